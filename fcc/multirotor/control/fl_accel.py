"""Feedback-linearisation (FL) linear-acceleration controller (seed 004, section 2.2).

Frame lon/lat/down = NED rotated by yaw (Eq. 1). Write the specific thrust
of Eq. 2-4 as the vector (X, Y, Z) with T = C_thr*u_thr,

    X = T cos(phi) sin(theta),  Y = T sin(phi),  Z = T cos(phi) cos(theta)
    a_lon  = -X - C_lon v_lon,air                                      (2)
    a_lat  =  Y - C_lat v_lat,air                                      (3)
    a_down = -Z + g - C_down v_down                                    (4)

Linearisation (rebuilt; the seed's Eq. 7-18 are lost, see paper-notes).
Horizontal, f_h = (-X, Y), steady wind, symmetric vehicle C_lon = C_lat =
C_h: the lon/lat frame turns at the yaw rate r, so d/dt of R(yaw)^T v_air
adds r*J(v_air) with J(x, y) = (y, -x), and C_h v_air = f_h - a_h:

    d/dt a_h = f_h_dot - C_h a_h + r J(a_h - f_h)

Setting d/dt a = u_FL and solving for the thrust rate gives the pure
integrator the seed describes ("considers yaw rate compensation"):

    X_dot = -u_lon - C_lon a_lon + r (a_lat - Y)
    Y_dot =  u_lat + C_lat a_lat + r (a_lon + X)
    Z_dot = -u_down - C_down a_down                 (from Eq. 4, no wind)

(per-axis C_lon, C_lat in the damping terms; the rotation term is exact for
C_lon = C_lat.) X, Y, Z are integrated (forward Euler) and clamped, so the
output is smooth and the plant seen from u_FL is G(s) = 1/s (Eq. 19).

Linear loop, per axis (Eq. 20-22): u_FL = K_P e + K_I/(s + F_f) e with e =
A_cmd - a, giving CL(s) = (K_P s + K_P F_f + K_I)/(s^2 + (K_P + F_f) s +
K_P F_f + K_I) ~ K_P/(s + K_P): bandwidth ~ K_P. A held acceleration
command ends with u_FL = 0, hence e = 0, whatever C_thr's error (the
integrator, not the model, holds the thrust).

Default K_I = 0 (our choice; the seed keeps K_I and F_f "well below" K_P
without numbers): the plant is already the pure integrator, so P alone has
zero steady-state error on a held step. A small leaky K_I adds a slow
pole-zero pair (K_P 3, K_I 0.3, F_f 0.1: pole -0.21, zero -0.20) whose tail,
~3 % of the step decaying over ~5 s, was measured as 0.1-0.2 m/s^2 of
"steady-state" error at the end of 2.5 s holds of a 3 m/s^2 step
(sitl/experiments/accel_steps.py); with K_I = 0 it is 0.01-0.03 m/s^2. The
term remains for a user who wants the extra low-frequency gain against a
drag-model error (the error of a ramp disturbance, 1/(K_P + K_I/F_f)).

Attitude/throttle compensation (Eq. 5-6 and the "throttle", "roll
compensation for longitudinal" items of the seed), with measured roll and
pitch and T = |(X, Y, Z)|:

    u_thr = Z / (C_thr cos(phi_meas) cos(theta_meas))
    sin(phi_cmd) = Y/T,   sin(theta_cmd) = X/(T cos(phi_meas))

Wind term (Eq. 5-6, theta_sum = theta_FL + theta_wind,comp): an estimated
wind velocity (lon, lat) adds (X, Y) += FL_WIND_COMP * (C_lon w_lon,
-C_lat w_lat) outside the integrator, cancelling the C*v_wind drag part.

Anti-windup: besides the forgetting factor of the PI, the thrust vector is
clamped (never wrapped): Z to [T_min, T_max sqrt(1 - FL_XY_MARG^2)], then
the horizontal part, direction kept, to tilt <= FL_TILT_MAX and |thrust| <=
T_max (vertical first with a horizontal margin, like PX4's MPC). The
conversion to angles clamps sin(phi_cmd) as well as sin(theta_cmd) to
sin(FL_TILT_MAX): a vector that did not come through the limit (the
GPS-lost drag damping of fcc.multirotor.control.cascade) is held to the tilt limit too.

Totality (fcc/finite.py), shared with the FF-PID controller: the PIDs and
the thrust integrator must refuse together, so ``update`` checks its inputs
before anything moves: unless the sum of their squares is finite (a NaN or
inf, or a value beyond ~1e153 -- below that every product of two inputs is
under half the float range, so nothing downstream overflows) it raises
NonFiniteInput with the state unchanged. Otherwise |roll_cmd|, |pitch_cmd|
<= FL_TILT_MAX and u_thr in [thr_min, thr_max]; dt is clamped by the PIDs
and here. ``attitude`` alone (finite vector with Z > 0, finite attitude)
gives the same ranges.
"""
from __future__ import annotations

