"""``gcs tune``'s fixed-wing path (gcs_tools/tune/fixedwing.py, issue #15) on seed 002's flying wing.

Unit: a closed-loop identification flight of the simulator's linearised flying wing (sim_bridge/dynamics/
linear.py, 10 m/s; elevator -> pitch and aileron -> roll, both 4th order), simulated here at the FCC's 250 Hz
with its PID form and the airframe's gains, chirps added to the command as DO_SYSID adds them, noise on the
measured angle: the fit must take the 4th order, recover the plant's frequency and step response, replay the
flight, and design gains that keep the margins on the true plant and come close to the gains designed on it.

SITL: missions/flying_wing_identification.waypoints flown (hand launch, a pitch and a roll chirp pair sent as
COMMAND_LONG on the two 600 m legs, belly landing), then ``gcs tune RUN_DIR --json``: the fits, their
closeness to the linearised model (whose elevator sign is the aero model's: trailing edge down positive, a
nose-down moment; the FCC's commands are positive-torque, so the pitch sign flips), and the designed gains.
Bounds are the measured values with a margin (the measurements in the comments).
"""
from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from conftest import inst
from gcs_tools.tune import design as mr_design
from gcs_tools.tune import fixedwing as fw
from gcs_tools.tune import paramfile
from gcs_tools.tune.sysid import chirp
from sim_bridge.dynamics.linear import transfer_function
from sim_bridge.vehicle import load_vehicle

MISSION = Path(__file__).resolve().parent.parent / "missions" / "flying_wing_identification.waypoints"
FLOWN = {"pitch": (1.223, 3.486, 0.187, 50.0), "roll": (0.321, 8.134, 0.342, 50.0)}   # the airframe's FWP_*
MAX_RAD = math.radians(20.0)
DT = 0.004
# the excitation the SITL flight sends per axis: (signal 0 chirp, amplitude, duration s, f0 Hz, f1 Hz)
CHIRPS = {"pitch": ((0, 0.15, 25.0, 0.1, 1.5), (0, 0.15, 15.0, 1.0, 6.0)),
          "roll": ((0, 0.25, 25.0, 0.1, 1.5), (0, 0.25, 15.0, 1.0, 6.0))}


def true_plant(axis: str, alt: float):
    """The linearised flying wing's surface (rad) -> angle (rad) at 10 m/s and ``alt`` m AMSL, in the FCC's
    positive-torque sign."""
    num, den = transfer_function(load_vehicle("flying_wing"), 10.0, alt, axis)
    return (-num if axis == "pitch" else num), den


def response(plant, w):
    return np.polyval(plant[0], 1j * w) / np.polyval(plant[1], 1j * w)


def step(plant, t, delay: float = 0.0):
    import control as ct
    return np.asarray(ct.step_response(ct.tf(*mr_design.with_delay(plant, delay)), t).outputs).ravel()


def closeness(fit, plant, horizon_s: float):
    """(median, max) relative error of the identified frequency response against ``plant``'s over the fitted
    points, and the largest step-response difference over ``horizon_s`` relative to the true step's peak."""
    w = fit.response.w[fit.used]
    e = np.abs(fit.frequency(w) - response(plant, w)) / np.abs(response(plant, w))
    t = np.arange(0.0, horizon_s, 0.002)
    y_true, y_fit = step(plant, t), step((fit.num, fit.den), t, fit.delay)
    return float(np.median(e)), float(e.max()), float(np.abs(y_fit - y_true).max() / np.abs(y_true).max())


# --- unit: a simulated closed-loop identification flight ------------------------------------------------

