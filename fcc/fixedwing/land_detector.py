"""Fixed-wing land detector, after PX4's (FixedwingLandDetector): *landed* once the ground speed,
the vertical speed and the airspeed have all stayed below their limits for LND_TRIGGER_S; in
the air again as soon as one is above it. So a take-off roll is 'in the air' from a walking
pace on, as in PX4; the commander only disarms after a landing (NavTarget.landing)."""
from __future__ import annotations

import math

from fcc.topics import AirData, VehicleLocalPosition
from vocab.params import Param

PARAMS = (
    Param("FWL_VEL_XY", 5.0, 0.5, 30.0, "Landed below this ground speed (m/s)"),
    Param("FWL_VEL_Z", 1.0, 0.1, 10.0, "Landed below this vertical speed (m/s)"),
    Param("FWL_AIRSPD", 8.0, 1.0, 50.0, "Landed below this airspeed (m/s)"),
)


class FixedWingLandDetector:
    def __init__(self, p):
        self.configure(p)
        self.reset()

    def configure(self, p) -> None:
        self.vxy, self.vz, self.airspeed = p["FWL_VEL_XY"], p["FWL_VEL_Z"], p["FWL_AIRSPD"]
        self.trigger_us = int(p["LND_TRIGGER_S"] * 1e6)

    def reset(self) -> None:
        self.landed = True
        self.ground_contact = True
        self._slow_since = None

    def observe(self, bus, now_us: int, armed: bool) -> bool:
        """Advance on the bus's latest estimate; returns the landed flag."""
        if not armed:
            self.reset()
            return True
        pos, air = bus.get(VehicleLocalPosition), bus.get(AirData)
        if pos is None:
            return self.landed
        tas = air.tas if air is not None else 0.0
        slow = math.hypot(pos.vx, pos.vy) < self.vxy and abs(pos.vz) < self.vz and tas < self.airspeed
        self.ground_contact = slow
        if not slow:
            self.landed, self._slow_since = False, None
        elif self._slow_since is None:
            self._slow_since = now_us
        elif now_us - self._slow_since >= self.trigger_us:
            self.landed = True
        return self.landed