import math

from fcc.control.pid import PID, clamp
from fcc.finite import DT_MAX, DT_MIN, NonFiniteInput, clamp_dt
from vocab.params import Param

PARAMS = (
    Param("FL_H_KP", 3.0, 0.0, 20.0,
          "FL horizontal PI K_P (1/s), Eq. 20; closed-loop bandwidth ~ K_P (Eq. 22)"),
    Param("FL_H_KI", 0.0, 0.0, 20.0,
          "FL horizontal PI K_I (1/s^2), Eq. 20; 0 by default, see the module docstring"),
    Param("FL_H_FF", 0.1, 0.0, 10.0, "FL horizontal forgetting factor F_f (1/s), Eq. 20"),
    Param("FL_V_KP", 4.0, 0.0, 20.0, "FL vertical PI K_P (1/s), Eq. 20"),
    Param("FL_V_KI", 0.0, 0.0, 20.0, "FL vertical PI K_I (1/s^2), Eq. 20; 0 by default"),
    Param("FL_V_FF", 0.1, 0.0, 10.0, "FL vertical forgetting factor F_f (1/s), Eq. 20"),
    Param("FL_TILT_MAX", 35.0, 5.0, 80.0,
          "Max tilt of the commanded thrust vector (deg); shared by FL and FF-PID"),
    Param("FL_THR_MIN", 0.1, 0.01, 1.0,
          "Min collective throttle u_thr in flight (0..1); T_min = C_thr*FL_THR_MIN"),
    Param("FL_THR_MAX", 0.9, 0.05, 1.0,
          "Max collective throttle u_thr (0..1); T_max = C_thr*FL_THR_MAX"),
    Param("FL_XY_MARG", 0.3, 0.0, 0.8,
          "Fraction of T_max kept for horizontal control at full climb (like PX4 MPC_THR_XY_MARG)"),
    Param("FL_WIND_COMP", 1.0, 0.0, 1.0,
          "Gain of the wind-compensation term (Eq. 5-6), 0 = off, 1 = cancel C*v_wind"),
)


class ThrustVectorMap:
    """Thrust-vector limits and the conversion (X, Y, Z) -> (roll, pitch, u_thr)
    shared by the FL controller and the FF-PID baseline."""

    def configure(self, p) -> None:
        self.c_thr = p["MDL_C_THR"]
        self.c_lon, self.c_lat, self.c_down = p["MDL_C_LON"], p["MDL_C_LAT"], p["MDL_C_DOWN"]
        tilt = math.radians(p["FL_TILT_MAX"])
        self._tan_tilt, self._sin_tilt, self._cos_tilt = math.tan(tilt), math.sin(tilt), math.cos(tilt)
        # no exception on an inconsistent pair set in flight: the maximum wins
        self.thr_max = p["FL_THR_MAX"]
        self.thr_min = min(p["FL_THR_MIN"], 0.5 * self.thr_max)
        self.t_min, self.t_max = self.c_thr * self.thr_min, self.c_thr * self.thr_max
        self._z_max = max(self.t_max * math.sqrt(1.0 - p["FL_XY_MARG"] ** 2), self.t_min)
        self._kw_lon = p["FL_WIND_COMP"] * self.c_lon
        self._kw_lat = -p["FL_WIND_COMP"] * self.c_lat

    def limit(self, x: float, y: float, z: float):
        """Clamp the thrust vector: Z to [T_min, T_max sqrt(1 - FL_XY_MARG^2)],
        then (X, Y) scaled to tilt <= max and |thrust| <= T_max."""
        z = clamp(z, self.t_min, self._z_max)
        h_max = min(z * self._tan_tilt, math.sqrt(self.t_max * self.t_max - z * z))
        h2 = x * x + y * y
        if h2 > h_max * h_max:
            k = h_max / math.sqrt(h2)
            return x * k, y * k, z
        return x, y, z

    def attitude(self, x: float, y: float, z: float, roll: float, pitch: float):
        """(X, Y, Z) -> (roll_cmd, pitch_cmd, u_thr) with the measured-attitude
        compensation; cosines of the measured angles floored at cos(tilt max)."""
        t = math.sqrt(x * x + y * y + z * z)
        cr = max(math.cos(roll), self._cos_tilt)
        s_max = self._sin_tilt
        u_thr = z / (self.c_thr * max(cr * math.cos(pitch), self._cos_tilt))
        return (math.asin(clamp(y / t, -s_max, s_max)), math.asin(clamp(x / (t * cr), -s_max, s_max)),
                clamp(u_thr, self.thr_min, self.thr_max))

    def _check_inputs(self, acmd_lon, acmd_lat, acmd_down, a_lon, a_lat, a_down, roll, pitch, r,
                     wind_lon, wind_lat) -> None:
        """Raise NonFiniteInput unless the sum of the inputs' squares is finite
        (see the module docstring: then nothing in ``update`` overflows)."""
        if not math.isfinite(acmd_lon * acmd_lon + acmd_lat * acmd_lat + acmd_down * acmd_down
                             + a_lon * a_lon + a_lat * a_lat + a_down * a_down + roll * roll
                             + pitch * pitch + r * r + wind_lon * wind_lon + wind_lat * wind_lat):
            raise NonFiniteInput(f"{type(self).__name__}: A_cmd ({acmd_lon!r}, {acmd_lat!r}, {acmd_down!r}), "
                                 f"a ({a_lon!r}, {a_lat!r}, {a_down!r}), attitude ({roll!r}, {pitch!r}), "
                                 f"r {r!r}, wind ({wind_lon!r}, {wind_lat!r})")


