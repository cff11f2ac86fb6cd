"""Land detector: ground contact and landed state from thrust and motion.

Like PX4's multicopter land detector: *ground contact* when the vehicle is
not moving vertically and either the commanded throttle is well below hover
or the reference asks for a descent (faster than DESCEND_FRAC * LND_VZ_MAX)
that is not happening -- PX4's "hit ground". The second keeps a controller
without an integrator on thrust (the FF-PID baseline, whose throttle stays
near hover on the ground) from hovering on its landing gear for ever; the
vehicle counts as *landed* once ground contact has lasted LND_TRIGGER_S.
It is *in the air* again as soon as the throttle rises above a fraction of
hover. Flight logic time (FCC clock) only.
"""
from __future__ import annotations

from fcc.model import G
from fcc.topics import AttitudeSetpoint, TrajectorySetpoint, VehicleLocalPosition
from vocab.params import Param

PARAMS = (
    Param("LND_THR_FRAC", 0.3, 0.05, 0.9, "Ground contact below this fraction of hover throttle"),
    Param("LND_VZ_MAX", 0.25, 0.05, 2.0, "Ground contact needs |vz| below this (m/s)"),
    Param("LND_TRIGGER_S", 0.5, 0.1, 5.0, "Ground contact lasting this long means landed (s)"),
    Param("LND_AIR_FRAC", 0.7, 0.1, 1.0, "In the air above this fraction of hover throttle"),
)
DESCEND_FRAC = 1.5     # a reference descending this many times LND_VZ_MAX counts as 'descending'


class LandDetector:
    def __init__(self, p):
        self.configure(p)
        self.reset()

    def configure(self, p) -> None:
        hover = G / p["MDL_C_THR"]
        self.thr_contact = p["LND_THR_FRAC"] * hover
        self.thr_air = p["LND_AIR_FRAC"] * hover
        self.vz_max = p["LND_VZ_MAX"]
        self.vz_descend = DESCEND_FRAC * p["LND_VZ_MAX"]
        self.trigger_us = int(p["LND_TRIGGER_S"] * 1e6)

    def reset(self) -> None:
        self.landed = True
        self.ground_contact = True
        self._contact_since = None

    def observe(self, bus, now_us: int, armed: bool) -> bool:
        """Advance on the bus's latest throttle, vertical speed and reference; returns the landed flag."""
        sp, pos, ref = bus.get(AttitudeSetpoint), bus.get(VehicleLocalPosition), bus.get(TrajectorySetpoint)
        return self.update(now_us, armed, sp.thrust if sp else 0.0, pos.vz if pos else 0.0, ref.vz if ref else 0.0)

    def update(self, now_us: int, armed: bool, thrust: float, vz: float, vz_ref: float = 0.0) -> bool:
        """Advance (vz_ref: the reference's vertical speed, NaN = none); returns the landed flag."""
        if not armed:
            self.reset()
            return True
        still = abs(vz) < self.vz_max
        self.ground_contact = still and (thrust < self.thr_contact or vz_ref > self.vz_descend)
        if self.landed:
            if thrust > self.thr_air:
                self.landed = False
                self._contact_since = None
            return self.landed
        if not self.ground_contact:
            self._contact_since = None
        elif self._contact_since is None:
            self._contact_since = now_us
        elif now_us - self._contact_since >= self.trigger_us:
            self.landed = True
        return self.landed
