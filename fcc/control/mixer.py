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

Saturation (like PX4's airmode-off desaturation): roll/pitch first -- the
collective is shifted down or up so every motor fits [t_idle, 1], and only
if the roll/pitch spread alone exceeds the range is it scaled; yaw then gets
the headroom left (scaled, never shifting the collective).

Thrust linearisation: the FCC's t (C_thr model, assumption b) is linear in
thrust; the prop's thrust goes as the command squared. PX4 THR_MDL_FAC:
t = (1 - f) u + f u^2, inverted:

    u = -(1 - f)/(2 f) + sqrt(((1 - f)/(2 f))^2 + t/f)      (u = sqrt(t) for f = 1)

MIX_IDLE is the lowest command while armed (t_idle = its thrust); outputs
when disarmed are the caller's business.
"""
from __future__ import annotations

import math

import numpy as np

from fcc.control.pid import clamp
from fcc.params import Param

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
        if f > 0.0:
            self._a = (1.0 - f) / (2.0 * f)
            self._b, self._c = self._a * self._a, 1.0 / f
        self.idle = idle
        self.t_idle = self.thrust_curve(idle)

    def reset(self) -> None:
        """Stateless; present for the common module interface."""

    def thrust_curve(self, u: float) -> float:
        """Relative thrust of motor command u (the model the mixer inverts)."""
        return (1.0 - self._f) * u + self._f * u * u

    def update(self, thrust, d_ail, d_ele, d_rud, p, q, r):
        tr, tp, ty = d_ail - self.k_p * p, d_ele - self.k_q * q, d_rud - self.k_r * r
        lo = self.t_idle
        rp = [tr * a + tp * b for a, b in self._rp]
        mn, mx = min(rp), max(rp)
        if mx - mn > 1.0 - lo:                       # roll/pitch alone do not fit: scale
            k = (1.0 - lo) / (mx - mn)
            rp = [v * k for v in rp]
            mn, mx = mn * k, mx * k
        c = clamp(thrust, lo - mn, 1.0 - mx)        # shift collective to fit roll/pitch
        t = [c + v for v in rp]
        k = 1.0                                      # yaw: scale into the headroom left
        for ti, y in zip(t, self._yaw):
            v = ty * y
            if ti + v > 1.0:
                k = min(k, (1.0 - ti) / v)
            elif ti + v < lo:
                k = min(k, (lo - ti) / v)
        ty *= k
        t = [ti + ty * y for ti, y in zip(t, self._yaw)]
        if not self._f:
            return [clamp(ti, lo, 1.0) for ti in t]
        a, b, cc, idle = self._a, self._b, self._c, self.idle
        return [clamp(math.sqrt(max(b + cc * ti, 0.0)) - a, idle, 1.0) for ti in t]
