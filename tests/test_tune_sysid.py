"""Step 1 of the seed-004 procedure (Appendix A): identification on synthetic logs with known answers.

The paper's Table 7 transfer functions are simulated at the FCC's 250 Hz,
driven by 3-2-1-1 multisteps and a chirp, with white measurement noise of
the variance the paper's MSE suggests; the fit must give them back.
"""
import numpy as np
import pytest
from scipy import signal

from gcs_tools.tune import report, sysid

DT = 0.004
PITCH = ([22.19, 949.3], [1.0, 10.36, 362.4])     # Table 7, MSE 0.06239
YAW = ([69.94], [1.0, 12.87])                      # Table 7, MSE 0.0713


def excitation(t):
    """Two 3-2-1-1 multisteps (0.1 s and 0.15 s units, the second reversed), then a
    0.2-8 Hz logarithmic chirp over 20 s: the flight-test manoeuvres."""
    return (sysid.multistep_3211(t, 0.1, 0.3, 1.0) + sysid.multistep_3211(t, 0.15, -0.3, 4.0)
            + sysid.chirp(t, 0.2, 8.0, 20.0, 0.2, 8.0))


def log(model, sigma, seed, t_end=30.0, delay=0.0, offset=0.0):
    t = np.arange(0.0, t_end, DT)
    u = excitation(t) + offset
    y = sysid.simulate_tf(*model, DT, u - offset, delay)
    return t, u, y + np.random.default_rng(seed).normal(0.0, sigma, len(t))


def rel(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)) / np.abs(np.asarray(b))


def test_zoh_simulation_is_exact_including_fractional_delay():
    """Against scipy's lsim on a 100x finer grid with the held, delayed input."""
    t = np.arange(0.0, 0.6, DT)
    u = np.sign(np.sin(2 * np.pi * 2.3 * t))
    fine = np.arange(0.0, 0.6, DT / 100)
    for delay in (0.0, 0.008, 0.0062):
        idx = np.floor((fine - delay) / DT + 1e-6).astype(int)
        u_fine = np.where(idx >= 0, u[np.clip(idx, 0, len(u) - 1)], 0.0)
        _, y_fine, _ = signal.lsim(PITCH, u_fine, fine, interp=False)
        y = sysid.simulate_tf(*PITCH, DT, u, delay, steady_start=False)
        # exact up to the fine grid's resolution of the fractional delay (dt/100)
        assert np.max(np.abs(y - y_fine[::100])) < 2e-3, delay


def test_table7_pitch_recovered(tmp_path):
    sigma = 0.25                   # MSE 0.0625 ~ the paper's 0.06239
    t, u, y = log(PITCH, sigma, seed=1)
    fit = sysid.fit_pitch_roll(t, u, y)
    assert fit.success
    assert np.all(rel(fit.num, PITCH[0]) < 0.03), fit.text()     # 22.59, 955.8 of 22.19, 949.3
    assert np.all(rel(fit.den[1:], PITCH[1][1:]) < 0.02), fit.text()   # 10.40, 364.8 of 10.36, 362.4
    assert fit.mse == pytest.approx(sigma ** 2, rel=0.03)        # the noise is all that is left
    wn, zeta = fit.wn_zeta
    assert wn == pytest.approx(np.sqrt(362.4), rel=0.01) and zeta == pytest.approx(10.36 / 2 / np.sqrt(362.4), rel=0.03)
    png = report.plot_tf_fit(fit, tmp_path / "pitch.png", "pitch", "delta_ele")
    assert png.stat().st_size > 20_000


def test_table7_yaw_recovered():
    sigma = 0.267                  # MSE 0.0713
    t, u, y = log(YAW, sigma, seed=2)
    fit = sysid.fit_yaw(t, u, y)
    assert np.all(rel(fit.num, YAW[0]) < 0.03) and rel(fit.den[1], YAW[1][1]) < 0.03, fit.text()
    assert fit.mse == pytest.approx(sigma ** 2, rel=0.03)
    assert fit.dc_gain == pytest.approx(69.94 / 12.87, rel=0.02)


def test_delay_and_trim_offset_fitted_with_dropped_samples():
    """A 20 ms delay (e.g. motor lag read as dead time), a trim offset on the
    input, and a log that lost 5 % of its samples (non-uniform time)."""
    t, u, y = log(YAW, 0.1, seed=3, delay=0.02, offset=0.05)
    keep = np.random.default_rng(4).random(len(t)) > 0.05
    keep[:2] = keep[-1] = True
    fit = sysid.fit_yaw(t[keep], u[keep], y[keep], delay=None, offset=True)
    assert fit.dt == pytest.approx(DT)
    assert fit.delay == pytest.approx(0.02, abs=0.002)
    assert fit.offset == pytest.approx(0.05, abs=0.005)
    assert np.all(rel(fit.num, YAW[0]) < 0.05) and rel(fit.den[1], YAW[1][1]) < 0.05, fit.text()


