"""Roll/pitch angle and yaw-rate controllers (seed 004, section 2.4).

Roll and pitch (Eq. 27, rebuilt), on the angle error, output the normalised
torque commands delta_ail, delta_ele (-1..1) the mixer takes:

    delta = (K_P + K_I/(s + F_f) + K_D s/(s/w_c + 1)) (angle_cmd - angle)

The derivative of the error uses the differenced command and the *measured*
Euler-angle rate from the gyro (exact kinematics, no differencing noise):
    phi_dot = p + tan(theta)(q sin(phi) + r cos(phi)),  theta_dot = q cos(phi) - r sin(phi)

Yaw: heading hold is a P loop, r_cmd = YAW_KP * wrap(yaw_sp - yaw) (+ feed-
forward), and the yaw rate has the feed-forward PI of Eq. 28 (no D: yaw
acceleration is not measured):

    delta_rud = K_FF r_cmd + (K_P + K_I/(s + F_f)) (r_cmd - r)

These loops sit on the mixer's angular-rate feedback (the seed's rate-
stabilised vehicle, fcc.multirotor.control.mixer). Default gains are the quad's, from
the loop design in docs/control_design.md (rate loop 10 rad/s in the mixer,
the angle PID's D adds 0.6x that rate gain, K_P = 4 rad/s x total rate gain:
attitude bandwidth ~9 rad/s, phase margin >= 45 deg at the motor input with
the slow motor lag and one sample of delay).

Totality (fcc/finite.py): the three PIDs must refuse together or not at
all, so ``update`` checks its inputs before any of them moves: unless the
sum of their squares is finite (a NaN or inf, or a value beyond ~1e153 --
below that no PID can overflow, since every product of two inputs stays
under half the float range) it raises NonFiniteInput with the state
unchanged. Outputs are in [-1, 1]; dt is clamped by the PIDs.
``heading_rate`` refuses a NaN or inf heading, set point or feed-forward
the same way.
"""
from __future__ import annotations

import math

from fcc.control.pid import FFPI, PID, clamp
from fcc.finite import NonFiniteInput
from vocab.params import Param

TWO_PI = 2.0 * math.pi


def _angle_params(axis: str, name: str, kp: float, ki: float, kd: float):
    a = f"ATT_{axis}"
    return (
        Param(f"{a}_KP", kp, 0.0, 10.0, f"{name} angle PID K_P (1/rad, normalised torque), Eq. 27"),
        Param(f"{a}_KI", ki, 0.0, 10.0, f"{name} angle PID K_I (1/(rad s)), Eq. 27"),
        Param(f"{a}_FF", 0.1, 0.0, 10.0, f"{name} angle PID forgetting factor F_f (1/s), Eq. 27"),
        Param(f"{a}_KD", kd, 0.0, 1.0, f"{name} angle PID K_D (s/rad), Eq. 27"),
        Param(f"{a}_WC", 80.0, 1.0, 500.0, f"{name} differentiator cut-off w_c (rad/s), Eq. 27"),
    )


PARAMS = (
    *_angle_params("R", "Roll", 0.30, 0.06, 0.028),
    *_angle_params("P", "Pitch", 0.51, 0.10, 0.048),
    Param("YAW_KP", 2.5, 0.0, 20.0, "Heading-hold P gain (1/s): r_cmd = YAW_KP*yaw error"),
    Param("YAW_RATE_MAX", 1.0, 0.05, 10.0, "Max commanded yaw rate (rad/s)"),
    Param("YAW_R_KFF", 0.33, 0.0, 10.0, "Yaw-rate feed-forward K_FF (s/rad), Eq. 28"),
    Param("YAW_R_KP", 0.16, 0.0, 10.0, "Yaw-rate K_P (s/rad), Eq. 28"),
    Param("YAW_R_KI", 0.16, 0.0, 10.0, "Yaw-rate K_I (1/rad), Eq. 28"),
    Param("YAW_R_FF", 0.1, 0.0, 10.0, "Yaw-rate forgetting factor F_f (1/s), Eq. 28"),
)


class AttitudeController:
    """``update(roll_cmd, pitch_cmd, yaw_rate_cmd, roll, pitch, p, q, r, dt)
    -> (d_ail, d_ele, d_rud)``, angles rad, rates rad/s (body p, q, r), outputs
    normalised -1..1. ``yaw_rate_cmd`` is clamped to YAW_RATE_MAX."""

    def __init__(self, p):
        self.roll = PID(0.0, out_min=-1.0, out_max=1.0)
        self.pitch = PID(0.0, out_min=-1.0, out_max=1.0)
        self.yaw_rate = FFPI(0.0, 0.0, out_min=-1.0, out_max=1.0)
        self.configure(p)

    def configure(self, p) -> None:
        for pid, a in ((self.roll, "ATT_R"), (self.pitch, "ATT_P")):
            pid.set_gains(p[f"{a}_KP"], p[f"{a}_KI"], p[f"{a}_FF"], p[f"{a}_KD"], p[f"{a}_WC"])
        self.yaw_rate.kff = p["YAW_R_KFF"]
        self.yaw_rate.set_gains(p["YAW_R_KP"], p["YAW_R_KI"], p["YAW_R_FF"])
        self.yaw_kp, self.yaw_rate_max = p["YAW_KP"], p["YAW_RATE_MAX"]

    def reset(self) -> None:
        for pid in (self.roll, self.pitch, self.yaw_rate):
            pid.reset()

    def heading_rate(self, yaw_sp: float, yaw: float, yaw_rate_ff: float = 0.0) -> float:
        """Heading hold: yaw-rate command from the wrapped heading error (rad/s)."""
        error = yaw_sp - yaw
        if not math.isfinite(error + yaw_rate_ff):
            raise NonFiniteInput(f"heading hold: set point {yaw_sp!r}, yaw {yaw!r}, feed-forward {yaw_rate_ff!r}")
        return self.yaw_kp * math.remainder(error, TWO_PI) + yaw_rate_ff

    def update(self, roll_cmd, pitch_cmd, yaw_rate_cmd, roll, pitch, p, q, r, dt):
        if not math.isfinite(roll_cmd * roll_cmd + pitch_cmd * pitch_cmd + yaw_rate_cmd * yaw_rate_cmd
                             + roll * roll + pitch * pitch + p * p + q * q + r * r):
            raise NonFiniteInput(f"attitude controller: commands ({roll_cmd!r}, {pitch_cmd!r}, {yaw_rate_cmd!r}), "
                                 f"attitude ({roll!r}, {pitch!r}), rates ({p!r}, {q!r}, {r!r})")
        sr, cr = math.sin(roll), math.cos(roll)
        roll_rate = p + math.tan(pitch) * (q * sr + r * cr)
        pitch_rate = q * cr - r * sr
        r_cmd = clamp(yaw_rate_cmd, -self.yaw_rate_max, self.yaw_rate_max)
        return (self.roll.update(roll_cmd, roll, dt, roll_rate),
                self.pitch.update(pitch_cmd, pitch, dt, pitch_rate),
                self.yaw_rate.update(r_cmd, r, dt))
