"""``gcs tune``: the whole seed-004 procedure on a synthetic FCC flight log with known answers.

The log is what the identification flight writes (fcc/logger.py at 250 Hz,
fcc/control/sysid.py excitations, ``param.*`` at the end): the FCC's own
attitude controller (fcc/multirotor/control/attitude.py, the airframe's gains) flies the
rate-stabilised quad_x -- the Table 7 structures with the coefficients
sitl.tune_truth derives from sim_bridge/vehicles/quad_x.toml and the
MIX_RATE_* gains (roll/pitch second order, yaw first order), a trim torque
offset on pitch -- closed loop, with sensor noise on rates and angles and the
excitation added at the mixer input. The translational motion is Eq. 2-4
with the vehicle's true C_thr and drag: a hover, then attitude and throttle
manoeuvres, then the roll, pitch (chirp + 3-2-1-1), yaw and thrust
excitations. The thrust follows the throttle through the vehicle's mean
motor lag (one linear first-order lag). The flown drag constants are
deliberately off, so the tuned file has to change them.
"""
from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest
from scipy import signal

from conftest import inst
from fcc.airframes import load_airframe
from fcc.app import PARAM_GROUPS
from fcc.control import sysid as fcc_sysid
from fcc.multirotor.control.attitude import AttitudeController
from fcc.model import G, thrust_accel
from fcc.params import ParamStore
from gcs_tools.cli import main
from gcs_tools.tune import paramfile, pipeline
from sitl import tune_truth as truth
from sitl.cli import main as sitl_main
from vocab import ports
from vocab.params import collect

DT = 0.004
VEHICLE = "quad_x"
FLOWN_OFF = dict(MDL_C_LON=0.30, MDL_C_LAT=0.28, MDL_C_DOWN=0.20, LOG_RATE_HZ=250.0)
PITCH_TRIM = 0.012                   # torque offset the pitch trim must take up (mixer-input units)
# excitations: (start s, axis, signal, amplitude, duration s, f0 Hz or unit s, f1 Hz)
SCHEDULE = ((46.0, 1, 0, 0.05, 12.0, 0.3, 6.0),
            (60.0, 2, 0, 0.05, 12.0, 0.3, 6.0),
            (72.2, 2, 2, 0.05, 5.0, 0.1, 0.0),           # 0.2 s after the chirp: joined to it
            (80.0, 3, 0, 0.15, 12.0, 0.3, 6.0),
            (94.0, 4, 0, 0.05, 12.0, 0.3, 10.0))
T_END = 110.0
K_V, K_Z = 0.1, 1.0                  # velocity hold outside the manoeuvres: rad per m/s, 1/s


def flown_params():
    store = ParamStore(collect(PARAM_GROUPS), load_airframe(VEHICLE).params)
    for name, value in FLOWN_OFF.items():
        store.set(name, value, persist=False)
    return {name: store[name] for name in collect(PARAM_GROUPS)}


def _plant(axis, kw):
    m = truth.true_rate_model(axis, kw, VEHICLE)
    a, b, c, d = signal.tf2ss(m["num"], m["den"])
    ad, bd, cd, _, _ = signal.cont2discrete((a, b, c, d), DT, "zoh")
    return ad, bd[:, 0], cd[0], m


