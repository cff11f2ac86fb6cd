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
                 v.max_thrust)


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
            cmd = ctl.update(t, every * DT, body.v, body.euler(), body.omega, air(h).density, gravity(h))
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
    settled = t > 5.0
    return {"micro_g_s": float(best), "accel_g_max_after_5s": float(a[settled].max()),
            "accel_g_rms_after_5s": float(np.sqrt(np.mean(a[settled] ** 2))),
            "pos_err_max_m": float(np.linalg.norm(pos - ref_p, axis=1).max()),
            "vel_err_max_mps": float(np.linalg.norm(vel - ref_v, axis=1).max()),
            "vel_err_after_5s_mps": float(np.linalg.norm(vel - ref_v, axis=1)[settled].max())}
