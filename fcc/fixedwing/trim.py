"""Trim of a fixed-wing aircraft for a given airspeed, flight-path angle and altitude (seed 001, Sec. IV).

The seed's recipe: wings level, no sideslip and no rates (beta = mu = p = q
= r = 0, so the lateral coefficients drop out), alpha small (cos alpha = 1,
sin alpha = alpha), thrust along the body x axis. Then the pitching moment,
the drag and the lift balance fix the elevator, the thrust and alpha:

    C_m0 + C_malpha alpha + C_mde de                                   = 0
    F_T  = qbar S (C_D0 + C_Dalpha alpha + C_Dde de) + m g(h) sin gamma
    F_T alpha + qbar S (C_L0 + C_Lalpha alpha + C_Lde de)              = m g(h) cos gamma

The seed writes the last two for level flight (gamma = 0); the gamma terms
are ours, the weight's components along and across the path. The moment
balance gives de linear in alpha, and substituting F_T leaves a quadratic
in alpha, solved in closed form; its root nearer zero is the trim (the
other lies far outside the small-angle model). qbar = rho(h) V^2 / 2 with
the seed's atmosphere (vocab.atmosphere). A trim beyond ALPHA_MAX (our
bound: the linear lift and the small angles stop holding there, and at low
speed the thrust term F_T alpha would "balance" any weight) is refused.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from vocab.atmosphere import air, gravity

ALPHA_MAX = math.radians(15.0)


@dataclass(frozen=True)
class LongitudinalModel:
    """What trim needs of an airframe: mass (kg), wing area (m^2), the longitudinal coefficients (per rad)."""
    mass: float
    area: float
    C_D0: float
    C_Dalpha: float
    C_L0: float
    C_Lalpha: float
    C_m0: float
    C_malpha: float
    C_mde: float
    C_Dde: float = 0.0
    C_Lde: float = 0.0


@dataclass(frozen=True)
class Trim:
    speed: float        # m/s
    gamma: float        # rad
    altitude: float     # m AMSL
    alpha: float        # rad
    elevator: float     # rad, positive trailing edge down
    thrust: float       # N


def trim(model: LongitudinalModel, speed: float, gamma: float = 0.0, altitude: float = 0.0) -> Trim:
    """The trim point; ValueError when the small-angle balance has none (too slow for any alpha)."""
    if not speed > 0.0:
        raise ValueError(f"speed must be > 0, got {speed!r}")
    g = gravity(altitude)
    qs = 0.5 * air(altitude).density * speed * speed * model.area
    e0, e1 = -model.C_m0 / model.C_mde, -model.C_malpha / model.C_mde        # de = e0 + e1 alpha
    d0 = qs * (model.C_D0 + model.C_Dde * e0) + model.mass * g * math.sin(gamma)
    d1 = qs * (model.C_Dalpha + model.C_Dde * e1)                            # F_T = d0 + d1 alpha
    l0, l1 = qs * (model.C_L0 + model.C_Lde * e0), qs * (model.C_Lalpha + model.C_Lde * e1)
    a, b, c = d1, d0 + l1, l0 - model.mass * g * math.cos(gamma)             # a alpha^2 + b alpha + c = 0
    alpha = _root_nearest_zero(a, b, c)
    if abs(alpha) > ALPHA_MAX:
        raise ValueError(f"no trim at {speed:g} m/s within the small-angle model: alpha would be "
                         f"{math.degrees(alpha):.1f} deg (limit {math.degrees(ALPHA_MAX):.0f})")
    return Trim(speed, gamma, altitude, alpha, e0 + e1 * alpha, d0 + d1 * alpha)


def _root_nearest_zero(a: float, b: float, c: float) -> float:
    if a == 0.0:
        if b == 0.0:
            raise ValueError("no trim: lift does not depend on alpha")
        return -c / b
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        raise ValueError("no trim at this speed: no angle of attack balances the weight")
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))     # the stable form of the quadratic roots
    roots = [q / a] + ([c / q] if q != 0.0 else [])
    return min(roots, key=abs)
