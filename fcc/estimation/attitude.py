"""Attitude estimation: nonlinear complementary filter on the quaternion.

Mahony, Hamel & Pflimlin, "Nonlinear complementary filters on the special
orthogonal group", IEEE TAC 53(5), 2008 (the "explicit complementary filter"
with bias estimation), in the form PX4's ``attitude_estimator_q`` uses. With
q rotating FRD body vectors into NED and R(q) its rotation matrix:

    e     = Kp * (d_meas x d_est)  +  K_mag * (-psi_err) * d_est      (1)
    b_dot = -Ki * e                                                   (2)
    w     = gyro - b + e                                              (3)
    q_dot = 1/2 * q (x) (0, w)                                        (4)

- d_est = R^T (0, 0, 1): where the estimate puts "down" in the body frame
  (the third row of R).
- d_meas = normalise(R^T a_ned - f): the measured gravity direction. The
  accelerometer measures f = R^T (a - g_ned), so R^T a - f = R^T g_ned:
  subtracting an external NED acceleration estimate ``accel_ned`` removes the
  manoeuvre acceleration from the gravity reference. Recommended: the
  position estimator's bias-corrected acceleration of the previous tick
  (``PositionEstimator.ax/ay/az``). Since that is R f + g - b_hat, the
  reference becomes R^T (g - b_hat): the manoeuvre cancels exactly and tilt
  is corrected from the GPS-observed acceleration error b_hat (a
  GPS-velocity-aided AHRS). That loop is stable while Kp stays well below
  the bias-tracking bandwidth of the position filter: tested stable to
  Kp = 1 with EKF_ACCB_NSD = 0.1 (unstable at Kp = 2, or at Kp = 1 with
  EKF_ACCB_NSD = 0.01); the defaults keep a factor 4. With accel_ned = 0
  the estimate leans towards the apparent gravity during manoeuvres
  (~10 deg for 3 m/s^2 sustained). The correction is skipped when
  |R^T a - f| is outside [0.5 g, 1.5 g] (free fall, impacts).
- psi_err = atan2(m_E, m_N) - EKF_MAG_DECL with m_NED = R m: the heading of
  the measured field in the estimated NED frame minus the declination, i.e.
  estimated minus true yaw (heading is relative to *true* north). The
  correction is applied about d_est, the world vertical seen in the body, so
  it changes yaw only, never tilt. ``update_mag`` stores psi_err; each
  ``update_imu`` applies the latest one for up to 0.2 s (a zero-order hold,
  so the heading gain does not depend on the magnetometer rate).

Linearised, tilt obeys s^2 + Kp s + Kp Ki and heading s^2 + K_mag s + K_mag Ki
(Ki is relative to the correction gains, as in PX4): Ki = Kp/4 is critically
damped. (4) is integrated with one Euler step and renormalised. Until
``converged`` the correction gains are x2 and (2) is off (fast, clean
initial alignment, no bias wind-up); afterwards (2) runs only while the tilt
correction angle is below 0.2 rad and the heading error below 0.3 rad.

Initialisation: from the first accelerometer and magnetometer samples,
roll = atan2(-f_y, -f_z), pitch = atan2(f_x, sqrt(f_y^2 + f_z^2)), and yaw
from the tilt-compensated field m_ll = Ry(pitch) Rx(roll) m (the lon/lat
frame): yaw = EKF_MAG_DECL - atan2(m_ll,y, m_ll,x). ``converged`` latches
once the tilt correction angle has stayed below 0.05 rad and the heading
error below 0.1 rad for EKF_ATT_CONV_T seconds.

Totality (fcc/finite.py): dt is clamped into [DT_MIN, DT_MAX]. A sample is
rejected -- state unchanged, ``rejected`` one up -- when it is NaN or inf,
or so large its square overflows (beyond ~1e153): before initialisation
(so it never becomes the initial attitude), for the magnetometer by the
square of its horizontal part in the estimated frame, for the IMU by the
gravity reference |R^T a - f|^2 (accelerometer and external acceleration)
plus the norm^2 of the integrated quaternion (gyro), checked once before
the bias, rates and quaternion are committed. Otherwise the quaternion is
finite and of unit norm, roll and yaw in [-pi, pi], pitch in [-pi/2, pi/2].
"""
from __future__ import annotations

import math

from fcc.finite import DT_MAX, DT_MIN, clamp_dt
from fcc.model import G
from vocab.params import Param

