"""Seed 000's experiment (Sec. 4.5): the fighter's gain-scheduled LQR flying the paper's manoeuvre -- hold the
initial point, forward and downward acceleration steps, hold -- on the true state, as the paper's.

In one process: the simulator's fighter (sim_bridge/dynamics/fixedwing.py, vehicle ``fx_tipn``: thrust
per engine, nozzles at 60 deg/s, engines' 1 s lag -- none of which the design model has) at 250 Hz,
started level at its nozzle trim at the schedule's nominal point (u 150 m/s) at 3000 m, and the FCC's
own controller and mixer
(fcc/fixedwing/gain_scheduled.py, fcc/fixedwing/mixer.py, the airframe fcc/airframes/fx_tipn.toml and
its two schedules) fed the true state on a bus of their own, in the TRACK phase from t = 0.

Four laws, the before and after of the issue:
- ``paper``: the paper's schedule (the pitch held at the nominal trim's: its points are not
  equilibria) and Eq. 33-34 as written, the trim inputs at the measured (u, w);
- ``paper, U at ref``: the same with the trim inputs read at the reference's (u, w) -- the
  steady-state error the paper reports, equal to what the residuals predict (predicted_error);
- ``trims``: true trim points (pitch free), Eq. 34 (U at the reference);
- ``trims+int``: true trims and integral action on the theta and u errors.

Figures: the error x - x_des of each state over the last half of the final hold (its mean: the steady
state) and the largest over the whole manoeuvre; the residual accelerations of the schedule along the
path explain the first (the paper's argument: a constant disturbance on the points).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fcc.airframes import load_airframe
from fcc.fixedwing import gain_scheduled, track
from fcc.fixedwing.gain_scheduled import GainScheduledControlModule, GainScheduledLaw
from fcc.fixedwing.mixer import FixedWingMixer
from fcc.fixedwing.phases import TRACK
from gcs_tools.design import gainsched as design
from fcc.topics import AirData, Bus, FlightPathSetpoint, VehicleAttitude, VehicleLocalPosition, \
    VehicleStatus
from sim_bridge.dynamics.fixedwing import FixedWing
from sim_bridge.vehicle import load_vehicle, vehicle_path
from vocab.atmosphere import air, gravity
from vocab.frames import ned_to_body

DT = 0.004
SPEED, ALTITUDE = 150.0, 3000.0           # the schedules' design point (fcc/airframes/fx_tipn.toml)
LAWS = {"paper": (0, 0, 0), "paper, U at ref": (0, 0, 1), "trims": (1, 0, 1),
        "trims+int": (1, 1, 1)}                    # FWG_TRIMS, FWG_INT, FWG_U_SCHED
STATES = ("theta", "u", "w", "q")


@dataclass
class Run:
    law: str
    t: list = field(default_factory=list)
    x: list = field(default_factory=list)           # theta, u, w, q (true)
    x_des: list = field(default_factory=list)
    alt: list = field(default_factory=list)
    inputs: list = field(default_factory=list)      # thrust N, nozzle pitch rad (the true ones)


def parameters(law: str, overrides=None) -> dict:
    trims, integral, u_sched = LAWS[law]
    p = {q.name: q.default for q in (*gain_scheduled.PARAMS, *track.PARAMS)}
    return p | {"FWG_TRIMS": trims, "FWG_INT": integral, "FWG_U_SCHED": u_sched} | dict(overrides or {})


def _truth(bus: Bus, now_us: int, body: FixedWing) -> tuple:
    """The true state on the bus as the estimator and air data would publish it (AirData.tas the pitot's:
    the airspeed along body x); returns x = (theta, u, w, q)."""
    roll, pitch, yaw = body.euler()
    p, q, r = body.omega
    vn, ve, vd = body.v
    u, v, w = ned_to_body(body.q, vn, ve, vd)
    speed = math.sqrt(u * u + v * v + w * w)
    bus.publish(VehicleAttitude(t_us=now_us, qw=body.q[0], qx=body.q[1], qy=body.q[2], qz=body.q[3], roll=roll,
                                pitch=pitch, yaw=yaw, p=p, q=q, r=r, converged=True))
    bus.publish(VehicleLocalPosition(t_us=now_us, x=body.p[0], y=body.p[1], z=body.p[2], vx=vn, vy=ve, vz=vd))
    bus.publish(AirData(t_us=now_us, ias=u, tas=u, alpha=math.atan2(w, u), beta=math.asin(v / speed),
                        rho=body._air()[0], valid=True, flying=True))
    return pitch, u, w, q


def fly(law: str, seconds: float | None = None, overrides=None, fixed_air: bool = True) -> Run:
    """The manoeuvre under ``law`` (a key of LAWS) for its duration (or ``seconds``); ``fixed_air``: the
    density and gravity held at the design altitude's whatever the height, as the paper's model has them
    (the schedule is designed so); False: the atmosphere's."""
    vdef, aircraft = load_vehicle("fx_tipn"), load_airframe("fx_tipn").aircraft
    p = parameters(law, overrides)
    body = FixedWing(vdef, alt0=0.0, atmosphere=(air(ALTITUDE).density, gravity(ALTITUDE)) if fixed_air else None)
    body.start_level(math.hypot(*aircraft.schedules[p["FWG_TRIMS"]].nominal), ALTITUDE)   # at the schedule's nominal
    bus = Bus()
    ctl, mixer = GainScheduledControlModule(bus, p, aircraft), FixedWingMixer(bus, aircraft)
    bus.publish(VehicleStatus(armed=True))
    bus.publish(FlightPathSetpoint(speed=SPEED, gamma=0.0, chi=0.0, phase=TRACK, line_chi=math.nan, down=math.nan))
    run = Run(law)
    seconds = track.duration(p) if seconds is None else seconds
    for k in range(round(seconds / DT)):
        now_us = k * round(DT * 1e6)
        x = _truth(bus, now_us, body)
        ctl.update(now_us)
        mixer.update(now_us)
        run.t.append(now_us * 1e-6)
        run.x.append(x)
        x_des = ctl.law.desired(*track.reference(now_us * 1e-6 - ctl._track_t0, ctl.law.schedule.nominal, p)[:2])
        run.x_des.append(tuple(float(v) for v in x_des))
        run.alt.append(-body.p[2])
        run.inputs.append((body.thrust, 0.5 * (body.nozzle[0] + body.nozzle[1])))
        body.step(DT, mixer.outputs, (0.0, 0.0, 0.0))
    return run


