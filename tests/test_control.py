"""Seed-004 control law in isolation: FL inversion, PID, mixer, position PD, loop margins."""
import math
import random
from types import SimpleNamespace

import control as ct
import numpy as np
import pytest

from fcc import model
from fcc.multirotor import guidance
from fcc.airframes import AirframeError, load_airframe
from fcc.multirotor.control import attitude, ffpid_accel, fl_accel, mixer, position
from fcc.control.pid import FFPI, PID
from fcc.finite import NonFiniteInput
from fcc.params import ParamStore
from fcc.topics import NavTarget
from vocab.params import collect

GROUPS = (model.PARAMS, fl_accel.PARAMS, ffpid_accel.PARAMS, attitude.PARAMS,
          mixer.PARAMS, position.PARAMS)
G = model.G

# Plant numbers of sim_bridge/vehicles/*.toml (mass kg, Ixx, Iyy, Izz kg m^2,
# per-rotor max thrust N, yaw moment constant m, motor lag up/down s).
PLANTS = {
    "quad_x": dict(mass=1.5, inertia=(0.029125, 0.029125, 0.055225), t_max=7.07, k_m=0.06,
                   tau=(0.0125, 0.025)),
    "x8": dict(mass=6.2, inertia=(0.1724, 0.1724, 0.3211), t_max=15.2, k_m=0.025,
               tau=(0.04, 0.06)),
}
DELAY_S = 0.004   # one 250 Hz sample: zero-order hold + computation in lockstep


def params(airframe="quad_x", **overrides):
    return ParamStore(collect(GROUPS), {**load_airframe(airframe).params, **overrides})


# --- (1) FL acceleration controller --------------------------------------------------------

def fly(ctrl, p, acmd, t_end, dt=0.004, tau_att=0.0, tau_thr=0.0, r=0.5, wind=(2.0, 1.0),
        c_thr_true=None):
    """Seed-004 translational model (Eq. 2-4) around ``ctrl``: roll/pitch and throttle
    follow the commands through first-order lags (0: immediate), yaw turns at ``r``,
    steady wind (NED). Starts drifting with the wind at hover. Returns times and
    (lon, lat, down) accelerations."""
    c_thr = p["MDL_C_THR"] if c_thr_true is None else c_thr_true
    c = (p["MDL_C_LON"], p["MDL_C_LAT"], p["MDL_C_DOWN"])
    ctrl.reset(G / p["MDL_C_THR"])
    vn, ve, vd = wind[0], wind[1], 0.0
    yaw = roll = pitch = 0.0
    u = G / c_thr
    lag, lag_thr = (1.0 - math.exp(-dt / tau) if tau else 1.0 for tau in (tau_att, tau_thr))
    out = []
    for k in range(int(round(t_end / dt))):
        tl, tt, td = model.thrust_accel(c_thr, u, roll, pitch)
        air_lon, air_lat = model.ned_to_lld(vn - wind[0], ve - wind[1], yaw)
        a = (tl - c[0] * air_lon, tt - c[1] * air_lat, td + G - c[2] * vd)
        out.append(a)
        roll_cmd, pitch_cmd, u_cmd = ctrl.update(*acmd, *a, roll, pitch, r, dt)
        u += lag_thr * (u_cmd - u)
        roll += lag * (roll_cmd - roll)
        pitch += lag * (pitch_cmd - pitch)
        an, ae = model.lld_to_ned(a[0], a[1], yaw)
        vn, ve, vd = vn + an * dt, ve + ae * dt, vd + a[2] * dt
        yaw += r * dt
    return np.arange(len(out)) * dt, np.array(out)


def pi_closed_loop(kp, ki, ff):
    """Eq. 21: CL(s) = (K_P s + K_P F_f + K_I) / (s^2 + (K_P + F_f) s + K_P F_f + K_I)."""
    return ct.tf([kp, kp * ff + ki], [1.0, kp + ff, kp * ff + ki])


@pytest.mark.parametrize("tau_att, tol", [(0.0, 0.01), (0.02, 0.05)])
def test_fl_makes_the_plant_an_integrator(tau_att, tol):
    """With the inversion, a follows the linear closed loop of Eq. 21 (plant 1/s, Eq. 19)
    despite drag, wind, yaw rate and the attitude lag."""
    p = params()
    acmd = (1.5, -1.0, -1.0)
    t, a = fly(fl_accel.FLAccelController(p), p, acmd, 3.0, tau_att=tau_att)
    for axis, name in enumerate("HHV"):
        cl = pi_closed_loop(p[f"FL_{name}_KP"], p[f"FL_{name}_KI"], p[f"FL_{name}_FF"])
        _, ref = ct.step_response(cl * acmd[axis], t)
        err = np.max(np.abs(a[:, axis] - ref))
        assert err < tol * abs(acmd[axis]), (name, err)


