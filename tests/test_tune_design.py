"""Steps 2, 3 and 5 of the seed-004 procedure: the optimiser (seed 002 Complex-RF), the gain
designs on the default plants of docs/control_design.md, and the parameter file."""
import math

import control as ct
import numpy as np
import pytest
from scipy import optimize

from fcc.airframes import load_airframe
from fcc.multirotor.control import fl_accel
from fcc.multirotor.control.position import PositionController
from fcc.estimation.accel_observer import AccelObserver
from fcc.params import ParamStore
from gcs_tools.param_client import read_file
from gcs_tools.missionfile import float32
from gcs_tools.tune import design, paramfile, pipeline, report
from sitl import tune_truth as truth
from gcs_tools.tune.complex_rf import complex_rf
from vocab.params import collect
from test_control import PLANTS, S, attitude_loops, axis_plant, check_margins, params, pid_tf

# --- Complex-RF (seed 002, Appendix E) --------------------------------------------------------

def quadratic(x):
    return (x[0] - 0.3) ** 2 + 2 * (x[1] + 0.5) ** 2 + 0.5 * (x[2] - 0.1) ** 2 + 1.0


def test_complex_rf_finds_a_known_minimum_reproducibly():
    r = complex_rf(quadratic, [-1] * 3, [1] * 3, rng=0, tol_func=1e-8, tol_x=1e-6)
    assert r.success and r.nfev <= 500
    assert r.x == pytest.approx([0.3, -0.5, 0.1], abs=2e-3) and r.fun == pytest.approx(1.0, abs=1e-5)
    again = complex_rf(quadratic, [-1] * 3, [1] * 3, rng=0, tol_func=1e-8, tol_x=1e-6)
    assert np.array_equal(again.x, r.x)                     # seeded: the same run


def test_complex_rf_on_rosenbrock_against_scipy():
    """Rosenbrock's valley in [-2, 2]^2: Complex-RF, Nelder-Mead and differential evolution
    all end at (1, 1); the evaluations each needed are what differ."""
    r = complex_rf(optimize.rosen, [-2, -2], [2, 2], rng=0, max_evals=3000, tol_func=1e-12, tol_x=1e-8)
    nm = optimize.minimize(optimize.rosen, [-1.2, 1.0], method="Nelder-Mead",
                           options=dict(xatol=1e-8, fatol=1e-12))
    de = optimize.differential_evolution(optimize.rosen, [(-2, 2)] * 2, seed=0, tol=1e-12)
    for x in (r.x, nm.x, de.x):
        assert x == pytest.approx([1.0, 1.0], abs=1e-3)
    assert r.fun < 1e-8 and r.nfev < 1500                 # ~850 here; NM ~ 200, DE ~ 4000


def test_complex_rf_implicit_constraint():
    """Box's rule: min |x|^2 subject to x0 + x1 >= 1 -> (0.5, 0.5), on the boundary."""
    r = complex_rf(lambda x: x @ x, [-2, -2], [2, 2], feasible=lambda x: x[0] + x[1] >= 1.0,
                   x0=[1.0, 1.0], rng=1, max_evals=2000, restarts=3, tol_func=1e-10, tol_x=1e-8)
    assert r.x[0] + r.x[1] >= 1.0 and r.x == pytest.approx([0.5, 0.5], abs=0.02)
    assert np.all(r.history_x.sum(axis=1) >= 1.0)           # never evaluated outside
    with pytest.raises(ValueError):
        complex_rf(quadratic, [1, 1, 1], [0, 2, 2])


# --- building blocks ------------------------------------------------------------------------

def test_fast_margins_equal_python_control():
    for airframe in ("quad_x", "x8"):
        for axis in "RP":
            for loop in attitude_loops(airframe, axis)[:2]:
                gm, pm, _, w_gm, w_pm, _ = ct.stability_margins(loop)
                assert design.fast_margins(*design.tf_poly(loop)) == pytest.approx((gm, pm, w_gm, w_pm), rel=1e-9)


