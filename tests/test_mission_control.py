"""Mission control in flight, on the simulated clock: pause (hold) and
resume, and set current.

The square mission: 0 takeoff, 1 speed, 2-6 waypoints, 7 land. Paused
after item 3 it must hold its position; resumed it goes on with item 4;
told to make item 6 current after item 4 it skips item 5.
"""
import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from conftest import inst
from gcs_tools import missionfile
from sitl.flight import FlightRecord, MissionPlan, run_flight
from sitl.processes import SitlConfig

M = mavlink
ITEMS = missionfile.read("missions/square.waypoints").items


def _reached(gcs, seq):
    return lambda: any(s == seq for _, s in gcs.reached)


def pause_resume_skip(gcs, plan, rec: FlightRecord):
    gcs.wait_heartbeat()
    assert gcs.upload_mission(plan.items) == M.MAV_MISSION_ACCEPTED
    gcs.arm(60)
    assert gcs.command_ok(M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    gcs.wait(_reached(gcs, 3), 120, "item 3")
    assert gcs.command_ok(M.MAV_CMD_DO_SET_MODE, 1, 4, 3) == M.MAV_RESULT_ACCEPTED     # pause: AUTO.LOITER
    rec.mark("pause", gcs)
    gcs.hold(10.0)
    rec.mark("resume", gcs)
    assert gcs.command_ok(M.MAV_CMD_DO_SET_MODE, 1, 4, 4) == M.MAV_RESULT_ACCEPTED     # resume: AUTO.MISSION
    gcs.wait(_reached(gcs, 4), 120, "item 4")
    gcs.mav.mission_set_current_send(1, 1, 6)
    gcs.wait(lambda: not gcs.armed, 300, "landed and disarmed")
    rec.mark("disarmed", gcs)
    rec.reached = list(gcs.reached)


def test_pause_holds_resume_continues_set_current_skips(tmp_path):
    rec_holder = {}

    def script(gcs, plan, rec):
        rec_holder["rec"] = rec
        pause_resume_skip(gcs, plan, rec)

    s = run_flight(SitlConfig(instance=inst(17), run_dir=str(tmp_path / "ctl")), MissionPlan("square", ITEMS),
                   script=script)
    assert s["ok"], s
    reached = [seq for _, seq in rec_holder["rec"].reached]
    assert reached == [0, 1, 2, 3, 4, 6, 7]
    truth = dict(np.load(tmp_path / "ctl" / "truth.npz"))
    ph = s["phases"]
    held = (truth["t"] >= ph["pause"] + 4.0) & (truth["t"] <= ph["resume"])
    p = truth["pos"][held]
    assert np.hypot(*(p[:, :2] - p[0, :2]).T).max() < 0.3       # holding still while paused
