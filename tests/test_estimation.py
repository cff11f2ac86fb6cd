"""State estimation from synthetic sensor data: attitude, position, acceleration observer.

Sensor models follow the simulator's: IMU 250 Hz (accel 1.86e-3 m/s^2/sqrt(Hz),
gyro 1.8665e-4 rad/s/sqrt(Hz), constant biases), magnetometer 100 Hz, baro
50 Hz, GPS 10 Hz delayed 0.1 s. Every run is seeded.
"""
from __future__ import annotations

import math
import random
import time

import numpy as np
import pytest

from fcc.estimation import position as pos_mod
from fcc.estimation.accel_observer import PARAMS as OBS_PARAMS, AccelObserver, measured_accel
from fcc.estimation.attitude import AttitudeEstimator, quat_from_euler
from fcc.estimation.position import PositionEstimator
from fcc.model import G, PARAMS as MODEL_PARAMS, thrust_accel
from vocab.params import collect
from vocab.geodesy import geodetic_to_ned, ned_to_geodetic

DT = 0.004
ACC_SD = 1.86e-3 / math.sqrt(DT)
GYR_SD = 1.8665e-4 / math.sqrt(DT)
MAG_SD = 0.005
FIELD = (0.2131, 0.0119, 0.4299)                  # sim_bridge.sensors.MAG_FIELD_NED (decl 3.2 deg)
REF = (47.397742, 8.545594, 488.0)
ZERO = (0.0, 0.0, 0.0)


def defaults(*groups, **over):
    values = {p.name: p.default for p in collect(groups).values()}
    values.update(over)
    return values


# --- rotation helpers (test-side truth) -------------------------------------------

def qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def qexp(w, dt):
    """Quaternion of a rotation by body rate w over dt."""
    n = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
    if n < 1e-12:
        return (1.0, 0.0, 0.0, 0.0)
    s = math.sin(0.5 * n * dt) / n
    return (math.cos(0.5 * n * dt), w[0] * s, w[1] * s, w[2] * s)


