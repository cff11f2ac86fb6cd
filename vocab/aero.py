"""A fixed-wing aircraft's aerodynamics from stability-axis coefficients (seed 001, Sec. III).

One model for both sides: the simulator computes the true forces with it
(sim_bridge/dynamics/fixedwing.py, from the vehicle file) and the FCC's
model-based control evaluates its own copy of the coefficients with it
(fcc/fixedwing), as seed 001's back-stepping does. With the air-relative
velocity in body axes (u, v, w):

    V = |(u, v, w)|,   alpha = atan2(w, u),   beta = asin(v / V)

the rates made dimensionless (p b/2V, q c/2V, r b/2V) and the deflections
(da, de, dr) positive trailing edge down:

    C_D = max(0, C_D0 + C_Dalpha alpha)
    C_Y = C_Ybeta beta + C_Yp pb/2V + C_Yr rb/2V + C_Yda da + C_Ydr dr
    C_L = C_L0 + C_Lalpha alpha + C_Lq qc/2V + C_Lde de
    C_l = C_l0 + C_lbeta beta + C_lp pb/2V + C_lr rb/2V + C_lda da + C_ldr dr
    C_m = C_m0 + C_malpha alpha + C_mq qc/2V + C_mde de
    C_n = C_n0 + C_nbeta beta + C_np pb/2V + C_nr rb/2V + C_nda da + C_ndr dr

The force acts in the stability axes, f_s = qbar S [-C_D, C_Y, -C_L], turned
into body axes by f_b = R_bs(alpha) f_s (a rotation by alpha about y); the
torque is qbar S [b C_l, c C_m, b C_n] in body axes, as the seed applies it.
One deviation: the seed's drag is linear in alpha and turns negative below
alpha = -C_D0/C_Dalpha (-7.2 deg for the A-37); C_D is held at 0 there.
"""
from __future__ import annotations

import math
from typing import NamedTuple

COEFFICIENTS = ("C_D0", "C_Dalpha", "C_L0", "C_Lalpha", "C_Lq", "C_Lde",
                "C_Ybeta", "C_Yp", "C_Yr", "C_Yda", "C_Ydr",
                "C_l0", "C_lbeta", "C_lp", "C_lr", "C_lda", "C_ldr",
                "C_m0", "C_malpha", "C_mq", "C_mde",
                "C_n0", "C_nbeta", "C_np", "C_nr", "C_nda", "C_ndr")
MIN_AIRSPEED = 1e-3          # m/s: below this the air exerts nothing (alpha and beta are undefined)


class Geometry(NamedTuple):
    span: float      # b, m
    chord: float     # mean aerodynamic chord c, m
    area: float      # S, m^2


def air_angles(u: float, v: float, w: float) -> tuple[float, float, float]:
    """(V, alpha, beta) of an air-relative body velocity; alpha = beta = 0 below MIN_AIRSPEED."""
    speed = math.sqrt(u * u + v * v + w * w)
    if speed < MIN_AIRSPEED:
        return speed, 0.0, 0.0
    return speed, math.atan2(w, u), math.asin(max(-1.0, min(1.0, v / speed)))


def coefficient_sums(c: dict, alpha, beta, ph, qh, rh, da, de, dr):
    """(C_D, C_Y, C_L, C_l, C_m, C_n) before C_D's floor at 0: sums and products only, so they evaluate on
    floats or on Taylor series alike (fcc/fixedwing/parabolic.py differentiates them)."""
    return (c["C_D0"] + c["C_Dalpha"] * alpha,
            c["C_Ybeta"] * beta + c["C_Yp"] * ph + c["C_Yr"] * rh + c["C_Yda"] * da + c["C_Ydr"] * dr,
            c["C_L0"] + c["C_Lalpha"] * alpha + c["C_Lq"] * qh + c["C_Lde"] * de,
            c["C_l0"] + c["C_lbeta"] * beta + c["C_lp"] * ph + c["C_lr"] * rh + c["C_lda"] * da + c["C_ldr"] * dr,
            c["C_m0"] + c["C_malpha"] * alpha + c["C_mq"] * qh + c["C_mde"] * de,
            c["C_n0"] + c["C_nbeta"] * beta + c["C_np"] * ph + c["C_nr"] * rh + c["C_nda"] * da + c["C_ndr"] * dr)


def forces_and_moments(c: dict, geo: Geometry, v_body, omega, surfaces, rho: float):
    """(fx, fy, fz) N and (l, m, n) N m in body axes for coefficients ``c`` (every COEFFICIENTS key)."""
    speed, alpha, beta = air_angles(*v_body)
    if speed < MIN_AIRSPEED:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    p, q, r = omega
    da, de, dr = surfaces
    ph, qh, rh = p * geo.span / (2 * speed), q * geo.chord / (2 * speed), r * geo.span / (2 * speed)
    cd, cy, cl, c_roll, c_pitch, c_yaw = coefficient_sums(c, alpha, beta, ph, qh, rh, da, de, dr)
    cd = max(0.0, cd)
    qs = 0.5 * rho * speed * speed * geo.area
    ca, sa = math.cos(alpha), math.sin(alpha)
    fsx, fsy, fsz = -qs * cd, qs * cy, -qs * cl
    return (ca * fsx - sa * fsz, fsy, sa * fsx + ca * fsz,
            qs * geo.span * c_roll, qs * geo.chord * c_pitch, qs * geo.span * c_yaw)


def control_moments(c: dict, geo: Geometry, speed: float, rho: float):
    """The 3x3 matrix d(l, m, n)/d(da, de, dr) (N m per rad) at airspeed ``speed``."""
    qs = 0.5 * rho * speed * speed * geo.area
    b, ch = qs * geo.span, qs * geo.chord
    return ((b * c["C_lda"], 0.0, b * c["C_ldr"]),
            (0.0, ch * c["C_mde"], 0.0),
            (b * c["C_nda"], 0.0, b * c["C_ndr"]))
