"""The A-37 through the whole stack: FCC airframe a37 (class fixedwing) on sim_bridge's A-37, flown by
a MAVLink ground station (gcs_tools.simgcs): HEARTBEAT type, arming, NAV_TAKEOFF as a runway take-off
(roll on the centreline, rotation, lift-off) and the back-stepping climb-out to the take-off altitude,
with VFR_HUD's airspeed from the pitot. Ground truth judges."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from conftest import inst
from sitl.flight import TakeoffPlan, fly_takeoff, run_flight
from sitl.processes import SitlConfig

TAKEOFF_ALT = 150.0


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("a37")
    cfg = SitlConfig(vehicle="a37", instance=inst(46), run_dir=str(tmp / "run"))
    records = {}

    def script(gcs, plan, rec):
        records["rec"] = rec
        fly_takeoff(gcs, plan, rec)
    summary = run_flight(cfg, TakeoffPlan(takeoff_alt=TAKEOFF_ALT), script=script)
    assert "error" not in summary, (summary.get("error"), summary.get("fcc_log_tail"))
    return summary, records["rec"], dict(np.load(tmp / "run" / "truth.npz"))


def test_the_fcc_says_it_is_a_fixed_wing(flight):
    _, rec, _ = flight
    assert rec.heartbeat_type == mavlink.MAV_TYPE_FIXED_WING


def test_the_take_off_roll_keeps_to_the_centreline_and_lifts_off_at_flying_speed(flight):
    _, rec, truth = flight
    t, p, v, ground = truth["t"], truth["pos"], truth["vel"], truth["on_ground"]
    armed = t >= rec.phases["armed"]
    roll = armed & ground & (np.linalg.norm(v, axis=1) > 1.0)
    assert roll.any()
    # within 3 m of the runway's line (east = 0; the FCC lays its line along its compass heading at the start:
    # a few tenths of a degree off the true one, 2.1 m over the 300 m run when this test was written)
    assert np.abs(p[roll, 1]).max() < 3.0
    liftoff = np.argmax(armed & ~ground)
    speed = np.linalg.norm(v[liftoff])
    assert 45.0 < speed < 90.0                              # above the 46 m/s stall, below the climb speed
    assert 50.0 < p[liftoff, 0] < 800.0                     # a take-off run of a light jet, metres north


def test_the_climb_out_reaches_the_take_off_altitude_wings_level(flight):
    _, rec, truth = flight
    t, p, euler = truth["t"], truth["pos"], np.degrees(truth["euler"])
    done = min(np.searchsorted(t, rec.phases["takeoff_done"]), len(t) - 1)
    height = -p[done, 2] - (-p[0, 2])
    assert abs(height - TAKEOFF_ALT) < 15.0
    # the climb proper: the loiter that follows take-off turns at once (its first tenths of a second
    # fall before the ground station sees the mode change)
    climbing = (t > rec.phases["armed"]) & ~truth["on_ground"] & (-p[:, 2] + p[0, 2] < TAKEOFF_ALT - 15.0)
    assert np.abs(euler[climbing, 0]).max() < 10.0          # roll: a straight climb-out
    # straight on: within 5 m of the line through the start of the run and the lift-off point (the line
    # is laid along the FCC's compass heading, a few tenths of a degree off true north)
    armed = t >= rec.phases["armed"]
    start, liftoff = p[np.argmax(armed), :2], p[np.argmax(armed & ~truth["on_ground"]), :2]
    d = (liftoff - start) / np.linalg.norm(liftoff - start)
    rel = p[climbing, :2] - start
    assert np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]).max() < 5.0


def test_vfr_hud_airspeed_is_the_pitots(flight):
    _, rec, truth = flight
    samples = [(s, a) for s, a, _ in rec.airspeeds if a > 30.0]
    assert len(samples) > 10
    t, air = truth["t"], truth.get("airspeed")
    v = np.linalg.norm(truth["vel"], axis=1) if air is None else air
    errors = [abs(a - v[min(np.searchsorted(t, s), len(t) - 1)]) for s, a in samples]
    assert max(errors) < 2.0 and not math.isnan(max(errors))