def test_fl_zero_steady_state_error_despite_c_thr_mismatch_ffpid_keeps_one():
    """Held step, steady heading, C_thr 20 % off, attitude and motor lags, 125 Hz."""
    acmd = (0.8, -0.6, -0.5)
    errors = {}
    for cls in (fl_accel.FLAccelController, ffpid_accel.FFPIDAccelController):
        p = params()
        _, a = fly(cls(p), p, acmd, 8.0, dt=0.008, tau_att=0.1, tau_thr=0.025, r=0.0,
                   c_thr_true=1.2 * p["MDL_C_THR"])
        errors[cls] = np.abs(np.array(acmd) - a[-1])
    assert np.all(errors[fl_accel.FLAccelController] < 0.02)
    assert np.all(errors[ffpid_accel.FFPIDAccelController] > 0.1)


def saturate(p, acmd_down):
    fl = fl_accel.FLAccelController(p)
    fl.reset(G / p["MDL_C_THR"])
    for _ in range(2000):          # a huge sustained demand forward and right
        roll, pitch, u = fl.update(50.0, 50.0, acmd_down, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.004)
    assert fl.x < 0 < fl.y and roll > 0 > pitch and fl.x == pytest.approx(-fl.y)
    return fl, math.atan2(math.hypot(fl.x, fl.y), fl.z), math.sqrt(fl.x ** 2 + fl.y ** 2 + fl.z ** 2)


def test_thrust_vector_limits_clamp_not_wrap():
    p = params()
    t_max = p["MDL_C_THR"] * p["FL_THR_MAX"]
    fl, tilt, _ = saturate(p, 0.0)               # level flight: tilt limit, Z held
    assert tilt == pytest.approx(math.radians(p["FL_TILT_MAX"]), abs=1e-9)
    assert fl.z == pytest.approx(G / p["MDL_C_THR"] * p["MDL_C_THR"])
    fl, tilt, thrust = saturate(p, -50.0)        # and climbing: |T| = T_max, margin kept
    assert thrust == pytest.approx(t_max) and math.hypot(fl.x, fl.y) == pytest.approx(p["FL_XY_MARG"] * t_max)


def test_reset_and_hover_trim():
    p = params()
    for cls in (fl_accel.FLAccelController, ffpid_accel.FFPIDAccelController):
        ctrl = cls(p)
        ctrl.reset(G / p["MDL_C_THR"])
        roll, pitch, u = ctrl.update(0, 0, 0, 0, 0, 0, 0.0, 0.0, 0.0, 0.004)
        assert (roll, pitch) == (0.0, 0.0) and u == pytest.approx(G / p["MDL_C_THR"])


@pytest.mark.parametrize("cls", [fl_accel.FLAccelController, ffpid_accel.FFPIDAccelController])
def test_wind_compensation_cancels_wind_drag(cls):
    """Eq. 5-6: (X, Y) += (C_lon w_lon, -C_lat w_lat) outside the FL integrator."""
    p = params()
    ctrl = cls(p)
    ctrl.reset(G / p["MDL_C_THR"])
    roll, pitch, _ = ctrl.update(0, 0, 0, 0, 0, 0, 0.0, 0.0, 0.0, 0.004, 3.0, -2.0)
    x, y = p["MDL_C_LON"] * 3.0, p["MDL_C_LAT"] * 2.0
    t = math.sqrt(x * x + y * y + G * G)
    assert math.sin(pitch) == pytest.approx(x / t, rel=1e-3) and pitch > 0   # nose up into the wind
    assert math.sin(roll) == pytest.approx(y / t, rel=1e-3) and roll > 0
    assert getattr(ctrl, "x", 0.0) == pytest.approx(0.0, abs=1e-9)   # not integrated
    off = cls(params(FL_WIND_COMP=0.0))
    off.reset(G / p["MDL_C_THR"])
    assert off.update(0, 0, 0, 0, 0, 0, 0.0, 0.0, 0.0, 0.004, 3.0, -2.0)[:2] == (0.0, 0.0)


