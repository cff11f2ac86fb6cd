"""A fixed-wing mission: NAV items as the legs and loiter circles of fcc/fixedwing/guidance.py, in order.

- NAV_WAYPOINT: a leg from the previous point to the item, left where the turn onto the next leg
  begins (turn anticipation at FWN_BANK_PLAN) -- the item is then reached;
- NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME: a circle about the item, its radius |param3|
  (0: FWN_LOITER_R) and its direction the sign of param3 (positive clockwise, as MAVLink defines
  it for forward-only vehicles); the aircraft turns onto the circle at once (the vector field
  converges from anywhere), and the count starts once it is within 10 % of the radius: param1
  turns of bearing swept, or param1 seconds, then the item is reached; UNLIM never ends;
- any other item is passed over here (take-off, landing and DO_ items come with the runway and
  the navigator).

Positions come from ``locate(item) -> (north, east, down)`` (the FCC's local frame, e.g.
fcc.navigation.mission.local_point); the first leg starts where the mission is started.
"""
from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc.fixedwing.guidance import Leg, Orbit, passed, turn_lead  # noqa: E402
from vocab.params import Param  # noqa: E402

PARAMS = (
    Param("FWN_LOITER_R", 1000.0, 50.0, 10000.0, "Fixed-wing loiter radius when an item gives none (m)"),
    Param("FWN_BANK_PLAN", 45.0, 10.0, 70.0, "Bank (deg) turns are planned with (turn anticipation)"),
)
C = mavlink
LOITERS = (C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TURNS, C.MAV_CMD_NAV_LOITER_TIME)
ON_CIRCLE = 0.1                  # within this fraction of the radius the loiter's count starts


class FixedWingMission:
    def __init__(self, items, start_ne, locate, speed: float, params: dict | None = None):
        p = {q.name: q.default for q in PARAMS} | dict(params or {})
        self.speed, self.radius, self.bank = speed, p["FWN_LOITER_R"], math.radians(p["FWN_BANK_PLAN"])
        self.reached: list[int] = []
        self._paths = self._plan(items, start_ne, locate)
        self._index = 0
        self._loiter_t0 = None        # when the current loiter's count began
        self._bearing = 0.0           # the bearing from its centre at the last step
        self._swept = 0.0             # bearing swept since, in the loiter's direction (rad)

    def _plan(self, items, start_ne, locate):
        """[(seq, item, path)] for the items flown here, legs chained from ``start_ne``."""
        paths, point = [], tuple(start_ne)
        for item in items:
            if item.command == C.MAV_CMD_NAV_WAYPOINT:
                n, e, d = locate(item)
                paths.append((item.seq, item, Leg(point, (n, e), -d, self.speed)))
                point = (n, e)
            elif item.command in LOITERS:
                n, e, d = locate(item)
                radius = abs(item.param3) or self.radius
                paths.append((item.seq, item, Orbit((n, e), radius, item.param3 >= 0.0, -d, self.speed)))
                point = (n, e)
        return paths

    @property
    def finished(self) -> bool:
        return self._index >= len(self._paths)

    def step(self, t: float, pos_ned):
        """The path to follow now (None once every item is done); records items as they are reached."""
        while not self.finished and self._done(t, pos_ned):
            self.reached.append(self._paths[self._index][0])
            self._index += 1
            self._loiter_t0, self._swept = None, 0.0
        return None if self.finished else self._paths[self._index][2]

    def _done(self, t, pos) -> bool:
        _, item, path = self._paths[self._index]
        if isinstance(path, Leg):
            nxt = self._paths[self._index + 1][2] if self._index + 1 < len(self._paths) else None
            lead = turn_lead(path, nxt, self.speed, self.bank) if isinstance(nxt, Leg) else 0.0
            return passed(path, pos, lead)
        return self._loiter_done(t, item, path, pos)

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
