"""Motor mixer with the seed's angular-rate feedback (seed 004, Fig. 1, section 3.3).

Rate feedback (the seed: "multirotor UAVs are inherently dynamically unstable
but are stable when an angular rate feedback loop is applied"; Step 1
identifies this rate-stabilised vehicle): per axis the torque command is

    tau = delta - K_w * omega          (K_w = MIX_RATE_P/Q/R, omega = p, q, r)

Allocation from the rotor geometry, rotors (x, y, yaw_dir) in FRD metres,
yaw_dir +1 for a CCW prop (reaction torque about +z FRD). Thrust t_i along
-z gives the body torques

    roll = -sum y_i t_i,   pitch = sum x_i t_i,   yaw = sum dir_i k t_i

and with a thrust row sum t_i the 4 x n matrix A is pseudo-inverted (minimum-
norm split for the X8's coaxial pairs; k drops out). Each torque column of
pinv(A) is normalised to max |entry| = 1: delta = 1 moves the most-loaded
motor by the full 0..1 thrust range; the thrust column to 1 per motor (an
airframe whose thrust column is not uniform is refused).

Saturation, priority roll/pitch > yaw > collective (PX4's airmode for
roll/pitch/yaw): roll/pitch are scaled, direction kept, only if their
spread across the motors alone exceeds the range 1 - t_idle; yaw is then
scaled only if roll/pitch + yaw spread exceeds it, by the largest k <= 1
that keeps it within (Newton's method on the convex spread, one or two
passes over the motors; the room floored at 0, so a rounding error of the
roll/pitch scaling never makes k negative); last the collective is shifted
as little as possible to fit every motor into [t_idle, 1]. So a demand that
fits is reproduced exactly, yaw is never more than demanded nor of the
other sign, and when yaw is cut the motors span the whole range. (Fitting
roll/pitch alone first and giving yaw only the headroom left there shifts
the collective for demands that fit, and cuts yaw that would have.)

Totality (fcc/finite.py): torque demands beyond MAX_DEMAND (the most-loaded
motor's full range many times over) are scaled down to it, roll and pitch
together so their direction is kept, before anything is added, so no
finite input overflows; a NaN or inf input, or a rate large enough to
overflow tau, is refused with NonFiniteInput. Every returned command is
finite and in [MIX_IDLE, 1].

Thrust linearisation: the FCC's t (C_thr model, assumption b) is linear in
thrust; the prop's thrust goes as the command squared. PX4 THR_MDL_FAC:
t = (1 - f) u + f u^2, inverted in the form that needs no case for f = 0
and stays exact for tiny f (the textbook root divides by f):

    u = 2 t / ((1 - f) + sqrt((1 - f)^2 + 4 f t))       (u = t for f = 0, sqrt(t) for f = 1)

MIX_IDLE is the lowest command while armed (t_idle = its thrust); outputs
when disarmed are the caller's business.
"""
from __future__ import annotations

import math

import numpy as np

from fcc.control.pid import clamp
from fcc.finite import NonFiniteInput
from vocab.params import Param

MAX_DEMAND = 10.0    # |normalised torque| beyond which a demand only saturates harder

PARAMS = (
    Param("MIX_RATE_P", 0.047, 0.0, 2.0,
          "Roll-rate feedback K_w (normalised torque per rad/s): tau = delta_ail - K_w p"),
    Param("MIX_RATE_Q", 0.079, 0.0, 2.0,
          "Pitch-rate feedback K_w (normalised torque per rad/s): tau = delta_ele - K_w q"),
    Param("MIX_RATE_R", 0.33, 0.0, 5.0,
          "Yaw-rate feedback K_w (normalised torque per rad/s): tau = delta_rud - K_w r"),
    Param("MIX_THR_MDL", 1.0, 0.0, 1.0,
          "Thrust model factor f (PX4 THR_MDL_FAC): thrust ~ (1-f) u + f u^2"),
    Param("MIX_IDLE", 0.05, 0.0, 0.5, "Idle motor command while armed (0..1)"),
)


def allocation(rotors):
    """Normalised (roll, pitch, yaw, thrust) columns of pinv(A), one value per motor."""
    r = np.asarray(rotors, dtype=float)
    if r.ndim != 2 or r.shape[1] != 3 or len(r) < 4:
        raise ValueError("rotors must be at least 4 rows of (x, y, yaw_dir)")
    if not np.all(np.abs(r[:, 2]) == 1.0):
        raise ValueError("yaw_dir must be +1 (CCW) or -1 (CW)")
    a = np.vstack((-r[:, 1], r[:, 0], r[:, 2], np.ones(len(r))))
    if np.linalg.matrix_rank(a) < 4:
        raise ValueError("rotor geometry cannot produce independent roll, pitch, yaw and thrust")
    b = np.linalg.pinv(a)
    b /= np.abs(b).max(axis=0)
    if not np.allclose(b[:, 3], 1.0):
        raise ValueError("asymmetric airframe: the thrust column is not uniform")
    return tuple(tuple(float(v) for v in col) for col in b.T)