def rot(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def errors_deg(q_true, est):
    """(tilt error, heading error) in degrees between truth and the estimate."""
    r_t, r_e = rot(q_true), rot((est.qw, est.qx, est.qy, est.qz))
    tilt = math.acos(min(1.0, float(r_t[2] @ r_e[2])))
    head = math.remainder(math.atan2(r_t[1, 0], r_t[0, 0]) - est.yaw, math.tau)
    return math.degrees(tilt), math.degrees(abs(head))


def noisy(rng, v, sd, bias=ZERO):
    return [v[i] + bias[i] + rng.gauss(0.0, sd) for i in range(3)]


def fly_attitude(est, seconds, q, omega, accel=lambda t: ZERO, gyro_bias=ZERO, compensate=False,
                 field=FIELD, seed=0):
    """Feed est with IMU/mag samples of a rotation profile; returns (final q, [(t, tilt, head)])."""
    rng = random.Random(seed)
    out = []
    for k in range(int(round(seconds / DT))):
        t = (k + 1) * DT
        w = omega(t)
        q = qmul(q, qexp(w, DT))
        a = accel(t)
        r = rot(q)
        if k % 10 == 0:
            est.update_mag(*noisy(rng, r.T @ field, MAG_SD))
        f = r.T @ (a[0], a[1], a[2] - G)
        est.update_imu(*noisy(rng, w, GYR_SD, gyro_bias), *noisy(rng, f, ACC_SD), DT,
                       tuple(a) if compensate else ZERO)
        out.append((t, *errors_deg(q, est)))
    return q, out


def still(t):
    return ZERO


def wobble(t):
    return (0.4 * math.sin(0.9 * t), 0.3 * math.sin(0.7 * t + 1.0), 0.5 * math.cos(0.4 * t))


# --- attitude ---------------------------------------------------------------------

def test_attitude_initialises_from_first_accel_and_mag():
    est = AttitudeEstimator()
    q0 = quat_from_euler(0.2, -0.1, 2.0)
    fly_attitude(est, DT, q0, still)
    assert est.initialised and not est.converged
    assert est.roll == pytest.approx(0.2, abs=0.01)
    assert est.pitch == pytest.approx(-0.1, abs=0.01)
    assert est.yaw == pytest.approx(2.0, abs=math.radians(5.0))   # one mag sample: sd 1.4 deg


def test_attitude_converges_from_wrong_initial_attitude():
    est = AttitudeEstimator()
    q0 = quat_from_euler(0.1, 0.05, -1.0)
    q, _ = fly_attitude(est, 0.1, q0, still)
    est.set_attitude(0.1 + 0.5, 0.05 - 0.4, -1.0 + 1.5)          # 30 deg tilt, 85 deg heading off
    assert not est.converged
    _, errs = fly_attitude(est, 30.0, q, wobble, seed=1)
    late = [e for e in errs if e[0] > 20.0]
    assert max(e[1] for e in late) < 1.0
    assert max(e[2] for e in late) < 2.0
    assert est.converged


def test_attitude_tracks_rotation_and_estimates_gyro_bias():
    est = AttitudeEstimator()
    bias = (0.01, -0.02, 0.015)
    _, errs = fly_attitude(est, 60.0, quat_from_euler(0.1, -0.05, 1.0), wobble, gyro_bias=bias, seed=2)
    late = [e for e in errs if e[0] > 30.0]
    assert max(e[1] for e in late) < 1.0
    assert max(e[2] for e in late) < 2.0
    assert (est.bx, est.by, est.bz) == pytest.approx(bias, abs=2e-3)
    assert est.converged


def test_magnetometer_corrects_heading_only():
    """A field rotated 30 deg about the vertical moves the yaw estimate, never the tilt."""
    est = AttitudeEstimator()
    q0 = quat_from_euler(0.3, -0.2, 0.5)
    q, _ = fly_attitude(est, 1.0, q0, still)
    c, s = math.cos(0.5236), math.sin(0.5236)
    turned = (c * FIELD[0] - s * FIELD[1], s * FIELD[0] + c * FIELD[1], FIELD[2])
    _, errs = fly_attitude(est, 20.0, q, still, field=turned, seed=3)
    assert max(e[1] for e in errs) < 0.2
    assert errs[-1][2] == pytest.approx(30.0, abs=1.0)


def test_accel_compensation_removes_manoeuvre_from_gravity_reference():
    """3 m/s^2 sustained north acceleration at constant attitude: with the
    external NED acceleration the tilt stays put; without it, it leans."""
    accel = (lambda t: (3.0, 0.0, 0.0))
    q0 = quat_from_euler(0.0, -math.atan2(3.0, G), 0.0)
    lean = []
    for compensate in (True, False):
        est = AttitudeEstimator()
        est.set_attitude(0.0, -math.atan2(3.0, G), 0.0)    # aligned before the manoeuvre
        _, errs = fly_attitude(est, 5.0, q0, still, accel=accel, compensate=compensate, seed=4)
        lean.append(max(e[1] for e in errs))
    assert lean[0] < 0.2 < 5.0 < lean[1]


# --- position -------------------------------------------------------------------------

def trajectory(t):
    """Hover 30 s, accelerate (1, -0.5, -0.2) m/s^2 for 5 s, then constant velocity."""
    acc = (1.0, -0.5, -0.2)
    s = min(max(t - 30.0, 0.0), 5.0)
    c = max(t - 35.0, 0.0)
    a = acc if 30.0 < t <= 35.0 else ZERO
    return ([0.5 * ai * s * s + ai * s * c for ai in acc], [ai * s for ai in acc], a)


def fly_position(est, seconds, traj, gps_sd=0.05, baro_sd=0.1, delay=0.1, accel_bias=(0.02, -0.03, 0.05),
                 glitch=None, seed=0):
    """Feed est with accel/baro/GPS of traj (in the REF frame); returns [(t, error xyz in est's frame)]."""
    rng = random.Random(seed)
    out = []
    for k in range(1, int(round(seconds / DT)) + 1):
        t = k * DT
        p, _, a = traj(t)
        est.predict(*noisy(rng, a, 0.03, accel_bias), DT)
        t_us = round(t * 1e6)
        if k % 5 == 0:
            est.update_baro(t_us, REF[2] + 3.0 - p[2] + rng.gauss(0.0, baro_sd))
        if k % 25 == 0:
            pd, vd, _ = traj(t - delay)
            n, e, d = noisy(rng, pd, gps_sd)
            if glitch and glitch[0] <= t < glitch[1]:
                n += glitch[2]
            lat, lon, alt = ned_to_geodetic(REF, n, e, pd[2] + rng.gauss(0.0, 0.15))
            est.update_gps(t_us, lat, lon, alt, *noisy(rng, vd, 0.05), 3)
        if est.ref_lat is not None:
            truth = est.local_from_global(*ned_to_geodetic(REF, *p))
            out.append((t, est.x - truth[0], est.y - truth[1], est.z - truth[2]))
    return out


def stats(errs, t0, t1):
    e = np.array([x[1:] for x in errs if t0 < x[0] <= t1])
    return e.mean(axis=0), np.sqrt((e ** 2).mean(axis=0))


def test_position_holds_hover_estimate():
    est = PositionEstimator()
    errs = fly_position(est, 30.0, trajectory, seed=5)
    _, rms = stats(errs, 15.0, 30.0)
    assert math.hypot(rms[0], rms[1]) < 0.035        # GPS white noise alone: 0.07 m
    assert rms[2] < 0.05                              # baro 0.1 m
    assert est.xy_valid and est.z_valid
    assert (est.bx, est.by, est.bz) == pytest.approx((0.02, -0.03, 0.05), abs=0.05)   # fast, noisy bias


def test_position_follows_accelerating_trajectory_without_delay_lag():
    est = PositionEstimator()
    errs = fly_position(est, 45.0, trajectory, seed=6)
    _, rms_acc = stats(errs, 30.0, 35.0)
    mean_cv, rms_cv = stats(errs, 37.0, 45.0)
    assert max(rms_acc) < 0.06
    assert max(rms_cv) < 0.05
    assert max(abs(mean_cv)) < 0.03                    # at 5.6 m/s the 0.1 s delay is 0.56 m


def test_gps_delay_compensation_removes_lag_bias():
    lag = []
    for delay_param in (0.1, 0.0):
        est = PositionEstimator(defaults(pos_mod.PARAMS, EKF_GPS_DELAY=delay_param))
        mean, _ = stats(fly_position(est, 45.0, trajectory, seed=7), 37.0, 45.0)
        lag.append(math.hypot(mean[0], mean[1]))
    assert lag[0] < 0.03 and lag[1] > 0.3


def test_reference_point_and_conversions_round_trip():
    for lat, lon, alt in ((REF[0] + 1e-3, REF[1] - 2e-3, 512.3), (-33.9, 151.2, 3.0)):
        x, y, z = geodetic_to_ned(REF, lat, lon, alt)
        assert ned_to_geodetic(REF, x, y, z) == pytest.approx((lat, lon, alt), abs=1e-9)
    x, y, z = geodetic_to_ned(REF, REF[0] + 1e-5, REF[1] + 1e-5, REF[2] - 2.0)
    assert (x, y, z) == pytest.approx((1.11319, 1.11319 * math.cos(math.radians(REF[0])), 2.0), rel=1e-4)
    assert geodetic_to_ned((0.0, 179.9999, 0.0), 0.0, -179.9999, 0.0)[1] == pytest.approx(22.26, abs=0.01)

    est = PositionEstimator()
    est.predict(0.0, 0.0, 0.0, DT)
    est.update_baro(4000, 400.0)
    assert est.z_valid and not est.xy_valid
    assert not est.update_gps(4000, 10.0, 20.0, 500.0, 0.0, 0.0, 0.0, 2)     # 2D fix: ignored
    assert est.update_gps(4000, 10.0, 20.0, 500.0, 0.0, 0.0, 0.0, 3)
    assert (est.ref_lat, est.ref_lon, est.ref_alt) == (10.0, 20.0, 500.0)
    assert est.xy_valid and (est.x, est.y, est.z) == (0.0, 0.0, 0.0)
    assert est.global_from_local(*est.local_from_global(10.001, 20.002, 480.0)) == pytest.approx(
        (10.001, 20.002, 480.0))
    for k in range(300):                                # 1.2 s without sensors
        est.predict(0.0, 0.0, 0.0, DT)
    assert not est.xy_valid and not est.z_valid


def test_dead_reckoning_on_air_velocity_bounds_the_velocity_and_learns_the_acceleration_error():
    """No GPS, a 0.2 m/s^2 error on the NED acceleration (a tilt error of ~1.2 deg), air data saying
    90 m/s north at 50 Hz: the velocity stays on the air data and the bias state takes the error;
    on the acceleration alone it would be 12 m/s off after 60 s. A NaN velocity is refused."""
    est = PositionEstimator()
    est.vx = 90.0
    for k in range(250 * 60):
        est.predict(0.2, -0.2, 0.0, DT)
        if k % 5 == 0:
            est.update_air_velocity(90.0, 0.0)
    assert (est.vx, est.vy) == pytest.approx((90.0, 0.0), abs=0.1)
    assert (est.bx, est.by) == pytest.approx((0.2, -0.2), abs=0.02)
    assert est.x == pytest.approx(90.0 * 60.0, abs=30.0)
    state = (est.x, est.vx, est.bx, est.rejected)
    est.update_air_velocity(math.nan, 0.0)
    assert (est.x, est.vx, est.bx, est.rejected) == state[:3] + (state[3] + 1,)


def test_gps_glitch_is_gated_then_reset_after_timeout():
    est = PositionEstimator()
    errs = fly_position(est, 25.0, lambda t: (ZERO, ZERO, ZERO), glitch=(15.0, 25.0, 20.0), seed=8)
    during = [abs(e[1]) for e in errs if 15.0 < e[0] < 15.9]
    assert max(during) < 0.1                            # 20 m jump rejected
    assert errs[-1][1] == pytest.approx(20.0, abs=0.3)  # followed the GPS after EKF_TIMEOUT


def test_vertical_gains_match_periodic_riccati():
    """The rate-spreading approximation against the exact periodic Riccati recursion."""
    p = defaults(pos_mod.PARAMS)
    est = PositionEstimator(p)
    qa, qb, n = p["EKF_ACC_NSD"] ** 2, p["EKF_ACCB_NSD"] ** 2, 5
    f, q = (np.array(m) for m in _discrete_model(1.0 / p["EKF_BARO_HZ"], qa, qb))
    hb, hg = np.array([[1.0, 0, 0]]), np.array([[1.0, 0, 0], [0, 1.0, 0]])
    rb = np.array([[p["EKF_BARO_STD"] ** 2]])
    rg = np.diag([p["EKF_GPS_ALT_STD"] ** 2, p["EKF_GPS_VD_STD"] ** 2])
    cov, kbs = np.eye(3), []
    for _ in range(400):
        kbs = []
        for _ in range(n):
            cov = f @ cov @ f.T + q
            k = cov @ hb.T @ np.linalg.inv(hb @ cov @ hb.T + rb)
            cov = (np.eye(3) - k @ hb) @ cov
            kbs.append(k.ravel())
        kg = cov @ hg.T @ np.linalg.inv(hg @ cov @ hg.T + rg)
        cov = (np.eye(3) - kg @ hg) @ cov
    assert np.array(est._kb) == pytest.approx(np.mean(kbs, axis=0), rel=0.1)
    assert np.array(est._kvg)[[1, 3, 5]] == pytest.approx(kg[:, 1], rel=0.1)


def _discrete_model(t, qa, qb):
    """F and Q of the position model over t, by brute-force fine integration."""
    f = np.array([[1.0, t, -0.5 * t * t], [0, 1.0, -t], [0, 0, 1.0]])
    steps = 200
    h = t / steps
    q = np.zeros((3, 3))
    for i in range(steps):
        s = (i + 0.5) * h
        phi = np.array([[1.0, s, -0.5 * s * s], [0, 1.0, -s], [0, 0, 1.0]])
        q += phi @ np.diag([0.0, qa, qb]) @ phi.T * h
    return f, q


# --- attitude + position together --------------------------------------------------

def test_coupled_attitude_position_through_manoeuvres():
    """Attitude with accel_ned from the position estimator (previous tick) while
    flying a 5 m figure-eight (up to 3 m/s^2): tilt stays within ~1 deg."""
    rng = random.Random(9)
    att, est = AttitudeEstimator(), PositionEstimator()
    w = 2 * math.pi / 12

    def truth(t):
        p = (5 * math.sin(w * t), 2.5 * math.sin(2 * w * t), 0.0)
        a = (-5 * w * w * math.sin(w * t), -10 * w * w * math.sin(2 * w * t), 0.0)
        lon, lat = math.cos(0.3 * t) * a[0] + math.sin(0.3 * t) * a[1], \
            -math.sin(0.3 * t) * a[0] + math.cos(0.3 * t) * a[1]
        thrust = math.sqrt(a[0] ** 2 + a[1] ** 2 + G * G)
        return p, a, quat_from_euler(math.asin(lat / thrust), math.atan2(-lon, G), 0.3 * t)

    q_prev = truth(0.0)[2]
    tilts = []
    for k in range(1, int(30.0 / DT) + 1):
        t = k * DT
        p, a, q = truth(t)
        dq = qmul((q_prev[0], -q_prev[1], -q_prev[2], -q_prev[3]), q)
        omega = [2.0 * c / DT for c in dq[1:]]
        q_prev = q
        r = rot(q)
        f = noisy(rng, r.T @ (a[0], a[1], a[2] - G), ACC_SD, (0.03, -0.02, 0.02))
        if k % 10 == 1:
            att.update_mag(*noisy(rng, r.T @ FIELD, MAG_SD))
        att.update_imu(*noisy(rng, omega, GYR_SD, (0.005, -0.005, 0.002)), *f, DT, (est.ax, est.ay, est.az))
        an, ae, ad = att.body_to_ned(*f)
        est.predict(an, ae, ad + G, DT)
        if k % 5 == 0:
            est.update_baro(round(t * 1e6), 500.0 + rng.gauss(0, 0.1))
        if k % 25 == 0:
            pd = truth(t - 0.1)[0]
            v = (5 * w * math.cos(w * (t - 0.1)), 5 * w * math.cos(2 * w * (t - 0.1)), 0.0)
            lat, lon, alt = ned_to_geodetic(REF, *noisy(rng, pd, 0.05))
            est.update_gps(round(t * 1e6), lat, lon, alt, *noisy(rng, v, 0.05), 3)
        if t > 15.0:
            tilts.append(errors_deg(q, att)[0])
    assert math.sqrt(np.mean(np.square(tilts))) < 1.0
    assert max(tilts) < 2.0


# --- acceleration observer --------------------------------------------------------

def flight_inputs(t):
    """Throttle, roll, pitch profile (smooth, up to ~15 deg)."""
    return (0.52 + 0.08 * math.sin(1.3 * t), 0.25 * math.sin(0.7 * t + 0.3), 0.2 * math.sin(0.9 * t))


def model_truth(seconds, p, sub=8):
    """True lon/lat/down acceleration of the model (Eq. 2-4, no wind, no yaw),
    integrated with fine sub-steps; yields (t, u_thr, roll, pitch, a_true)."""
    c = (p["MDL_C_LON"], p["MDL_C_LAT"], p["MDL_C_DOWN"])
    v = [0.0, 0.0, 0.0]
    h = DT / sub
    t = 0.0
    for _ in range(int(round(seconds / DT))):
        for _ in range(sub):
            u, r, pt = flight_inputs(t + 0.5 * h)
            thr = thrust_accel(p["MDL_C_THR"], u, r, pt)
            v = [v[i] + h * (thr[i] + (G if i == 2 else 0.0) - c[i] * v[i]) for i in range(3)]
            t += h
        u, r, pt = flight_inputs(t)
        thr = thrust_accel(p["MDL_C_THR"], u, r, pt)
        yield t, u, r, pt, [thr[i] + (G if i == 2 else 0.0) - c[i] * v[i] for i in range(3)]


def test_observer_is_unbiased_and_reduces_noise():
    p = defaults(OBS_PARAMS, MODEL_PARAMS)
    obs = AccelObserver(p)
    rng = random.Random(10)
    sd = 0.3                                             # vibration-level accelerometer noise
    err, meas_err = [], []
    for t, u, r, pt, a in model_truth(60.0, p):
        m = noisy(rng, a, sd)
        est = obs.update(*m, u, r, pt, DT)
        if t > 1.0:
            err.append([a[i] - est[i] for i in range(3)])
            meas_err.append([a[i] - m[i] for i in range(3)])
    err, meas_err = np.array(err), np.array(meas_err)
    std = err.std(axis=0)
    assert np.all(np.abs(err.mean(axis=0)) < 0.01)       # noise sd 0.3: unbiased
    assert np.all(std < meas_err.std(axis=0) / 3.0)


def test_observer_error_decays_as_exp_minus_c_plus_l():
    p = defaults(OBS_PARAMS, MODEL_PARAMS)
    obs = AccelObserver(p)
    e0 = 1.0
    rates = (p["MDL_C_LON"] + p["OBS_L_H"], p["MDL_C_LAT"] + p["OBS_L_H"], p["MDL_C_DOWN"] + p["OBS_L_V"])
    for k, (t, u, r, pt, a) in enumerate(model_truth(0.5, p)):
        if k == 0:
            obs.update(*a, u, r, pt, DT)
            obs.lon, obs.lat, obs.down = a[0] + e0, a[1] + e0, a[2] + e0
            t0 = t
            continue
        est = obs.update(*a, u, r, pt, DT)
        for i in range(3):
            assert a[i] - est[i] == pytest.approx(-e0 * math.exp(-rates[i] * (t - t0)), abs=0.002)


def test_observer_thrust_feed_forward_moves_estimate_at_once():
    obs = AccelObserver()
    obs.update(0.0, 0.0, 0.0, 0.52, 0.0, 0.0, DT)
    lon, lat, down = obs.update(0.0, 0.0, 0.0, 0.62, 0.0, 0.0, DT)     # measurement not yet moved
    assert down == pytest.approx(-0.1 * obs.c_thr * math.exp(-(0.1166 + 20.0) * DT), rel=1e-6)
    assert lon == lat == 0.0


def test_measured_accel_matches_the_thrust_model():
    for roll, pitch in ((0.0, 0.0), (0.3, -0.2), (-0.5, 0.4)):
        thr = thrust_accel(18.85, 0.5, roll, pitch)
        meas = measured_accel(roll, pitch, 0.0, 0.0, -18.85 * 0.5)
        assert meas == pytest.approx((thr[0], thr[1], thr[2] + G), abs=1e-12)


# --- timings ------------------------------------------------------------------------

def _per_call_us(fn, n=20000):
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - start) / n * 1e6