def test_ise_is_the_integral_of_the_squared_step_error():
    p = params()
    g = axis_plant("quad_x", 1)
    m = design._Loops(*design.tf_poly(ct.feedback(g, p["MIX_RATE_Q"])), p["MIX_RATE_Q"], "pid", 0.1, 80.0)
    x = [p["ATT_P_KP"], p["ATT_P_KI"], p["ATT_P_KD"]]
    t = np.arange(0.0, 60.0, 1e-3)
    _, y = ct.step_response(ct.tf(*m.loops(x)[1]), t)
    e2 = (1.0 - y) ** 2
    assert design._ise(m, x, None, 0.004) == pytest.approx(np.trapezoid(e2, t), rel=1e-4)
    assert design._ise(m, x, 60.0, 0.004) == pytest.approx(np.trapezoid(e2, t), rel=0.03)   # sampled sum


def test_perturbed_models():
    p = params()
    kw = p["MIX_RATE_Q"]
    h = ct.feedback(axis_plant("quad_x", 1), kw)
    models = dict((label, (n, d)) for label, n, d in design.perturbed_models(h, kw))
    assert list(models) == ["nominal", "gain +10%", "gain -10%", "time +10%", "time -10%"]
    g0 = ct.tf(*design.open_loop_from_rate_stabilised(h, kw))
    g1 = ct.tf(*design.open_loop_from_rate_stabilised(models["gain +10%"], kw))
    w = np.array([1.0, 10.0, 50.0])
    assert g1(1j * w) == pytest.approx(1.1 * g0(1j * w), rel=1e-6)           # the bare vehicle x 1.1
    g2 = ct.tf(*design.open_loop_from_rate_stabilised(models["time +10%"], kw))
    assert g2(1j * w / 1.1) == pytest.approx(g0(1j * w), rel=1e-6)           # time constants x 1.1


# --- designs on the default plants (docs/control_design.md) ----------------------------------

def plant(airframe, axis):
    p = params(airframe)
    kw = p[("MIX_RATE_P", "MIX_RATE_Q", "MIX_RATE_R")[axis]]
    g = axis_plant(airframe, axis)
    return g, kw, ct.feedback(g, kw)


@pytest.fixture(scope="module")
def designs():
    out = {}
    for airframe, axis in (("quad_x", 0), ("quad_x", 1)):
        _, kw, h = plant(airframe, axis)
        out[airframe, axis] = design.design_attitude_pid(h, kw)
    _, kw, h = plant("quad_x", 1)
    out["robust"] = design.design_attitude_pid(h, kw, robust=True, perturb="gain")   # seed 002's 3 systems
    _, kw, h = plant("quad_x", 2)
    out["yaw"] = design.design_yaw_ffpi(h, kw)
    out["yaw robust"] = design.design_yaw_ffpi(h, kw, robust=True, perturb="gain")
    return out


def angle_loops(d, g, kw):
    """The loops exactly as tests/test_control.py builds them for the FCC's gains."""
    c = pid_tf(d.kp, d.ki, d.ff, d.kd, d.wc)
    return (kw + c / S) * g, c * ct.feedback(g, kw) / S


@pytest.mark.parametrize("key", [("quad_x", 0), ("quad_x", 1)])
def test_designed_attitude_pid_meets_the_design_rules(designs, key):
    d = designs[key]
    g, kw, _ = plant(*key)
    for loop in angle_loops(d, g, kw):
        check_margins(loop)                                   # PM >= 45 deg, GM >= 6 dB, stable
    rep = d.reports["nominal"]
    assert rep["motor input"]["pm_deg"] == pytest.approx(45.0, abs=1.0)   # the margin binds there
    assert rep["step"]["Overshoot"] < 15.0 and rep["step"]["RiseTime"] < 1.0
    # near the hand design of docs/control_design.md (quad pitch 0.51 / 0.10 / 0.048)
    assert 0.5 < d.kp / params(key[0])[f"ATT_{'RP'[key[1]]}_KP"] < 2.0


