"""Property tests: the control chain is total (fcc/finite.py).

For any input -- saturating demands on every axis at once, zero, negative,
tiny, huge, inf and NaN time steps, finite numbers of any magnitude,
parameters anywhere within their bounds -- each piece returns finite outputs
in its documented range, or refuses with NonFiniteInput and keeps its state
(checked by snapshot). A finite input is refused only once one beyond
``REFUSE_ABOVE`` has been given; NaN and inf where they mean nothing always
are. Value
properties where they are cheap: the mixer reproduces a feasible demand,
keeps the roll:pitch direction when it scales and never exceeds or flips
yaw; a PID with ki = kd = 0 is kp*e clamped; the leaky integral is exact for
any forgetting factor; the position PD is Eq. 33 until it saturates.
Counter-examples found are plain regression tests in tests/test_control.py.
"""
from __future__ import annotations

import glob
import math
import os
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from property_support import (BAD, DT, FINITE, INF, MODERATE, NAN, Huge, all_finite, huge, param_values,
                              same_state, snapshot, store)

from fcc import model
from fcc.multirotor import guidance
from fcc.airframes import FOLDER, load_airframe
from fcc.multirotor.control import attitude, ffpid_accel, fl_accel, mixer, position
from fcc.multirotor.control.attitude import AttitudeController
from fcc.multirotor.control.ffpid_accel import FFPIDAccelController
from fcc.multirotor.control.fl_accel import FLAccelController
from fcc.multirotor.control.mixer import Mixer
from fcc.control.pid import FFPI, PID, clamp
from fcc.multirotor.control.position import PositionController
from fcc.finite import NonFiniteInput
from fcc.multirotor.guidance import Reference
from fcc.topics import NavTarget

AIRFRAMES = sorted(name for name in (os.path.basename(f)[:-5] for f in glob.glob(os.path.join(FOLDER, "*.toml")))
                   if load_airframe(name).vehicle_class == "multirotor")      # the rotor mixer's airframes
CONTROL = (model.PARAMS, fl_accel.PARAMS, ffpid_accel.PARAMS, attitude.PARAMS, mixer.PARAMS, position.PARAMS)
ACCEL = (model.PARAMS, fl_accel.PARAMS, ffpid_accel.PARAMS)
TOL = 1e-9


def refused_unchanged(piece, call) -> bool:
    """Run ``call``; on NonFiniteInput check the state is unchanged and return True."""
    before = snapshot(piece)
    try:
        call()
    except NonFiniteInput:
        assert same_state(before, snapshot(piece)), "refused, but the state changed"
        return True
    return False


# --- mixer and allocation, every airframe ---------------------------------------------------

# an airframe file and mixer parameters anywhere within their bounds (drawn as data, so a
# counter-example prints them)
MIXERS = st.tuples(st.sampled_from(AIRFRAMES), param_values(mixer.PARAMS))


def make_mixer(name, values):
    af = load_airframe(name)
    return af, Mixer(af.rotors, store(CONTROL, values, af.params))


def wrench(rotors, mix, u):
    """(roll, pitch, yaw, thrust) the commands ``u`` produce, from the rotor
    geometry, in the allocation's normalised units (a demand d gives d)."""
    r = np.asarray(rotors, dtype=float)
    a = np.vstack((-r[:, 1], r[:, 0], r[:, 2], np.ones(len(r))))
    scale = np.abs(np.linalg.pinv(a)).max(axis=0)
    return (a @ np.array([mix.thrust_curve(v) for v in u])) * scale


def torque(mix, delta, rates):
    return [d - k * w for d, k, w in zip(delta, (mix.k_p, mix.k_q, mix.k_r), rates)]


TRIPLE = st.tuples(FINITE, FINITE, FINITE)