def test_timings():
    att, est, obs = AttitudeEstimator(), PositionEstimator(), AccelObserver()
    att.set_attitude(0.05, -0.03, 1.0)
    att.update_mag(0.2, 0.05, 0.43)
    for k in range(10):
        est.predict(0.0, 0.0, 0.0, DT)
    est.update_baro(40000, 500.0)
    est.update_gps(40000, *REF, 0.0, 0.0, 0.0, 3)
    acc = (0.1, -0.2, 0.05)
    times = {
        "attitude.update_imu": _per_call_us(lambda: att.update_imu(0.01, -0.02, 0.03, 0.3, -0.2, -9.8, DT, acc)),
        "attitude.update_mag": _per_call_us(lambda: att.update_mag(0.2, 0.05, 0.43)),
        "attitude.body_to_ned": _per_call_us(lambda: att.body_to_ned(0.3, -0.2, -9.8)),
        "position.predict": _per_call_us(lambda: est.predict(0.01, -0.02, 0.03, DT)),
        "position.update_baro": _per_call_us(lambda: est.update_baro(40000, 500.0)),
        "position.update_gps": _per_call_us(lambda: est.update_gps(40000, *REF, 0.0, 0.0, 0.0, 3)),
        "observer.update": _per_call_us(lambda: obs.update(0.1, -0.1, 0.05, 0.52, 0.05, -0.03, DT)),
        "measured_accel": _per_call_us(lambda: measured_accel(0.05, -0.03, 0.3, -0.2, -9.8)),
    }
    for name, us in times.items():
        print(f"{name:24s} {us:6.2f} us")