PARAMS = (
    Param("EKF_ATT_KP", 0.5, 0.0, 20.0,
          "Tilt correction gain Kp (rad/s per rad of tilt error): the accelerometer "
          "complementary-filter crossover."),
    Param("EKF_ATT_KI", 0.125, 0.0, 5.0,
          "Gyro bias gain Ki (1/s), relative to the correction gains: b_dot = -Ki*e. "
          "Ki = Kp/4 is critically damped."),
    Param("EKF_ATT_MAG_K", 0.5, 0.0, 20.0,
          "Heading correction gain (rad/s per rad of heading error), magnetometer."),
    Param("EKF_MAG_DECL", 3.2, -180.0, 180.0,
          "Magnetic declination (deg, east positive): heading is estimated relative to true "
          "north. Default: the simulator's field at home, (0.2131, 0.0119, 0.4299) G NED "
          "(WMM, Zurich): atan2(0.0119, 0.2131) = 3.2 deg."),
    Param("EKF_ATT_CONV_T", 1.0, 0.0, 60.0,
          "Time (s) the corrections must stay small (tilt < 0.05 rad, heading < 0.1 rad) "
          "before the attitude counts as converged."),
)

_ZERO = (0.0, 0.0, 0.0)
_N2_MIN = (0.5 * G) ** 2          # gravity-reference magnitude window, (m/s^2)^2
_N2_MAX = (1.5 * G) ** 2
_MAG_HOLD_S = 0.2                 # a heading error is applied this long after its sample
_CONV_TILT2 = math.sin(0.05) ** 2  # convergence thresholds
_CONV_HEAD = 0.1
_BIAS_TILT2 = math.sin(0.2) ** 2   # the bias integrates only below these errors
_BIAS_HEAD = 0.3
_BOOST = 2.0                       # correction gain factor until converged


def _rotation(w, x, y, z):
    """Rows of R(q) (body -> NED) as a flat 9-tuple r00..r22."""
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))