def synthetic_log(seed=0, rate_noise=0.02, angle_noise=0.002, acc_noise=0.3, vel_noise=0.03, schedule=SCHEDULE,
                  t_end=T_END, with_params=True):
    """The arrays of an fcc_log.npz (see the module docstring)."""
    rng = np.random.default_rng(seed)
    p = flown_params()
    ctrl = AttitudeController(p)
    plants = [_plant(a, p[k]) for a, k in (("roll", "MIX_RATE_P"), ("pitch", "MIX_RATE_Q"), ("yaw", "MIX_RATE_R"))]
    trim = np.array([0.0, PITCH_TRIM, 0.0])
    c_true = truth.true_drag(VEHICLE)
    c_thr, c_d = c_true["MDL_C_THR"], (c_true["MDL_C_LON"], c_true["MDL_C_LAT"], c_true["MDL_C_DOWN"])
    lag = math.exp(-DT / truth.true_thrust_model(VEHICLE)["tau"])
    t = np.arange(0.0, t_end, DT)
    n = len(t)

    def wander(scale, f_max, k=6):
        out = sum(np.sin(2 * np.pi * rng.uniform(0.02, f_max) * t + rng.uniform(0, 2 * np.pi)) for _ in range(k))
        return scale * out / 3.0

    manoeuvre = np.clip((t - 12.0) / 3.0, 0.0, 1.0) * np.clip((42.0 - t) / 3.0, 0.0, 1.0)
    roll_sp, pitch_sp = manoeuvre * wander(0.3, 0.15), manoeuvre * wander(0.3, 0.15)
    yaw_rate_sp = manoeuvre * wander(0.5, 0.05)
    thr_extra = manoeuvre * wander(0.15, 0.08)
    state = np.where(t < 2.0, 1, np.where(t < 3.0, 3, np.where(t < t_end - 3.0, 2, np.where(t < t_end - 2.0, 4, 1))))
    exc = np.zeros((n, 4))
    sid = []                            # (k, axis, signal, active, value) rows as the logger writes them
    for start, axis, sig, amp, dur, f0, f1 in schedule:
        ks = np.flatnonzero((t >= start) & (t < start + dur))
        chirp = sig == 0
        for k in ks:
            v = amp * fcc_sysid.excitation(sig, t[k] - start, dur, f0 if chirp else 0.0, f1, 0.0 if chirp else f0)
            exc[k, axis - 1] = v
            sid.append((k, axis, sig, 1.0, v))
        sid.append((ks[-1] + 1, axis, sig, 0.0, 0.0))
    # one tick at a time: the FCC's attitude controller around the three rate-stabilised axes,
    # outside the manoeuvres a velocity hold (the position loop's part) for the attitude and
    # throttle, and Eq. 2-4 in still air with the attitude and thrust held over the tick
    hold = 1.0 - manoeuvre
    ang_noise = rng.normal(0.0, angle_noise, (n, 3))
    rate_noise_k = rng.normal(0.0, rate_noise, (n, 3))
    u, ang, rates = np.zeros((n, 4)), np.zeros((n, 3)), np.zeros((n, 3))
    acc, vel = np.zeros((n, 3)), np.zeros((n, 3))
    xs = [np.zeros(len(pl[0])) for pl in plants]
    ads, bds, cds = ([pl[j] for pl in plants] for j in range(3))
    a_k, w_k = np.zeros(3), np.zeros(3)
    vn = ve = vd = 0.0
    u_motor = None
    for k in range(n):
        ang[k], rates[k], vel[k] = a_k, w_k, (vn, ve, vd)
        if state[k] == 1:
            continue
        c, s_ = math.cos(a_k[2]), math.sin(a_k[2])
        v_lon, v_lat = c * vn + s_ * ve, -s_ * vn + c * ve
        m_ang, m_rate = a_k + ang_noise[k], w_k + rate_noise_k[k]
        delta = ctrl.update(roll_sp[k] - hold[k] * K_V * v_lat, pitch_sp[k] + hold[k] * K_V * v_lon,
                            yaw_rate_sp[k], m_ang[0], m_ang[1], *m_rate, DT)
        cr = math.cos(a_k[0])
        u_thr = (G / c_thr + thr_extra[k] + hold[k] * K_Z * vd / c_thr) / (cr * math.cos(a_k[1])) + exc[k, 3]
        u[k] = (delta[0] + exc[k, 0], delta[1] + exc[k, 1], delta[2] + exc[k, 2], u_thr)
        u_motor = u_thr if u_motor is None else u_motor       # the motors at t_k: u[k] acts from here on
        tl, tt, td = thrust_accel(c_thr, u_motor, a_k[0], a_k[1])
        u_motor = u_thr + (u_motor - u_thr) * lag              # over the held tick, exactly
        al, at, ad = tl - c_d[0] * v_lon, tt - c_d[1] * v_lat, td + G - c_d[2] * vd
        an, ae = c * al - s_ * at, s_ * al + c * at
        acc[k] = an, ae, ad
        vn, ve, vd = vn + an * DT, ve + ae * DT, vd + ad * DT
        # u[k] acts over [t_k, t_k+1): the rate at k+1 is the first to see it
        for i in range(3):
            xs[i] = ads[i] @ xs[i] + bds[i] * (u[k, i] - trim[i])
        w_new = np.array([cds[i] @ xs[i] for i in range(3)])
        a_k = a_k + 0.5 * (w_k + w_new) * DT
        w_k = w_new
    pos = np.array([0.0, 0.0, -10.0]) + np.cumsum(vel, axis=0) * DT
    log = {}
    for i, name in enumerate(("roll", "pitch", "yaw", "thrust")):
        log[f"ActuatorControls.{name}"] = u[:, i]
    for i, name in enumerate(("roll", "pitch", "yaw")):
        log[f"VehicleAttitude.{name}"] = ang[:, i] + ang_noise[:, i]
        log[f"VehicleAttitude.{'pqr'[i]}"] = rates[:, i] + rate_noise_k[:, i]
    for i, c in enumerate("xyz"):
        log[f"VehicleLocalPosition.{c}"] = pos[:, i]
        log[f"VehicleLocalPosition.v{c}"] = vel[:, i] + rng.normal(0.0, vel_noise, n)
        log[f"VehicleLocalPosition.a{c}"] = acc[:, i] + rng.normal(0.0, acc_noise, n)
    t_us = np.round(t * 1e6)
    for topic in ("ActuatorControls", "VehicleAttitude", "VehicleLocalPosition"):
        log[f"{topic}.t_us"] = t_us
    log["VehicleStatus.t_us"] = t_us
    log["VehicleStatus.landed_state"] = state.astype(float)
    log["VehicleStatus.armed"] = (t >= 1.0).astype(float)
    # SysIdStatus: no rows before the first excitation; after a stop the logger repeats it
    rows = {r[0]: r for r in sid}
    cols = {f: [] for f in ("t_us", "axis", "signal", "active", "value")}
    last = None
    for k in range(min(rows, default=n), n):
        if k in rows:
            last = (t_us[k], *rows[k][1:])
        for f, v in zip(cols, last):
            cols[f].append(v)
    for f, v in cols.items():
        log[f"SysIdStatus.{f}"] = np.array(v, float)
    if with_params:
        log.update({f"param.{name}": np.array(float(v)) for name, v in p.items()})
    return log


