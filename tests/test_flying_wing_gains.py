"""Seed 002's gain design on our flying-wing model (sitl/experiments/flying_wing_gains.py): PID
pitch-from-elevator and roll-from-aileron by Complex-RF, nominal and robust (C_mq / C_lp +-10 %).
What the robust set buys: its margins hold on every model, where the nominal set's phase margin
drops below 45 deg on the perturbed ones, and its worst overshoot is smaller. Bounds stated
(the issue asks for them): robust worst-case overshoot < 20 % in pitch and < 30 % in roll, 2 %
settling < 3 s in pitch and < 8 s in roll (the slow spiral mode's tail)."""
from __future__ import annotations

import pytest

from sitl.experiments import flying_wing_gains as fwg

BOUNDS = {"pitch": (20.0, 3.0), "roll": (30.0, 8.0)}      # worst overshoot %, worst settling s


@pytest.fixture(scope="module")
def result():
    return fwg.run()


@pytest.mark.parametrize("loop", ["pitch", "roll"])
def test_the_robust_set_keeps_its_margins_and_bounds_on_every_model(result, loop):
    steps = result[loop]["steps"]
    robust, nominal = steps["robust"].values(), steps["nominal"].values()
    assert all(f["pm_deg"] >= fwg.PM_MIN - 0.01 and abs(f["gm_db"]) >= fwg.GM_MIN_DB for f in robust)
    assert min(f["pm_deg"] for f in nominal) < fwg.PM_MIN - 1.0        # the nominal set's margin is spent
    worst = lambda fs, key: max(f[key] for f in fs)                   # noqa: E731
    assert worst(robust, "overshoot_pct") < worst(nominal, "overshoot_pct")
    overshoot_max, settling_max = BOUNDS[loop]
    assert worst(robust, "overshoot_pct") < overshoot_max and worst(robust, "settling_s") < settling_max


def test_the_gains_are_inside_the_search_box_not_on_its_walls(result):
    for loop in ("pitch", "roll"):
        for gains in result[loop]["gains"].values():
            for value, top in zip((gains["kp"], gains["ki"], gains["kd"]), fwg.GAIN_MAX):
                assert 0.0 < value < 0.95 * top, (loop, gains)