# --- totality regressions (issue 11): counter-examples of tests/test_properties_estimation.py ----

NAN, INF = math.nan, math.inf


def attitude_state(est):
    return repr([getattr(est, n) for n in AttitudeEstimator.__slots__ if n != "rejected"])


def test_attitude_rejects_a_gyro_sample_that_overflows_the_quaternion():
    # counter-example: gyro z 6.7e156 (K_P 0, first samples 0): |q|^2 overflowed, q became (0, -0, 0, 0) for good;
    # with dt 2.7e154 the next step then raised ZeroDivisionError normalising it
    est = AttitudeEstimator()
    est.set_attitude(0.1, -0.2, 0.3)
    before = attitude_state(est)
    est.update_imu(0.0, 0.0, 1e300, 0.0, 0.0, -G, DT)
    assert est.rejected == 1 and attitude_state(est) == before
    est.update_imu(0.0, 0.0, 1.0, 0.0, 0.0, -G, 2.681561585988519e+154)
    assert est.rejected == 1 and est.yaw == pytest.approx(0.3 + 0.5, abs=0.05)     # dt clamped to 0.5 s
    assert math.fsum(v * v for v in (est.qw, est.qx, est.qy, est.qz)) == pytest.approx(1.0, abs=1e-12)


def test_attitude_clamps_an_infinite_dt():
    # counter-example: dt inf made the quaternion NaN
    est = AttitudeEstimator()
    est.set_attitude(0.0, 0.0, 0.0)
    est.update_imu(0.0, 0.0, 0.0, 0.0, 0.0, -G, INF)
    assert est.rejected == 0 and all(map(math.isfinite, (est.qw, est.qx, est.qy, est.qz)))


