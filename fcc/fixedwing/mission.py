"""A fixed-wing mission: its items as take-off, legs, loiter circles and a landing, flown in order.

- NAV_TAKEOFF: the runway take-off of fcc/fixedwing/runway.py (or what ``takeoff`` builds: the
  navigator's hand launch) along the heading the mission starts with, to the item's altitude;
- NAV_WAYPOINT: a leg from the previous point to the item, left where the turn onto the next leg
  begins (turn anticipation at FWN_BANK_PLAN) -- the item is then reached;
- NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME: a circle about the item, its radius |param3|
  (0: FWN_LOITER_R) and its direction the sign of param3 (positive clockwise, as MAVLink defines
  it for forward-only vehicles); the aircraft turns onto the circle at once (the vector field
  converges from anywhere), and the count starts once it is within 10 % of the radius: param1
  turns of bearing swept, or param1 seconds, then the item is reached; UNLIM never ends;
- NAV_LAND: the approach from the previous point, glide slope, flare and roll-out of
  fcc/fixedwing/runway.py onto the item (lat = lon = 0: home); reached once stopped, and then
  still flown (the roll-out, brakes on) until the commander disarms -- a mission never goes on
  past a landing into a take-off run;
- DO_LAND_START marks where the landing sequence begins (RTL and LAND jump there, the
  navigator's business); DO_CHANGE_SPEED (param2 > 0) sets the airspeed of the legs after it;
- any other item is passed over: reached at once.

Positions come from ``locate(item) -> (north, east, down)`` (the FCC's local frame, e.g.
fcc.navigation.mission.local_point; NaN north/east: 'here'); the first leg starts where the
mission is started. Progress is reported as fcc.navigation.mission.MissionRunner reports it
(``current``, ``reached``, ``reached_count``, ``reached_log``, ``finished``).
"""
from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc.fixedwing import guidance, runway  # noqa: E402
from fcc.fixedwing.guidance import Leg, Orbit, passed, turn_lead  # noqa: E402
from fcc.fixedwing.runway import Command, Landing, Takeoff, fly_path  # noqa: E402
from vocab.params import Param  # noqa: E402

PARAMS = (
    Param("FWN_LOITER_R", 1500.0, 5.0, 10000.0, "Fixed-wing loiter radius when an item gives none (m)"),
    Param("FWN_BANK_PLAN", 45.0, 10.0, 70.0, "Bank (deg) turns are planned with (turn anticipation)"),
)
C = mavlink
LOITERS = (C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TURNS, C.MAV_CMD_NAV_LOITER_TIME)
NAV = (C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LAND, *LOITERS)
ON_CIRCLE = 0.1                  # within this fraction of the radius the loiter's count starts
REACHED_LOG = 64


def _first_takeoff(items) -> int:
    """The index of the first NAV_TAKEOFF (0 without one)."""
    return next((i for i, it in enumerate(items) if it.command == C.MAV_CMD_NAV_TAKEOFF), 0)


def land_start(items) -> int | None:
    """The index of the mission's DO_LAND_START (the landing sequence), None without one."""
    return next((i for i, it in enumerate(items) if it.command == C.MAV_CMD_DO_LAND_START), None)


