"""Local NED position/velocity from GPS, barometer and the accelerometer.

Model, per NED axis (three independent copies), states s = (p, v, b):

    p_dot = v,   v_dot = a_meas - b - w_a,   b_dot = w_b                  (1)

a_meas is the IMU specific force rotated to NED with the attitude estimate
plus gravity (R f + g); b absorbs the accelerometer bias *and* the slowly
varying tilt error of the attitude estimate seen in NED. w_a (density
EKF_ACC_NSD) and w_b (EKF_ACCB_NSD) are white. Prediction at IMU rate is the
exact discretisation of (1) with a_meas held over dt:

    a = a_meas - b,   p += v dt + a dt^2/2,   v += a dt                    (2)

Corrections use constant gains: the steady-state Kalman gain of (1)
discretised over the measurement interval T (Van Loan), from
``scipy.linalg.solve_discrete_are`` at configure time (Simon, "Optimal State
Estimation", 2006, Sec. 7.3):

- horizontal: GPS position and velocity every T = 1/EKF_GPS_HZ,
  H = [[1,0,0],[0,1,0]], R = diag(EKF_GPS_P_STD^2, EKF_GPS_V_STD^2).
- vertical: baro every T = 1/EKF_BARO_HZ plus GPS altitude and vertical
  velocity (low weight) every n = EKF_BARO_HZ/EKF_GPS_HZ baro intervals. The
  GPS information is spread over the baro rate (variance x n) for the Riccati
  equation and its gain is applied x n when a fix arrives; against the exact
  periodic Riccati solution this is within 6 % for the defaults.

- dead reckoning (a fixed-wing without GPS): the air-relative velocity turned into NED plus the
  wind learnt while GPS was good, horizontal velocity only, H = [0, 1, 0], R = EKF_AIR_V_STD^2,
  every T = 1/EKF_BARO_HZ (the pitot's rate, it comes with the baro), no delay, with the
  gain of the (v, b) part of (1) alone (a velocity says nothing of the position)
  (``update_air_velocity``). Ours, after PX4 EKF2's airspeed fusion, which keeps a plane's
  velocity bounded without GPS; the measurement's errors (the held wind, the synthetic angle of
  attack) are slow, not white, so EKF_AIR_V_STD is large.

Innovation is measurement minus H s; s += K * innovation.

GPS delay: a fix received at ``t_us`` was valid at t_us - EKF_GPS_DELAY. A
ring buffer holds the estimated (p, v) of every predict step; the innovation
is taken against the buffered estimate nearest that time, and the correction
K*y is propagated over the delay D by the model's transition matrix before
it is added to the current state (dp += D dv - D^2/2 db, dv -= D db). The
buffer stores states minus the running sum of all corrections, so a past
estimate read back includes the corrections made after it (no double
counting when the delay exceeds the GPS interval). The estimator's clock is
the FCC time of its latest predict: it starts at the first update's t_us
and advances by each predict's dt (call predict before the same tick's
updates); a message stamped later than the clock, or more than 0.5 s
earlier, re-anchors it.

GPS gate: a fix whose horizontal position innovation exceeds EKF_GPS_GATE
standard deviations of its steady-state innovation is rejected; after
EKF_TIMEOUT s of rejections the horizontal state is reset to the GPS.

Reference point: the first fix with fix_type >= 3 sets ref_lat/ref_lon/
ref_alt; local NED about it is vocab.geodesy's sphere of radius 6378137 m:
north = dlat R, east = dlon R cos(ref_lat), down = -(alt - ref_alt), the
model the simulator uses. At that fix the local origin moves to the
vehicle (x, y, z := v * delay) and the baro offset is re-taken so that
z_baro = -(alt_baro - baro_ref) agrees (before the first fix, z is relative
to the first baro sample). The horizontal frame is the GPS's own, so ref
noise cancels; the vertical frame is the baro's, so for EKF_REF_T seconds
ref_alt is refined as the mean of (GPS alt + z at the fix's time): the AMSL
altitude of z = 0, which keeps local and global altitudes consistent (one
fix alone would leave a ~0.15 m offset; after 10 s it is ~0.015 m).

Totality (fcc/finite.py): dt is clamped into [DT_MIN, DT_MAX]. Each step
is computed in full before anything changes, and the sample rejected --
state (clock included) unchanged, ``rejected`` one up, a GPS fix reported
unused -- when it is not finite (any of its numbers, time stamp included),
or when a result would not be: the predicted states (checked as the buffer
entry, which contains them), or any state or correction sum after a
correction (all axes of a fix or none). An innovation too large to square
is gated out like any outlier, so the reset after EKF_TIMEOUT recovers a
state that an absurd fix once threw far off; a gated-out fix is not a
rejected sample (it moves the clock as before). So every state stays
finite, whatever the samples.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from fcc.finite import DT_MAX, DT_MIN, clamp_dt
from vocab.params import Param
from vocab.geodesy import geodetic_to_ned, ned_to_geodetic

PARAMS = (
    Param("EKF_ACC_NSD", 0.05, 1e-4, 10.0,
          "Noise density of the NED acceleration input (m/s^2/sqrt(Hz)) in the filter "
          "model; the IMU's own 1.86e-3 inflated for attitude error and vibration."),
    Param("EKF_ACCB_NSD", 0.1, 1e-5, 1.0,
          "Random walk of the NED acceleration bias state (m/s^2/sqrt(s)). Fast enough to "
          "follow attitude tilt errors (see fcc.estimation.attitude on the coupling)."),
    Param("EKF_GPS_P_STD", 0.05, 0.01, 50.0, "GPS horizontal position noise std (m)."),
    Param("EKF_GPS_V_STD", 0.05, 0.01, 10.0, "GPS velocity noise std, horizontal (m/s)."),
    Param("EKF_GPS_ALT_STD", 0.5, 0.01, 100.0,
          "GPS altitude noise std (m) as used: large, so the baro dominates."),
    Param("EKF_GPS_VD_STD", 0.2, 0.01, 10.0, "GPS vertical velocity noise std as used (m/s)."),
    Param("EKF_BARO_STD", 0.1, 0.01, 20.0, "Baro altitude noise std (m)."),
    Param("EKF_GPS_DELAY", 0.1, 0.0, 0.5, "GPS measurement age at its t_us (s)."),
    Param("EKF_GPS_HZ", 10.0, 1.0, 50.0, "GPS rate (Hz) assumed for the steady-state gains."),
    Param("EKF_BARO_HZ", 50.0, 1.0, 250.0, "Baro rate (Hz) assumed for the steady-state gains."),
    Param("EKF_AIR_V_STD", 2.0, 0.1, 50.0,
          "Dead reckoning: air-data velocity (air velocity plus the held wind) noise std as used (m/s)."),
    Param("EKF_GPS_GATE", 10.0, 1.0, 100.0,
          "GPS horizontal position innovation gate (standard deviations)."),
    Param("EKF_REF_T", 10.0, 0.0, 600.0,
          "Time (s) after the first fix during which ref_alt is refined (mean of GPS alt + z)."),
    Param("EKF_TIMEOUT", 1.0, 0.1, 10.0,
          "Sensor timeout (s): xy/z invalid without an accepted fix/baro sample this long; "
          "GPS rejected this long resets the horizontal state."),
)

_BUF_N = 256                    # predict steps kept: 1.02 s at 250 Hz
_RESYNC_US = 5e5
_AXES = (("x", "vx", "bx", "_cx", "_cvx"), ("y", "vy", "by", "_cy", "_cvy"),
         ("z", "vz", "bz", "_cz", "_cvz"))
_A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0]])


def steady_state_gain(t, q_acc, q_bias, h, r):
    """Steady-state Kalman gain K (n x m) and innovation covariance S (m x m)
    of model (1) with measurements h (m x n), noise covariance r, every t s.
    n = 3: the whole model; n = 2: its (v, b) part alone, for a velocity that
    is measured without a position (position is then unobservable)."""
    n = h.shape[1]
    a, qc = _A[3 - n:, 3 - n:], np.diag([0.0, q_acc, q_bias][3 - n:])
    m = np.zeros((2 * n, 2 * n))              # Van Loan: expm([[-A, Qc], [0, A^T]] t)
    m[:n, :n], m[:n, n:], m[n:, n:] = -a, qc, a.T
    e = scipy.linalg.expm(m * t)
    f = e[n:, n:].T
    q = f @ e[:n, n:]
    p = scipy.linalg.solve_discrete_are(f.T, h.T, q, r)
    s = h @ p @ h.T + r
    return p @ h.T @ np.linalg.inv(s), s


class PositionEstimator:
    """Per-axis (pos, vel, accel-bias) filter with constant Kalman gains.

    Outputs (attributes): ``x, y, z`` (m), ``vx, vy, vz`` (m/s), ``ax, ay, az``
    (bias-corrected NED acceleration, m/s^2), ``bx, by, bz`` (bias state),
    ``ref_lat, ref_lon, ref_alt`` (None before the first fix), the
    properties ``xy_valid``, ``z_valid``, and ``rejected``: samples refused
    (see Totality in the module docstring).
    """

    __slots__ = ("x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "bx", "by", "bz",
                 "ref_lat", "ref_lon", "ref_alt", "rejected",
                 "_cx", "_cy", "_cz", "_cvx", "_cvy", "_cvz",
                 "_kh", "_kvg", "_kb", "_ka", "_gate2", "_delay", "_delay_us", "_tout_us",
                 "_buf", "_n", "_t_us", "_dt_us", "_synced",
                 "_baro_ref", "_gps_ok_us", "_baro_ok_us", "_gps_bad_since",
                 "_ref_t_us", "_ref_until_us", "_ref_n", "_ref_sum")

    def __init__(self, p=None):
        self.rejected = 0
        self.configure(p if p is not None else {d.name: d.default for d in PARAMS})
        self.reset()

    def configure(self, p):
        q_acc, q_bias = p["EKF_ACC_NSD"] ** 2, p["EKF_ACCB_NSD"] ** 2
        kh, sh = steady_state_gain(1.0 / p["EKF_GPS_HZ"], q_acc, q_bias, np.eye(2, 3),
                                   np.diag([p["EKF_GPS_P_STD"] ** 2, p["EKF_GPS_V_STD"] ** 2]))
        n = max(1.0, round(p["EKF_BARO_HZ"] / p["EKF_GPS_HZ"]))
        kv, _ = steady_state_gain(1.0 / p["EKF_BARO_HZ"], q_acc, q_bias,
                                  np.array([[1.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0]]),
                                  np.diag([p["EKF_BARO_STD"] ** 2, n * p["EKF_GPS_ALT_STD"] ** 2,
                                           n * p["EKF_GPS_VD_STD"] ** 2]))
        self._kh = tuple(float(k) for k in kh.ravel())           # rows p, v, b; cols pos, vel
        self._kvg = tuple(float(k) for k in (n * kv[:, 1:]).ravel())
        self._kb = tuple(float(k) for k in kv[:, 0])
        ka, _ = steady_state_gain(1.0 / p["EKF_BARO_HZ"], q_acc, q_bias, np.array([[1.0, 0.0]]),
                                  np.array([[p["EKF_AIR_V_STD"] ** 2]]))
        self._ka = (0.0,) + tuple(float(k) for k in ka[:, 0])     # position is not corrected
        self._gate2 = p["EKF_GPS_GATE"] ** 2 * float(sh[0, 0])
        self._delay = p["EKF_GPS_DELAY"]
        self._delay_us = self._delay * 1e6
        self._tout_us = p["EKF_TIMEOUT"] * 1e6
        self._ref_t_us = p["EKF_REF_T"] * 1e6

    def reset(self):
        self.x = self.y = self.z = self.vx = self.vy = self.vz = 0.0
        self.ax = self.ay = self.az = self.bx = self.by = self.bz = 0.0
        self._cx = self._cy = self._cz = self._cvx = self._cvy = self._cvz = 0.0
        self.ref_lat = self.ref_lon = self.ref_alt = None
        self._buf = [(0.0,) * 6] * _BUF_N
        self._n = 0
        self._t_us, self._dt_us, self._synced = 0.0, 4000.0, False
        self._baro_ref = None
        self._gps_ok_us = self._baro_ok_us = self._gps_bad_since = -math.inf
        self._ref_until_us, self._ref_n, self._ref_sum = -math.inf, 0, 0.0

    @property
    def xy_valid(self):
        return self.ref_lat is not None and self._t_us - self._gps_ok_us < self._tout_us

    @property
    def z_valid(self):
        return self._t_us - max(self._gps_ok_us, self._baro_ok_us) < self._tout_us

    def predict(self, ax, ay, az, dt):
        """Propagate with the measured NED acceleration (R f + g, m/s^2) over dt (s)."""
        if not DT_MIN <= dt <= DT_MAX:
            dt = clamp_dt(dt)
        ax -= self.bx
        ay -= self.by
        az -= self.bz
        h = 0.5 * dt * dt
        vx, vy, vz = self.vx, self.vy, self.vz
        x = self.x + vx * dt + ax * h
        y = self.y + vy * dt + ay * h
        z = self.z + vz * dt + az * h
        vx += ax * dt
        vy += ay * dt
        vz += az * dt
        entry = (x - self._cx, y - self._cy, z - self._cz, vx - self._cvx, vy - self._cvy, vz - self._cvz)
        if not math.isfinite(entry[0] + entry[1] + entry[2] + entry[3] + entry[4] + entry[5]):
            self.rejected += 1
            return
        self.ax, self.ay, self.az = ax, ay, az
        self.x, self.y, self.z, self.vx, self.vy, self.vz = x, y, z, vx, vy, vz
        self._buf[self._n % _BUF_N] = entry
        self._n += 1
        self._dt_us = dt * 1e6
        self._t_us += self._dt_us

    def _clock(self, t_us):
        """The clock after a message stamped t_us: re-anchored to it when needed."""
        if not self._synced or t_us > self._t_us or self._t_us - t_us > _RESYNC_US:
            return float(t_us)
        return self._t_us

    def _set_clock(self, now):
        self._t_us, self._synced = now, True

    def _past(self, now, t_us):
        """Buffered (x, y, z, vx, vy, vz) nearest FCC time t_us (the clock at
        ``now``), with later corrections."""
        newest = max(0, min(self._n, _BUF_N) - 1)
        back = int(min(max((now - t_us) / self._dt_us + 0.5, 0.0), newest))
        s = self._buf[(self._n - 1 - back) % _BUF_N]
        return (s[0] + self._cx, s[1] + self._cy, s[2] + self._cz,
                s[3] + self._cvx, s[4] + self._cvy, s[5] + self._cvz)

    def _correct(self, corrections) -> bool:
        """Add each (axis, dp, dv, db) to that axis's state and to its running
        correction sums: all of them, or -- when a result would not be finite
        -- none (returns False)."""
        new = []
        for axis, dp, dv, db in corrections:
            names = _AXES[axis]
            p, v, b, cp, cv = (getattr(self, n) for n in names)
            new.append((names, (p + dp, v + dv, b + db, cp + dp, cv + dv)))
        if not math.isfinite(sum(sum(values) for _, values in new)):
            return False
        for names, values in new:
            for name, value in zip(names, values):
                setattr(self, name, value)
        return True

    def _delayed(self, axis, k, yp, yv):
        """The correction K*(yp, yv) at the fix's time, propagated over the delay."""
        d = self._delay
        dp = k[0] * yp + k[1] * yv
        dv = k[2] * yp + k[3] * yv
        db = k[4] * yp + k[5] * yv
        return axis, dp + d * dv - 0.5 * d * d * db, dv - d * db, db

    def _jump(self, axis, p, v):
        """The correction that sets an axis's position and velocity (reference set, GPS reset)."""
        name_p, name_v = _AXES[axis][:2]
        return axis, p - getattr(self, name_p), v - getattr(self, name_v), 0.0

    def _reject(self):
        self.rejected += 1
        return False

    def update_baro(self, t_us, alt_m):
        """Baro pressure altitude (m) at FCC time t_us."""
        ref = alt_m if self._baro_ref is None else self._baro_ref
        y = ref - alt_m - self.z
        kb = self._kb
        if not (math.isfinite(t_us + ref) and self._correct(((2, kb[0] * y, kb[1] * y, kb[2] * y),))):
            self._reject()
            return
        self._set_clock(self._clock(t_us))
        self._baro_ref = ref
        self._baro_ok_us = self._t_us

    def update_air_velocity(self, vn, ve):
        """Dead reckoning: the horizontal ground velocity air data imply (NED m/s), now."""
        ka, yx, yy = self._ka, vn - self.vx, ve - self.vy
        if not self._correct(((0, ka[0] * yx, ka[1] * yx, ka[2] * yx), (1, ka[0] * yy, ka[1] * yy, ka[2] * yy))):
            self._reject()

    def update_gps(self, t_us, lat, lon, alt, vn, ve, vd, fix_type):
        """GPS fix received at FCC time t_us (deg, deg, m AMSL, NED m/s).
        Returns True when the fix was used."""
        if fix_type < 3:
            return False
        if not math.isfinite(t_us + lat + lon + alt + vn + ve + vd):
            return self._reject()
        now = self._clock(t_us)
        if self.ref_lat is None:
            return self._set_reference(now, lat, lon, alt, vn, ve, vd)
        n, e, _ = self.local_from_global(lat, lon, alt)
        past = self._past(now, t_us - self._delay_us)
        yx, yy = n - past[0], e - past[1]
        if yx * yx + yy * yy > self._gate2:   # an overflowing innovation too: the reset after the timeout recovers
            return self._gate_out(now, n, e, vn, ve)
        return self._fuse(now, alt, past, yx, yy, vn, ve, vd)

    def _fuse(self, now, alt, past, yx, yy, vn, ve, vd):
        """Correct with a fix inside the gate (``past``: the state at its time); refine ref_alt."""
        ref_alt, ref_n, ref_sum = self.ref_alt, self._ref_n, self._ref_sum
        if now < self._ref_until_us:
            ref_n, ref_sum = ref_n + 1, ref_sum + alt + past[2]
            ref_alt = ref_sum / ref_n
        fix = (self._delayed(0, self._kh, yx, vn - past[3]), self._delayed(1, self._kh, yy, ve - past[4]),
               self._delayed(2, self._kvg, ref_alt - alt - past[2], vd - past[5]))
        if not (math.isfinite(ref_sum) and self._correct(fix)):
            return self._reject()
        self.ref_alt, self._ref_n, self._ref_sum = ref_alt, ref_n, ref_sum
        self._set_clock(now)
        self._gps_ok_us, self._gps_bad_since = now, -math.inf
        return True

    def _gate_out(self, now, n, e, vn, ve):
        """Gate a fix out; reset the horizontal state after EKF_TIMEOUT of rejections."""
        if self._gps_bad_since != -math.inf and now - self._gps_bad_since >= self._tout_us:
            d = self._delay
            if not self._correct((self._jump(0, n + vn * d, vn), self._jump(1, e + ve * d, ve))):
                return self._reject()
            self._set_clock(now)
            self._gps_ok_us, self._gps_bad_since = now, -math.inf
            return True
        if self._gps_bad_since == -math.inf:
            self._gps_bad_since = now
        self._set_clock(now)
        return False

    def _set_reference(self, now, lat, lon, alt, vn, ve, vd):
        """First good fix: it defines the local origin; the baro offset is re-taken."""
        d = self._delay
        baro_ref = None if self._baro_ref is None else self._baro_ref - (self.z - vd * d)
        if not ((baro_ref is None or math.isfinite(baro_ref))
                and self._correct((self._jump(0, vn * d, vn), self._jump(1, ve * d, ve), self._jump(2, vd * d, vd)))):
            return self._reject()
        self.ref_lat, self.ref_lon, self.ref_alt = lat, lon, alt
        self._ref_until_us, self._ref_n, self._ref_sum = now + self._ref_t_us, 1, alt
        self._baro_ref = baro_ref
        self._set_clock(now)
        self._gps_ok_us = now
        return True

    def local_from_global(self, lat, lon, alt):
        return geodetic_to_ned((self.ref_lat, self.ref_lon, self.ref_alt), lat, lon, alt)

    def global_from_local(self, x, y, z):
        return ned_to_geodetic((self.ref_lat, self.ref_lon, self.ref_alt), x, y, z)