@pytest.fixture(scope="module")
def log():
    return synthetic_log()


def save(log, path):
    np.savez(path, **log)
    return str(path)


def gcs(*argv, cli=main):
    """(exit code, stdout, stderr) of ``gcs ARGV`` in-process (``cli=sitl_main``: ``sitl ARGV``)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli(list(argv))
    return rc, out.getvalue(), err.getvalue()


def one_line_error(rc, err, *words, prog="gcs: "):
    assert rc == 1 and err.count("\n") == 1 and err.startswith(prog), err
    assert "Traceback" not in err and all(w in err for w in words), err


@pytest.fixture(scope="module")
def run(log, tmp_path_factory):
    """``gcs tune`` on the synthetic log: its summary.json, the folder and what it printed.
    Robust over the +/-10 % gain models (seed 002's three systems; the default five take
    a few seconds more)."""
    folder = tmp_path_factory.mktemp("flight")
    save(log, folder / "fcc_log.npz")
    rc, out, err = gcs("tune", str(folder), "--truth", VEHICLE, "--perturb", "gain", cli=sitl_main)   # the run folder
    assert rc == 0, err
    return json.loads((folder / "tune" / "summary.json").read_text()), folder, out


def rel(a, b):
    return abs(a - b) / abs(b)


def test_segments_from_sysid_status(log):
    segs, notes = pipeline.find_segments(log)
    assert {a: len(v) for a, v in segs.items()} == {"roll": 1, "pitch": 1, "yaw": 1, "thrust": 1} and not notes
    roll, pitch, yaw = segs["roll"][0], segs["pitch"][0], segs["yaw"][0]
    assert roll.start == pytest.approx(46.0) and roll.end == pytest.approx(58.0 - DT)
    assert roll.window == pytest.approx((45.5, 59.0 - DT / 2))        # padded; half way to the pitch run
    assert pitch.signals == ("chirp", "3-2-1-1") and pitch.runs == 2   # joined across the 0.2 s gap
    assert pitch.end == pytest.approx(77.2 - DT) and pitch.amplitude == pytest.approx(0.05)
    assert pitch.window[1] == pytest.approx(0.5 * (77.2 - DT + 80.0)) and yaw.window[0] == pytest.approx(79.5)
    t, u, y = pipeline.rate_data(log, "pitch", pitch.window)
    assert np.allclose(np.diff(t), DT) and len(t) == len(u) == len(y)


def test_rate_models_recovered(run):
    s, _, _ = run
    flown = flown_params()
    for axis, kw in (("roll", "MIX_RATE_P"), ("pitch", "MIX_RATE_Q"), ("yaw", "MIX_RATE_R")):
        fit, true = s["rates"][axis], truth.true_rate_model(axis, flown[kw], VEHICLE)
        assert fit["kw"] == flown[kw]
        assert rel(fit["dc_gain"], true["dc_gain"]) < 0.01, (axis, fit["tf"])
        assert rel(fit["wn"], true["wn"]) < 0.03 and rel(fit["zeta"], true["zeta"]) < 0.03, (axis, fit["tf"])
        assert fit["mse"] == pytest.approx(0.02 ** 2, rel=0.1)      # the rate noise is all that is left
        assert fit["delay_s"] < 0.004 and fit["samples"] > 3000
    assert s["rates"]["pitch"]["offset"] == pytest.approx(PITCH_TRIM, rel=0.05)   # the trim torque
    assert abs(s["rates"]["roll"]["offset"]) < 1e-3


def test_thrust_model_recovered_and_used(run):
    """u_thr -> a_down, first order: the gain is C_thr, the pole the motor lag; the
    vertical FL loop's margins then include that lag (without it its gain margin is infinite)."""
    s, _, _ = run
    thrust, true = s["thrust"], truth.true_thrust_model(VEHICLE)
    assert thrust["input"] == "ActuatorControls.thrust" and thrust["output"] == "VehicleLocalPosition.az"
    assert rel(thrust["c_thr"], true["C_thr"]) < 0.03 and rel(thrust["tau_s"], true["tau"]) < 0.10, thrust["tf"]
    assert thrust["mse"] == pytest.approx(0.3 ** 2, rel=0.1)                    # the accelerometer noise
    fl_v = s["loops"]["fl_v"]
    assert 20.0 < fl_v["gm_db"] < 60.0 and 60.0 < fl_v["pm_deg"] < 90.0


