"""Fixed-wing path following: straight legs and loiter circles as (V_d, gamma_d, chi_d) commands.

The back-stepping cascade (fcc/fixedwing/backstepping.py) takes a speed, a flight-path angle and
a course; this module turns a path into them, as a navigator's output.

Lateral: the vector-field path following of Nelson, Barber, McLain and Beard ("Vector field path
following for miniature air vehicles", IEEE Trans. Robotics 23(3), 2007):

- a straight leg from a to b, with course chi_q and signed cross-track error e (m, positive right
  of the leg):  chi_d = chi_q - chi_inf (2/pi) atan(k_line e)
- a circle of radius R about c, lam = +1 clockwise, -1 counter-clockwise (seen from above, NED), at
  distance d and bearing phi from the centre:  chi_d = phi + lam (pi/2 + atan(k_orbit (d - R)/R))

chi_inf (the entry angle far from the path, < pi/2) and the gains are parameters. Vertical
(ours): a climb angle proportional to the height error, gamma_d = sat(k_h (h_d - h) / V,
+-gamma_max). A leg is done when the aircraft passes the plane through b normal to the leg
(no acceptance radius to miss at speed) -- or, with a next leg, that far before b where a turn
of radius R = V^2 / (g tan(mu_max)) onto the next leg begins: R tan(dchi/2) ahead, dchi the
course change (turn anticipation, as ArduPlane's and PX4's fixed-wing navigators cut a corner
instead of overshooting it by a turn radius).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from vocab.atmosphere import G0
from vocab.params import Param

PARAMS = (
    Param("FWG_CHI_INF", 60.0, 5.0, 89.0, "Path following: entry angle far from a leg (deg), Nelson et al. 2007"),
    Param("FWG_K_LINE", 0.01, 0.0001, 1.0, "Path following: leg gain k_line (1/m), Nelson et al. 2007"),
    Param("FWG_K_ORBIT", 2.0, 0.1, 20.0, "Path following: loiter gain k_orbit, Nelson et al. 2007"),
    Param("FWG_K_H", 0.5, 0.01, 5.0, "Height loop: climb rate per metre of height error (1/s), ours"),
    Param("FWG_GAMMA_MAX", 10.0, 1.0, 30.0, "Height loop: flight-path angle limit (deg), ours"),
)


@dataclass(frozen=True)
class Leg:
    """A straight leg a -> b, NED metres (north, east), flown at height ``alt`` (m) and speed ``speed``."""
    a: tuple
    b: tuple
    alt: float
    speed: float


@dataclass(frozen=True)
class Orbit:
    """A loiter circle about ``centre`` (north, east), ``radius`` m, clockwise when ``clockwise``."""
    centre: tuple
    radius: float
    clockwise: bool
    alt: float
    speed: float


class PathFollower:
    def __init__(self, params: dict | None = None):
        p = {q.name: q.default for q in PARAMS} | dict(params or {})
        self.chi_inf = math.radians(p["FWG_CHI_INF"])
        self.k_line, self.k_orbit = p["FWG_K_LINE"], p["FWG_K_ORBIT"]
        self.k_h, self.gamma_max = p["FWG_K_H"], math.radians(p["FWG_GAMMA_MAX"])

    def command(self, path, pos_ned, speed: float):
        """(V_d, gamma_d, chi_d) to follow ``path`` (a Leg or an Orbit) from ``pos_ned``, flying at ``speed``."""
        chi = self._leg(path, pos_ned) if isinstance(path, Leg) else self._orbit(path, pos_ned)
        climb = self.k_h * (path.alt + pos_ned[2]) / max(speed, 1.0)
        return path.speed, max(-self.gamma_max, min(self.gamma_max, climb)), chi

    def _leg(self, leg: Leg, pos):
        chi_q = math.atan2(leg.b[1] - leg.a[1], leg.b[0] - leg.a[0])
        e = cross_track(leg, pos)
        return math.remainder(chi_q - self.chi_inf * 2.0 / math.pi * math.atan(self.k_line * e), math.tau)

    def _orbit(self, orbit: Orbit, pos):
        dn, de = pos[0] - orbit.centre[0], pos[1] - orbit.centre[1]
        d, phi = math.hypot(dn, de), math.atan2(de, dn)
        lam = 1.0 if orbit.clockwise else -1.0
        return math.remainder(phi + lam * (math.pi / 2 + math.atan(self.k_orbit * (d - orbit.radius) / orbit.radius)),
                              math.tau)


def cross_track(leg: Leg, pos) -> float:
    """Signed distance (m) of ``pos`` from the leg's line, positive to the right of a -> b."""
    ln, le = leg.b[0] - leg.a[0], leg.b[1] - leg.a[1]
    length = math.hypot(ln, le) or 1.0
    return ((pos[1] - leg.a[1]) * ln - (pos[0] - leg.a[0]) * le) / length


def passed(leg: Leg, pos, ahead_m: float = 0.0) -> bool:
    """Whether ``pos`` is past the plane normal to the leg ``ahead_m`` before its end b."""
    ln, le = leg.b[0] - leg.a[0], leg.b[1] - leg.a[1]
    return ((pos[0] - leg.b[0]) * ln + (pos[1] - leg.b[1]) * le) / (math.hypot(ln, le) or 1.0) >= -ahead_m


def turn_lead(leg: Leg, next_leg: Leg, speed: float, bank_max: float) -> float:
    """How far before b the turn onto ``next_leg`` starts: R tan(dchi/2), R = V^2/(g tan(bank_max))."""
    dchi = abs(math.remainder(math.atan2(next_leg.b[1] - next_leg.a[1], next_leg.b[0] - next_leg.a[0])
                              - math.atan2(leg.b[1] - leg.a[1], leg.b[0] - leg.a[0]), math.tau))
    return speed * speed / (G0 * math.tan(bank_max)) * math.tan(min(dchi, math.radians(170.0)) / 2.0)
