"""The open-loop modes of a fixed-wing model: its numerical linearisation about level trim.

The state is (u, v, w, roll, pitch, yaw, p, q, r): the body-axis velocity, so that nothing but
the heading's own rate depends on the heading; its derivative is the simulator's own 6-DOF model
(sim_bridge/dynamics/fixedwing.py) turned into body axes (dv_b/dt = R^T a - omega x v_b), with
the Euler-angle rates;
the Jacobian comes from central differences at :func:`level_trim`. As the seeds' linear
models are (seed 002 ch. 6, Appendix C), it is split into the longitudinal block (u, w,
pitch, q) and the lateral one (v, roll, yaw, p, r), whose eigenvalues are the modes: a
complex pair of short period and one of phugoid; the roll subsidence and the spiral (real),
the Dutch roll (a complex pair) and the heading's zero.

The transfer functions the thesis tunes its loops on (ch. 6: both 4th order) come from the same
blocks with the surface's column of the input Jacobian: elevator -> pitch from (u, w, pitch, q),
aileron -> roll from (v, roll, p, r) (the heading, which nothing depends on, left out).
Deflections in rad, positive as vocab/aero.py's coefficients have them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from sim_bridge.dynamics.fixedwing import FixedWing, FixedWingDef, level_trim
from vocab.frames import body_to_ned, ned_to_body, quat_from_euler

LONGITUDINAL, LATERAL = (0, 2, 4, 7), (1, 3, 5, 6, 8)
LOOPS = {"pitch": (LONGITUDINAL, 1, 4), "roll": ((1, 3, 6, 8), 0, 3)}    # states, surface, output
STEP = 1e-6


@dataclass(frozen=True)
class Modes:
    """Eigenvalues (1/s) of the two blocks at the trim (alpha rad, elevator rad, thrust N)."""
    longitudinal: tuple
    lateral: tuple
    trim: tuple

    def named(self) -> dict:
        """{mode: eigenvalue} (the upper one of each complex pair), by the usual ordering: the
        faster longitudinal pair is the short period; of the lateral reals the fastest is the roll
        subsidence and the slowest non-zero one the spiral."""
        lon = sorted((z for z in self.longitudinal if z.imag > 0), key=abs)
        lat_pairs = [z for z in self.lateral if z.imag > 0]
        reals = sorted((z.real for z in self.lateral if abs(z.imag) < 1e-9 and abs(z) > 1e-6), key=abs)
        return {"phugoid": lon[0], "short_period": lon[-1], "dutch_roll": lat_pairs[0],
                "spiral": reals[0], "roll": reals[-1]}


def period(z: complex) -> float:
    return 2.0 * math.pi / abs(z.imag)


def jacobian(vdef: FixedWingDef, speed: float, alt: float):
    """(A, B, trim) of the model flying north, level, at ``speed`` m/s and ``alt`` m AMSL (alpha the
    trim's, so the body velocity is (V cos alpha, 0, V sin alpha)); B's
    columns are the aileron, elevator and rudder deflections."""
    alpha, de, thrust = level_trim(vdef, speed, alt, on_nozzles=False)
    body = FixedWing(vdef, alt0=alt)
    atmosphere = body._air()
    u0 = np.array([0.0, de, 0.0])

    def f(x, u):
        roll, pitch = x[3], x[4]
        p, q, r = x[6:]
        att = quat_from_euler(*x[3:6])
        d = body._accel_and_rates((*body_to_ned(att, *x[:3]), *att, p, q, r), (thrust,), tuple(u),
                                  (0.0, 0.0, 0.0), atmosphere, -math.inf)
        ax, ay, az = ned_to_body(att, *d[:3])
        vu, vv, vw = x[:3]
        turn = q * math.sin(roll) + r * math.cos(roll)
        return np.array([ax - (q * vw - r * vv), ay - (r * vu - p * vw), az - (p * vv - q * vu),
                         p + math.tan(pitch) * turn, q * math.cos(roll) - r * math.sin(roll),
                         turn / math.cos(pitch), d[7], d[8], d[9]])

    x0 = np.array([speed * math.cos(alpha), 0.0, speed * math.sin(alpha), 0.0, alpha, 0.0, 0.0, 0.0, 0.0])

    def column(dx, du):
        return (f(x0 + dx, u0 + du) - f(x0 - dx, u0 - du)) / (2 * STEP)

    a = np.stack([column(STEP * np.eye(9)[i], np.zeros(3)) for i in range(9)], axis=1)
    b = np.stack([column(np.zeros(9), STEP * np.eye(3)[i]) for i in range(3)], axis=1)
    return a, b, (alpha, de, thrust)


def transfer_function(vdef: FixedWingDef, speed: float, alt: float, loop: str):
    """(num, den), descending powers of s, of ``loop``: 'pitch' (elevator -> pitch) or 'roll'
    (aileron -> roll), rad per rad."""
    states, surface, output = LOOPS[loop]
    a, b, _ = jacobian(vdef, speed, alt)
    idx = list(states)
    c = np.zeros((1, len(idx)))
    c[0, idx.index(output)] = 1.0
    num, den = signal.ss2tf(a[np.ix_(idx, idx)], b[idx, surface:surface + 1], c, np.zeros((1, 1)))
    num = np.trim_zeros(np.where(np.abs(num[0]) < 1e-9 * np.max(np.abs(num[0])), 0.0, num[0]), "f")
    return num, den


def modes(vdef: FixedWingDef, speed: float, alt: float) -> Modes:
    a, _, trim = jacobian(vdef, speed, alt)
    block = lambda idx: tuple(np.linalg.eigvals(a[np.ix_(idx, idx)]))   # noqa: E731
    return Modes(block(LONGITUDINAL), block(LATERAL), trim)