class FixedWingMission:
    """The items from index ``start`` on, flown from ``start_pos`` (north, east, down) on ``heading``
    (rad, the take-off's runway course); ``field_down``: the runway's NED down (home's);
    ``params``: the parameter store or a dict of overrides (PARAMS, runway.PARAMS, guidance.PARAMS);
    ``takeoff(start, chi, ground_down, alt_down, speed)``: a NAV_TAKEOFF's segment (default a Takeoff)."""

    def __init__(self, items, start_pos, locate, speed: float, params=None, start: int = 0,
                 heading: float = 0.0, field_down: float | None = None, home_ne=(0.0, 0.0), on_ground=False,
                 takeoff=None):
        p = _with_defaults(params)
        self._new_takeoff = takeoff or (lambda *args: Takeoff(*args, p))
        self.items = items
        self.speed, self.radius, self.bank = speed, p["FWN_LOITER_R"], math.radians(p["FWN_BANK_PLAN"])
        self.current = min(max(start, 0), len(items))
        self.reached, self.reached_count, self.reached_log = -1, 0, []
        field = start_pos[2] if field_down is None else field_down
        todo = items[self.current:]
        self._segments = self._plan(todo, tuple(start_pos), locate, p, heading, field, home_ne,
                                    _first_takeoff(todo) if on_ground else 0)
        self._index = 0
        self._loiter_t0 = None        # when the current loiter's count began
        self._bearing = 0.0           # the bearing from its centre at the last step
        self._swept = 0.0             # bearing swept since, in the loiter's direction (rad)
        self._rolled_out = False      # the landing is done: its item reached, the roll-out held

    def _plan(self, items, point, locate, p, heading, field, home_ne, runway_at=0):
        """[(seq, item, segment)]: a Leg, Orbit, Takeoff or Landing, or None for an item done at once.
        NAV items before index ``runway_at`` (the first NAV_TAKEOFF of a mission started on the
        ground) are passed at once: MAVProxy and Mission Planner upload the home row as item 0, a
        NAV_WAYPOINT at home that ArduPlane never flies -- flown, it sent the A-37 down the runway
        at full thrust on the cascade for 2.7 km."""
        segments, speed = [], self.speed
        for k, item in enumerate(items):
            cmd, seg = item.command, None
            if k < runway_at and cmd in NAV:
                pass
            elif cmd == C.MAV_CMD_DO_CHANGE_SPEED and item.param2 > 0:
                speed = item.param2
            elif cmd == C.MAV_CMD_NAV_TAKEOFF:
                _, _, d = locate(item)
                seg = self._new_takeoff(point[:2], heading, field, d, speed)
                point = (point[0], point[1], d)
            elif cmd in NAV:
                n, e, d = locate(item)
                if math.isnan(n):
                    n, e = home_ne if cmd == C.MAV_CMD_NAV_LAND else point[:2]
                seg = self._nav(item, point, (n, e, d), speed, p, field)
                point = (n, e, d)
            segments.append((item.seq, item, seg))
        return segments

    def _nav(self, item, point, here, speed, p, field):
        if item.command == C.MAV_CMD_NAV_WAYPOINT:
            return Leg(point[:2], here[:2], -here[2], speed)
        if item.command == C.MAV_CMD_NAV_LAND:
            return Landing(point, (here[0], here[1], field), p)
        radius = abs(item.param3) or self.radius
        return Orbit(here[:2], radius, item.param3 >= 0.0, -here[2], speed)

    @property
    def finished(self) -> bool:
        return self._index >= len(self._segments)

    @property
    def segment(self):
        return None if self.finished else self._segments[self._index][2]

    def command(self, t: float, pos_ned, ground_speed: float, follower) -> Command | None:
        """What to fly now (None once every item is done); records items as they are reached."""
        while not self.finished and self._done(t, pos_ned, ground_speed):
            self._report(self._segments[self._index][0])
            if isinstance(self.segment, Landing):
                self._rolled_out = True        # stays the current item: on the runway until disarmed
                break
            self._index += 1
            self.current += 1
            self._loiter_t0, self._swept = None, 0.0
        seg = self.segment
        if seg is None:
            return None
        if isinstance(seg, (Takeoff, Landing)):
            return seg.command(pos_ned, follower)
        return fly_path(follower, seg, pos_ned)

    def _report(self, seq: int) -> None:
        self.reached = seq
        self.reached_count += 1
        self.reached_log.append(seq)
        del self.reached_log[:-REACHED_LOG]

    def _done(self, t, pos, ground_speed) -> bool:
        _, item, seg = self._segments[self._index]
        if self._rolled_out:
            return False
        if seg is None:
            return True
        if isinstance(seg, (Takeoff, Landing)):
            return seg.done(pos, ground_speed)
        if isinstance(seg, Leg):
            nxt = self._segments[self._index + 1][2] if self._index + 1 < len(self._segments) else None
            lead = turn_lead(seg, nxt, seg.speed, self.bank) if isinstance(nxt, Leg) else 0.0
            return passed(seg, pos, lead)
        return self._loiter_done(t, item, seg, pos)

    def _loiter_done(self, t, item, orbit: Orbit, pos) -> bool:
        dn, de = pos[0] - orbit.centre[0], pos[1] - orbit.centre[1]
        bearing = math.atan2(de, dn)
        if self._loiter_t0 is None:
            if abs(math.hypot(dn, de) - orbit.radius) > ON_CIRCLE * orbit.radius:
                return False
            self._loiter_t0, self._bearing = t, bearing
        step = math.remainder(bearing - self._bearing, math.tau)
        self._swept += step if orbit.clockwise else -step
        self._bearing = bearing
        if item.command == C.MAV_CMD_NAV_LOITER_TURNS:
            return self._swept >= 2 * math.pi * item.param1
        if item.command == C.MAV_CMD_NAV_LOITER_TIME:
            return t - self._loiter_t0 >= item.param1
        return False


def _with_defaults(params):
    """``params`` as a mapping that falls back on the declared defaults (a dict of overrides, or the store)."""
    if params is None or isinstance(params, dict):
        return {q.name: q.default for group in (PARAMS, runway.PARAMS, guidance.PARAMS) for q in group} | dict(
            params or {})
    return params
