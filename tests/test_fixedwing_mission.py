"""A fixed-wing mission (fcc/fixedwing/mission.py) flown by the A-37 in process: waypoints, a loiter
of one clockwise turn, a timed counter-clockwise loiter, then a loiter without end."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fcc.fixedwing.backstepping import THEOREM_2
from fcc.fixedwing.guidance import PathFollower
from fcc.fixedwing.mission import FixedWingMission
from sim_bridge.vehicle import load_vehicle
from sitl.experiments import backstepping as bs
from vocab.mission_items import FRAME_LOCAL_NED, MissionItem, mavlink as C

ALT, SPEED = 1000.0, 100.0


def item(seq, command, n, e, alt=ALT, p1=0.0, p3=0.0):
    return MissionItem(seq=seq, frame=FRAME_LOCAL_NED, command=command, param1=p1, param3=p3,
                       x=round(n * 1e4), y=round(e * 1e4), z=-alt)


ITEMS = (item(0, C.MAV_CMD_NAV_WAYPOINT, 4000, 0),
         item(1, C.MAV_CMD_DO_CHANGE_SPEED, 0, 0),                        # passed over here
         item(2, C.MAV_CMD_NAV_LOITER_TURNS, 6000, 3000, p1=1, p3=1200),  # one clockwise turn
         item(3, C.MAV_CMD_NAV_WAYPOINT, 2000, 6000, alt=1200),
         item(4, C.MAV_CMD_NAV_LOITER_TIME, 0, 6000, p1=60, p3=-1000),    # 60 s counter-clockwise
         item(5, C.MAV_CMD_NAV_LOITER_UNLIM, 0, 0))


def locate(it):
    return it.x * 1e-4, it.y * 1e-4, it.z


@pytest.fixture(scope="module")
def flight():
    mission, follower, times = FixedWingMission(ITEMS, (0.0, 0.0, -ALT), locate, SPEED), PathFollower(), {}

    def profile(t, state, position):
        before = mission.reached_count
        cmd = mission.command(t, position, math.hypot(*state.v_ned[:2]), follower)
        if mission.reached_count > before:
            times[mission.reached] = t
        return cmd.speed, cmd.gamma, cmd.chi

    run = bs.fly(load_vehicle("a37"), THEOREM_2, 560.0, profile=profile, start=(SPEED, ALT))
    return mission, times, run


def test_the_items_are_reached_in_order_and_the_last_loiter_holds(flight):
    mission, times, _ = flight
    assert mission.reached_log == [0, 1, 2, 3, 4]   # the DO_ item is passed at once; LOITER_UNLIM never ends
    assert not mission.finished


def test_the_loiters_keep_their_direction_count_and_radius(flight):
    _, times, run = flight
    t, pos = np.asarray(run.t), np.asarray(run.position)
    assert times[4] - times[3] > 60.0               # the timed loiter: its 60 s count starts on the circle
    for seq, centre, radius, clockwise in ((2, (6000, 3000), 1200, True), (4, (0, 6000), 1000, False)):
        start = times[seq - 1] if seq - 1 in times else times[seq - 2]
        sel = (t > times[seq] - 0.25 * (times[seq] - start)) & (t < times[seq])  # the last quarter of each loiter
        d = np.hypot(pos[sel, 0] - centre[0], pos[sel, 1] - centre[1])
        assert np.max(np.abs(d - radius)) < 15.0, seq
        bearing = np.unwrap(np.arctan2(pos[sel, 1] - centre[1], pos[sel, 0] - centre[0]))
        assert (bearing[-1] > bearing[0]) == clockwise, seq
    climb = (t > times[3] - 5) & (t < times[3])
    assert np.all(np.abs(-pos[climb, 2] - 1200.0) < 5.0)     # the leg to item 3 climbed to its height


def test_a_home_row_before_the_take_off_is_not_flown_from_the_runway():
    """MAVProxy uploads a WPL file's home row as item 0 (a NAV_WAYPOINT at home): on the ground the
    mission starts with the take-off roll, not with a leg to home."""
    from fcc.fixedwing.phases import ROLL
    items = (item(0, C.MAV_CMD_NAV_WAYPOINT, 0.3, -0.2, alt=0.0), item(1, C.MAV_CMD_NAV_TAKEOFF, 0, 0, alt=150.0),
             item(2, C.MAV_CMD_NAV_WAYPOINT, 3000, 0, alt=250.0))
    mission = FixedWingMission(items, (0.0, 0.0, 0.0), locate, SPEED, on_ground=True)
    cmd = mission.command(0.0, (0.0, 0.0, 0.0), 0.0, PathFollower())
    assert cmd.phase == ROLL and mission.current == 1 and mission.reached_log == [0]