def test_attitude_rejects_nan_first_samples():
    # counter-examples: a NaN magnetometer sample before initialisation was kept as the initial heading (and a NaN
    # gyro or accelerometer sample was not rejected either): the initial attitude would have been NaN
    est = AttitudeEstimator()
    est.update_mag(NAN, 0.0, 0.0)
    est.update_imu(NAN, 0.0, 0.0, 0.0, 0.0, -G, DT)
    est.update_imu(0.0, 0.0, 0.0, 0.0, NAN, -G, DT)
    assert est.rejected == 3 and not est.initialised
    est.update_mag(*FIELD)
    est.update_imu(0.0, 0.0, 0.0, 0.0, 0.0, -G, DT)
    assert est.initialised and all(map(math.isfinite, (est.roll, est.pitch, est.yaw)))


def test_position_clamps_dt_so_a_large_acceleration_stays_finite():
    # counter-example: az 4.49e304 then a predict of dt 1e6 (not clamped) made z inf
    est = PositionEstimator()
    est.predict(0.0, 0.0, 4.494232828167325e+304, DT)
    est.predict(0.0, 0.0, 0.0, 1e6)
    assert est.rejected == 0 and all(map(math.isfinite, (est.z, est.vz)))


@pytest.mark.parametrize("dt, t_us", [(0.0, 0), (DT, NAN)])
def test_position_gps_after_zero_dt_or_with_nan_stamp(dt, t_us):
    # counter-examples: a predict of dt 0 made the next fix divide by a zero step (ZeroDivisionError); a fix
    # stamped NaN raised ValueError converting the NaN look-back to an integer
    est = PositionEstimator()
    est.update_gps(0, *REF, 0.0, 0.0, 0.0, 3)
    est.predict(0.0, 0.0, 0.0, dt)
    est.update_gps(t_us, *REF, 0.0, 0.0, 0.0, 3)
    assert est.rejected == (0 if t_us == t_us else 1) and all(map(math.isfinite, (est.x, est.y, est.z)))