def test_throttle_and_roll_compensation():
    """u_thr = Z/(C_thr cos(phi) cos(theta)); sin(theta) = X/(T cos(phi_meas))."""
    p = params()
    tv = fl_accel.FLAccelController(p)
    roll, pitch = math.radians(20), math.radians(10)
    x, y, z = 2.0, 3.0, 9.0
    _, pitch_cmd, u = tv.attitude(x, y, z, roll, pitch)
    assert u == pytest.approx(z / (p["MDL_C_THR"] * math.cos(roll) * math.cos(pitch)))
    t = math.sqrt(x * x + y * y + z * z)
    assert math.sin(pitch_cmd) == pytest.approx(x / (t * math.cos(roll)))


# --- (2) PID --------------------------------------------------------------------------------

def test_integral_is_exact_and_bounded_by_forgetting_factor():
    dt, ff = 0.004, 0.5
    pid = PID(0.0, ki=1.0, ff=ff)
    for k in range(1, 15001):        # 60 s of a sustained unit error
        out = pid.update(1.0, 0.0, dt)
        if k == 250:
            assert out == pytest.approx((1 - math.exp(-ff * k * dt)) / ff, rel=1e-9)
    assert out == pytest.approx(1.0 / ff, rel=1e-6)     # bounded (a pure integrator: 60)
    for _ in range(int(5 / ff / dt)):                     # error gone: it forgets
        out = pid.update(0.0, 0.0, dt)
    assert abs(out) < 0.01 / ff


def test_derivative_filter_tracks_slope_and_attenuates_noise():
    dt, wc = 0.004, 20.0
    ramp = PID(0.0, kd=1.0, wc=wc)
    for k in range(500):
        d = ramp.update(0.5 * k * dt, 0.0, dt)
    assert d == pytest.approx(0.5, rel=1e-6)
    rng = random.Random(1)
    noise = [rng.gauss(0.0, 0.01) for _ in range(5000)]
    filtered = PID(0.0, kd=1.0, wc=wc, d_on_meas=True)
    raw = np.diff(noise) / dt
    out = np.array([filtered.update(0.0, n, dt) for n in noise])
    assert np.std(out) < 0.15 * np.std(raw)


def test_derivative_with_measured_rate_and_output_limits():
    dt = 0.004
    pid = PID(0.0, kd=2.0, wc=100.0, out_min=-1.0, out_max=1.0)
    for k in range(300):   # set-point ramp 0.3/s, measurement turning at 0.1/s (gyro)
        d = pid.update(0.3 * k * dt, 0.0, dt, meas_rate=0.1)
    assert d == pytest.approx(2.0 * (0.3 - 0.1), rel=1e-6)
    assert pid.update(100.0, 0.0, dt) == 1.0 and PID(5.0, out_min=-1.0).update(-1, 0, dt) == -1.0


def test_ffpi_feed_forward_and_zero_error():
    ffpi = FFPI(0.33, 0.16, 0.16, 0.1)
    assert ffpi.update(1.0, 1.0, 0.004) == pytest.approx(0.33)
    ffpi.reset()
    assert ffpi.update(1.0, 0.0, 0.004) == pytest.approx(0.33 + 0.16 + 0.16 * 0.004, rel=1e-3)


# --- (3) mixer ------------------------------------------------------------------------------

def body_wrench(rotors, t, plant):
    """(roll, pitch, yaw torque N m, thrust N) of relative rotor thrusts t."""
    f = np.asarray(t) * plant["t_max"]
    r = np.asarray(rotors)
    return (-(r[:, 1] * f).sum(), (r[:, 0] * f).sum(), (plant["k_m"] * r[:, 2] * f).sum(), f.sum())


@pytest.mark.parametrize("airframe", ["quad_x", "x8"])
def test_mixer_unit_torques_no_cross_coupling(airframe):
    af, plant = load_airframe(airframe), PLANTS[airframe]
    p = params(airframe)
    mix = mixer.Mixer(af.rotors, p)
    hover = body_wrench(af.rotors, [0.5] * mix.n, plant)
    cols = mixer.allocation(af.rotors)
    for axis in range(3):
        delta = [0.0, 0.0, 0.0]
        delta[axis] = 0.2
        u = mix.update(0.5, *delta, 0.0, 0.0, 0.0)
        wrench = np.array(body_wrench(af.rotors, [mix.thrust_curve(v) for v in u], plant))
        expect = 0.2 * body_wrench(af.rotors, cols[axis], plant)[axis]
        assert expect > 0 and max(abs(v) for v in cols[axis]) == pytest.approx(1.0)
        assert wrench[axis] == pytest.approx(expect, rel=1e-9)
        others = [wrench[i] for i in range(3) if i != axis]
        assert np.allclose(others, 0.0, atol=1e-9) and wrench[3] == pytest.approx(hover[3])


