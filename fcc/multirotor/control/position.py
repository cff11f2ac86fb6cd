"""Position PD guidance (seed 004, section 4.3, Eq. 33-34).

    a_cmd = K_P (p_sp - p) + K_D (v_sp - v) + a_ff

With the acceleration loop ~ 1 the closed loop is (Eq. 33)
    CL_pos(s) = (K_D s + K_P) / (s^2 + K_D s + K_P),
so (Eq. 34) K_P = w_n^2 and K_D = 2 zeta w_n, computed from POS_*_WN/ZETA.
w_n is kept >= 3x below the FL acceleration bandwidth (~FL_*_KP) so the
"acceleration loop ~ 1" assumption holds; what binds is the phase margin
of the PD around the real FL loop (>= 45 deg: w_n 0.7 horizontal, 1.0
vertical for the quad; docs/control_design.md).

NaN set-point components (TrajectorySetpoint convention): a NaN position
drops the position term -- velocity-only control on that axis with gain
K_D; a NaN velocity means v_sp = 0 (brake / hold). Limits: horizontal
|a| <= POS_ACC_H_MAX keeping the direction, vertical |a_down| <=
POS_ACC_V_MAX. Everything in local NED; the caller rotates the horizontal
part to lon/lat with fcc.model.ned_to_lld.

Totality (fcc/finite.py): stateless, so only the result is checked. Unless
a_h^2 + a_down is finite -- a NaN or inf in a measured state or a
feed-forward, or in a position whose set point is set (one whose set point
is NaN is not read), or values so large the acceleration or its square
overflows (beyond ~1e153 m/s^2) -- ``limit`` and so ``update`` raise
NonFiniteInput; otherwise |a_h| <= POS_ACC_H_MAX, direction kept, and
|a_down| <= POS_ACC_V_MAX.
"""
from __future__ import annotations

import math

from fcc.control.pid import clamp
from fcc.finite import NonFiniteInput
from vocab.params import Param

PARAMS = (
    Param("POS_H_ZETA", 0.9, 0.3, 2.0, "Horizontal position-loop damping zeta (-), Eq. 34"),
    Param("POS_H_WN", 0.7, 0.05, 5.0, "Horizontal position-loop natural frequency w_n (rad/s), Eq. 34"),
    Param("POS_V_ZETA", 0.9, 0.3, 2.0, "Vertical position-loop damping zeta (-), Eq. 34"),
    Param("POS_V_WN", 1.0, 0.05, 5.0, "Vertical position-loop natural frequency w_n (rad/s), Eq. 34"),
    Param("POS_ACC_H_MAX", 4.0, 0.1, 20.0, "Max horizontal acceleration command (m/s^2)"),
    Param("POS_ACC_V_MAX", 3.0, 0.1, 20.0, "Max vertical acceleration command, up and down (m/s^2)"),
)


def _axis(kp: float, kd: float, p: float, v: float, p_sp: float, v_sp: float) -> float:
    """PD on one axis; NaN p_sp: velocity only; NaN v_sp: v_sp = 0."""
    a = kd * (v_sp - v) if v_sp == v_sp else -kd * v
    return a + kp * (p_sp - p) if p_sp == p_sp else a


class PositionController:
    """``update(x, y, z, vx, vy, vz, x_sp, y_sp, z_sp, vx_sp, vy_sp, vz_sp,
    ax_ff=0, ay_ff=0, az_ff=0) -> (ax, ay, az)`` in NED, m, m/s, m/s^2."""

    def __init__(self, p):
        self.configure(p)

    def configure(self, p) -> None:
        wh, wv = p["POS_H_WN"], p["POS_V_WN"]
        self.kp_h, self.kd_h = wh * wh, 2.0 * p["POS_H_ZETA"] * wh
        self.kp_v, self.kd_v = wv * wv, 2.0 * p["POS_V_ZETA"] * wv
        self.acc_h_max, self.acc_v_max = p["POS_ACC_H_MAX"], p["POS_ACC_V_MAX"]

    def reset(self) -> None:
        """Stateless; present for the common module interface."""

    def update(self, x, y, z, vx, vy, vz, x_sp, y_sp, z_sp, vx_sp, vy_sp, vz_sp,
               ax_ff=0.0, ay_ff=0.0, az_ff=0.0):
        ax = _axis(self.kp_h, self.kd_h, x, vx, x_sp, vx_sp) + ax_ff
        ay = _axis(self.kp_h, self.kd_h, y, vy, y_sp, vy_sp) + ay_ff
        az = _axis(self.kp_v, self.kd_v, z, vz, z_sp, vz_sp) + az_ff
        return self.limit(ax, ay, az)

    def limit(self, ax: float, ay: float, az: float):
        """Acceleration limits; the horizontal limit keeps the direction."""
        h2 = ax * ax + ay * ay
        if not math.isfinite(h2 + az):
            raise NonFiniteInput(f"position PD: acceleration ({ax!r}, {ay!r}, {az!r})")
        if h2 > self.acc_h_max * self.acc_h_max:
            k = self.acc_h_max / math.sqrt(h2)
            ax, ay = ax * k, ay * k
        return ax, ay, clamp(az, -self.acc_v_max, self.acc_v_max)
