"""Each bundled mission flown through both processes (issue 4 'must show').

Scripted on the simulated clock like ``sitl fly MISSION``: upload, arm,
MISSION_START, follow MISSION_ITEM_REACHED to the end, land. Figures come
from ground truth: every item reached in order (DO_JUMP repeats included),
cross-track error at 5 m/s, landing on the mission's land point.
"""
import pytest

from conftest import inst
from gcs_tools import missionfile
from sitl.flight import MissionPlan, fly_mission, run_flight
from sitl.processes import SitlConfig

MISSIONS = ["square", "survey", "jump", "pick_and_place"]
WIND = {"wind_speed": 5.0, "wind_dir_deg": 45.0,
        "gust": {"amplitude": [3.0, 2.0, 0.0], "length_m": 30.0, "start_s": 20.0}}


def fly(tmp_path, name: str, instance: int, **cfg_kw) -> dict:
    path = f"missions/{name}.waypoints"
    plan = MissionPlan(path, missionfile.read(path).items)
    summary = run_flight(SitlConfig(instance=instance, run_dir=str(tmp_path / name), **cfg_kw), plan,
                         script=fly_mission)
    assert summary["ok"], (summary.get("error"), summary.get("fcc_log_tail"), summary.get("sim_log_tail"))
    return summary


@pytest.mark.parametrize("name", MISSIONS)
def test_bundled_mission_in_calm_air(tmp_path, name):
    s = fly(tmp_path, name, inst(15))
    assert s["reached_in_order"], (s["reached"], s["expected_reached"])
    assert s["max_cross_track_m"] <= 0.5
    assert s["land_error_m"] <= 0.5
    if name == "jump":
        assert s["jumps"] == {"5": 2}          # DO_JUMP at seq 5, repeat 2


def test_square_in_wind_and_gusts(tmp_path):
    s = fly(tmp_path, "square", inst(16), env=WIND)
    assert s["reached_in_order"]
    assert s["max_cross_track_m"] <= 1.5
    assert s["land_error_m"] <= 0.5