def test_mixer_rate_feedback():
    af = load_airframe("quad_x")
    p = params()
    mix = mixer.Mixer(af.rotors, p)
    for axis in range(3):
        rates = [0.0, 0.0, 0.0]
        rates[axis] = 1.0
        delta = [0.0, 0.0, 0.0]
        delta[axis] = -p[("MIX_RATE_P", "MIX_RATE_Q", "MIX_RATE_R")[axis]]
        assert mix.update(0.5, 0.0, 0.0, 0.0, *rates) == pytest.approx(mix.update(0.5, *delta, 0, 0, 0))


def test_mixer_desaturation_keeps_roll_pitch():
    af, plant = load_airframe("quad_x"), PLANTS["quad_x"]
    mix = mixer.Mixer(af.rotors, params())
    t = lambda u: [mix.thrust_curve(v) for v in u]   # noqa: E731
    full_roll = body_wrench(af.rotors, mixer.allocation(af.rotors)[0], plant)[0]
    # high collective + roll: thrust shifted down, roll kept
    w = body_wrench(af.rotors, t(mix.update(0.95, 0.3, 0.0, 0.0, 0, 0, 0)), plant)
    assert w[0] == pytest.approx(0.3 * full_roll) and w[3] < 4 * 0.95 * plant["t_max"]
    # low collective + roll: thrust raised, roll kept, nothing below idle
    u = mix.update(0.05, 0.3, 0.0, 0.0, 0, 0, 0)
    assert body_wrench(af.rotors, t(u), plant)[0] == pytest.approx(0.3 * full_roll)
    assert min(u) == pytest.approx(mix.idle)
    # roll + pitch beyond the range: scaled together, direction kept
    w = body_wrench(af.rotors, t(mix.update(0.5, 0.8, 0.8, 0.0, 0, 0, 0)), plant)
    full_pitch = body_wrench(af.rotors, mixer.allocation(af.rotors)[1], plant)[1]
    assert w[0] / full_roll == pytest.approx(w[1] / full_pitch) and w[0] < 0.8 * full_roll
    # yaw gives way to roll
    u = mix.update(0.5, 0.4, 0.0, 0.8, 0, 0, 0)
    w = body_wrench(af.rotors, t(u), plant)
    assert w[0] == pytest.approx(0.4 * full_roll) and 0 < w[2]
    assert all(mix.idle <= v <= 1.0 for v in u) and min(u) == pytest.approx(mix.idle)  # yaw used up


@pytest.mark.parametrize("factor", [0.0, 0.3, 1.0])
def test_thrust_linearisation_is_the_inverse(factor):
    mix = mixer.Mixer(load_airframe("quad_x").rotors, params(MIX_THR_MDL=factor))
    for thrust in (0.1, 0.4, 0.52, 0.9, 1.0):
        u = mix.update(thrust, 0.0, 0.0, 0.0, 0, 0, 0)
        assert [mix.thrust_curve(v) for v in u] == pytest.approx([thrust] * 4)
    if factor == 1.0:                                   # u = sqrt(t)
        assert mix.update(0.25, 0, 0, 0, 0, 0, 0)[0] == pytest.approx(0.5)
    assert mix.update(0.0, 0, 0, 0, 0, 0, 0) == pytest.approx([mix.idle] * 4)


def test_mixer_refuses_bad_geometry():
    with pytest.raises(ValueError):
        mixer.allocation([(0.1, 0.1, 1)] * 4)
    with pytest.raises(ValueError):
        mixer.allocation([(0.2, 0.2, 1), (-0.1, -0.1, 1), (0.1, -0.1, -1), (-0.1, 0.1, -1)])


# --- (4) position PD ------------------------------------------------------------------------