def test_position_rejects_a_nan_acceleration_keeping_its_state():
    # counter-example: predict(nan, 0, 0) made x and vx NaN
    est = PositionEstimator()
    est.update_baro(0, 0.0)
    state = lambda: repr([getattr(est, n) for n in PositionEstimator.__slots__ if n != "rejected"])   # noqa: E731
    before = state()
    est.predict(NAN, 0.0, 0.0, DT)
    assert est.rejected == 1 and state() == before


def test_position_recovers_after_an_absurd_fix():
    # counter-example (of a first version of the rejection): a fix with ve 3.4e156 threw the state far off, and
    # every sane fix after it was rejected as an innovation too large to square; now it is gated, then reset
    est = PositionEstimator()
    est.update_gps(0, *REF, 0.0, 3.3519519824856493e+156, 0.0, 3)
    for k in range(1, 600):
        est.predict(0.0, 0.0, 0.0, DT)
        if k % 25 == 0:
            est.update_gps(k * 4000, *REF, 0.0, 0.0, 0.0, 3)
    assert est.rejected == 0 and est.xy_valid and abs(est.y) < 1.0 and abs(est.vy) < 1.0


@pytest.mark.parametrize("where, bad, dt", [(0, NAN, DT), (4, INF, DT), (5, INF, DT), (0, 0.0, -710.0)])
def test_observer_rejects_nan_and_inf_and_clamps_dt(where, bad, dt):
    # counter-examples: a NaN measurement made the estimate NaN for good; roll or pitch inf raised ValueError in
    # thrust_accel; dt -710 raised OverflowError in exp
    obs = AccelObserver()
    obs.update(0.0, 0.0, 0.0, 0.5, 0.0, 0.0, DT)
    args = [0.1, 0.2, 0.3, 0.5, 0.0, 0.0]
    args[where] = bad
    out = obs.update(*args, dt)
    assert all(map(math.isfinite, out)) and obs.rejected == (bad != 0.0)