class FLAccelController(ThrustVectorMap):
    """``update(acmd_lon, acmd_lat, acmd_down, a_lon, a_lat, a_down, roll, pitch,
    r, dt, wind_lon=0, wind_lat=0) -> (roll_cmd, pitch_cmd, u_thr)``.

    Accelerations in m/s^2 (lon, lat, down), angles rad, r rad/s, wind m/s
    (lon, lat), dt s. ``a`` is the observed acceleration (Table 2 observer).
    """

    def __init__(self, p):
        self._pi = (PID(0.0), PID(0.0), PID(0.0))
        self.configure(p)
        self.reset()

    def configure(self, p) -> None:
        super().configure(p)
        for pi, axis in zip(self._pi, "HHV"):
            pi.set_gains(p[f"FL_{axis}_KP"], p[f"FL_{axis}_KI"], p[f"FL_{axis}_FF"])

    def reset(self, u_thr: float = 0.0) -> None:
        """X = Y = 0, Z = C_thr*u_thr (idle on the ground, hover trim in the air)."""
        self.x = self.y = 0.0
        self.z = self.c_thr * u_thr
        for pi in self._pi:
            pi.reset()

    def level(self) -> None:
        """Horizontal thrust back to zero and its integrators cleared: flying
        without a horizontal acceleration reference (GPS lost), the attitude
        is held level instead of integrated against an unobservable error."""
        self.x = self.y = 0.0
        self._pi[0].reset()
        self._pi[1].reset()

    def update(self, acmd_lon, acmd_lat, acmd_down, a_lon, a_lat, a_down,
               roll, pitch, r, dt, wind_lon=0.0, wind_lat=0.0):
        self._check_inputs(acmd_lon, acmd_lat, acmd_down, a_lon, a_lat, a_down, roll, pitch, r, wind_lon, wind_lat)
        if not DT_MIN <= dt <= DT_MAX:
            dt = clamp_dt(dt)
        lon, lat, down = self._pi
        u_lon = lon.update(acmd_lon, a_lon, dt)
        u_lat = lat.update(acmd_lat, a_lat, dt)
        u_down = down.update(acmd_down, a_down, dt)
        x, y = self.x, self.y
        wx, wy = self._kw_lon * wind_lon, self._kw_lat * wind_lat
        x, y, z = self.limit(
            x + dt * (-u_lon - self.c_lon * a_lon + r * (a_lat - y)) + wx,
            y + dt * (u_lat + self.c_lat * a_lat + r * (a_lon + x)) + wy,
            self.z + dt * (-u_down - self.c_down * a_down))
        self.x, self.y, self.z = x - wx, y - wy, z
        return self.attitude(x, y, z, roll, pitch)
