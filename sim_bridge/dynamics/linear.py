"""The open-loop modes of a fixed-wing model: its numerical linearisation about level trim.

The state is (v_n, v_e, v_d, roll, pitch, yaw, p, q, r) flying north, its derivative the
simulator's own 6-DOF model (sim_bridge/dynamics/fixedwing.py) with the Euler-angle rates;
the Jacobian comes from central differences at :func:`level_trim`. As the seeds' linear
models are (seed 002 ch. 6, Appendix C), it is split into the longitudinal block (v_n, v_d,
pitch, q) and the lateral one (v_e, roll, yaw, p, r), whose eigenvalues are the modes: a
complex pair of short period and one of phugoid; the roll subsidence and the spiral (real),
the Dutch roll (a complex pair) and the heading's zero.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim_bridge.dynamics.fixedwing import FixedWing, FixedWingDef, level_trim
from vocab.frames import quat_from_euler

LONGITUDINAL, LATERAL = (0, 2, 4, 7), (1, 3, 5, 6, 8)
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
    """(A, trim) of the model flying north, level, at ``speed`` m/s and ``alt`` m AMSL."""
    alpha, de, thrust = level_trim(vdef, speed, alt)
    body = FixedWing(vdef, alt0=alt)
    atmosphere = body._air()

    def f(x):
        roll, pitch = x[3], x[4]
        p, q, r = x[6:]
        d = body._accel_and_rates((*x[:3], *quat_from_euler(*x[3:6]), p, q, r), thrust, (0.0, de, 0.0),
                                  (0.0, 0.0, 0.0), atmosphere, -math.inf)
        turn = q * math.sin(roll) + r * math.cos(roll)
        return np.array([d[0], d[1], d[2], p + math.tan(pitch) * turn, q * math.cos(roll) - r * math.sin(roll),
                         turn / math.cos(pitch), d[7], d[8], d[9]])

    x0 = np.array([speed, 0.0, 0.0, 0.0, alpha, 0.0, 0.0, 0.0, 0.0])
    a = np.zeros((9, 9))
    for i in range(9):
        e = np.zeros(9)
        e[i] = STEP
        a[:, i] = (f(x0 + e) - f(x0 - e)) / (2 * STEP)
    return a, (alpha, de, thrust)


def modes(vdef: FixedWingDef, speed: float, alt: float) -> Modes:
    a, trim = jacobian(vdef, speed, alt)
    block = lambda idx: tuple(np.linalg.eigvals(a[np.ix_(idx, idx)]))   # noqa: E731
    return Modes(block(LONGITUDINAL), block(LATERAL), trim)
