"""Mission runner: executes the stored mission item by item.

NAV items become behaviours (fcc.multirotor.behaviours); DO_ and
CONDITION_ items act at once (or wait, for CONDITION_DELAY) and the runner
moves on; DO_SET_HOME and DO_GRIPPER are handed to the navigator as
``actions``, which it publishes for the commander and the payload. Each item reached is reported (MissionStatus.reached and
reached_count), the ground station sees MISSION_CURRENT and
MISSION_ITEM_REACHED from that. DO_JUMP jumps ``param2`` times (-1 =
forever) to item ``param1``. At the end the runner holds, lands or returns
(MIS_END_ACTION 0/1/2).

Frames (MISSION_ITEM_INT): global ones use degE7 and the estimator's
reference point; GLOBAL_RELATIVE_ALT altitudes are above home, GLOBAL ones
AMSL; LOCAL_NED x/y are metres x 1e4. lat = lon = 0 on TAKEOFF/LAND means
'where the vehicle is' (PX4's convention).
"""
from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc.multirotor.behaviours import Goto, Land, Rtl, Takeoff, corner  # noqa: E402
from fcc.topics import MissionStatus  # noqa: E402
from vocab.geodesy import geodetic_to_ned  # noqa: E402
from vocab.mission_items import FRAME_LOCAL_NED, GLOBAL_FRAMES, RELATIVE_FRAMES  # noqa: E402

C = mavlink
END_HOLD, END_LAND, END_RTL = 0, 1, 2
REACHED_LOG = 64


def local_point(item, pos, status):
    """(x, y, z) local NED of a NAV item; NaN x/y for 'here' (lat = lon = 0)."""
    if item.frame == FRAME_LOCAL_NED:
        return item.x * 1e-4, item.y * 1e-4, item.z
    if item.frame in RELATIVE_FRAMES:
        z = status.home_z - item.z
    elif item.frame in GLOBAL_FRAMES:
        z = -(item.z - pos.ref_alt)
    else:
        z = pos.z
    if item.x == 0 and item.y == 0:
        return math.nan, math.nan, z
    x, y, _ = geodetic_to_ned((pos.ref_lat, pos.ref_lon, pos.ref_alt), item.lat_deg, item.lon_deg, pos.ref_alt)
    return x, y, z


def new_request(bus, topic, serials: dict, key: str):
    """The latest ``topic`` message on the bus if its ``serial`` is one not yet acted on (then
    remembered in ``serials[key]``), else None: how a navigator takes each request once."""
    req = bus.get(topic)
    if req is None or req.serial == serials[key]:
        return None
    serials[key] = req.serial
    return req


def mission_status(now_us: int, runner, version) -> MissionStatus:
    """The MissionStatus of a runner (this module's, or a vehicle class's with the same progress fields)."""
    return MissionStatus(t_us=now_us, current=runner.current, reached=runner.reached,
                         reached_count=runner.reached_count, reached_log=tuple(runner.reached_log),
                         count=len(runner.items), finished=runner.finished, version=version)


def _or(value, fallback):
    return fallback if math.isnan(value) else value