def quat_from_euler(roll, pitch, yaw):
    """ZYX Euler angles (rad) -> quaternion (w, x, y, z), body -> NED."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


class AttitudeEstimator:
    """Mahony complementary filter with gyro bias and yaw-only magnetometer correction.

    Call ``update_imu`` every IMU sample and ``update_mag`` on each
    magnetometer sample. Outputs (attributes, valid once ``initialised``):
    quaternion ``qw, qx, qy, qz``; ``roll, pitch, yaw`` (rad, ZYX); bias-corrected
    rates ``p, q, r`` (rad/s); gyro bias ``bx, by, bz`` (rad/s); ``converged``;
    ``rejected``: samples refused (see Totality in the module docstring).
    """

    __slots__ = ("kp", "ki", "mag_k", "decl", "conv_t",
                 "qw", "qx", "qy", "qz", "roll", "pitch", "yaw", "p", "q", "r",
                 "bx", "by", "bz", "initialised", "converged", "rejected",
                 "_kp", "_km", "_acc0", "_mag0", "_mag_err", "_mag_hold", "_conv_timer")

    def __init__(self, p=None):
        self.converged = False
        self.rejected = 0
        self.configure(p if p is not None else {d.name: d.default for d in PARAMS})
        self.reset()

    def configure(self, p):
        self.kp = p["EKF_ATT_KP"]
        self.ki = p["EKF_ATT_KI"]
        self.mag_k = p["EKF_ATT_MAG_K"]
        self.decl = math.radians(p["EKF_MAG_DECL"])
        self.conv_t = p["EKF_ATT_CONV_T"]
        self._set_converged(self.converged)

    def reset(self):
        self.qw, self.qx, self.qy, self.qz = 1.0, 0.0, 0.0, 0.0
        self.roll = self.pitch = self.yaw = 0.0
        self.p = self.q = self.r = 0.0
        self.bx = self.by = self.bz = 0.0
        self.initialised = False
        self._set_converged(False)
        self._acc0 = self._mag0 = None
        self._mag_err = 0.0
        self._mag_hold = 0.0
        self._conv_timer = 0.0

    def set_attitude(self, roll, pitch, yaw):
        """Start from the given Euler angles (rad); restarts the convergence timer."""
        self.qw, self.qx, self.qy, self.qz = quat_from_euler(roll, pitch, yaw)
        self.roll, self.pitch, self.yaw = roll, pitch, yaw
        self.initialised, self._conv_timer = True, 0.0
        self._set_converged(False)

    def _first_sample(self, slot, x, y, z, rest=0.0):
        """Keep a sample for the initial attitude (unless it, or ``rest``, the
        square of the rest of its message, is rejected) and try to start."""
        if math.isfinite(x * x + y * y + z * z + rest):
            setattr(self, slot, (x, y, z))
            self._try_init()
        else:
            self.rejected += 1

    def _try_init(self):
        """Level from the stored accelerometer sample, heading from the magnetometer."""
        if self._acc0 is None or self._mag0 is None:
            return
        fx, fy, fz = self._acc0
        mx, my, mz = self._mag0
        roll = math.atan2(-fy, -fz)
        pitch = math.atan2(fx, math.sqrt(fy * fy + fz * fz))
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        m_lat = cr * my - sr * mz
        m_lon = cp * mx + sp * (sr * my + cr * mz)
        yaw = math.remainder(self.decl - math.atan2(m_lat, m_lon), math.tau)
        self.set_attitude(roll, pitch, yaw)

    def update_mag(self, mx, my, mz):
        """Magnetometer sample (any unit, FRD body): store the heading error psi_err."""
        if not self.initialised:
            self._first_sample("_mag0", mx, my, mz)
            return
        r00, r01, r02, r10, r11, r12 = _rotation(self.qw, self.qx, self.qy, self.qz)[:6]
        m_n = r00 * mx + r01 * my + r02 * mz
        m_e = r10 * mx + r11 * my + r12 * mz
        h2 = m_n * m_n + m_e * m_e
        if not math.isfinite(h2):
            self.rejected += 1
        elif h2 > 1e-12:
            self._mag_err = math.remainder(math.atan2(m_e, m_n) - self.decl, math.tau)
            self._mag_hold = _MAG_HOLD_S

    def update_imu(self, gx, gy, gz, ax, ay, az, dt, accel_ned=_ZERO):
        """One IMU sample: gyro (rad/s), specific force (m/s^2), FRD; dt (s);
        accel_ned: external NED acceleration estimate (m/s^2) removed from the
        gravity reference."""
        if not self.initialised:
            an, ae, ad = accel_ned
            self._first_sample("_acc0", ax, ay, az, gx * gx + gy * gy + gz * gz + an * an + ae * ae + ad * ad)
            return
        if not DT_MIN <= dt <= DT_MAX:
            dt = clamp_dt(dt)
        w, x, y, z = self.qw, self.qx, self.qy, self.qz
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(w, x, y, z)
        an, ae, ad = accel_ned
        # measured gravity in body axes: R^T a_ned - f
        mx = an * r00 + ae * r10 + ad * r20 - ax
        my = an * r01 + ae * r11 + ad * r21 - ay
        mz = an * r02 + ae * r12 + ad * r22 - az
        n2 = mx * mx + my * my + mz * mz
        if _N2_MIN < n2 < _N2_MAX:
            k = 1.0 / math.sqrt(n2)
            cx = k * (my * r22 - mz * r21)      # d_meas x d_est
            cy = k * (mz * r20 - mx * r22)
            cz = k * (mx * r21 - my * r20)
        else:
            cx = cy = cz = 0.0
        kp = self._kp
        ex, ey, ez = kp * cx, kp * cy, kp * cz
        heading = self._mag_hold > 0.0
        if heading:
            km = -self._km * self._mag_err
            ex += km * r20
            ey += km * r21
            ez += km * r22
        tilt2 = cx * cx + cy * cy + cz * cz
        bx, by, bz = self.bx, self.by, self.bz
        if self.converged and tilt2 < _BIAS_TILT2 and abs(self._mag_err) < _BIAS_HEAD:
            kb = self.ki * dt
            bx -= kb * ex
            by -= kb * ey
            bz -= kb * ez
        p, q, r = gx - bx, gy - by, gz - bz
        h = 0.5 * dt
        wx, wy, wz = (p + ex) * h, (q + ey) * h, (r + ez) * h
        w, x, y, z = (w - x * wx - y * wy - z * wz, x + w * wx + y * wz - z * wy,
                      y + w * wy - x * wz + z * wx, z + w * wz + x * wy - y * wx)
        q2 = w * w + x * x + y * y + z * z
        if not math.isfinite(n2 + q2):
            self.rejected += 1
            return
        if heading:
            self._mag_hold -= dt
        self.bx, self.by, self.bz = bx, by, bz
        self.p, self.q, self.r = p, q, r
        self._set_quaternion(w, x, y, z, 1.0 / math.sqrt(q2))
        if not self.converged:
            self._check_converged(tilt2, dt)

    def _set_quaternion(self, w, x, y, z, k):
        """The quaternion k (w, x, y, z) and its Euler angles."""
        w, x, y, z = w * k, x * k, y * k, z * k
        self.qw, self.qx, self.qy, self.qz = w, x, y, z
        self.roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        self.pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - x * z))))
        self.yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    def _set_converged(self, converged):
        """Converged: nominal gains; before: gains x2 and no bias integration."""
        boost = 1.0 if converged else _BOOST
        self.converged, self._kp, self._km = converged, self.kp * boost, self.mag_k * boost

    def _check_converged(self, tilt2, dt):
        if tilt2 < _CONV_TILT2 and abs(self._mag_err) < _CONV_HEAD:
            self._conv_timer += dt
            if self._conv_timer >= self.conv_t:
                self._set_converged(True)
        else:
            self._conv_timer = 0.0

    def body_to_ned(self, x, y, z):
        """Rotate a body (FRD) vector into NED with the current estimate."""
        r = _rotation(self.qw, self.qx, self.qy, self.qz)
        return (r[0] * x + r[1] * y + r[2] * z,
                r[3] * x + r[4] * y + r[5] * z,
                r[6] * x + r[7] * y + r[8] * z)