def test_complex_rf_design_compared_with_scipy_optimisers(designs):
    _, kw, h = plant("quad_x", 1)
    crf = designs["quad_x", 1]
    nm = design.design_attitude_pid(h, kw, method="nelder-mead")
    de = design.design_attitude_pid(h, kw, method="differential_evolution", max_evals=900)
    best = min(nm.cost, de.cost)
    assert crf.cost <= 1.02 * best, (crf.cost, nm.cost, de.cost)
    assert crf.kp == pytest.approx(nm.kp, rel=0.1) and crf.kd == pytest.approx(nm.kd, rel=0.1)


def test_robust_design_keeps_the_margins_on_the_perturbed_plants(designs):
    _, kw, h = plant("quad_x", 1)
    robust, nominal = designs["robust"], designs["quad_x", 1]

    def worst_pm(d):
        pms = []
        for label, n, dd in design.perturbed_models(h, kw, kind="gain"):
            rep = design.evaluate_design(d, (n, dd), kw)
            pms.append(min(rep["angle loop"]["pm_deg"], rep["motor input"]["pm_deg"]))
            assert rep["angle loop"]["gm_db"] >= (6.0 if d is robust else 0.0)
        return min(pms)

    assert worst_pm(robust) >= 45.0 > worst_pm(nominal)        # nominal: 43 deg at +10 % gain
    assert set(robust.ise) == {"nominal", "gain +10%", "gain -10%"}
    assert robust.cost == pytest.approx(sum(robust.ise.values()))


def test_designed_yaw_ffpi(designs):
    g, kw, h = plant("quad_x", 2)
    for d in (designs["yaw"], designs["yaw robust"]):
        assert d.kff == pytest.approx(1.0 / h.dcgain(), rel=1e-9)    # K_FF = 1/H(0) ~ K_w
        assert d.kff == pytest.approx(kw, rel=0.02)
        check_margins((kw + pid_tf(d.kp, d.ki, d.ff)) * g)            # as test_yaw_rate_loop_margins
        check_margins(pid_tf(d.kp, d.ki, d.ff) * h)
    for label in ("gain +10%", "gain -10%"):
        m = designs["yaw robust"].reports[label]
        assert m["motor input"]["pm_deg"] >= 45.0 and m["motor input"]["gm_db"] >= 6.0


def test_yaw_ki_floor_keeps_an_integral_and_the_margins(designs):
    """The reference-step ISE drives the yaw K_I to its bound; ``ki_min`` keeps one (for
    torque offsets) and the design still meets the rules, at a higher ISE."""
    g, kw, h = plant("quad_x", 2)
    free = designs["yaw"]
    floor = max(10.0 * free.ki, 0.05)
    kept = design.design_yaw_ffpi(h, kw, ki_min=floor)
    assert kept.ki >= floor - 1e-12
    check_margins((kw + pid_tf(kept.kp, kept.ki, kept.ff)) * g)
    check_margins(pid_tf(kept.kp, kept.ki, kept.ff) * h)
    assert kept.cost >= free.cost


def test_designs_on_the_papers_table7_models():
    """From the identified models alone (no K_w: only the angle / rate loop is broken),
    with one FCC sample of delay (Pade): Table 7 pitch and yaw."""
    delay = ct.tf(*ct.pade(0.004, 2))
    h = ct.tf([22.19, 949.3], [1.0, 10.36, 362.4])
    d = design.design_attitude_pid(h, delay=0.004)
    check_margins(pid_tf(d.kp, d.ki, d.ff, d.kd, d.wc) * h * delay / S)
    r = ct.tf([69.94], [1.0, 12.87])
    y = design.design_yaw_ffpi(r, delay=0.004)
    assert y.kff == pytest.approx(12.87 / 69.94)
    check_margins(pid_tf(y.kp, y.ki, y.ff) * r * delay)


def test_design_report_png(designs, tmp_path):
    png = report.plot_designs({"pitch": designs["quad_x", 1], "pitch robust": designs["robust"],
                               "yaw rate": designs["yaw robust"]}, tmp_path / "designs.png")
    assert png.stat().st_size > 50_000


# --- step 5 ---------------------------------------------------------------------------------