def errors(run: Run) -> np.ndarray:
    return np.array(run.x) - np.array(run.x_des)


def metrics(run: Run, p=None) -> dict:
    """Steady-state error (mean over the final hold's last 10 s) and largest error per state from the
    step on, the largest during the hold at the initial point (its entry), the climb over the manoeuvre."""
    p = parameters(run.law) if p is None else p
    t, e = np.array(run.t), errors(run)
    end = track.duration(p)
    steady = t >= end - min(10.0, 0.5 * p["FWG_END_S"])
    out = {"law": run.law}
    for i, name in enumerate(STATES):
        out[f"e_{name}_steady"] = float(e[steady, i].mean())
        out[f"e_{name}_steady_abs"] = abs(out[f"e_{name}_steady"])
        out[f"e_{name}_max"] = float(np.abs(e[t >= p["FWG_HOLD_S"], i]).max())
        out[f"e_{name}_entry"] = float(np.abs(e[t < p["FWG_HOLD_S"], i]).max())
    out["climb_m"] = float(run.alt[-1] - run.alt[0])
    return out


def predicted_error(law: str, p=None) -> np.ndarray:
    """The paper's explanation as a number: the schedule's residual accelerations (u', w', q') at the final
    point, a constant disturbance d on the linearised closed loop x' = (A - B K) e + d, leave the steady
    error e = -(A - B K)^-1 d (theta, u, w, q) -- the design model's, at its fixed density."""
    p = parameters(law) if p is None else p
    schedule = load_airframe("fx_tipn").aircraft.schedules[p["FWG_TRIMS"]]
    u, w, _, _ = track.reference(track.duration(p), schedule.nominal, p)
    v = design.load(vehicle_path("fx_tipn"), ALTITUDE)
    pt = design.design_point(v, (u, w), None if schedule.free_theta else float(schedule.x[0, 0, 0]))
    d = np.concatenate([[0.0], pt.residual])
    return -np.linalg.solve(pt.a - pt.b @ pt.k, d)