def fly_closed_loop(plant, gains, r, noise: float, seed: int = 0):
    """(u, y) of ``plant`` flown by the FCC's PID on the measured angle (set point 0, fcc/control/pid.py: the
    integral summed, the derivative a filtered difference quotient), the excitation ``r`` added to its output,
    white ``noise`` (rad) on the measurement; 250 Hz, the plant sampled exactly for the held command."""
    a, b, c, _, _ = signal.cont2discrete(signal.tf2ss(*plant), DT, method="zoh")
    kp, ki, kd, wc = gains
    beta = math.exp(-wc * DT)
    rng = np.random.default_rng(seed)
    x = np.zeros((a.shape[0], 1))
    integral = deriv = e_prev = 0.0
    u, y = np.zeros(len(r)), np.zeros(len(r))
    for k in range(len(r)):
        y[k] = (c @ x).item() + noise * rng.standard_normal()
        e = -y[k]
        integral += DT * e
        deriv = beta * deriv + (1.0 - beta) * (e - e_prev) / DT
        e_prev = e
        u[k] = kp * e + ki * integral + kd * deriv + r[k]
        x = a @ x + b * u[k]
    return u, y


@pytest.fixture(scope="module", params=["pitch", "roll"])
def synthetic(request):
    axis = request.param
    plant = true_plant(axis, 100.0)
    t = DT * np.arange(int(44.0 / DT))
    (_, amp, d1, f0, f1), (_, _, d2, g0, g1) = CHIRPS[axis]
    r = MAX_RAD * (chirp(t, f0, f1, d1, amp, t0=1.0) + chirp(t, g0, g1, d2, amp, t0=2.0 + d1))
    u, y = fly_closed_loop(plant, FLOWN[axis], r, noise=0.002)
    fr = fw.frequency_response(t, r, u, y)

    def flown_loop_stable(f):
        fw.replay(f, t, np.zeros_like(t), r, y, FLOWN[axis])
        return bool(np.isfinite(f.vaf))

    return axis, plant, fw.identify(fr, admissible=flown_loop_stable, axis=axis)


def test_the_fit_takes_the_4th_order_and_recovers_the_plant(synthetic):
    axis, plant, fit = synthetic
    assert fit.order == (2, 4), fit.candidates                 # J pitch 28 / 5.5 / 2.6, roll 423 / 202 / 2.5
    assert fit.cost < 10.0 and fit.band_hz[0] < 0.35 and fit.band_hz[1] > 5.0
    med, worst, step_err = closeness(fit, plant, 1.0)
    # measured: pitch 2.0 % / 6.1 % / 0.7 %, roll 3.6 % / 20.5 % / 10.2 % (its spiral, below the band)
    assert med < 0.05 and worst < 0.3 and step_err < 0.15, (med, worst, step_err)
    assert fit.vaf > 0.98                                      # replay: pitch 0.984, roll 0.997
    assert fit.delay < 0.004      # the zero-order hold's half sample, 2 ms (fitted: 2.0 / 1.4 ms)
    if axis == "roll":                                         # the Dutch roll: unstable, at its frequency
        dutch = [p for p in fit.poles if p.imag > 1.0]
        true = [p for p in np.roots(plant[1]) if p.imag > 1.0]
        assert len(dutch) == 1 and dutch[0].real > 0 and abs(abs(dutch[0]) / abs(true[0]) - 1) < 0.05


def test_gains_designed_on_the_fit_keep_the_margins_on_the_true_plant(synthetic):
    """Like for like with sitl/experiments/flying_wing_gains.py (its 50 ms servo lag on both): the nominal design
    on the identified plant, flown on the true one, keeps phase and gain margin (measured PM 45.8 / 45.9 deg)
    and costs little more step error than the design on the true plant itself (measured: pitch +0.3 %, roll
    +2 %); K_P and K_D come close (pitch 1.30 / 0.202 against 1.245 / 0.216, roll 0.285 / 0.356 against
    0.371 / 0.354), K_I not (pitch 2.5 against 6.2): the step error is flat in it."""
    axis, plant, fit = synthetic
    lag = [0.05, 1.0]
    true = (plant[0], np.polymul(plant[1], lag))
    identified = mr_design.with_delay((fit.num, fit.den), fit.delay)
    gains = fw.design({"nominal": (identified[0], np.polymul(identified[1], lag))})
    best = fw.design({"nominal": true})
    on_true = fw.step_figures((gains["kp"], gains["ki"], gains["kd"]), true)
    optimum = fw.step_figures((best["kp"], best["ki"], best["kd"]), true)
    assert on_true["pm_deg"] > fw.PM_MIN - 3.0 and abs(on_true["gm_db"]) > fw.GM_MIN_DB
    assert on_true["sse"] < 1.15 * optimum["sse"], (gains, best)
    assert gains["kp"] == pytest.approx(best["kp"], rel=0.3) and gains["kd"] == pytest.approx(best["kd"], rel=0.15)


