"""Luenberger observer for the linear acceleration (seed 004, Table 2, Eq. 23-30).

Differentiating the model (fcc.model, Eq. 2-4) with constant drag constants
and v_dot = a gives, per axis of the lon/lat/down frame,

    a_dot = -C a + T_dot                                               (1)

with T the thrust part of Eq. 2-4, ``fcc.model.thrust_accel``:
T_lon = -C_thr u_thr cos(phi) sin(theta), T_lat = C_thr u_thr sin(phi),
T_down = -C_thr u_thr cos(phi) cos(theta) (gravity is constant and drops
out). So A = -C, B U = T (B = -C_thr, U = u_thr cos(phi) sin(theta) for lon in
the paper's notation), and the observer is

    a_hat_dot = -C a_hat + T_dot + L (a_meas - a_hat)                  (2)

C = MDL_C_LON / MDL_C_LAT / MDL_C_DOWN (the model's parameters), L = OBS_L_H
(lon, lat) and OBS_L_V (down). The estimation error e = a - a_hat obeys
e_dot = -(C + L) e (Eq. 30): pick L = w_obs - C for a desired observer
bandwidth w_obs (rad/s). The default L = 20 1/s gives w_obs ~ 20.2 rad/s,
several times the FL acceleration loop's bandwidth (its K_P) and a noise
reduction of sqrt(w_obs dt / 2) ~ 0.2 at 250 Hz. a_meas is unbiased
whenever the model holds, so is a_hat.

Discretisation (exact for T changing in steps at the samples and a_meas
held over the step, zero-order hold): with phi = exp(-(C + L) dt),

    a_hat[k] = phi (a_hat[k-1] + T[k] - T[k-1]) + (1 - phi) L/(C + L) a_meas[k]

i.e. a thrust change moves the estimate at once (the feed-forward that lets
the observer follow commanded changes without lag) and the measurement
pulls it with the continuous error dynamics, sampled. The first update
starts the estimate at the measurement. 1 - phi is computed as
-expm1(-(C + L) dt), exact for small steps.

Totality (fcc/finite.py): dt is clamped into [DT_MIN, DT_MAX] (when the
coefficients are recomputed). A sample is rejected -- state unchanged,
``rejected`` one up, the last estimate returned -- when the new estimate or
thrust term is not finite: a NaN or inf measurement, throttle or attitude
(an infinite angle is caught where math.sin refuses it), or finite ones so
large the arithmetic overflows.
"""
from __future__ import annotations

import math

from fcc.finite import clamp_dt
from fcc.model import G, PARAMS as MODEL_PARAMS, thrust_accel
from vocab.params import Param

PARAMS = (
    Param("OBS_L_H", 20.0, 0.1, 200.0,
          "Observer gain L, lon and lat (1/s): error decays as exp(-(C_lon + L) t)."),
    Param("OBS_L_V", 20.0, 0.1, 200.0,
          "Observer gain L, down (1/s): error decays as exp(-(C_down + L) t)."),
)


def measured_accel(roll, pitch, fx, fy, fz):
    """Measured (lon, lat, down) acceleration (m/s^2) from the specific force f
    (FRD, m/s^2): a = Ry(pitch) Rx(roll) f + (0, 0, g), i.e. R f + g rotated by -yaw."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    t = sr * fy + cr * fz
    return cp * fx + sp * t, cr * fy - sr * fz, cp * t - sp * fx + G


class AccelObserver:
    """Per-axis observer (2). Outputs (attributes): ``lon, lat, down`` (m/s^2);
    ``rejected``: samples refused (see Totality in the module docstring)."""

    __slots__ = ("c_thr", "_c", "_l", "lon", "lat", "down", "rejected", "_thr", "_dt_in", "_f", "_k")

    def __init__(self, p=None):
        self.rejected = 0
        self.configure(p if p is not None else {d.name: d.default for d in PARAMS + MODEL_PARAMS})
        self.reset()

    def configure(self, p):
        self.c_thr = p["MDL_C_THR"]
        self._c = (p["MDL_C_LON"], p["MDL_C_LAT"], p["MDL_C_DOWN"])
        self._l = (p["OBS_L_H"], p["OBS_L_H"], p["OBS_L_V"])
        self._dt_in = None

    def reset(self):
        self.lon = self.lat = self.down = 0.0
        self._thr = None

    def _coefficients(self, dt_in):
        dt = clamp_dt(dt_in)
        self._dt_in = dt_in
        self._f = tuple(math.exp(-(c + l) * dt) for c, l in zip(self._c, self._l))
        self._k = tuple(-math.expm1(-(c + l) * dt) * l / (c + l) for c, l in zip(self._c, self._l))

    def update(self, meas_lon, meas_lat, meas_down, u_thr, roll, pitch, dt):
        """One step: measured acceleration (m/s^2), throttle u_thr, roll/pitch (rad), dt (s).
        Returns the estimate (lon, lat, down)."""
        try:
            t_lon, t_lat, t_down = thr = thrust_accel(self.c_thr, u_thr, roll, pitch)
        except ValueError:                      # sin/cos of an infinite angle
            return self._reject()
        prev = self._thr
        if prev is None:
            lon, lat, down = meas_lon, meas_lat, meas_down
        else:
            if dt != self._dt_in:
                self._coefficients(dt)
            f0, f1, f2 = self._f
            k0, k1, k2 = self._k
            lon = f0 * (self.lon + t_lon - prev[0]) + k0 * meas_lon
            lat = f1 * (self.lat + t_lat - prev[1]) + k1 * meas_lat
            down = f2 * (self.down + t_down - prev[2]) + k2 * meas_down
        if not math.isfinite(lon + lat + down + t_lon + t_lat + t_down):
            return self._reject()
        self._thr = thr
        self.lon, self.lat, self.down = lon, lat, down
        return lon, lat, down

    def _reject(self):
        self.rejected += 1
        return self.lon, self.lat, self.down
