"""Gravity and the ISA troposphere as functions of altitude, as seed 001 (Sec. III) gives them.

    g(h)   = g0 (R / (R + h))^2,                 R = 6356 km, g0 = 9.80665 m/s^2
    T(h)   = T0 - L h,                           T0 = 288.15 K, L = 6.5 K/km
    P(h)   = P0 (T(h) / T0)^(M g(h) / (R* L)),   P0 = 101325 Pa
    rho(h) = P(h) M / (R* T(h))
    a(h)   = sqrt(gamma R* T(h) / M),            gamma = 1.4

with R* = 8.31432 J/(mol K) and M = 28.9644 g/mol. The seed writes g(h), not
g0, in the pressure exponent (the standard atmosphere has g0 there); we
follow the seed -- at 5 km the two differ by 0.02 % in pressure. ``h`` is
the geometric altitude above mean sea level (m); the troposphere formulas
are used as they are up to 11 km and refused above (the seed's flights stay
far below).
"""
from __future__ import annotations

import math
from typing import NamedTuple

G0 = 9.80665               # m/s^2
EARTH_RADIUS_M = 6356e3    # the seed's R for g(h)
T0 = 288.15                # K
P0 = 101325.0              # Pa
LAPSE = 6.5e-3             # K/m
R_GAS = 8.31432            # J/(mol K)
MOLAR_MASS = 28.9644e-3    # kg/mol
GAMMA = 1.4
TROPOPAUSE_M = 11000.0


class Air(NamedTuple):
    temperature_k: float
    pressure_pa: float
    density: float          # kg/m^3
    speed_of_sound: float   # m/s


def gravity(h: float) -> float:
    """g(h), m/s^2, at altitude h (m AMSL)."""
    return G0 * (EARTH_RADIUS_M / (EARTH_RADIUS_M + h)) ** 2


def air(h: float) -> Air:
    """The air at altitude ``h`` (m AMSL), -1 km to the tropopause."""
    if not -1000.0 <= h <= TROPOPAUSE_M:
        raise ValueError(f"altitude {h!r} m outside the troposphere model (-1000 to {TROPOPAUSE_M:.0f} m)")
    t = T0 - LAPSE * h
    p = P0 * (t / T0) ** (MOLAR_MASS * gravity(h) / (R_GAS * LAPSE))
    return Air(t, p, p * MOLAR_MASS / (R_GAS * t), math.sqrt(GAMMA * R_GAS * t / MOLAR_MASS))