def test_a_fixed_wing_log_without_roll_or_pitch_excitation_is_a_one_line_error(tmp_path):
    from gcs_tools.cli import main
    t = np.arange(0, 20_000_000, 4000, dtype=float)
    log = {"FlightPathSetpoint.t_us": t, "ActuatorControls.t_us": t, "VehicleAttitude.t_us": t,
           "SysIdStatus.t_us": t, "SysIdStatus.active": np.zeros(len(t)), "SysIdStatus.axis": np.zeros(len(t)),
           "SysIdStatus.signal": np.zeros(len(t)), "SysIdStatus.value": np.zeros(len(t)),
           "param.FWP_PIT_P": np.array(1.219)}
    for name in ("roll", "pitch", "yaw", "thrust"):
        log[f"ActuatorControls.{name}"] = np.zeros(len(t))
    for name in ("roll", "pitch", "p", "q", "r"):
        log[f"VehicleAttitude.{name}"] = np.zeros(len(t))
    np.savez(tmp_path / "fcc_log.npz", **log)
    assert fw.is_fixed_wing(log)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["tune", str(tmp_path)])
    text = err.getvalue()
    assert rc == 1 and text.count("\n") == 1 and text.startswith("gcs: ") and "Traceback" not in text, text
    assert "no roll or pitch excitation" in text and "MAV_CMD_USER_1" in text


# --- SITL: the identification flight and gcs tune on its log ----------------------------------------------

@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """The identification flight (missions/flying_wing_identification.waypoints) and ``gcs tune`` on its run
    folder: (summary.json printed by --json, the run folder, the flight's summary)."""
    from pymavlink.dialects.v20 import common as mavlink

    from gcs_tools import missionfile
    from gcs_tools.cli import main
    from sitl.flight import MissionPlan, run_flight, start_mission
    from sitl.processes import SitlConfig

    tmp = tmp_path_factory.mktemp("fw_ident")
    items = missionfile.read(MISSION).items
    cfg = SitlConfig(vehicle="flying_wing", instance=inst(61), run_dir=str(tmp / "run"),
                     fcc_args=["--param", "LOG_RATE_HZ=250"])

    def on_the_leg(gcs, seq, north):
        """Past item ``seq`` (the leg's start), flying straight along it (+1 north, -1 south), wings level."""
        def ok():
            lp, att = gcs.latest.get("LOCAL_POSITION_NED"), gcs.latest.get("ATTITUDE")
            return (any(s == seq for _, s in gcs.reached) and lp is not None and att is not None
                    and north * lp.vx > 8.0 and abs(lp.vy) < 0.5 and abs(att.roll) < math.radians(3.0))
        return ok

    def script(gcs, plan, rec):
        start_mission(gcs, plan, rec)
        for axis, no, seq, north in (("pitch", 2, 1, 1), ("roll", 1, 3, -1)):
            gcs.wait(on_the_leg(gcs, seq, north), 120.0, f"on the {axis} leg")
            for run in CHIRPS[axis]:
                n = len(gcs.statustexts)
                assert gcs.command_ok(mavlink.MAV_CMD_USER_1, no, *run) == mavlink.MAV_RESULT_ACCEPTED
                gcs.wait(lambda: any("SysId done" in text for _, _, text in gcs.statustexts[n:]), run[2] + 5.0,
                         f"the {axis} chirp done")
        last = len(plan.items) - 1
        gcs.wait(lambda: any(s == last for _, s in gcs.reached) or not gcs.armed, 200.0, "landed")
        gcs.wait(lambda: not gcs.armed, 60.0, "disarmed")
        rec.mark("disarmed", gcs)
        rec.reached = list(gcs.reached)

    summary = run_flight(cfg, MissionPlan(path="flying_wing_identification", items=items, mission_timeout_s=400),
                         script=script)
    assert summary["ok"] and "error" not in summary, summary.get("error")
    # vocab/fcc_parameters.json, the table gcs tune checks the FWP_* names against, may lag the FCC's (it did
    # when the flying wing's parameters came); the FCC's own table is what it would refuse or accept.
    from fcc.app import all_param_groups
    from vocab.params import collect
    table = collect(all_param_groups())
    out = io.StringIO()
    mp = pytest.MonkeyPatch()
    mp.setattr(paramfile, "fcc_param_table", lambda: table)
    try:
        with contextlib.redirect_stdout(out):
            rc = main(["tune", str(tmp / "run"), "--json", "--out", str(tmp / "tuned.params"),
                       "--report-dir", str(tmp / "report")])
    finally:
        mp.undo()
    assert rc == 0
    return json.loads(out.getvalue()), tmp, summary