def test_estimator_module_nan_gps_velocity_keeps_the_tilt_correction():
    # found in review: a fix with a NaN velocity made the manoeuvre correction NaN for the rest of the flight, so
    # the attitude filter's gravity reference was NaN and its tilt correction silently off (a 0.2 rad roll error
    # set after it stayed)
    from fcc.estimation.estimator import PARAM_GROUPS, EstimatorModule
    from fcc.params import ParamStore
    from fcc.topics import Bus, SensorBaro, SensorGps, SensorImu, SensorMag
    bus = Bus()
    module = EstimatorModule(bus, ParamStore(collect(PARAM_GROUPS + (MODEL_PARAMS,))))
    for k in range(250 * 12):
        t = k * 4000
        bus.publish(SensorImu(t_us=t, ax=0.0, ay=0.0, az=-G, gx=0.0, gy=0.0, gz=0.0))
        if k % 2 == 0:
            bus.publish(SensorMag(t_us=t, x=FIELD[0], y=FIELD[1], z=FIELD[2]))
        if k % 5 == 0:
            bus.publish(SensorBaro(t_us=t, pressure_hpa=1000.0, alt_m=REF[2], temperature_c=20.0))
        if k % 25 == 0:
            bus.publish(SensorGps(t_us=t, lat_deg=REF[0], lon_deg=REF[1], alt_m=REF[2], vn=NAN if k == 1000 else 0.0,
                                  ve=0.0, vd=0.0, fix_type=3, satellites=10, eph=1.0, epv=1.0))
        module.update(t)
        if k == 1001:
            module.att.set_attitude(0.2, 0.0, module.att.yaw)
    assert abs(module.att.roll) < 0.01 and module.att.rejected == 0