def test_drag_recovered(run):
    s, _, _ = run
    d, true = s["drag"], truth.true_drag(VEHICLE)
    assert d["c_thr_method"] == "hover" and d["hover_samples"] > 2000
    assert rel(d["C_thr"], true["MDL_C_THR"]) < 0.005
    for axis, tol in (("lon", 0.03), ("lat", 0.03), ("down", 0.05)):
        line = d[f"C_{axis}"]
        assert rel(line["value"], true[f"MDL_C_{axis.upper()}"]) < tol, (axis, line)
        assert line["rmse"] == pytest.approx(0.3, rel=0.05)           # the accelerometer noise


def test_gains_and_parameter_file(run):
    s, folder, _ = run
    flown, params = flown_params(), s["params"]
    # designed loops keep the rules on every model they were designed for
    for axis in ("roll", "pitch", "yaw"):
        models = s["designs"][axis]["models"]
        assert set(models) == {"nominal", "gain +10%", "gain -10%"}
        for rep in models.values():
            for loop in (v for v in rep.values() if "pm_deg" in v):
                assert loop["pm_deg"] >= 45.0 and loop["gm_db"] >= 6.0 and loop["stable"]
    assert params["ATT_P_KP"] == s["designs"]["pitch"]["kp"] and params["ATT_R_KD"] == s["designs"]["roll"]["kd"]
    assert params["YAW_R_KFF"] == pytest.approx(1.0 / s["rates"]["yaw"]["dc_gain"])
    assert params["ATT_P_FF"] == flown["ATT_P_FF"] and params["ATT_P_WC"] == flown["ATT_P_WC"]
    # the identified drag replaces the flown one; the observer keeps the flown bandwidth (Eq. 30)
    c = s["drag"]
    assert params["MDL_C_LON"] == c["C_lon"]["value"] and params["MDL_C_DOWN"] == c["C_down"]["value"]
    w_h = flown["OBS_L_H"] + 0.5 * (FLOWN_OFF["MDL_C_LON"] + FLOWN_OFF["MDL_C_LAT"])
    assert params["OBS_L_H"] == pytest.approx(w_h - 0.5 * (c["C_lon"]["value"] + c["C_lat"]["value"]))
    assert params["OBS_L_V"] == pytest.approx(flown["OBS_L_V"] + FLOWN_OFF["MDL_C_DOWN"] - c["C_down"]["value"])
    for name in ("FL_H_KP", "FL_V_KP", "FL_H_KI", "POS_H_WN", "POS_V_ZETA"):       # bandwidths flown
        assert params[name] == flown[name]
    assert s["loops"]["fl_h"]["pm_deg"] > 45.0 and s["loops"]["pos_h"]["stable"]
    assert s["changes"]["MDL_C_LON"] == {"flown": FLOWN_OFF["MDL_C_LON"], "new": params["MDL_C_LON"]}
    # the file: QGC format, every value as the FCC's parameter store takes it
    path = folder / "tuned.params"
    assert s["files"]["params"] == str(path)
    back = paramfile.read_param_file(path)
    assert back.keys() == params.keys() and len(params) == 30
    assert back == pytest.approx(params, rel=1e-6)                                # float32 in the file
    store = ParamStore(collect(PARAM_GROUPS), load_airframe(VEHICLE).params)
    for name, value in back.items():
        store.set(name, value, persist=False)
    assert store["ATT_P_KD"] == pytest.approx(params["ATT_P_KD"], rel=1e-6)