# -- through the whole stack: the TRACK mode over MAVLink (scenario kind "track") -------------------

@dataclass(frozen=True)
class TrackPlan:
    """The scenario's [experiment] table (kind = "track"): how long the ground station waits in LOITER after
    arming before asking for TRACK, and for the mode to end."""
    after_arming_s: float = 20.0
    timeout_s: float = 300.0


def plan_from_table(table: dict, source) -> TrackPlan:
    from sim_bridge.table import Table
    t = Table(table, "[experiment] ", source)
    t.string("kind")
    plan = TrackPlan(t.number("after_arming_s", default=20.0), t.number("timeout_s", default=300.0))
    t.done()
    return plan


def run_experiment(plan: TrackPlan, cfg) -> dict:
    """Arm (in the air), LOITER, DO_SET_MODE to TRACK (custom main 4, sub 21), wait for it to hand back to
    LOITER; the manoeuvre judged from ground truth against the FCC's reference (``truth_metrics``)."""
    from pymavlink.dialects.v20 import common as mavlink

    from sitl.flight import TakeoffPlan, run_flight
    from vocab import modes

    def script(gcs, _plan, rec):
        gcs.wait_heartbeat()
        gcs.arm(60.0)
        gcs.hold(plan.after_arming_s)
        if gcs.command_ok(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                          *modes.TRACK) != mavlink.MAV_RESULT_ACCEPTED:
            raise RuntimeError("TRACK refused")
        gcs.wait(lambda: gcs.mode == modes.TRACK, 5.0, "TRACK in HEARTBEAT")
        gcs.wait(lambda: gcs.mode == modes.LOITER, plan.timeout_s, "the mode's end (LOITER)")
        gcs.hold(2.0)
    summary = run_flight(cfg, TakeoffPlan(), script=script)
    try:
        truth = dict(np.load(f"{cfg.run_dir}/truth.npz"))
    except OSError:
        return summary
    texts = [(t, text) for t, _, text in summary.get("events", ())]
    summary["figures"] = truth_metrics(truth, texts, _fcc_params(cfg.fcc_args))
    summary["experiment"] = "track"
    return summary


def _fcc_params(args: list) -> dict:
    """The FWG_* values the FCC was given (``--param NAME=VALUE``) over the defaults."""
    given = dict(a.split("=", 1) for flag, a in zip(args, args[1:]) if flag == "--param")
    p = parameters("paper, U at ref")
    return p | {k: float(v) for k, v in given.items() if k in p}


def truth_metrics(truth, texts, p: dict) -> dict:
    """The figures of :func:`metrics` from the truth log: the state (theta, u, w of the air-relative velocity
    in body axes; q as theta's rate) against the reference from the FCC's 'Track: manoeuvre started'."""
    start = next((t for t, text in texts if text == gain_scheduled.TRACK_STARTED), None)
    if start is None:
        return {}
    t = truth["t"]
    sel = (t >= start) & (t <= start + track.duration(p))
    schedule = load_airframe("fx_tipn").aircraft.schedules[int(p["FWG_TRIMS"])]
    law = GainScheduledLaw(schedule, False, 1.0, 1.0, True)        # for its x_des only
    run = Run(law=_law_name(p))
    theta = truth["euler"][sel, 1]
    rate = np.gradient(theta, t[sel])
    for ti, th, qr, q, v, w in zip(t[sel], theta, rate, truth["quat"][sel], truth["vel"][sel], truth["wind"][sel]):
        u_b, _, w_b = ned_to_body(tuple(q), *(v - w))
        u_d, w_d, _, _ = track.reference(ti - start, schedule.nominal, p)
        run.t.append(ti - start)
        run.x.append((th, u_b, w_b, qr))
        run.x_des.append(tuple(float(c) for c in law.desired(u_d, w_d)))
        run.alt.append(-truth["pos"][np.searchsorted(t, ti), 2])
    return metrics(run, p)


def _law_name(p: dict) -> str:
    key = (p["FWG_TRIMS"], p["FWG_INT"], p["FWG_U_SCHED"])
    return next((name for name, v in LAWS.items() if v == key), "FWG_TRIMS {:g}, FWG_INT {:g}, FWG_U_SCHED {:g}".format(*key))