class Mixer:
    """``update(thrust, d_ail, d_ele, d_rud, p, q, r) -> [motor commands 0..1]``:
    thrust 0..1 (collective, linear in thrust), deltas normalised, rates rad/s."""

    def __init__(self, rotors, p):
        roll, pitch, self._yaw, _ = allocation(rotors)
        self._rp = tuple(zip(roll, pitch))
        self.n = len(roll)
        self.configure(p)

    def configure(self, p) -> None:
        self.k_p, self.k_q, self.k_r = p["MIX_RATE_P"], p["MIX_RATE_Q"], p["MIX_RATE_R"]
        f, idle = p["MIX_THR_MDL"], p["MIX_IDLE"]
        self._f = f
        self._g, self._4f = 1.0 - f, 4.0 * f
        self.idle = idle
        self.t_idle = self.thrust_curve(idle)

    def reset(self) -> None:
        """Stateless; present for the common module interface."""

    def thrust_curve(self, u: float) -> float:
        """Relative thrust of motor command u (the model the mixer inverts)."""
        return (1.0 - self._f) * u + self._f * u * u

    def command(self, t: float) -> float:
        """Motor command for relative thrust t in [0, 1] (the inverse of thrust_curve)."""
        g = self._g
        den = g + math.sqrt(g * g + self._4f * t)
        return 2.0 * t / den if den > 0.0 else 0.0

    def update(self, thrust, d_ail, d_ele, d_rud, p, q, r):
        tr, tp, ty = d_ail - self.k_p * p, d_ele - self.k_q * q, d_rud - self.k_r * r
        if not (math.isfinite(tr) and math.isfinite(tp) and math.isfinite(ty) and math.isfinite(thrust)):
            raise NonFiniteInput(f"mixer: thrust {thrust!r}, torque ({tr!r}, {tp!r}, {ty!r})")
        lo = self.t_idle
        span = 1.0 - lo
        rp = self._roll_pitch(tr, tp, span)
        yaw = self._yaw
        ty = clamp(ty, -MAX_DEMAND, MAX_DEMAND)
        t = [a + ty * y for a, y in zip(rp, yaw)]
        if max(t) - min(t) > span:
            ty *= self._yaw_scale(rp, ty, span)
            t = [a + ty * y for a, y in zip(rp, yaw)]
        c = clamp(thrust, lo - min(t), 1.0 - max(t))     # shift the collective to fit
        command, idle = self.command, self.idle
        return [clamp(command(clamp(c + v, lo, 1.0)), idle, 1.0) for v in t]

    def _roll_pitch(self, tr, tp, span):
        """Per-motor roll/pitch thrust, scaled (direction kept) to a spread within ``span``."""
        big = max(abs(tr), abs(tp))
        if big > MAX_DEMAND:
            tr, tp = tr * (MAX_DEMAND / big), tp * (MAX_DEMAND / big)
        rp = [tr * a + tp * b for a, b in self._rp]
        spread = max(rp) - min(rp)
        if spread > span:
            k = span / spread
            rp = [v * k for v in rp]
        return rp

    def _yaw_scale(self, rp, ty, span) -> float:
        """The largest k <= 1 keeping the spread of rp_i + k v_i (v_i = ty y_i)
        within ``span``, that of rp alone being within it. The spread is convex
        and piecewise linear in k, so Newton's method from k = 1 lands on the
        answer from above: each step is the root of the line of the highest and
        the lowest motor at the current k, (rp_hi - rp_lo) + k (v_hi - v_lo) = span."""
        v = [ty * y for y in self._yaw]
        k = 1.0
        for _ in range(2 * len(v)):             # at most one step per piece of the spread
            t = [a + k * b for a, b in zip(rp, v)]
            hi, lo = t.index(max(t)), t.index(min(t))
            slope = v[hi] - v[lo]
            if t[hi] - t[lo] <= span or slope <= 0.0:
                break
            step = max(span - (rp[hi] - rp[lo]), 0.0) / slope
            if step >= k:                       # the same root again: over by a rounding error only
                break
            k = step
        return k