def test_truth_table(run):
    s, _, _ = run
    assert s["truth"]["vehicle"] == VEHICLE
    rows = {r["quantity"]: r for r in s["truth"]["rows"]}
    assert list(rows) == ["roll dc_gain", "roll wn", "roll zeta", "pitch dc_gain", "pitch wn", "pitch zeta",
                          "yaw dc_gain", "yaw pole", "thrust C_thr", "thrust tau", "MDL_C_THR", "MDL_C_LON",
                          "MDL_C_LAT", "MDL_C_DOWN"]
    for name, r in rows.items():
        # the motor lag is 5 samples: 0.3 m/s^2 of accelerometer noise leaves it the least sure (-2..-8 % over seeds)
        assert abs(r["error_pct"]) < {"MDL_C_DOWN": 5.0, "thrust tau": 10.0}.get(name, 3.0), r
        assert r["error_pct"] == pytest.approx(100 * (r["identified"] / r["true"] - 1))


def test_report_files(run):
    s, folder, _ = run
    files = s["files"]
    assert set(files) == {"params", "rate_roll", "rate_pitch", "rate_yaw", "rate_thrust", "drag", "designs",
                          "timeline"}
    for key, path in files.items():
        if key != "params":
            data = open(path, "rb").read()
            assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 50_000, key
    rc, out, err = gcs("tune", str(folder / "tune" / "summary.json"))        # not a log
    one_line_error(rc, err, "cannot read", "summary.json")


