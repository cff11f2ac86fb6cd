"""Seed 002's flying wing through the whole stack: FCC airframe flying_wing (elevons, hand launch, belly
landing, seed 002's PID loops with the robust Complex-RF gains) on sim_bridge's flying wing, flying
missions/flying_wing_two_points.waypoints -- a throw, a climb to 15 m, two waypoints 20 m apart at
10 m/s, two loiter turns, a belly landing at home. Ground truth judges (gcs_tools.mission_eval.wing_flight);
the bounds are what the flights measured when these tests were written (2026-12-17), with margin."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from conftest import inst
from vocab.geodesy import DEFAULT_HOME, geodetic_to_ned

MISSION = Path(__file__).resolve().parent.parent / "missions" / "flying_wing_two_points.waypoints"


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    from sitl.experiments.flying_wing_mission import Case, fly
    out = tmp_path_factory.mktemp("wing")
    result = fly(Case("calm"), inst(66), out)
    assert result["error"] is None, result
    run = Path(result["truth"]).parent
    return result, dict(np.load(result["truth"])), dict(np.load(run / "fcc_log.npz"))


def test_every_item_is_reached_and_the_wing_ends_disarmed(flight):
    result, _, _ = flight
    assert result["reached"] == [0, 1, 2, 3, 4]        # take-off, WP1, WP2, loiter, LAND (at the stop)
    assert result["disarmed"]


def test_the_hand_launch_keeps_the_motor_off_until_the_throw_then_climbs(flight):
    _, truth, log = flight
    t, p = truth["t"], truth["pos"]
    speed = np.linalg.norm(truth["vel"], axis=1)
    thrown = t[np.argmax(speed > 1.0)]                 # the hand starts moving
    out_t, motor = log["ActuatorControls.t_us"] * 1e-6, log["ActuatorControls.thrust"]
    held = (out_t < thrown - 0.1) & (out_t > 1.0)
    assert held.any() and motor[held].max() == 0.0    # armed in the hand, the motor off
    on = out_t[np.argmax(motor > 0.2)]
    assert 0.0 < on - thrown < 0.4                     # the launch detector fires within the 0.25 s throw
    assert -p[0, 2] == pytest.approx(1.8, abs=0.01)    # thrown from the hand's height
    climbed = t > thrown + 15.0
    assert (-p[climbed, 2] - 1.8).max() > 14.0         # to the take-off altitude (15 m above the hand)
    first_climb = (t > thrown) & (t < thrown + 15.0)
    assert (-p[first_climb, 2]).min() > 1.0            # no sinking back to the ground after the throw


def test_the_legs_are_flown_on_the_line_at_height_and_speed(flight):
    result, _, _ = flight
    assert result["cross_track_max"] < 1.5             # measured 0.64 m
    assert result["height_err_max"] < 3.5              # measured 2.1 m: the climb-out's overshoot
    assert result["height_err_rms"] < 1.5
    assert result["airspeed_err_rms"] < 1.5            # measured 1.1 m/s, the climb-out's speed-up included


def test_the_loiter_holds_its_radius_at_a_steady_bank(flight):
    result, _, _ = flight
    assert result["loiter_radius_err_rms"] < 2.0       # measured 0.9 m on a 25 m circle
    assert result["bank_max_deg"] < 47.0               # measured 40: the roll-in to a 35 deg command


def test_the_belly_landing_touches_down_near_home_on_the_approach_and_slides_to_a_stop(flight):
    result, truth, _ = flight
    assert -5.0 < result["touchdown_past_aim_m"] < 20.0      # measured 7.3 m past: the flare floats
    assert abs(result["touchdown_off_line_m"]) < 2.0
    assert 0.0 < result["touchdown_sink_mps"] < 1.6          # measured 1.13 m/s
    assert 1.0 < result["slide_m"] < 12.0                     # measured 6.2 m on grass (mu 0.4)
    v_end = np.linalg.norm(truth["vel"][-1])
    assert v_end < 0.05 and truth["on_ground"][-1]


# -- a real ground station flies it: MAVSDK --

def test_mavsdk_uploads_the_two_waypoint_mission_and_the_wing_flies_it_and_lands(sitl_factory):
    from gcs_tools import missionfile
    from test_mavsdk import Client
    items = missionfile.read(MISSION).items
    procs = sitl_factory(inst(67), vehicle="flying_wing")
    c = Client(inst(67))
    try:
        c.fly_mission_raw(items, "in the air (thrown)", 240)
    finally:
        c.close()
    procs.stop()
    truth = dict(np.load(procs.truth_path))
    p = truth["pos"]
    for item in items[1:3]:                              # the two waypoints, passed within their 5 m
        n, e, _ = geodetic_to_ned(DEFAULT_HOME, item.x * 1e-7, item.y * 1e-7, DEFAULT_HOME[2])
        closest = np.hypot(p[:, 0] - n, p[:, 1] - e).min()
        assert closest < item.param2, (item.seq, closest)
    assert len(truth["touchdowns"]) and truth["touchdowns"][0][1] < 1.6
    td = min(int(np.searchsorted(truth["t"], truth["touchdowns"][0][0])), len(p) - 1)
    assert math.hypot(*p[td, :2]) < 20.0                # on the approach, near home (the aim)
    assert mavlink.MAV_CMD_NAV_LAND == items[-1].command


# -- what an ArduPlane user expects of a small wing: a sensible RTL --

def test_a_lost_link_brings_the_wing_home_to_circle_at_its_rtl_height(tmp_path):
    """The ground station's heartbeat stops on the first leg: "link lost", RTL -- the mission has no
    DO_LAND_START, so home at FWN_RTL_ALT (20 m above the field) and a FWN_LOITER_R (25 m) circle about
    it, as ArduPlane's RTL loiters over home (RTL_AUTOLAND 0)."""
    from gcs_tools import missionfile
    from sitl.flight import MissionPlan, run_flight, start_mission
    from sitl.processes import SitlConfig
    from vocab import modes
    items = missionfile.read(MISSION).items
    cfg = SitlConfig(vehicle="flying_wing", instance=inst(66), run_dir=str(tmp_path / "run"))

    def script(gcs, plan, rec):
        start_mission(gcs, plan, rec)
        gcs.wait(lambda: any(seq == 0 for _, seq in gcs.reached), 60.0, "take-off done")
        gcs.link_down = lambda sim_s: True
        gcs.wait(lambda: gcs.mode == modes.RTL, 30.0, "RTL")
        rec.mark("rtl", gcs)
        gcs.hold(60.0)
        rec.mark("end", gcs)
    summary = run_flight(cfg, MissionPlan("wing link loss", items), script=script)
    assert "end" in summary["phases"], (summary.get("error"), summary.get("events"))
    truth = dict(np.load(tmp_path / "run" / "truth.npz"))
    t, p = truth["t"], truth["pos"]
    last = (t > summary["phases"]["end"] - 20.0) & (t <= summary["phases"]["end"])
    radius = np.hypot(p[last, 0], p[last, 1])
    assert np.all(np.abs(radius - 25.0) < 5.0)                   # on the circle about home
    assert np.all(np.abs(-p[last, 2] - 20.0) < 2.5)              # at 20 m above the grass
