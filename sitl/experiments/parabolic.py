"""Seed 003's experiment (Sec. 4): the ballistic phase of a parabolic flight under dynamic feedback
linearisation (fcc/fixedwing/parabolic.py), the controller given the true state, as the paper's.

In one process: the simulator's aircraft (sim_bridge/dynamics/fixedwing.py, vehicle ``zero_g``,
an A300-class transport) at 250 Hz and the controller at CONTROL_HZ on the true state, its
surface deflections through the simulator's actuators (40 deg/s) and its throttle through the
engines' 0.5 s lag (neither in the controller's model). The start is the paper's entry (Tab. 2):
V_x = 76.7 m/s, V_z = -64.3 m/s (a 40 deg climb at 100 m/s), here at 6000 m, with the paper's
perturbations of 0.1 rad on alpha, beta and the rates unless ``perturbed`` is False (the exact
zero-lift entry). The paper integrates 15 s; we fly ``seconds``.

Figures of merit (the issue's; the paper reports the last two): the residual acceleration at the
centre of mass -- the accelerometer's specific force, |f| / g0, what an experiment floating in
the cabin feels -- and the longest stretch below 0.01 g; the position and velocity errors against
the ballistic parabola from the entry state. Sensor noise and turbulence come with the SITL
scenario (the FCC's estimate, not the truth).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fcc.fixedwing.parabolic import Model, ParabolicController, outputs
from sim_bridge.dynamics.fixedwing import FixedWing, FixedWingDef
from vocab.aero import COEFFICIENTS
from vocab.atmosphere import G0, air, gravity
from vocab.frames import quat_from_euler

DT = 0.004
CONTROL_HZ = 50.0
ENTRY_V = (76.7, 0.0, -64.3)            # m/s NED, the paper's Tab. 2
ENTRY_ALT = 6000.0
MICRO_G = 0.01


@dataclass
class Run:
    t: list = field(default_factory=list)
    pos: list = field(default_factory=list)
    vel: list = field(default_factory=list)
    accel_g: list = field(default_factory=list)     # |specific force| / g0
    outputs: list = field(default_factory=list)     # V, Theta, Psi, Phi
    reference: list = field(default_factory=list)
    commands: list = field(default_factory=list)    # throttle, delta_a, delta_e, delta_r


def model(v: FixedWingDef) -> Model:
    return Model({k: v.aero.get(k, 0.0) for k in COEFFICIENTS}, v.span, v.chord, v.area, v.mass, v.inertia,
                 v.max_thrust, v.thrust_tau)


def entry_state(v: FixedWingDef, perturbation: float):
    """(velocity NED, euler, rates, thrust N, alpha): the entry at zero lift, with ``perturbation`` (rad, rad/s)
    added to alpha, the bank and the three rates."""
    gamma = math.atan2(-ENTRY_V[2], ENTRY_V[0])
    alpha0 = -v.aero["C_L0"] / v.aero["C_Lalpha"]
    d = perturbation
    speed = math.hypot(ENTRY_V[0], ENTRY_V[2])
    cd = v.aero["C_D0"] + v.aero["C_Dalpha"] * alpha0
    drag = 0.5 * air(ENTRY_ALT).density * speed * speed * v.area * cd
    return ENTRY_V, (d, gamma + alpha0 + d, 0.0), (d, d, d), drag, alpha0


def fly(v: FixedWingDef, seconds: float = 20.0, perturbation: float = 0.0, w=(1.5, 1.5, 1.5, 3.0)) -> Run:
    """The ballistic phase from the entry; the surfaces start where the controller's first command puts
    them (where the pull-up before it would have left them)."""
    body = FixedWing(v, alt0=0.0)
    vel, euler, rates, thrust, _ = entry_state(v, perturbation)
    ctl = ParabolicController(model(v), w)
    ctl.start(0.0, vel, gravity(ENTRY_ALT), thrust / v.max_thrust)
    first = ParabolicController(model(v), w)
    first.start(0.0, vel, gravity(ENTRY_ALT), thrust / v.max_thrust)
    _, *surfaces = first.update(0.0, 0.0, vel, euler, rates, air(ENTRY_ALT).density, gravity(ENTRY_ALT))
    body.reset(position=(0.0, 0.0, -ENTRY_ALT), velocity=vel, q=quat_from_euler(*euler), omega=rates, thrust=thrust,
               surfaces=surfaces)
    every = round(1.0 / (CONTROL_HZ * DT))
    u = [0.0] * 16
    run = Run()
    for k in range(round(seconds / DT)):
        t = k * DT
        h = -body.p[2]
        if k % every == 0:
            cmd = ctl.update(t, every * DT, body.v, body.euler(), body.omega, air(h).density, gravity(h),
                             thrust=body.thrust)
            throttle, surfaces = cmd[0], cmd[1:]
            for s, d in zip((v.aileron, v.elevator, v.rudder), surfaces):
                u[s.channel] = s.command(d)
            u[v.thrust_channel] = throttle
            run.t.append(t)
            run.pos.append(body.p)
            run.vel.append(body.v)
            run.accel_g.append(math.sqrt(sum(f * f for f in body.specific_force_body())) / G0)
            z = (*body.v, *body.euler(), *body.omega, 0.0, 0.0)
            run.outputs.append([float(y) for y in outputs(z)])
            run.reference.append([r[0] for r in ctl.ref.outputs(t)])
            run.commands.append(cmd)
        body.step(DT, u, (0.0, 0.0, 0.0))
    return run


def metrics(run: Run, g: float = None) -> dict:
    """The figures of merit of the module docstring."""
    t, pos, vel = np.array(run.t), np.array(run.pos), np.array(run.vel)
    g = gravity(ENTRY_ALT) if g is None else g
    p0, v0 = pos[0], vel[0]
    ref_v = v0 + np.outer(t, (0.0, 0.0, g))
    ref_p = p0 + np.outer(t, v0) + 0.5 * np.outer(t * t, (0.0, 0.0, g))
    a = np.array(run.accel_g)
    low = a < MICRO_G
    best, start, length = 0.0, None, 0.0
    for i, ok in enumerate(low):
        if ok and start is None:
            start = t[i]
        if start is not None and (not ok or i == len(low) - 1):
            length = (t[i] if not ok else t[i] + (t[1] - t[0])) - start
            best, start = max(best, length), None
    settled = t > min(5.0, t[-1] / 2)
    return {"micro_g_s": float(best), "accel_g_max_after_5s": float(a[settled].max()),
            "accel_g_rms_after_5s": float(np.sqrt(np.mean(a[settled] ** 2))),
            "pos_err_max_m": float(np.linalg.norm(pos - ref_p, axis=1).max()),
            "vel_err_max_mps": float(np.linalg.norm(vel - ref_v, axis=1).max()),
            "vel_err_after_5s_mps": float(np.linalg.norm(vel - ref_v, axis=1)[settled].max())}


# -- the whole manoeuvre, as a parabolic-flight crew flies it ---------------------------------------

LEVEL_SPEED = 150.0                      # m/s, level at ENTRY_ALT before the pull-up
PULL_UP_DEG, PULL_UP_S = 45.0, 10.0      # the pull-up's climb angle (the A300 Zero-G: 47), over a cosine ramp
PULL_OUT_DEG = -45.0                     # the ballistic phase ends at this flight-path angle (Zero-G: -42)
LEVEL_S = 5.0

# The abort box (ours, Novespace-like): leaving it in the ballistic phase hands the aircraft back to
# the normal controller, which levels it.
ALPHA_BOX_DEG = (-10.0, 15.0)
LOAD_BOX_G = (-1.0, 2.5)
SPEED_BOX = (70.0, 230.0)
PHASES = ("level", "pull-up", "ballistic", "pull-out", "abort")


@dataclass
class Manoeuvre(Run):
    phase: list = field(default_factory=list)
    alpha_deg: list = field(default_factory=list)
    gamma_deg: list = field(default_factory=list)
    load_g: list = field(default_factory=list)       # the specific force along -z body, g
    injection_s: float | None = None
    t_in: float | None = None                       # the parabola's start: the push-over done
    exit_s: float | None = None
    aborted: str = ""


def _pull(t: float, t0: float, start: float, goal: float) -> float:
    """A cosine ramp from ``start`` to ``goal`` (rad) over PULL_UP_S from t0."""
    from sitl.experiments.backstepping import ramp
    return start + (goal - start) * ramp(t, t0, PULL_UP_S)


def _box(alpha: float, load: float, speed: float) -> str:
    """Why the state is outside the abort box, or ''."""
    if not ALPHA_BOX_DEG[0] <= math.degrees(alpha) <= ALPHA_BOX_DEG[1]:
        return f"alpha {math.degrees(alpha):.1f} deg"
    if not LOAD_BOX_G[0] <= load <= LOAD_BOX_G[1]:
        return f"load factor {load:.2f} g"
    if not SPEED_BOX[0] <= speed <= SPEED_BOX[1]:
        return f"speed {speed:.0f} m/s"
    return ""


def fly_manoeuvre(v: FixedWingDef, seconds: float = 80.0, env=None, noise: dict | None = None, seed: int = 0,
                  w=(1.5, 1.5, 1.5, 3.0)) -> Manoeuvre:
    """Level flight, the pull-up (seed 001's back-stepping, fcc/fixedwing/backstepping.py, on V and gamma),
    the ballistic phase (seed 003's law) from the pull-up's end at PULL_UP_DEG to PULL_OUT_DEG, and the
    pull-out back to level. The ballistic phase begins with the law's push-over (ParabolicController.inject:
    the parabola restarted from the state until the engines have spooled down, then fixed at t_in). All on the state the controllers are given: the truth, plus white noise of
    ``noise`` = {"v": m/s, "angle": rad, "rate": rad/s} standard deviations (a stand-in for an estimator's
    errors, ours), in the wind of ``env`` (an Environment: turbulence) if given -- which the controllers
    do not know: they fly on the inertial velocity with a calm-air model (an FCC knows a mean wind, not
    the gusts), so turbulence is a disturbance, as on a real parabolic flight."""
    from fcc.fixedwing.backstepping import AircraftState, BacksteppingController
    from sitl.experiments.backstepping import airframe
    rng = np.random.default_rng(seed)
    sig = {"v": 0.0, "angle": 0.0, "rate": 0.0} | (noise or {})
    body = FixedWing(v, alt0=0.0)
    body.start_level(LEVEL_SPEED, ENTRY_ALT)
    bs = BacksteppingController(airframe(v), {})
    dfl = ParabolicController(model(v), w)
    u, run, calm = [0.0] * 16, Manoeuvre(), (0.0, 0.0, 0.0)
    phase, t_pull, gamma_from, every = "level", None, 0.0, round(1.0 / (CONTROL_HZ * DT))
    for k in range(round(seconds / DT)):
        t = k * DT
        wind = env.wind_ned(t, body.p, body.air_data(calm)[0]) if env else calm
        vel = tuple(x + rng.normal(0.0, sig["v"]) for x in body.v) if sig["v"] else body.v
        euler = tuple(x + rng.normal(0.0, sig["angle"]) for x in body.euler()) if sig["angle"] else body.euler()
        rates = tuple(x + rng.normal(0.0, sig["rate"]) for x in body.omega) if sig["rate"] else body.omega
        h = -body.p[2]
        speed, alpha, _ = body.air_data(wind)
        gamma = math.atan2(-body.v[2], math.hypot(body.v[0], body.v[1]))
        load = -body.specific_force_body()[2] / G0
        if phase == "level" and t >= LEVEL_S:
            phase, t_pull, gamma_from = "pull-up", t, 0.0
        elif phase == "pull-up" and gamma >= math.radians(PULL_UP_DEG) - 0.005:
            phase, run.injection_s = "ballistic", t
            dfl.inject(t, vel, gravity(h), body.thrust / v.max_thrust)
        elif phase == "ballistic" and (gamma <= math.radians(PULL_OUT_DEG) or _box(alpha, load, speed)):
            run.aborted = "" if gamma <= math.radians(PULL_OUT_DEG) else _box(alpha, load, speed)
            phase, t_pull, gamma_from, run.exit_s = "abort" if run.aborted else "pull-out", t, gamma, t
            bs = BacksteppingController(airframe(v), {})
            bs.thrust = body.thrust
        if phase == "ballistic":
            if k % every == 0:
                cmd = dfl.update(t, every * DT, vel, euler, rates, air(h).density, gravity(h), calm, body.thrust)
                run.t_in = dfl.t_in
                u[v.thrust_channel] = cmd[0]
                for s, d in zip((v.aileron, v.elevator, v.rudder), cmd[1:]):
                    u[s.channel] = s.command(d)
        else:
            goal = math.radians(PULL_UP_DEG) if phase == "pull-up" else 0.0
            gamma_d = goal if phase == "level" else _pull(t, t_pull, gamma_from, goal)
            q = quat_from_euler(*euler)
            out = bs.update(DT, AircraftState(vel, q, rates, h, calm), LEVEL_SPEED, gamma_d, 0.0)
            u[v.thrust_channel] = out.thrust / v.max_thrust
            for s, d in zip((v.aileron, v.elevator, v.rudder), out.surfaces):
                u[s.channel] = s.command(d)
        if k % every == 0:
            run.t.append(t)
            run.pos.append(body.p)
            run.vel.append(body.v)
            run.accel_g.append(math.sqrt(sum(f * f for f in body.specific_force_body())) / G0)
            run.phase.append(phase)
            run.alpha_deg.append(math.degrees(alpha))
            run.gamma_deg.append(math.degrees(gamma))
            run.load_g.append(load)
        body.step(DT, u, wind)
    return run


def manoeuvre_metrics(run: Manoeuvre) -> dict:
    """metrics() over the ballistic phase from t_in (the push-over's end), and how the manoeuvre went."""
    out = {"injection_s": run.injection_s, "t_in_s": run.t_in, "exit_s": run.exit_s, "aborted": run.aborted,
           "load_g_max": float(max(run.load_g)), "alpha_deg_range": (float(min(run.alpha_deg)),
                                                                      float(max(run.alpha_deg))),
           "end_phase": run.phase[-1], "end_gamma_deg": run.gamma_deg[-1]}
    if run.injection_s is None:
        return out
    t_in = run.t_in if run.t_in is not None else math.inf
    sel = [i for i, ph in enumerate(run.phase) if ph == "ballistic" and run.t[i] >= t_in]
    if not sel:
        return out
    part = Run(t=[run.t[i] - t_in for i in sel], pos=[run.pos[i] for i in sel],
               vel=[run.vel[i] for i in sel], accel_g=[run.accel_g[i] for i in sel])
    out.update(metrics(part, gravity(-run.pos[sel[0]][2])))
    out["ballistic_s"] = part.t[-1]
    return out


# -- through the whole stack: the PARABOLA mode over MAVLink (scenario kind "parabola") --------------

@dataclass(frozen=True)
class ParabolaPlan:
    """The scenario's [experiment] table (kind = "parabola"): how long the ground station waits in LOITER
    after arming before asking for the mode, and for the mode to end."""
    after_arming_s: float = 10.0
    timeout_s: float = 120.0


def plan_from_table(table: dict, source) -> ParabolaPlan:
    from sim_bridge.table import Table
    t = Table(table, "[experiment] ", source)
    t.string("kind")
    plan = ParabolaPlan(t.number("after_arming_s", default=10.0), t.number("timeout_s", default=120.0))
    t.done()
    return plan


def run_experiment(plan: ParabolaPlan, cfg) -> dict:
    """Arm (in the air), LOITER, DO_SET_MODE to PARABOLA (custom main 4, sub 20), wait for it to hand back
    to LOITER; the ballistic phase (between the FCC's "0 g" and its pull-out or abort STATUSTEXT) judged
    from ground truth: ``truth_metrics``."""
    from pymavlink.dialects.v20 import common as mavlink

    from sitl.flight import TakeoffPlan, run_flight
    from vocab import modes

    def script(gcs, _plan, rec):
        gcs.wait_heartbeat()
        gcs.arm(60.0)
        rec.mark("armed", gcs)
        gcs.hold(plan.after_arming_s)
        if gcs.command_ok(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                          *modes.PARABOLA) != mavlink.MAV_RESULT_ACCEPTED:
            raise RuntimeError("PARABOLA refused")
        gcs.wait(lambda: gcs.mode == modes.PARABOLA, 5.0, "PARABOLA in HEARTBEAT")
        rec.mark("parabola", gcs)
        gcs.wait(lambda: gcs.mode == modes.LOITER, plan.timeout_s, "the mode's end (LOITER)")
        rec.mark("done", gcs)
        gcs.hold(5.0)
    summary = run_flight(cfg, TakeoffPlan(), script=script)
    try:
        truth = dict(np.load(f"{cfg.run_dir}/truth.npz"))
    except OSError:
        return summary
    texts = [(t, text) for t, _, text in summary.get("events", ())]
    summary["figures"] = truth_metrics(truth, texts)
    summary["experiment"] = "parabola"
    return summary


def truth_metrics(truth, texts) -> dict:
    """The ballistic phase from the FCC's 'Parabola: fixed' (t_in, the push-over done) to its pull-out or
    abort: the residual
    acceleration at the CG, |accel - g| / g0 from the truth log, its RMS, maximum and the longest stretch
    below MICRO_G; how the mode ended."""
    start = next((t for t, text in texts if text == "Parabola: fixed"), None)
    end = next((t for t, text in texts if start is not None and t >= start and (
        "pull-out" in text or "aborted" in text)), None)
    out = {"aborted": next((text for _, text in texts if "aborted" in text), "")}
    if start is None or end is None:
        return out
    t, accel, pos = truth["t"], truth["accel"], truth["pos"]
    sel = (t >= start) & (t <= end)
    g = np.array([gravity(-z) for z in pos[sel, 2]])
    a = np.linalg.norm(accel[sel] - np.outer(g, (0.0, 0.0, 1.0)), axis=1) / G0
    run = Run(t=list(t[sel] - start), pos=list(pos[sel]), vel=list(truth["vel"][sel]), accel_g=list(a))
    out.update(metrics(run, float(g.mean())))
    out.update(ballistic_s=float(end - start), accel_g_rms=float(np.sqrt(np.mean(a * a))))
    return out