def test_position_gains_and_closed_loop_matches_eq33():
    p = params(POS_ACC_H_MAX=20.0, POS_ACC_V_MAX=20.0)
    pos = position.PositionController(p)
    wn, zeta = p["POS_H_WN"], p["POS_H_ZETA"]
    assert pos.kp_h == pytest.approx(wn ** 2) and pos.kd_h == pytest.approx(2 * zeta * wn)
    assert pos.kp_v == pytest.approx(p["POS_V_WN"] ** 2)
    dt = 0.004
    t = np.arange(0.0, 8.0, dt)
    ref = 3.0 * (1.0 - np.cos(np.minimum(t, 2.0) * math.pi / 2.0)) / 2.0   # smooth 0 -> 3 m
    vref = np.gradient(ref, dt)
    x = v = 0.0
    out = []
    for r, vr in zip(ref, vref):
        out.append(x)
        a, _, _ = pos.update(x, 0, 0, v, 0, 0, r, 0, 0, vr, 0, 0)
        x, v = x + v * dt + 0.5 * a * dt * dt, v + a * dt     # double integrator, exact for held a
    cl = ct.tf([pos.kd_h, pos.kp_h], [1.0, pos.kd_h, pos.kp_h])   # Eq. 33
    _, y = ct.forced_response(cl, t, ref)
    assert np.max(np.abs(np.array(out) - y)) < 0.01 * 3.0


def test_position_nan_means_velocity_only_and_limits_keep_direction():
    p = params()
    pos = position.PositionController(p)
    nan = float("nan")
    ax, ay, az = pos.update(5.0, -3.0, -10.0, 0.0, 0.0, 0.0, nan, nan, -10.0, 1.0, 0.0, nan)
    assert ax == pytest.approx(pos.kd_h * 1.0) and ay == 0.0 and az == 0.0
    ax, ay, az = pos.update(0, 0, 0, 0, 0, 0, 30.0, 40.0, -100.0, 0, 0, 0)
    assert math.hypot(ax, ay) == pytest.approx(p["POS_ACC_H_MAX"]) and ax / ay == pytest.approx(0.75)
    assert az == -p["POS_ACC_V_MAX"]


# --- attitude controller --------------------------------------------------------------------

def test_attitude_controller_signs_and_yaw():
    p = params()
    att = attitude.AttitudeController(p)
    d_ail, d_ele, d_rud = att.update(0.1, -0.1, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.004)
    assert d_ail > 0 and d_ele < 0 and d_rud > 0
    assert att.heading_rate(math.radians(170), math.radians(-170)) == pytest.approx(
        -p["YAW_KP"] * math.radians(20))
    att.reset()
    _, _, d_rud = att.update(0.0, 0.0, 50.0, 0.0, 0.0, 0.0, 0.0, p["YAW_RATE_MAX"], 0.004)
    assert d_rud == pytest.approx(p["YAW_R_KFF"] * p["YAW_RATE_MAX"])   # command clamped, e = 0


# --- loop margins of the default gains (python-control) ------------------------------------

S = ct.tf("s")


def axis_plant(airframe, axis):
    """Normalised torque command -> body rate: b e^{-sT} / (s (tau_down s + 1)),
    b = torque of delta = 1 through the mixer columns / inertia (rad/s^2)."""
    af, plant = load_airframe(airframe), PLANTS[airframe]
    b = body_wrench(af.rotors, mixer.allocation(af.rotors)[axis], plant)[axis] / plant["inertia"][axis]
    delay = ct.tf(*ct.pade(DELAY_S, 2))
    return b * delay / (S * (plant["tau"][1] * S + 1))


def pid_tf(kp, ki, ff, kd=0.0, wc=1.0):
    return kp + ki / (S + ff) + kd * S / (S / wc + 1)


def attitude_loops(airframe, axis_name):
    """Loop at the motor input ((K_w + C_PID/s) G) and the angle loop around the
    rate-stabilised vehicle; the angle closed loop."""
    p = params(airframe)
    axis = "RP".index(axis_name)
    g = axis_plant(airframe, axis)
    kw = p[("MIX_RATE_P", "MIX_RATE_Q")[axis]]
    a = f"ATT_{axis_name}"
    c = pid_tf(p[f"{a}_KP"], p[f"{a}_KI"], p[f"{a}_FF"], p[f"{a}_KD"], p[f"{a}_WC"])
    angle_loop = c * ct.feedback(g, kw) / S
    return (kw + c / S) * g, angle_loop, ct.feedback(angle_loop, 1)


def check_margins(loop, pm_min=45.0, gm_min_db=6.0):
    gm, pm, _, _ = ct.margin(loop)
    assert np.all(np.real(ct.feedback(loop, 1).poles()) < 0)
    assert pm >= pm_min and 20 * np.log10(gm) >= gm_min_db, (pm, gm)


