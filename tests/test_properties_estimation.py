"""Property tests: the estimators are total (fcc/finite.py).

For any sensor sample -- finite of any magnitude, NaN, inf -- and any time
step, with parameters anywhere within their bounds, each estimator either
takes the sample and keeps finite outputs in range (a unit quaternion, Euler
angles in their ranges, finite position-filter states and observer
outputs), or rejects it: its state unchanged (checked by snapshot) and its
``rejected`` counter one up. A finite sample is rejected only beyond
``REFUSE_ABOVE``; a NaN or inf one always is. Counter-examples found are
plain regression tests in tests/test_estimation.py.
"""
from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st
from property_support import BAD, DT, FINITE, MODERATE, Huge, huge, param_values, same_state, snapshot, store

from fcc import model
from fcc.estimation import accel_observer, attitude, position
from fcc.estimation.accel_observer import AccelObserver
from fcc.estimation.attitude import AttitudeEstimator
from fcc.estimation.position import PositionEstimator

OBSERVER = (accel_observer.PARAMS, model.PARAMS)


def taken(est, call) -> bool:
    """Run ``call``; if the estimator rejected the sample, check it kept its
    state and counted the rejection, and return False."""
    before, count = snapshot(est, skip=("rejected",)), est.rejected
    call()
    if est.rejected == count:
        return True
    assert est.rejected == count + 1
    assert same_state(before, snapshot(est, skip=("rejected",))), "sample rejected, but the state changed"
    return False


def rejected(est, call) -> bool:
    return not taken(est, call)


# --- attitude estimator ------------------------------------------------------------------------

def vectors(values):
    return st.tuples(values, values, values)


def imu_steps(values, size):
    """IMU samples (gyro, specific force, dt, external acceleration), some with a magnetometer sample."""
    return st.lists(st.tuples(vectors(values), vectors(values), DT, vectors(values), st.none() | vectors(values)),
                    min_size=1, max_size=size)


def check_attitude(est):
    q = (est.qw, est.qx, est.qy, est.qz)
    assert all(map(math.isfinite, q)) and abs(math.fsum(v * v for v in q) - 1.0) < 1e-12
    assert -math.pi <= est.roll <= math.pi and -math.pi / 2 <= est.pitch <= math.pi / 2
    assert -math.pi <= est.yaw <= math.pi
    assert all(map(math.isfinite, (est.p, est.q, est.r, est.bx, est.by, est.bz)))


def feed(est, gyro, accel, dt, accel_ned, mag):
    """One IMU sample (and a magnetometer one first); True if all were taken,
    False if one was rejected -- then only with a sample beyond REFUSE_ABOVE."""
    ok = mag is None or taken(est, lambda: est.update_mag(*mag))
    ok = taken(est, lambda: est.update_imu(*gyro, *accel, dt, accel_ned)) and ok
    assert ok or huge(*gyro, *accel, *accel_ned, *(mag or ()))
    return ok


@settings(max_examples=150)
@given(param_values(attitude.PARAMS), vectors(FINITE), vectors(FINITE), imu_steps(FINITE, 30))
def test_attitude_estimate_unit_norm_and_in_range_for_any_samples(values, acc0, mag0, steps):
    est = AttitudeEstimator(store((attitude.PARAMS,), values))
    feed(est, (0.0, 0.0, 0.0), acc0, 0.004, (0.0, 0.0, 0.0), mag0)
    for step in steps:
        feed(est, *step)
        if est.initialised:
            check_attitude(est)


@settings(max_examples=50)
@given(param_values(attitude.PARAMS), imu_steps(st.floats(-30.0, 30.0), 500))
def test_attitude_stays_unit_norm_over_long_random_sequences(values, steps):
    """Physical magnitudes: nothing is rejected, and |q| = 1 after every one of hundreds of steps."""
    est = AttitudeEstimator(store((attitude.PARAMS,), values))
    est.set_attitude(0.1, -0.2, 0.3)
    for step in steps:
        assert feed(est, *step)
        check_attitude(est)


@settings(max_examples=200)
@given(param_values(attitude.PARAMS), st.booleans(), imu_steps(MODERATE, 5), st.integers(0, 11), BAD,
       st.lists(MODERATE, min_size=12, max_size=12), DT)