@pytest.mark.long
def test_the_identification_flight_flies_both_excitations_and_lands(flown):
    _, _, summary = flown
    done = [text for _, _, text in summary["events"] if text.startswith("SysId done")]
    assert done == ["SysId done: pitch chirp"] * 2 + ["SysId done: roll chirp"] * 2, summary["events"]
    assert summary["reached_in_order"] and summary["touchdown_speed_mps"] < 2.0


def fit_of(s, axis):
    f = s["fits"][axis]
    return fw.AngleFit(num=np.array(f["num"]), den=np.array(f["den"]), delay=f["delay_s"], offset=0.0,
                       mse=f["replay"]["mse"], fit_percent=f["replay"]["fit_percent"], dt=DT, t=np.zeros(0),
                       u=np.zeros(0), y=np.zeros(0), y_fit=np.zeros(0), axis=axis, cost=f["cost_j"])


@pytest.mark.long
def test_gcs_tune_fits_pitch_and_roll_close_to_the_linearised_wing(flown):
    s, _, _ = flown
    assert s["vehicle_class"] == "fixedwing" and s["surface_max_deg"] == 20.0
    pitch, roll = s["fits"]["pitch"], s["fits"]["roll"]
    # Measured on two flights (the FCC's course loop changed between them): orders pitch 1/3 (its 2/4, J 0.7,
    # puts the phugoid in the right half plane, where the flown loop is unstable: rejected), roll 2/4; J 3.2 and
    # 3.8-4.1 (<= 50 is "nearly an overlay", Tischler & Remple)
    assert pitch["order"] == "1/3" and roll["order"] == "2/4", (pitch["candidates_j"], roll["candidates_j"])
    assert pitch["cost_j"] < 10.0 and roll["cost_j"] < 10.0
    # the closed-loop replay with the gains flown: VAF measured 0.9985-0.9986 (fit 96 %) and 0.968-0.997
    # (82-94 %); the linearised model's own replay gave the same (0.9989, 0.968 on the first flight): what is
    # left is the flight's, not the fit's
    assert pitch["replay"]["vaf"] > 0.99 and roll["replay"]["vaf"] > 0.95
    for axis, f in (("pitch", pitch), ("roll", roll)):
        fit = fit_of(s, axis)
        w = 2 * np.pi * np.logspace(math.log10(f["band_hz"][0]), math.log10(f["band_hz"][1]), 40)
        plant = true_plant(axis, 503.0)                       # 15 m above the 488 m home
        e = np.abs(fit.frequency(w) - response(plant, w)) / np.abs(response(plant, w))
        t = np.arange(0.0, 0.5, 0.002)                        # the band's lower edge, 0.3 Hz: ~0.5 s
        y_true, y_fit = step(plant, t), step((fit.num, fit.den), t, fit.delay)
        step_err = np.abs(y_fit - y_true).max() / np.abs(y_true).max()
        # measured over the band (0.31-6.35 Hz): pitch 4.7-4.8 % median / 17-18 % max, roll 4.6-5.1 % / 17-30 %;
        # step to 0.5 s: pitch 9.3-9.6 % (the 1/3's slow pole against the phugoid), roll 1.0-2.4 %
        assert np.median(e) < 0.08 and e.max() < 0.4 and step_err < 0.15, (axis, np.median(e), e.max(), step_err)
    sp = [p for p in fit_of(s, "pitch").poles if p.imag > 1.0][0]        # the short period, |p| 12.5 vs 11.8
    sp_true = [p for p in np.roots(true_plant("pitch", 503.0)[1]) if p.imag > 5.0][0]
    assert abs(abs(sp) / abs(sp_true) - 1) < 0.1
    dutch = [p for p in fit_of(s, "roll").poles if p.imag > 1.0]          # the Dutch roll, 0.20+4.13j vs 0.23+4.14j
    assert len(dutch) == 1 and dutch[0].real > 0 and abs(dutch[0].imag / 4.142 - 1) < 0.05