@pytest.mark.parametrize("airframe", ["quad_x", "x8"])
@pytest.mark.parametrize("axis_name", ["R", "P"])
def test_attitude_loop_margins(airframe, axis_name):
    at_input, angle_loop, _ = attitude_loops(airframe, axis_name)
    check_margins(at_input)
    check_margins(angle_loop)


@pytest.mark.parametrize("airframe", ["quad_x", "x8"])
def test_yaw_rate_loop_margins(airframe):
    p = params(airframe)
    c = p["MIX_RATE_R"] + pid_tf(p["YAW_R_KP"], p["YAW_R_KI"], p["YAW_R_FF"])
    check_margins(c * axis_plant(airframe, 2))


def position_loop(p, axis, accel_cl):
    wn = p[f"POS_{axis}_WN"]
    kp, kd = wn ** 2, 2 * p[f"POS_{axis}_ZETA"] * wn
    return (kd * S + kp) / S ** 2 * accel_cl


@pytest.mark.parametrize("airframe", ["quad_x", "x8"])
def test_fl_and_position_loops_with_the_attitude_loop(airframe):
    """Horizontal: FL loop C_PI/s around the attitude closed loop, the position
    PD around that; vertical: FL around the motor lag and one sample. Margins,
    and position >= 3x slower than FL."""
    p = params(airframe)
    for axis_name in "RP":
        attitude_cl = attitude_loops(airframe, axis_name)[2]
        fl_loop = pid_tf(p["FL_H_KP"], p["FL_H_KI"], p["FL_H_FF"]) * attitude_cl / S
        check_margins(fl_loop)
        check_margins(position_loop(p, "H", ct.feedback(fl_loop, 1)))
    motor = ct.tf(*ct.pade(DELAY_S, 2)) / (PLANTS[airframe]["tau"][1] * S + 1)
    fl_loop = pid_tf(p["FL_V_KP"], p["FL_V_KI"], p["FL_V_FF"]) * motor / S
    check_margins(fl_loop)
    check_margins(position_loop(p, "V", ct.feedback(fl_loop, 1)))
    assert p["FL_H_KP"] >= 3 * p["POS_H_WN"] and p["FL_V_KP"] >= 3 * p["POS_V_WN"]


# --- airframes ------------------------------------------------------------------------------

def test_airframes_load():
    quad, x8 = load_airframe("quad_x"), load_airframe("x8")
    assert (quad.mav_type, len(quad.rotors), x8.mav_type, len(x8.rotors)) == (2, 4, 14, 8)
    assert quad.rotors[0] == (0.13, 0.22, 1) and x8.rotors[4] == (0.2828, 0.2828, -1)
    assert x8.params["MDL_C_THR"] == pytest.approx(8 * 15.2 / 6.2, abs=0.01)
    params("x8")   # every override names a known parameter within its bounds


def test_airframe_errors(tmp_path):
    with pytest.raises(AirframeError, match="not found"):
        load_airframe("no_such_frame")
    bad = tmp_path / "bad.toml"
    bad.write_text('mav_type = 2\nrotors = [[0.1, 0.1, 2]]\n')
    with pytest.raises(AirframeError, match="yaw_dir"):
        load_airframe(str(bad))


@pytest.mark.parametrize("airframe", ["quad_x", "x8"])
def test_mixer_full_roll_pitch_without_yaw_is_finite(airframe):
    """Regression (issue 11): after the roll/pitch shift a motor sat a rounding
    error below idle, its yaw term was 0, and the yaw headroom divided by it
    (ZeroDivisionError: the mixer published nothing for as long as the demand
    stayed saturated)."""
    mix = mixer.Mixer(load_airframe(airframe).rotors, params(airframe))
    for thrust, roll, pitch in ((0.5, 0.8, 0.8), (0.05, 1.0, 1.0), (1.0, -1.0, 1.0), (0.3, 0.7, -0.9)):
        u = mix.update(thrust, roll, pitch, 0.0, 0, 0, 0)
        assert all(mix.idle <= v <= 1.0 for v in u)


# --- totality regressions (issue 11): counter-examples of tests/test_properties_control.py -------

NAN, INF = math.nan, math.inf


def pid_state(pid):
    return repr((pid.i, pid.x, pid.d))