def test_printed_summary(run):
    s, folder, out = run
    lines = out.splitlines()
    assert lines[0] == "log: 110.0 s at 250 Hz, parameters flown from the log"
    assert lines[2].startswith("pitch  (") and "[60.0-77.2 s, chirp+3-2-1-1, amplitude 0.05]" in lines[2]
    assert any(line.startswith("drag   C_thr 18.85 (hover)") for line in lines)
    assert any(line.startswith("gains  yaw   K_FF 0.33") for line in lines)
    assert f"  MDL_C_LON   {s['params']['MDL_C_LON']:.6g}   (flown 0.3)" in lines
    assert any(line.startswith("| MDL_C_THR | 18.85 | 18.85 | ") for line in lines)
    assert lines[-2] == f"wrote {folder / 'tuned.params'} (30 parameters)"
    assert lines[-1].startswith(f"wrote {folder / 'tune'}: rate_roll.png, rate_pitch.png")


def test_yaw_ki_floor_from_the_command_line(log, tmp_path):
    """The flown log's yaw design takes K_I to ~0 (a reference step has no use for it);
    --yaw-ki-min keeps one in the written file."""
    folder = tmp_path / "flight"
    folder.mkdir()
    save(log, folder / "fcc_log.npz")
    rc, out, err = gcs("tune", str(folder), "--nominal", "--no-drag", "--yaw-ki-min", "0.2")
    assert rc == 0, err
    params = paramfile.read_param_file(folder / "tuned.params")
    assert params["YAW_R_KI"] >= 0.2 - 1e-6
    rc, out, err = gcs("tune", str(folder), "--nominal", "--no-drag", "--yaw-ki-min", "1e6")
    one_line_error(rc, err, "yaw K_I minimum 1e+06 outside YAW_R_KI's range")


def test_drag_only_without_excitation_and_push(tmp_path):
    """A flight without identification excitations: an error naming the way out; with
    --drag-only the drag and observer are tuned (no design), and --push goes the way of
    `gcs params load` (from a QGC copy when --out is not one) -- no vehicle here."""
    path = save(synthetic_log(schedule=(), t_end=40.0, seed=3), tmp_path / "fcc_log.npz")
    rc, out, err = gcs("tune", path, "--json")
    one_line_error(rc, err, "no identification excitation", "DO_SYSID")
    rc, out, err = gcs("tune", str(tmp_path), "--drag-only", "--out", str(tmp_path / "drag.toml"), "--obs-bw-h", "15",
                       "--push", "--instance", str(inst(69)), "--timeout", "0.5")
    one_line_error(rc, err, f"no vehicle heartbeat on udpin:127.0.0.1:{ports.gcs(inst(69))} within 0.5 s")
    params = paramfile.read_param_file(tmp_path / "drag.toml")           # an airframe [params] table
    assert {k for k in params if not k.startswith(("FL_", "POS_"))} == {
        "MDL_C_THR", "MDL_C_LON", "MDL_C_LAT", "MDL_C_DOWN", "OBS_L_H", "OBS_L_V"}
    assert params["OBS_L_H"] == pytest.approx(15.0 - 0.5 * (params["MDL_C_LON"] + params["MDL_C_LAT"]))
    assert paramfile.read_param_file(tmp_path / "tune" / "tuned.params") == pytest.approx(params, rel=1e-6)
    s = json.loads((tmp_path / "tune" / "summary.json").read_text())
    assert s["rates"] == {} and s["designs"] == {} and set(s["files"]) == {"params", "drag", "timeline"}