@settings(max_examples=200)
@given(MIXERS, FINITE, TRIPLE, TRIPLE)
def test_mixer_commands_in_range_roll_pitch_direction_kept_yaw_never_grows(mx, thrust, delta, rates):
    af, mix = make_mixer(*mx)
    tau = torque(mix, delta, rates)
    if not all(map(math.isfinite, tau)):          # the documented refusal of finite input: tau overflows
        with pytest.raises(NonFiniteInput):
            mix.update(thrust, *delta, *rates)
        return
    u = mix.update(thrust, *delta, *rates)
    assert len(u) == mix.n and all(mix.idle <= v <= 1.0 for v in u)
    got = wrench(af.rotors, mix, u)
    rp = np.array(tau[:2])
    big = np.abs(rp).max()
    if big == 0.0:
        assert np.allclose(got[:2], 0.0, atol=TOL)
    else:
        unit = rp / big / np.hypot(*(rp / big))
        assert abs(got[0] * unit[1] - got[1] * unit[0]) < TOL           # parallel to the demand
        assert got[:2] @ unit > -TOL and math.hypot(*got[:2]) <= math.hypot(*tau[:2]) + TOL
    assert got[2] * math.copysign(1.0, tau[2]) > -TOL and abs(got[2]) <= abs(tau[2]) + TOL
    if abs(got[2]) < min(abs(tau[2]), mixer.MAX_DEMAND) - TOL:     # yaw cut: as little as the range allows
        assert min(u) == pytest.approx(mix.idle, abs=TOL) and max(u) == pytest.approx(1.0, abs=TOL)


@settings(max_examples=150)
@given(MIXERS, st.floats(0.2, 0.8), st.tuples(*[st.floats(-0.3, 0.3)] * 3),
       st.tuples(*[st.floats(-0.5, 0.5)] * 3))
def test_mixer_reproduces_a_feasible_demand_exactly(mx, thrust, delta, rates):
    af, mix = make_mixer(*mx)
    tau = torque(mix, delta, rates)
    cols = mixer.allocation(af.rotors)
    ideal = [thrust + sum(d * c[i] for d, c in zip(tau, cols[:3])) for i in range(mix.n)]
    assume(all(mix.t_idle + TOL <= t <= 1.0 - TOL for t in ideal))
    got = wrench(af.rotors, mix, mix.update(thrust, *delta, *rates))
    assert got == pytest.approx([*tau, thrust], abs=TOL)


@settings(max_examples=200)
@given(MIXERS, st.integers(0, 6), BAD, st.lists(FINITE, min_size=7, max_size=7))
def test_mixer_refuses_nan_and_inf(mx, where, bad, args):
    _, mix = make_mixer(*mx)
    args[where] = bad
    assert refused_unchanged(mix, lambda: mix.update(*args))


# --- PID and FF-PI -----------------------------------------------------------------------

LIMITS = st.one_of(st.just((-INF, INF)), st.just((-1.0, 1.0)), st.tuples(FINITE, FINITE).map(sorted))
GAINS = st.fixed_dictionaries(dict(kp=st.floats(0, 20), ki=st.floats(0, 20), ff=st.floats(0, 10),
                                   kd=st.floats(0, 1), wc=st.floats(1, 1000)))
PIDS = st.tuples(st.sampled_from(("PID", "PID d_on_meas", "FFPI")), GAINS, st.floats(0, 10), LIMITS)


def make_pid(kind, gains, kff, limits):
    """A PID or FF-PI with gains within the bounds of the parameters that set them."""
    if kind == "FFPI":
        return FFPI(kff, **gains, out_min=limits[0], out_max=limits[1])
    return PID(**gains, out_min=limits[0], out_max=limits[1], d_on_meas=kind == "PID d_on_meas")


def pid_steps(values):
    return st.lists(st.tuples(values, values, DT, st.none() | values), min_size=1, max_size=30)


@settings(max_examples=200)
@given(PIDS, pid_steps(FINITE))
def test_pid_output_finite_within_limits_or_refused_unchanged(pid_args, steps):
    pid = make_pid(*pid_args)
    seen = Huge()
    for sp, meas, dt, rate in steps:
        out, big = [], seen(sp, meas, rate or 0.0)
        if refused_unchanged(pid, lambda: out.append(pid.update(sp, meas, dt, rate))):
            assert big
            continue
        assert pid.out_min <= out[0] <= pid.out_max and math.isfinite(out[0])
        assert all_finite(pid, skip=("out_min", "out_max"))


