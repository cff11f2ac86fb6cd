"""SITL flights, simulator and FCC in one process or two, MAVLink all the way (issue 2 'must show').

Each flight: arm, take off to 10 m, hover 20 s sim time, land, disarm --
scripted by a ground station on the simulated clock. Figures come from the
simulator's ground truth, with the default sensor noise on.
"""
import numpy as np
import pytest

from conftest import inst
from sitl_harness import fly_hover


@pytest.mark.parametrize("vehicle, instance", [("quad_x", 11), ("x8", 12)])
def test_hover_accuracy_and_landing_calm_air(tmp_path, vehicle, instance):
    s, truth = fly_hover(tmp_path, vehicle, inst(instance), vehicle=vehicle)
    assert s["hover_rms_horizontal_m"] <= 0.10
    assert s["hover_rms_altitude_m"] <= 0.15
    assert s["touchdown_distance_m"] <= 0.3
    assert "disarmed" in s["phases"]
    assert truth["on_ground"][-1]


def test_hover_holds_within_half_a_metre_in_wind_and_gust(tmp_path):
    gust = {"amplitude": [3.0, 2.0, 0.0], "length_m": 30.0, "start_s": 0.0}
    s, truth = fly_hover(tmp_path, "wind", inst(13), env={"wind_speed": 5.0, "wind_dir_deg": 45.0, "gust": gust})
    hover = (truth["t"] >= s["phases"]["hover_start"]) & (truth["t"] <= s["phases"]["hover_end"])
    assert s["hover_max_horizontal_m"] <= 0.5
    assert s["hover_max_altitude_m"] <= 0.5
    assert hover.sum() > 900          # the whole 20 s window was sampled at 50 Hz
    assert s["touchdown_distance_m"] <= 0.5


def test_same_seed_gives_identical_ground_truth_in_one_process_or_two(tmp_path):
    """The one-process mode's direct link carries the bytes TCP would, so it
    flies the two-process flight bit for bit."""
    _, a = fly_hover(tmp_path, "a", inst(14), seed=7, hover_s=5.0)
    _, b = fly_hover(tmp_path, "b", inst(14), seed=7, hover_s=5.0, processes=2)
    _, c = fly_hover(tmp_path, "c", inst(14), seed=8, hover_s=5.0)
    assert a["t"].shape == b["t"].shape
    assert all(np.array_equal(a[k], b[k]) for k in a) and sorted(a) == sorted(b)
    assert not np.array_equal(a["pos"][: len(c["pos"])], c["pos"][: len(a["pos"])])