def test_mixer_reproduces_a_feasible_demand_that_roll_pitch_alone_would_shift():
    # counter-example: the collective went 0.21875 -> 0.2525 although the whole demand fits (yaw relieves the low motor)
    af = load_airframe("quad_x")
    mix = mixer.Mixer(af.rotors, params())
    cols = mixer.allocation(af.rotors)
    ideal = [0.21875 + 0.1875 * cols[0][i] + 0.0625 * cols[1][i] - 0.0625 * cols[2][i] for i in range(4)]
    u = mix.update(0.21875, 0.1875, 0.0625, -0.0625, 0, 0, 0)
    assert [mix.thrust_curve(v) for v in u] == pytest.approx(ideal, abs=1e-12)


@pytest.mark.parametrize("gains, steps", [
    ({}, [0.0]),                                   # first step of dt 0: AttributeError '_ai' (0.0 meant 'recompute')
    ({"kd": 1.0}, [0.004, 0.0]),                   # dt 0 after a sample: ZeroDivisionError in the backward difference
    ({"ff": 1.0}, [-710.0]),                       # negative dt: OverflowError in exp(-F_f dt)
    ({}, [-15.0]),                                 # negative dt: OverflowError in exp(-w_c dt), w_c 50
    ({"ki": 1.0}, [INF]),                          # dt inf: integral 0 * inf, NaN output and state
])
def test_pid_clamps_any_dt(gains, steps):
    pid = PID(1.0, **gains)
    for dt in steps:
        assert pid.update(0.5, 0.0, dt) == pytest.approx(0.5 * (1.0 + gains.get("ki", 0.0) * min(max(dt, 1e-6), 0.5)))


@pytest.mark.parametrize("ff, dt", [(0.03125, 1e-6), (1e-20, 0.004), (5e-324, 0.004)])
def test_pid_integral_exact_for_small_forgetting_factor(ff, dt):
    # counter-example: F_f 0.03125, dt 1e-6 gave 9.99999983264388e-07 (1 - exp lost digits); F_f dt < ~1e-17 gave 0
    x = ff * dt
    assert PID(0.0, ki=1.0, ff=ff).update(1.0, 0.0, dt) == pytest.approx(dt * (-math.expm1(-x) / x if x else 1.0),
                                                                       rel=1e-15, abs=0.0)


def test_pid_refuses_nan_keeping_its_state():
    # counter-example: update(nan, 0, 0.004) returned NaN (clamp passes it) and left the integral NaN
    pid = PID(1.0, ki=1.0, out_min=-1.0, out_max=1.0)
    pid.update(0.2, 0.0, 0.004)
    before = pid_state(pid)
    with pytest.raises(NonFiniteInput):
        pid.update(NAN, 0.0, 0.004)
    assert pid_state(pid) == before


def test_pid_after_a_huge_input_refuses_what_would_overflow_then_recovers():
    # counter-example of the property test's first oracle: K_D 1, measurement 1.8e302, then (0, 0) with dt 0
    # (clamped to 1e-6): the difference quotient overflows. Refused with the state unchanged -- a small input may
    # be refused after a huge one (fcc/finite.py) -- and the next step of 4 ms is taken
    pid = PID(0.0, kd=1.0, wc=1.0)
    pid.update(0.0, 1.797693134862316e+302, 0.004)
    before = pid_state(pid)
    with pytest.raises(NonFiniteInput):
        pid.update(0.0, 0.0, 0.0)
    assert pid_state(pid) == before
    assert math.isfinite(pid.update(0.0, 0.0, 0.004))


def test_attitude_refuses_an_overflowing_error_keeping_its_state():
    # counter-example: pitch command 7.19e305, pitch -1.79e308 (K_P = K_I = 1, F_f 0): the pitch integral went inf
    att = attitude.AttitudeController(params(ATT_P_KP=1.0, ATT_P_KI=1.0, ATT_P_FF=0.0, ATT_P_KD=0.0))
    with pytest.raises(NonFiniteInput):
        att.update(0.0, 7.19077253944917e+305, 0.0, 0.0, -1.7905023623228666e+308, 0.0, 0.0, 0.0, 0.004)
    assert att.pitch.i == 0.0 and att.pitch.x is None


@pytest.mark.parametrize("where", [0, 3, 4])
def test_attitude_refuses_nan_and_inf_angles(where):
    # counter-examples: roll or pitch inf raised ValueError (math domain) from sin/tan; a NaN command gave NaN
    args = [0.0] * 8
    args[where] = INF if where else NAN
    with pytest.raises(NonFiniteInput):
        attitude.AttitudeController(params()).update(*args, 0.004)