@settings(max_examples=200)
@given(PIDS, pid_steps(MODERATE), st.integers(0, 2), BAD, MODERATE, MODERATE, DT, MODERATE)
def test_pid_refuses_nan_and_inf_keeping_its_state(pid_args, warmup, where, bad, sp, meas, dt, rate):
    pid = make_pid(*pid_args)
    assume(where < 2 or pid.kd)                     # the measured rate is read by the D term only
    for step in warmup:
        pid.update(*step)
    args = [sp, meas, rate]
    args[where] = bad
    assert refused_unchanged(pid, lambda: pid.update(args[0], args[1], dt, args[2]))


@settings(max_examples=200)
@given(st.floats(0, 20), LIMITS, st.lists(st.tuples(MODERATE, MODERATE, DT), min_size=1, max_size=10))
def test_pid_with_ki_kd_zero_is_kp_error_clamped(kp, limits, steps):
    pid = PID(kp, out_min=limits[0], out_max=limits[1])
    for sp, meas, dt in steps:
        assert pid.update(sp, meas, dt) == clamp(kp * (sp - meas), *limits)


@settings(max_examples=200)
@given(st.floats(0, 10), st.floats(1e-6, 0.5), st.floats(-1e3, 1e3), st.integers(1, 100))
def test_leaky_integral_is_exact_for_any_forgetting_factor(ff, dt, e, n):
    """i(t) = e (1 - exp(-F_f t))/F_f for a held error (e t for F_f = 0)."""
    pid = PID(0.0, ki=1.0, ff=ff)
    for _ in range(n):
        out = pid.update(e, 0.0, dt)
    x = ff * n * dt
    expect = e * n * dt * (-math.expm1(-x) / x if x else 1.0)
    assert out == pytest.approx(expect, rel=1e-9, abs=1e-300)


# --- attitude: roll/pitch PID, heading hold, yaw-rate FF-PI ---------------------------------

ATT_STEP = st.tuples(*[FINITE] * 8, DT)


@settings(max_examples=200)
@given(param_values(attitude.PARAMS), st.lists(ATT_STEP, min_size=1, max_size=20))
def test_attitude_outputs_within_one_or_refused_unchanged(values, steps):
    ctrl = AttitudeController(store(CONTROL, values))
    seen = Huge()
    for *args, dt in steps:
        out, big = [], seen(*args)
        if refused_unchanged(ctrl, lambda: out.append(ctrl.update(*args, dt))):
            assert big
            continue
        assert len(out[0]) == 3 and all(-1.0 <= v <= 1.0 for v in out[0])
        assert all_finite(ctrl)


@settings(max_examples=200)
@given(param_values(attitude.PARAMS), st.lists(st.tuples(*[MODERATE] * 8, DT), max_size=5),
       st.integers(0, 7), BAD, st.lists(MODERATE, min_size=8, max_size=8), DT)
def test_attitude_refuses_nan_and_inf_keeping_its_state(values, warmup, where, bad, args, dt):
    ctrl = AttitudeController(store(CONTROL, values))
    for *w, w_dt in warmup:
        ctrl.update(*w, w_dt)
    args[where] = bad
    assert refused_unchanged(ctrl, lambda: ctrl.update(*args, dt))


@settings(max_examples=200)
@given(param_values(attitude.PARAMS), st.lists(st.one_of(FINITE, BAD), min_size=3, max_size=3))
def test_heading_rate_finite_or_refused(values, args):
    ctrl = AttitudeController(store(CONTROL, values))
    out = []
    if refused_unchanged(ctrl, lambda: out.append(ctrl.heading_rate(*args))):
        assert not all(map(math.isfinite, args)) or huge(*args)
    else:
        assert math.isfinite(out[0])


@settings(max_examples=100)
@given(param_values(attitude.PARAMS), st.lists(st.tuples(*[MODERATE] * 8, DT), min_size=1, max_size=5))
def test_attitude_p_only_and_yaw_feed_forward_values(values, steps):
    """K_I = K_D = 0 and yaw K_P = K_I = 0: the outputs are K_P e clamped and
    K_FF r_cmd clamped, with r_cmd within YAW_RATE_MAX."""
    values.update({f"ATT_{a}_{k}": 0.0 for a in "RP" for k in ("KI", "KD")}, YAW_R_KP=0.0, YAW_R_KI=0.0)
    p = store(CONTROL, values)
    ctrl = AttitudeController(p)
    for rc, pc, yc, roll, pitch, *rates, dt in steps:
        rate_max = p["YAW_RATE_MAX"]
        assert ctrl.update(rc, pc, yc, roll, pitch, *rates, dt) == (
            clamp(p["ATT_R_KP"] * (rc - roll), -1, 1), clamp(p["ATT_P_KP"] * (pc - pitch), -1, 1),
            clamp(p["YAW_R_KFF"] * clamp(yc, -rate_max, rate_max), -1, 1))