def test_observer_gain_gives_the_error_bandwidth_in_the_fcc_observer():
    """Eq. 30 through fcc/estimation/accel_observer.py: the error decays as exp(-w_obs t)."""
    c, w_obs, dt = 0.2313, 15.0, 0.004
    gain = design.observer_gain(c, w_obs)
    assert gain == pytest.approx(w_obs - c)
    p = {"MDL_C_THR": 18.85, "MDL_C_LON": c, "MDL_C_LAT": c, "MDL_C_DOWN": 0.1166,
         "OBS_L_H": gain, "OBS_L_V": 20.0}
    obs = AccelObserver(p)
    a0 = 2.0                                   # decelerating by drag at constant thrust
    obs.update(a0 + 1.0, 0.0, 0.0, 0.5, 0.0, 0.0, dt)   # start with a 1 m/s^2 error
    t = np.arange(1, 200) * dt
    err = []
    for tk in t:
        a = a0 * math.exp(-c * tk)
        err.append(obs.update(a, 0.0, 0.0, 0.5, 0.0, 0.0, dt)[0] - a)
    tau = t[np.argmax(np.array(err) < math.exp(-1.0))]
    assert tau == pytest.approx(1.0 / w_obs, rel=0.08)
    with pytest.raises(ValueError):
        design.observer_gain(0.3, 0.2)


def test_fl_pi_from_bandwidth_reproduces_the_fcc_defaults_and_eq21():
    p = {q.name: q.default for q in fl_accel.PARAMS}
    assert design.fl_pi_gains(p["FL_H_KP"]) == pytest.approx((p["FL_H_KP"], p["FL_H_KI"], p["FL_H_FF"]))
    assert design.fl_pi_gains(p["FL_V_KP"]) == pytest.approx((p["FL_V_KP"], p["FL_V_KI"], p["FL_V_FF"]))
    # K_I = 0: Eq. 21 is K_P/(s + K_P); its -3 dB (not -3.01 dB) frequency is 0.9976 K_P
    assert ct.bandwidth(design.fl_closed_loop(*design.fl_pi_gains(3.0))) == pytest.approx(3.0, rel=3e-3)
    kp, ki, ff = design.fl_pi_gains(3.0, ki_ratio=0.1, exact=True)      # with an integral: K_P solved
    assert ct.bandwidth(design.fl_closed_loop(kp, ki, ff)) == pytest.approx(3.0, rel=1e-6)
    assert kp != 3.0 and ki == pytest.approx(0.1 * kp)
    cl = design.fl_closed_loop(kp, ki, ff)                 # Eq. 21 as tests/test_control.py writes it
    eq21 = ct.tf([kp, kp * ff + ki], [1.0, kp + ff, kp * ff + ki])
    w = np.array([0.1, 1.0, 10.0])
    assert cl(1j * w) == pytest.approx(eq21(1j * w))
    # horizontal FL loop around the default quad's attitude closed loop keeps the rules
    rep = design.fl_loop_report(*design.fl_pi_gains(3.0), attitude_loops("quad_x", "P")[2])
    assert rep["pm_deg"] >= 45.0 and rep["gm_db"] >= 6.0 and rep["stable"]


def test_position_pd_matches_the_fcc():
    p = params(POS_H_WN=0.7, POS_H_ZETA=0.9)
    pos = PositionController(p)
    assert design.position_pd(0.7, 0.9) == pytest.approx((pos.kp_h, pos.kd_h))
    rep = design.position_loop_report(0.7, 0.9)            # Eq. 33 with the acceleration loop ~ 1
    assert rep["step"]["Overshoot"] == pytest.approx(
        ct.step_info(ct.tf([1.26, 0.49], [1, 1.26, 0.49]))["Overshoot"], rel=1e-6)


# --- parameter file --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tuned(designs):
    return paramfile.fcc_params(pitch=designs["quad_x", 1], roll=designs["quad_x", 0], yaw=designs["yaw robust"],
                                c_thr=18.9, c_lon=0.24, c_lat=0.22, c_down=0.12, obs_bw_h=20.0, obs_bw_v=20.0,
                                fl_h=design.fl_pi_gains(3.0), fl_v=design.fl_pi_gains(4.0),
                                pos_h=(0.7, 0.9), pos_v=(1.0, 0.9))