@pytest.mark.parametrize("yaw, ff", [(INF, 0.0), (0.0, NAN)])
def test_heading_rate_refuses_nan_and_inf(yaw, ff):
    # counter-examples: yaw inf raised ValueError from math.remainder; a NaN feed-forward returned NaN
    with pytest.raises(NonFiniteInput):
        attitude.AttitudeController(params()).heading_rate(0.0, yaw, ff)


@pytest.mark.parametrize("cls", [fl_accel.FLAccelController, ffpid_accel.FFPIDAccelController])
@pytest.mark.parametrize("where, bad", [(0, NAN), (6, INF), (7, INF)])
def test_accel_controllers_refuse_nan_and_inf_keeping_their_state(cls, where, bad):
    # counter-examples: a NaN command gave NaN roll/pitch and a NaN thrust state; roll/pitch inf: ValueError from cos
    ctrl = cls(params())
    ctrl.reset(0.5)
    args = [0.0] * 9
    args[where] = bad
    before = repr(vars(ctrl))
    with pytest.raises(NonFiniteInput):
        ctrl.update(*args, 0.004)
    assert repr(vars(ctrl)) == before


def test_fl_clamps_an_infinite_dt():
    # counter-example: dt inf made the thrust integrator inf * 0 = NaN
    fl = fl_accel.FLAccelController(params())
    fl.reset(0.5)
    assert all(map(math.isfinite, fl.update(0, 0, 0, 0, 0, 0, 0, 0, 0, INF)))


def test_thrust_vector_attitude_limits_roll_as_well_as_pitch():
    # counter-example: FL_TILT_MAX 5 deg, attitude(0, 1, 1) (a vector no limit had clamped) gave roll 45 deg
    fl = fl_accel.FLAccelController(params(FL_TILT_MAX=5.0))
    roll, pitch, _ = fl.attitude(0.0, 1.0, 1.0, 0.0, 0.0)
    assert roll == pytest.approx(math.radians(5.0)) and pitch == 0.0


@pytest.mark.parametrize("state", [
    (0, 0, 0, 0, 4.49423283715579e+307, 0, NAN, NAN),   # velocity-only: -K_D v overflowed, hypot inf, 0 * inf = NaN
    (NAN, 0, 0, 0, 0, 0, 0.0, NAN),                     # NaN measured position with its set point set: NaN output
])
def test_position_pd_refuses_overflow_and_nan(state):
    pd = position.PositionController(params(POS_H_WN=2.0, POS_H_ZETA=1.0))
    *pos_vel, x_sp, v_sp = state
    with pytest.raises(NonFiniteInput):
        pd.update(*pos_vel, x_sp, NAN, NAN, v_sp, NAN, NAN, 0, 0, 0)


def nav_target(**kw):
    t = dict(x=NAN, y=NAN, z=NAN, vx=0.0, vy=0.0, vz=0.0, yaw=0.0, speed_h=0.0, speed_up=0.0, speed_down=0.0,
             speed_end=0.0, from_x=NAN, from_y=NAN)
    return NavTarget(**{**t, **kw})


@pytest.mark.parametrize("steps", [
    [INF],                 # velocity mode, dt inf: NaN velocity
    [0.004, 0.0],          # dt 0: ZeroDivisionError in the jerk j/dt
    [0.004, -0.004],       # dt < 0: negative jerk limit, j = 0 > it, ZeroDivisionError in j_max / j
])
def test_guidance_clamps_any_dt(steps):
    ref = guidance.Reference(ParamStore(collect([guidance.PARAMS])))
    for dt in steps:
        ref.update(nav_target(), SimpleNamespace(x=0.0, y=0.0, z=0.0), dt)
    assert all(map(math.isfinite, (ref.vx, ref.vy, ref.vz, ref.ax, ref.ay, ref.az, ref.jx, ref.jy)))


def test_guidance_refuses_a_nan_speed():
    # counter-example: a NaN speed was not refused; speed_end NaN, dropped by min(), left the reference
    # oscillating about a 10 m target (x 6.4 m, vx -3.2 m/s after 30 s) instead of braking onto it
    ref = guidance.Reference(ParamStore(collect([guidance.PARAMS])))
    before = repr(vars(ref))
    with pytest.raises(NonFiniteInput):
        ref.update(nav_target(x=10.0, y=0.0, z=0.0, speed_h=5.0, speed_up=1.0, speed_down=1.0, speed_end=NAN),
                   SimpleNamespace(x=0.0, y=0.0, z=0.0), 0.02)
    assert repr(vars(ref)) == before