# --- FL and FF-PID acceleration controllers ---------------------------------------------------

ACCEL_STEP = st.tuples(*[FINITE] * 9, DT, FINITE, FINITE)   # A_cmd, a, roll, pitch, r, dt, wind
CONTROLLERS = st.sampled_from((FLAccelController, FFPIDAccelController))


def check_attitude_command(ctrl, p, out):
    tilt = math.radians(p["FL_TILT_MAX"]) + TOL
    roll, pitch, thr = out
    assert abs(roll) <= tilt and abs(pitch) <= tilt and ctrl.thr_min <= thr <= ctrl.thr_max


@settings(max_examples=200)
@given(CONTROLLERS, param_values(*ACCEL), st.floats(0, 1), st.lists(ACCEL_STEP, min_size=1, max_size=20))
def test_accel_controllers_tilt_and_throttle_in_range_or_refused_unchanged(cls, values, u0, steps):
    p = store(CONTROL, values)
    ctrl = cls(p)
    ctrl.reset(u0)
    seen = Huge()
    for *args, dt, w_lon, w_lat in steps:
        out, big = [], seen(*args, w_lon, w_lat)
        if refused_unchanged(ctrl, lambda: out.append(ctrl.update(*args, dt, w_lon, w_lat))):
            assert big
            continue
        check_attitude_command(ctrl, p, out[0])
        assert all_finite(ctrl, skip=("out_min", "out_max"))


@settings(max_examples=200)
@given(CONTROLLERS, param_values(*ACCEL), st.lists(st.tuples(*[MODERATE] * 9, DT), max_size=5),
       st.integers(0, 10), BAD, st.lists(MODERATE, min_size=11, max_size=11), DT)
def test_accel_controllers_refuse_nan_and_inf_keeping_their_state(cls, values, warmup, where, bad, args, dt):
    ctrl = cls(store(CONTROL, values))
    ctrl.reset(0.5)
    for *w, w_dt in warmup:
        ctrl.update(*w, w_dt)
    args[where] = bad
    assert refused_unchanged(ctrl, lambda: ctrl.update(*args[:9], dt, *args[9:]))


@settings(max_examples=200)
@given(CONTROLLERS, param_values(*ACCEL), FINITE, FINITE, st.floats(1e-3, 1e3), FINITE, FINITE)
def test_thrust_vector_attitude_in_range_for_any_vector(cls, values, x, y, z, roll, pitch):
    """ThrustVectorMap.attitude as the GPS-lost path calls it, on a vector no limit has clamped."""
    p = store(CONTROL, values)
    ctrl = cls(p)
    check_attitude_command(ctrl, p, ctrl.attitude(x, y, z, roll, pitch))


# --- position PD -----------------------------------------------------------------------------

def pd_inputs(values):
    return st.tuples(*[values] * 6, *[st.one_of(st.just(NAN), values)] * 6, *[values] * 3)


@settings(max_examples=200)
@given(param_values(position.PARAMS), pd_inputs(FINITE))
def test_position_pd_within_acceleration_limits_or_refused(values, args):
    pd = PositionController(store(CONTROL, values))
    out = []
    if refused_unchanged(pd, lambda: out.append(pd.update(*args))):
        assert huge(*(v for v in args if v == v))
        return
    ax, ay, az = out[0]
    assert math.hypot(ax, ay) <= pd.acc_h_max * (1 + TOL) and abs(az) <= pd.acc_v_max