@pytest.mark.long
def test_gcs_tune_designs_gains_within_the_constraints_and_writes_them(flown):
    s, tmp, _ = flown
    written = paramfile.read_param_file(tmp / "tuned.params")
    assert set(written) == {f"FWP_{a}_{k}" for a in ("PIT", "ROL") for k in "PID"}
    for axis, pre in (("pitch", "FWP_PIT"), ("roll", "FWP_ROL")):
        d = s["designs"][axis]
        for name in ("nominal", "robust"):
            g = d[name]
            assert all(0.0 <= g[k] <= top for k, top in zip(("kp", "ki", "kd"), fw.GAIN_MAX))
        robust = d["robust"]
        assert len(robust["models"]) == 5                      # nominal, gain +-10 %, time +-10 %
        for figures in robust["models"].values():              # the design's constraints, on every model
            assert figures["pm_deg"] >= fw.PM_MIN - 0.01 and abs(figures["gm_db"]) >= fw.GM_MIN_DB
        assert min(f["pm_deg"] for f in d["nominal"]["models"].values()) < fw.PM_MIN     # spent off nominal
        assert written[f"{pre}_P"] == pytest.approx(robust["kp"], rel=1e-6)
        assert written[f"{pre}_I"] == pytest.approx(robust["ki"], rel=1e-6)
        # the robust gains on the linearised wing, with the design's delay (the identified one): margins kept
        # (measured PM 49.7-49.8 / 48.8-49.3 deg, GM 21-23 dB, overshoot 13 / 18-21 %), and the 20-30 ms rise
        # an ideal servo allows (the SITL's: rate-limited, no lag)
        plant = true_plant(axis, 503.0)
        on_true = fw.step_figures((robust["kp"], robust["ki"], robust["kd"]),
                                  mr_design.with_delay(plant, d["delay_s"]), d["wc"])
        assert on_true["pm_deg"] > fw.PM_MIN - 3.0 and abs(on_true["gm_db"]) > fw.GM_MIN_DB, (axis, on_true)
        assert on_true["rise_s"] < 0.1 and on_true["overshoot_pct"] < 30.0
    assert {p.rsplit("/", 1)[-1] for p in s["files"].values()} >= {
        "frequency_pitch.png", "frequency_roll.png", "replay_pitch.png", "replay_roll.png", "designs.png",
        "timeline.png", "summary.json", "tuned.params"}