def test_equation_error_start_and_tf_text():
    t, u, y = log(PITCH, 0.25, seed=5)
    fit = sysid.fit_pitch_roll(t, u, y)
    b, a = fit.initial                      # the SVF guess is already in the neighbourhood
    assert np.all(rel(a[1:], PITCH[1][1:]) < 0.2) and rel(b[-1], PITCH[0][-1]) < 0.2
    assert sysid.tf_text(*PITCH) == "(22.19 s + 949.3) / (s^2 + 10.36 s + 362.4)"
    g = fit.to_control(extra_delay=DT)
    assert g.dcgain() == pytest.approx(fit.dc_gain, rel=1e-9)


def test_bad_input_refused():
    t = np.arange(0.0, 1.0, DT)
    with pytest.raises(ValueError, match="does not vary"):
        sysid.fit_yaw(t, np.zeros_like(t), np.zeros_like(t))
    with pytest.raises(ValueError, match="increasing"):
        sysid.fit_yaw(t[::-1], t, t)


def sim_log(vehicle, axis, amplitude, t_end=30.0):
    """The simulator's rigid body (sim_bridge.dynamics.multirotor) flown open loop through the FCC's
    mixer with its rate feedback, high up (no ground in reach), one axis excited."""
    from fcc.airframes import load_airframe
    from fcc.multirotor.control.mixer import Mixer
    from sim_bridge.dynamics.multirotor import Multirotor
    from sim_bridge.vehicle import load_vehicle
    from test_control import params
    p = params(vehicle)
    body, mixer = Multirotor(load_vehicle(vehicle)), Mixer(load_airframe(vehicle).rotors, p)
    body.reset(position=(0.0, 0.0, -20000.0))
    hover = 9.80665 / p["MDL_C_THR"]
    for _ in range(1000):                                   # motors up to hover speed
        body.step(DT, mixer.update(hover, 0.0, 0.0, 0.0, *body.omega), (0.0, 0.0, 0.0))
    t = np.arange(0.0, t_end, DT)
    u = amplitude * excitation(t) / 0.3
    y = np.empty_like(t)
    for k in range(len(t)):
        y[k] = body.omega[axis]
        delta = [0.0, 0.0, 0.0]
        delta[axis] = u[k]
        body.step(DT, mixer.update(hover, *delta, *body.omega), (0.0, 0.0, 0.0))
    return t, u, y, p[("MIX_RATE_P", "MIX_RATE_Q", "MIX_RATE_R")[axis]]


def test_simulator_vehicle_identified_against_its_true_constants():
    """End to end on the simulator's physics (motor lags up/down, rotor speed squared,
    rate damping): the Table 7 structures recover the rate-stabilised vehicle that
    sitl.tune_truth derives from the vehicle file -- the DC gain exactly, w_n and
    zeta within the mean-lag approximation; yaw first order with a delay for the lag."""
    from gcs_tools.tune.pipeline import markdown_table
    from sitl import tune_truth as truth
    fits, kw = {}, {}
    for vehicle, axis, name in (("quad_x", 1, "pitch"), ("x8", 1, "pitch"), ("quad_x", 2, "yaw")):
        t, u, y, kw_axis = sim_log(vehicle, axis, 0.05 if axis < 2 else 0.2)
        fit = sysid.fit_tf(t, u, y, 1, 2) if axis < 2 else sysid.fit_yaw(t, u, y, delay=None)
        rows = {r["quantity"]: r for r in truth.identified_vs_true({name: fit}, {name: kw_axis}, vehicle=vehicle)}
        assert abs(rows[f"{name} dc_gain"]["error_pct"]) < 1.5, (vehicle, rows)
        if axis < 2:
            assert abs(rows[f"{name} wn"]["error_pct"]) < 3 and abs(rows[f"{name} zeta"]["error_pct"]) < 4, rows
            assert fit.mse < 1e-4                           # nearly linear at this amplitude
        else:
            assert 0.01 < fit.delay < 0.03                   # the motor lag, as dead time
        fits[vehicle, name], kw[vehicle, name] = fit, kw_axis
    table = markdown_table(truth.identified_vs_true({"pitch": fits["quad_x", "pitch"]},
                                                          {"pitch": kw["quad_x", "pitch"]}))
    assert table.count("\n") == 4 and "pitch dc_gain" in table