class MissionRunner:
    def __init__(self, items, start: int, lim, end_action: int):
        self.items = items
        self.current = min(max(start, 0), len(items))
        self.lim = lim
        self.end_action = end_action
        self.behaviour = None
        self.jumps = {}
        self.reached = -1
        self.reached_count = 0
        self.reached_log = []
        self.finished = False
        self.speed = None
        self.yaw = None
        self._delay_until = None
        self._last_point = None      # where the previous NAV item left the vehicle (leg start)
        self.actions = []            # ('home', (x, y, z)) / ('gripper', (instance, action)) /
                                     # ('sysid', (axis, signal, amp, duration)) for the navigator

    def set_current(self, seq: int) -> None:
        self.current = min(max(seq, 0), len(self.items))
        self.behaviour = None
        self.finished = False
        self._last_point = None

    def step(self, now_us, pos, status, yaw):
        """The behaviour to fly this step (None: hold where you are)."""
        if self.yaw is None:
            self.yaw = yaw
        for _ in range(len(self.items) + 1):      # DO_ items chain within one step
            if self.behaviour is not None:
                if self.behaviour.step(now_us, pos, status) and not self.finished:
                    self._item_done()
                    continue
                return self.behaviour
            if self.current >= len(self.items):
                return self._end(pos, status)
            if not self._start_item(now_us, self.items[self.current], pos, status):
                return self.behaviour
        return self.behaviour

    def _item_done(self) -> None:
        self._report(self.current)
        self.behaviour = None
        self.current += 1

    def _report(self, seq: int) -> None:
        self.reached = seq
        self.reached_count += 1
        self.reached_log.append(seq)
        del self.reached_log[:-REACHED_LOG]

    def _end(self, pos, status):
        if not self.finished:
            self.finished = True
            if self.end_action == END_LAND:
                self.behaviour = Land(pos.x, pos.y, self.yaw, self.lim)
            elif self.end_action == END_RTL:
                self.behaviour = Rtl(pos, status, self.yaw, self.lim)
        return self.behaviour

    def _start_item(self, now_us, item, pos, status) -> bool:
        """Begin an item; True when it completed at once (DO_/CONDITION_)."""
        cmd = item.command
        if cmd in NAV_BUILDERS:
            self.behaviour = NAV_BUILDERS[cmd](self, item, pos, status)
            return False
        if cmd == C.MAV_CMD_CONDITION_DELAY:
            if self._delay_until is None:
                self._delay_until = now_us + int(item.param1 * 1e6)
            if now_us < self._delay_until:
                return False
            self._delay_until = None
        elif cmd == C.MAV_CMD_DO_JUMP:
            return self._jump(item)
        elif cmd == C.MAV_CMD_DO_CHANGE_SPEED and item.param2 != -1:      # -1: no change, -2: default
            self.speed = item.param2 if item.param2 > 0 else None
        elif cmd == C.MAV_CMD_DO_SET_HOME:
            where = (math.nan,) * 3 if item.param1 == 1 else local_point(item, pos, status)
            self.actions.append(("home", where))
        elif cmd == C.MAV_CMD_DO_GRIPPER:
            self.actions.append(("gripper", (int(item.param1), int(item.param2))))
        elif cmd == C.MAV_CMD_USER_1:                   # DO_SYSID (fcc/control/sysid.py)
            self.actions.append(("sysid", (int(item.param1), int(item.param2), item.param3, item.param4)))
        elif cmd == C.MAV_CMD_CONDITION_YAW:
            turn = math.radians(item.param1) * (-1.0 if item.param3 < 0 else 1.0)
            self.yaw = self.yaw + turn if item.param4 else math.radians(item.param1)
        self._item_done()
        return True

    def _jump(self, item) -> bool:
        done = self.jumps.get(item.seq, 0)
        if item.param2 >= 0 and done >= item.param2:
            self._item_done()
            return True
        self.jumps[item.seq] = done + 1
        self._report(item.seq)
        self.current = int(item.param1)
        return True

    # -- NAV items --

    def _waypoint(self, item, pos, status):
        x, y, z = local_point(item, pos, status)
        x, y = _or(x, pos.x), _or(y, pos.y)
        yaw = self.yaw if math.isnan(item.param4) else math.radians(item.param4)
        self.yaw = yaw
        start = self._last_point or (pos.x, pos.y)
        turn = (0.0, 0.0)
        nxt = self._next_waypoint(pos, status)
        if nxt is not None and item.param1 <= 0:
            turn = corner(start, (x, y), nxt, self.speed or self.lim.cruise, self.lim)
        self._last_point = (x, y)
        return Goto(x, y, z, yaw, self.lim, speed=self.speed, hold_s=item.param1, radius=item.param2,
                    leg_from=start, corner=turn)

    def _next_waypoint(self, pos, status):
        """The point of the next item if it is a plain waypoint (a corner to turn at)."""
        seq = self.current + 1
        if seq >= len(self.items) or self.items[seq].command != C.MAV_CMD_NAV_WAYPOINT:
            return None
        x, y, _ = local_point(self.items[seq], pos, status)
        return None if math.isnan(x) else (x, y)

    def _loiter(self, item, pos, status):
        x, y, z = local_point(item, pos, status)
        x, y = _or(x, pos.x), _or(y, pos.y)
        start, self._last_point = self._last_point or (pos.x, pos.y), (x, y)
        forever = item.command == C.MAV_CMD_NAV_LOITER_UNLIM
        return Goto(x, y, z, self.yaw, self.lim, speed=self.speed, hold_s=item.param1 if item.command == C.MAV_CMD_NAV_LOITER_TIME else 0.0,
                    forever=forever, leg_from=start)

    def _takeoff(self, item, pos, status):
        x, y, z = local_point(item, pos, status)
        behaviour = Takeoff(pos, z, self.yaw, self.lim, x=None if math.isnan(x) else x,
                            y=None if math.isnan(y) else y)
        self._last_point = (behaviour.t.x, behaviour.t.y)
        return behaviour

    def _land(self, item, pos, status):
        x, y, _ = local_point(item, pos, status)
        self._last_point = None
        return Land(_or(x, pos.x), _or(y, pos.y), self.yaw, self.lim)

    def _rtl(self, item, pos, status):
        self._last_point = None
        return Rtl(pos, status, self.yaw, self.lim)


NAV_BUILDERS = {
    C.MAV_CMD_NAV_WAYPOINT: MissionRunner._waypoint,
    C.MAV_CMD_NAV_LOITER_TIME: MissionRunner._loiter,
    C.MAV_CMD_NAV_LOITER_UNLIM: MissionRunner._loiter,
    C.MAV_CMD_NAV_LOITER_TURNS: MissionRunner._loiter,      # a multirotor reaches the point and goes on
    C.MAV_CMD_NAV_TAKEOFF: MissionRunner._takeoff,
    C.MAV_CMD_NAV_LAND: MissionRunner._land,
    C.MAV_CMD_NAV_RETURN_TO_LAUNCH: MissionRunner._rtl,
}