@settings(max_examples=200)
@given(param_values(position.PARAMS), pd_inputs(st.floats(-1e3, 1e3)))
def test_position_pd_is_eq33_until_it_saturates_then_keeps_direction(values, args):
    pd = PositionController(store(CONTROL, values))
    ax, ay, az = pd.update(*args)
    want = [(kd * ((0.0 if v_sp != v_sp else v_sp) - v) + (0.0 if p_sp != p_sp else kp * (p_sp - p)) + a_ff)
            for p, v, p_sp, v_sp, a_ff, kp, kd in zip(args[0:3], args[3:6], args[6:9], args[9:12], args[12:15],
                                                       (pd.kp_h, pd.kp_h, pd.kp_v), (pd.kd_h, pd.kd_h, pd.kd_v))]
    h = math.hypot(*want[:2])
    k = min(1.0, pd.acc_h_max / h) if h else 1.0
    assert (ax, ay) == pytest.approx((want[0] * k, want[1] * k), rel=1e-9, abs=1e-9)
    assert az == pytest.approx(clamp(want[2], -pd.acc_v_max, pd.acc_v_max), rel=1e-12, abs=1e-12)


@settings(max_examples=200)
@given(param_values(position.PARAMS), pd_inputs(MODERATE), st.integers(0, 8), BAD)
def test_position_pd_refuses_nan_and_inf_in_a_measured_state(values, args, where, bad):
    """Velocity and feed-forward are always used, a position when its set point is set."""
    args = list(args)
    index = (0, 1, 2, 3, 4, 5, 12, 13, 14)[where]
    if index < 3:
        args[index + 6] = 0.0
    args[index] = bad
    pd = PositionController(store(CONTROL, values))
    assert refused_unchanged(pd, lambda: pd.update(*args))


# --- guidance reference ----------------------------------------------------------------------

@st.composite
def nav_targets(draw, values):
    """A target: per axis a position or NaN (fly by velocity), a leg start or none, speeds."""
    t = NavTarget(**{k: draw(st.one_of(st.just(NAN), values)) for k in ("x", "y", "z")},
                  **{k: draw(values) for k in ("vx", "vy", "vz", "speed_h", "speed_up", "speed_down", "speed_end")},
                  yaw=0.0)
    t.from_x, t.from_y = draw(st.one_of(st.just((NAN, NAN)), st.tuples(values, values)))
    return t


def guidance_steps(values):
    pos = st.builds(SimpleNamespace, x=values, y=values, z=values)
    return st.lists(st.tuples(nav_targets(values), pos, DT), min_size=1, max_size=20)


@settings(max_examples=120)
@given(param_values(guidance.PARAMS), guidance_steps(FINITE))
def test_guidance_reference_finite_and_within_limits_or_refused_unchanged(values, steps):
    ref = Reference(store((guidance.PARAMS,), values))
    seen = Huge()
    for target, pos, dt in steps:
        big = seen(*(v for v in (getattr(target, n) for n in NavTarget.__slots__) if v == v), pos.x, pos.y, pos.z)
        if refused_unchanged(ref, lambda: ref.update(target, pos, dt)):
            assert big
            continue
        assert all(map(math.isfinite, (ref.vx, ref.vy, ref.vz, ref.ax, ref.ay, ref.az, ref.jx, ref.jy)))
        by_position = not (math.isnan(target.x) or math.isnan(target.y))
        assert math.isfinite(ref.x + ref.y) if by_position else math.isnan(ref.x) and math.isnan(ref.y)
        assert math.isfinite(ref.z) if target.z == target.z else math.isnan(ref.z)
        assert math.hypot(ref.ax, ref.ay) <= ref.acc_h * (1 + TOL) and abs(ref.az) <= ref.acc_v * (1 + TOL)


@settings(max_examples=120)
@given(param_values(guidance.PARAMS), guidance_steps(MODERATE), nav_targets(MODERATE), st.integers(0, 3), BAD)
def test_guidance_refuses_a_nan_or_inf_speed_keeping_its_state(values, warmup, target, where, bad):
    ref = Reference(store((guidance.PARAMS,), values))
    for step in warmup:
        ref.update(*step)
    setattr(target, ("speed_h", "speed_up", "speed_down", "speed_end")[where], bad)
    assert refused_unchanged(ref, lambda: ref.update(target, SimpleNamespace(x=0.0, y=0.0, z=0.0), 0.02))
