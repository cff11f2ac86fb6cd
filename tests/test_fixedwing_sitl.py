"""The A-37 through the whole stack: FCC airframe a37 (class fixedwing) on sim_bridge's A-37, flown by
a MAVLink ground station (gcs_tools.simgcs): HEARTBEAT type, arming, NAV_TAKEOFF as a runway take-off
(roll on the centreline, rotation, lift-off) and the back-stepping climb-out to the take-off altitude,
with VFR_HUD's airspeed from the pitot. Ground truth judges."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from conftest import inst
from sitl.flight import TakeoffPlan, fly_takeoff, run_flight, start_mission
from sitl.processes import SitlConfig

TAKEOFF_ALT = 150.0
MISSIONS = Path(__file__).resolve().parent.parent / "missions"
C_LAND, C_LAND_START = mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_DO_LAND_START


def missionfile_items(name: str):
    from gcs_tools import missionfile
    return missionfile.read(MISSIONS / f"{name}.waypoints").items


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
    # within 4 m of the runway's line (east = 0; the FCC lays its line along its compass heading at the start:
    # a few tenths of a degree off the true one, 2.1-3.1 m over the 300-400 m run when this test was written)
    assert np.abs(p[roll, 1]).max() < 4.0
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


# -- a real ground station flies the A-37's mission: MAVSDK --

def _touchdown(truth):
    """(time, metres past the aim point at home, metres off the take-off run's line, sink m/s)."""
    from gcs_tools.mission_eval import runway_touchdown
    r = runway_touchdown(truth, (0.0, 0.0))
    assert r, "no runway touchdown after the flight"
    return r["runway_touchdown_s"], r["runway_past_aim_m"], r["runway_off_centreline_m"], r["runway_sink_mps"]


def test_mavsdk_flies_the_a37_circuit_to_a_touchdown_on_the_centreline(sitl_factory):
    from test_mavsdk import Client
    procs = sitl_factory(inst(47), vehicle="a37")
    c = Client(inst(47))
    try:
        c.fly_mission_raw(missionfile_items("a37_circuit"), "in the air (take-off roll done)", 300)
    finally:
        c.close()
    procs.stop()
    truth = dict(np.load(procs.truth_path))
    assert len(truth["touchdowns"]), ("no touchdown", truth["t"][-1], truth["pos"][-1])
    _, north, east, sink = _touchdown(truth)
    assert -50.0 < north < 300.0              # the aim point is home (0, 0); the flare floats past it
    assert abs(east) < 5.0                    # on the runway's centreline (the take-off run's line)
    assert 0.0 < sink < 2.5                   # a landing, not an arrival
    assert truth["euler"][-1][0] == pytest.approx(0.0, abs=0.05)   # stopped wings level, on its wheels


# -- failsafe: link loss mid-mission --

def test_link_loss_mid_mission_returns_home_and_loiters_over_it(tmp_path):
    """A mission without a landing sequence; the ground station's heartbeat stops 60 s into it: RTL,
    home at FWN_RTL_ALT (300 m) and a circle of FWN_LOITER_R about it."""
    from gcs_tools.simgcs import GcsTimeout
    from sitl.flight import MissionPlan
    from vocab import modes
    items = [i for i in missionfile_items("a37_circuit") if i.command not in (C_LAND_START, C_LAND)]
    items = [dataclasses.replace(i, seq=k) for k, i in enumerate(items[:4])]   # take-off and three waypoints
    cfg = SitlConfig(vehicle="a37", instance=inst(48), run_dir=str(tmp_path / "run"))
    seen = {}

    def script(gcs, plan, rec):
        start_mission(gcs, plan, rec)
        gcs.link_down = lambda sim_s: sim_s > rec.phases["armed"] + 60.0
        try:
            gcs.wait(lambda: gcs.mode == modes.RTL, 120.0, "RTL")
        except GcsTimeout:
            return
        rec.mark("rtl", gcs)
        seen["texts"] = list(gcs.statustexts)
        gcs.hold(300.0)                        # home is ~3 km away: there, and more than a circle
        rec.mark("end", gcs)
    summary = run_flight(cfg, MissionPlan("a37 link loss", items), script=script)
    assert "rtl" in summary["phases"], (summary.get("error"), summary.get("events"))
    assert any("link lost" in text.lower() for _, _, text in seen["texts"])
    truth = dict(np.load(tmp_path / "run" / "truth.npz"))
    t, p = truth["t"], truth["pos"]
    last = (t > summary["phases"]["end"] - 60.0) & (t <= summary["phases"]["end"])
    radius = np.hypot(p[last, 0], p[last, 1])
    height = -p[last, 2] + p[0, 2]
    assert np.all(np.abs(radius - 1500.0) < 200.0)          # on the loiter circle about home
    assert np.all(np.abs(height - 300.0) < 30.0)            # at the return altitude


def test_gps_loss_mid_mission_loiters_level_on_dead_reckoning(tmp_path):
    """GPS stops for good 100 s into the mission, on a leg, in a 5 m/s wind: "GPS lost" and LOITER
    on dead reckoning (air data and the wind learnt before the loss): a steady level circle from
    where it was, for 200 s, holding its height, and its position estimate still near the truth."""
    import json

    from sitl.flight import MissionPlan
    from vocab import modes
    items = [i for i in missionfile_items("a37_circuit") if i.command not in (C_LAND_START, C_LAND)]
    items = [dataclasses.replace(i, seq=k) for k, i in enumerate(items[:4])]
    faults = json.dumps([{"kind": "sensor_stop", "target": "gps", "at_s": 100.0}])
    cfg = SitlConfig(vehicle="a37", instance=inst(52), run_dir=str(tmp_path / "run"),
                     sim_args=["--faults-json", faults, "--env", json.dumps({"wind_speed": 5.0, "wind_dir_deg": 45.0})])

    def script(gcs, plan, rec):
        start_mission(gcs, plan, rec)
        gcs.wait(lambda: any("gps lost" in text.lower() for _, _, text in gcs.statustexts), 150.0, "GPS lost")
        gcs.wait(lambda: gcs.mode == modes.LOITER, 5.0, "LOITER")
        rec.mark("loiter", gcs)
        gcs.hold(200.0)
        rec.mark("end", gcs)
    summary = run_flight(cfg, MissionPlan("a37 GPS loss", items), script=script)
    assert "end" in summary["phases"], (summary.get("error"), summary.get("events"))
    truth = dict(np.load(tmp_path / "run" / "truth.npz"))
    t, p, euler = truth["t"], truth["pos"], truth["euler"]
    lost, end = summary["phases"]["loiter"], summary["phases"]["end"]
    loiter = (t > lost) & (t <= end)
    height = -p[loiter, 2] + p[0, 2]
    assert np.all(np.abs(height - height[0]) < 40.0)                  # level
    bank = np.degrees(np.abs(euler[loiter, 0]))
    assert np.percentile(bank, 95) < 40.0 and bank.max() < 70.0       # a steady turn (~28 deg), not a spiral
    assert np.all(np.linalg.norm(truth["vel"][loiter], axis=1) > 70.0)  # flying, well above the stall
    log = dict(np.load(tmp_path / "run" / "fcc_log.npz"))
    log_t = log["VehicleLocalPosition.t_us"] * 1e-6
    k = np.searchsorted(log_t, end, side="right") - 1                 # the last estimate, and the truth then
    j = min(np.searchsorted(t, log_t[k]), len(t) - 1)
    drift = math.hypot(log["VehicleLocalPosition.x"][k] - p[j, 0] + p[0, 0],
                       log["VehicleLocalPosition.y"][k] - p[j, 1] + p[0, 1])
    assert log_t[k] > lost + 150.0
    assert drift < 600.0                                              # dead reckoning: 200 s at ~90 m/s
    centre = p[loiter][:, :2].mean(axis=0)                              # about one full circle and more
    assert np.hypot(*(centre - p[np.searchsorted(t, lost), :2])) < 2500.0   # circling where it lost the GPS


def test_a_new_current_item_during_the_take_off_roll_is_flown_after_the_take_off(tmp_path):
    """MISSION_SET_CURRENT 2 while the A-37 rolls (1 s after the start, on the ground): the roll and
    climb-out go on along the runway, and after the take-off (item 0) the mission flies to item 2,
    skipping item 1 (flown at once, the roll would turn towards a waypoint off the runway)."""
    from sitl.flight import MissionPlan
    cfg = SitlConfig(vehicle="a37", instance=inst(53), run_dir=str(tmp_path / "run"))
    seen, nav = {}, []

    def script(gcs, plan, rec):
        tap = gcs.on_message
        gcs.on_message = lambda msg: (tap(msg), msg.get_type() == "NAV_CONTROLLER_OUTPUT" and nav.append(
            (gcs.sim_s, msg.target_bearing, msg.wp_dist, msg.xtrack_error)))
        start_mission(gcs, plan, rec)
        gcs.hold(1.0)
        seen["rolling"] = gcs.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
        gcs.mav.mission_set_current_send(1, 1, 2)
        gcs.wait(lambda: any(seq == 2 for _, seq in gcs.reached), 240.0, "item 2")
        seen["reached"], seen["t_takeoff"] = [seq for _, seq in gcs.reached], gcs.reached[0][0]
        rec.mark("end", gcs)
    summary = run_flight(cfg, MissionPlan("a37 set current in the roll", missionfile_items("a37_circuit")),
                         script=script)
    assert "end" in summary["phases"], (summary.get("error"), summary.get("events"))
    assert seen["rolling"]
    assert seen["reached"] == [0, 2]
    truth = dict(np.load(tmp_path / "run" / "truth.npz"))
    rolling = truth["on_ground"].astype(bool) & (truth["t"] > summary["phases"]["mission_start"])
    assert rolling.any() and np.abs(truth["pos"][rolling, 1] - truth["pos"][0, 1]).max() < 4.0   # on the centreline
    # NAV_CONTROLLER_OUTPUT on the leg to item 2: bearing and distance to its waypoint, as the truth has them
    from vocab.geodesy import DEFAULT_HOME, geodetic_to_ned
    target = missionfile_items("a37_circuit")[2]
    wn, we, _ = geodetic_to_ned(DEFAULT_HOME, target.x * 1e-7, target.y * 1e-7, 0.0)
    leg = [(t, b, d, x) for t, b, d, x in nav if seen["t_takeoff"] + 2.0 < t < summary["phases"]["end"] - 2.0]
    assert len(leg) > 20
    for t, bearing, dist, xtrack in leg:
        n, e = truth["pos"][min(np.searchsorted(truth["t"], t), len(truth["t"]) - 1), :2] - truth["pos"][0, :2]
        true_dist = math.hypot(wn - n, we - e)
        assert abs(dist - true_dist) < 0.02 * true_dist + 20.0
        assert abs(math.remainder(bearing - math.degrees(math.atan2(we - e, wn - n)), 360.0)) < 3.0
        assert abs(xtrack) < 300.0 and math.isfinite(xtrack)


# -- MAVProxy flies it too; a lost link with a landing sequence lands --

def test_mavproxy_loads_arms_and_flies_the_a37_circuit_to_the_runway(sitl_factory, tmp_path):
    from test_peers_fly_missions import mavproxy_flies
    n = inst(49)
    procs = sitl_factory(n, vehicle="a37")
    mavproxy_flies(n, MISSIONS / "a37_circuit.waypoints", tmp_path, timeout_s=300.0)
    procs.stop()
    truth = dict(np.load(procs.truth_path))
    _, north, east, sink = _touchdown(truth)
    assert -50.0 < north < 300.0 and abs(east) < 5.0 and 0.0 < sink < 2.5


def test_link_loss_with_a_landing_sequence_returns_and_lands_on_the_runway(tmp_path):
    """The whole circuit; the link is lost 60 s in, on the first leg: RTL flies the mission's landing
    sequence (DO_LAND_START on), as PX4's RTL does with one, and the A-37 lands and disarms."""
    from sitl.flight import MissionPlan
    from vocab import modes
    items = missionfile_items("a37_circuit")
    cfg = SitlConfig(vehicle="a37", instance=inst(50), run_dir=str(tmp_path / "run"))

    def script(gcs, plan, rec):
        start_mission(gcs, plan, rec)
        gcs.link_down = lambda sim_s: sim_s > rec.phases["armed"] + 60.0
        gcs.wait(lambda: gcs.mode == modes.RTL, 120.0, "RTL")
        rec.mark("rtl", gcs)
        gcs.wait(lambda: not gcs.armed, 600.0, "landed and disarmed")
        rec.mark("disarmed", gcs)
    summary = run_flight(cfg, MissionPlan("a37 link loss, landing sequence", items), script=script)
    assert "disarmed" in summary["phases"], (summary.get("error"), summary.get("events"))
    truth = dict(np.load(tmp_path / "run" / "truth.npz"))
    t_touch, north, east, sink = _touchdown(truth)
    assert t_touch > summary["phases"]["rtl"] + 60.0          # it flew the approach, not a crash
    assert -50.0 < north < 300.0 and abs(east) < 5.0 and 0.0 < sink < 2.5


def test_low_battery_returns_and_flies_the_landing_sequence(tmp_path):
    """The avionics battery drops to 2 % of its charge 60 s into the circuit (3.41 V a cell, below
    BAT_LOW_CELL): "Low battery" and RTL, which on a mission with a landing sequence flies it; the
    A-37 lands and disarms."""
    import json

    from sitl.flight import MissionPlan
    from vocab import modes
    faults = json.dumps([{"kind": "battery_drain", "soc_drop": 0.97, "at_s": 60.0}])   # to 2 %: 3.41 V a cell
    cfg = SitlConfig(vehicle="a37", instance=inst(51), run_dir=str(tmp_path / "run"),
                     sim_args=["--faults-json", faults])

    def script(gcs, plan, rec):
        start_mission(gcs, plan, rec)
        gcs.wait(lambda: gcs.mode == modes.RTL, 120.0, "RTL")
        rec.mark("rtl", gcs)
        gcs.wait(lambda: not gcs.armed, 600.0, "landed and disarmed")
        rec.mark("disarmed", gcs)
    summary = run_flight(cfg, MissionPlan("a37 low battery", missionfile_items("a37_circuit")), script=script)
    assert "disarmed" in summary["phases"], (summary.get("error"), summary.get("events"))
    assert any("low battery" in text.lower() for _, _, text in summary["events"])
    truth = dict(np.load(tmp_path / "run" / "truth.npz"))
    t_touch, north, east, sink = _touchdown(truth)
    assert t_touch > summary["phases"]["rtl"] + 60.0
    assert -50.0 < north < 300.0 and abs(east) < 5.0 and 0.0 < sink < 2.5


def test_the_summary_judges_a_runway_landing_past_the_aim_point_and_off_the_centreline():
    from gcs_tools.mission_eval import runway_touchdown
    t = np.arange(0.0, 100.0, 0.5)
    ground = (t < 10.0) | (t >= 80.0)
    speed = np.where(t < 10.0, 6.0 * t, 60.0)
    north = np.where(t < 80.0, np.cumsum(speed) * 0.5 - 3000.0, 20.0)   # north along the runway, lands at 20 m
    pos = np.stack([north, np.where(t >= 80.0, 1.5, 0.0), np.zeros_like(t)], axis=1)
    vel = np.stack([speed, np.zeros_like(t), np.zeros_like(t)], axis=1)
    truth = {"t": t, "pos": pos, "vel": vel, "on_ground": ground, "touchdowns": np.array([[79.99, 0.8]])}
    out = runway_touchdown(truth, (0.0, 0.0))
    assert out == pytest.approx({"runway_past_aim_m": 20.0, "runway_off_centreline_m": 1.5, "runway_sink_mps": 0.8,
                                 "runway_touchdown_s": 80.0})
    hover = dict(truth, vel=np.zeros_like(vel))                       # took off vertically: not judged
    assert runway_touchdown(hover, (0.0, 0.0)) == {}