def test_user_errors_are_one_line(tmp_path, log):
    rc, _, err = gcs("tune", str(tmp_path / "nothing.npz"))
    one_line_error(rc, err, "no flight log", "nothing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file")
    one_line_error(*gcs("tune", str(bad))[::2], "cannot read", "bad.npz")
    other = save({"SomethingElse.t_us": np.arange(10.0)}, tmp_path / "other.npz")
    one_line_error(*gcs("tune", other)[::2], "the log lacks ActuatorControls.t_us", "not an FCC flight log")
    path = save(log, tmp_path / "fcc_log.npz")
    one_line_error(*gcs("tune", path, "--truth", "no_such_vehicle", cli=sitl_main)[::2], "--truth no_such_vehicle",
                   "no such vehicle", prog="sitl tune: ")
    one_line_error(*gcs("tune", path, "--drag-only", "--no-drag")[::2], "nothing to do")
    slow = {k: (v if k.startswith("param.") else v[::10]) for k, v in log.items()}      # LOG_RATE_HZ 25
    one_line_error(*gcs("tune", save(slow, tmp_path / "slow.npz"))[::2], "sampled at 25 Hz", "LOG_RATE_HZ 250")


def test_axes_without_excitation_and_roll_from_pitch():
    """Pitch only, in a log without param.* (the FCC's defaults assumed): roll and yaw are
    skipped with a note and no ATT_R_* is written -- unless roll takes the pitch gains."""
    log = synthetic_log(schedule=((5.0, 2, 0, 0.05, 8.0, 0.3, 6.0),), t_end=16.0, with_params=False)
    opts = dict(robust=False, drag=False)
    res = pipeline.tune_from_log(log, pipeline.TuneOptions(**opts))
    assert set(res.rates) == {"pitch"} and not res.flown_from_log
    assert any("roll: no excitation" in n for n in res.notes) and any("yaw: no excitation" in n for n in res.notes)
    assert any("no param.*" in n for n in res.notes)
    assert not any(k.startswith(("ATT_R_", "YAW_", "FL_", "POS_")) for k in res.params)
    copied = pipeline.tune_from_log(log, pipeline.TuneOptions(roll_from_pitch=True, **opts))
    assert copied.copied == {"roll": "pitch"}
    assert all(copied.params[f"ATT_R_{g}"] == copied.params[f"ATT_P_{g}"] for g in ("KP", "KI", "KD", "FF", "WC"))
    assert "roll   gains copied from pitch" in copied.text()


@pytest.mark.parametrize("den, order", [((1.0, 12.87), 1), ((1.0, 20.0, 116.0), 2)])
def test_yaw_model_order_follows_the_data(den, order):
    """Table 7's first-order yaw is kept when it explains the data; a rudder -> r with a
    motor lag comparable to the rate loop (second order) gets the second-order model."""
    from gcs_tools.tune import sysid
    from gcs_tools.tune.pipeline import TuneOptions, TuneResult, _fit_yaw
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 20.0, 0.004)
    u = sysid.chirp(t, 0.3, 8.0, 20.0, 0.1)
    num = (den[-1] * 1.6,)
    y = sysid.simulate_tf(num, den, 0.004, u) + rng.normal(0.0, 0.002, len(t))
    res = TuneResult(options=TuneOptions(), flown={}, flown_from_log=False, log_rate_hz=250.0, duration_s=20.0)
    fit = _fit_yaw(t, u, y, TuneOptions(), res, dict(offset=True, delay=None, max_delay=0.05))
    assert len(fit.den) - 1 == order and fit.dc_gain == pytest.approx(1.6, rel=0.02)
    assert bool(res.notes) == (order == 2)