def test_fcc_params_names_and_values(tuned, designs):
    assert tuned["ATT_P_KP"] == designs["quad_x", 1].kp and tuned["ATT_R_KD"] == designs["quad_x", 0].kd
    assert tuned["ATT_P_WC"] == 80.0 and tuned["ATT_P_FF"] == 0.1
    assert tuned["YAW_R_KFF"] == designs["yaw robust"].kff
    assert tuned["OBS_L_H"] == pytest.approx(20.0 - 0.23) and tuned["OBS_L_V"] == pytest.approx(20.0 - 0.12)
    assert tuned["POS_V_WN"] == 1.0 and tuned["FL_V_KP"] == 4.0 and tuned["FL_V_KI"] == 0.0
    table = paramfile.fcc_param_table()
    assert set(tuned) <= set(table) and len(tuned) == 30
    only_pitch = paramfile.fcc_params(pitch=designs["quad_x", 1])    # roll = pitch (seed's symmetry)
    assert only_pitch["ATT_R_KP"] == only_pitch["ATT_P_KP"]
    with pytest.raises(ValueError, match="ATT_R_KD"):
        paramfile.check_params({"ATT_R_KD": 5.0})
    with pytest.raises(ValueError, match="not an FCC parameter"):
        paramfile.check_params({"ATT_X_KP": 1.0})


def test_param_files_round_trip_through_the_fcc_loaders(tuned, tmp_path):
    table = collect(__import__("fcc.app", fromlist=["PARAM_GROUPS"]).PARAM_GROUPS)
    airframe = load_airframe("quad_x").params
    # the FCC's own state file: loaded at boot by ParamStore, as fcc/app.py does
    state = tmp_path / "state" / "0"
    state.mkdir(parents=True)
    assert paramfile.write_param_file(state / "params.json", tuned) == "json"
    store = ParamStore(table, airframe, path=str(state / "params.json"))
    assert {k: store[k] for k in tuned} == tuned
    # QGC file for `gcs params load` (values travel as float32)
    assert paramfile.write_param_file(tmp_path / "tuned.params", tuned) == "qgc"
    entries = read_file(tmp_path / "tuned.params")
    assert {name: float32(value) for _, name, value in entries} == {k: float32(v) for k, v in tuned.items()}
    assert paramfile.read_param_file(tmp_path / "tuned.params").keys() == tuned.keys()
    # an airframe [params] table
    paramfile.write_param_file(tmp_path / "tuned.toml", tuned, comment="tuned by gcs_tools.tune")
    back = paramfile.read_param_file(tmp_path / "tuned.toml")
    assert back == tuned
    assert {k: ParamStore(table, back)[k] for k in tuned} == tuned


# --- the simulator's truth -------------------------------------------------------------------

def test_truth_matches_the_design_document():
    quad, x8 = truth.axis_constants("quad_x"), truth.axis_constants("x8")
    assert [round(quad[a]["b"], 1) for a in ("roll", "pitch", "yaw")] == [213.6, 126.2, 30.7]
    assert [round(x8[a]["b"], 1) for a in ("roll", "yaw")] == [199.5, 9.5]
    assert truth.true_drag("quad_x")["MDL_C_THR"] == pytest.approx(4 * 7.07 / 1.5)
    p = params()
    m = truth.true_rate_model("pitch", p["MIX_RATE_Q"])
    g = axis_plant("quad_x", 1)
    assert m["dc_gain"] == pytest.approx(ct.feedback(g, p["MIX_RATE_Q"]).dcgain(), rel=0.01)  # + rot damping
    tau = PLANTS["quad_x"]["tau"]
    assert m["tau"] == pytest.approx(sum(tau) / 2)
    rows = truth.compare({"MDL_C_LON": 0.24, "dc_gain": 12.0}, {"MDL_C_LON": 0.2313, "dc_gain": m["dc_gain"]})
    assert rows[0]["error_pct"] == pytest.approx(100 * (0.24 / 0.2313 - 1))
    assert "| MDL_C_LON | 0.24 | 0.2313 | +3.8 % |" in pipeline.markdown_table(rows)