def test_attitude_rejects_nan_and_inf_keeping_its_state(values, initialised, warmup, where, bad, args, dt):
    """Before initialisation too: a bad first sample must not become the initial attitude."""
    est = AttitudeEstimator(store((attitude.PARAMS,), values))
    if initialised:
        est.set_attitude(0.1, -0.2, 0.3)
        for step in warmup:
            feed(est, *step)
    args[where] = bad
    if where < 9:
        assert rejected(est, lambda: est.update_imu(*args[:6], dt, tuple(args[6:9])))
    else:
        assert rejected(est, lambda: est.update_mag(*args[9:]))


# --- position estimator ------------------------------------------------------------------------

T_US = st.one_of(st.integers(0, 2 ** 62), FINITE)


def position_ops(values):
    predict = st.tuples(st.just("predict"), values, values, values, DT)
    baro = st.tuples(st.just("update_baro"), T_US, values)
    gps = st.tuples(st.just("update_gps"), T_US, *[values] * 6, st.sampled_from((3, 3, 2)))
    return st.lists(st.one_of(predict, baro, gps), min_size=1, max_size=30)


def check_position(est):
    states = [getattr(est, n) for n in ("x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "bx", "by", "bz")]
    refs = [v for v in (est.ref_lat, est.ref_lon, est.ref_alt) if v is not None]
    assert all(map(math.isfinite, states + refs))
    assert isinstance(est.xy_valid, bool) and isinstance(est.z_valid, bool)


@settings(max_examples=40)
@given(param_values(position.PARAMS), position_ops(FINITE))
def test_position_estimate_finite_for_any_samples(values, ops):
    """A sample may be rejected only if it, or one taken before (the state may be as large), is huge."""
    est = PositionEstimator(store((position.PARAMS,), values))
    seen = Huge()
    for name, *args in ops:
        big = seen(*args)
        if not taken(est, lambda: getattr(est, name)(*args)):
            assert big
        check_position(est)


@settings(max_examples=40)
@given(param_values(position.PARAMS), position_ops(MODERATE), st.sampled_from(("predict", "baro", "gps")),
       st.integers(0, 6), BAD, st.lists(MODERATE, min_size=7, max_size=7))
def test_position_rejects_nan_and_inf_keeping_its_state(values, warmup, sensor, where, bad, args):
    est = PositionEstimator(store((position.PARAMS,), values))
    for name, *w in warmup:
        getattr(est, name)(*w)
    args[where % {"predict": 3, "baro": 2, "gps": 7}[sensor]] = bad
    if sensor == "predict":
        call = lambda: est.predict(*args[:3], 0.004)          # noqa: E731
    elif sensor == "baro":
        call = lambda: est.update_baro(args[0], args[1])     # noqa: E731
    else:
        call = lambda: est.update_gps(*args, 3)              # noqa: E731
    assert rejected(est, call)


# --- acceleration observer ---------------------------------------------------------------------

OBS_STEP = st.tuples(*[FINITE] * 6, DT)    # measured a (lon, lat, down), u_thr, roll, pitch, dt


@settings(max_examples=200)
@given(param_values(*OBSERVER), st.lists(OBS_STEP, min_size=1, max_size=30))
def test_observer_output_finite_for_any_samples(values, steps):
    obs = AccelObserver(store(OBSERVER, values))
    seen = Huge()
    for step in steps:
        out, big = [], seen(*step[:6])
        if not taken(obs, lambda: out.append(obs.update(*step))):
            assert big
        else:
            assert out[0] == (obs.lon, obs.lat, obs.down) and all(map(math.isfinite, out[0]))


@settings(max_examples=200)
@given(param_values(*OBSERVER), st.lists(st.tuples(*[MODERATE] * 6, DT), max_size=5), st.integers(0, 5), BAD,
       st.lists(MODERATE, min_size=6, max_size=6), DT)
def test_observer_rejects_nan_and_inf_keeping_its_state(values, warmup, where, bad, args, dt):
    obs = AccelObserver(store(OBSERVER, values))
    for step in warmup:
        obs.update(*step)
    args[where] = bad
    out = []
    assert rejected(obs, lambda: out.append(obs.update(*args, dt)))
    assert out[0] == (obs.lon, obs.lat, obs.down)          # the unchanged estimate
