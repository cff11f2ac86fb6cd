"""Seed 001's experiment (Sec. VI): the A-37 flies an aggressive speed, climb and heading profile
under each back-stepping law, in calm air and in a steady wind shear with the 1-cosine gust.

In one process: the simulator's aircraft (sim_bridge/dynamics/fixedwing.py) and the FCC's
controller (fcc/fixedwing/backstepping.py), fed the true state and the true wind (an ideal
air-data system; see that module's docstring for what an unknown wind does), stepped at 250 Hz.
The MAVLink path comes with the FCC's fixed-wing class.

The profile is our rebuild of Figs. 3-4, whose curves the scan kept only as axes (V between
100 and 160 m/s over 200 s, angles of some tens of degrees): cosine ramps between holds,

    V_d     120 m/s; to 150 over 20-40 s; to 110 over 120-140 s
    gamma_d 0; to +10 deg over 30-40 s, back to 0 over 60-70 s; to -5 deg over 150-160 s, 0 over 180-190 s
    chi_d   0; to 90 deg over 50-80 s; to -30 deg over 130-160 s

Disturbed: a logarithmic wind shear (5 m/s at 20 ft from the west, z0 = 2 ft: 16 m/s at 1 km;
the seed does not give its shear) and the seed's gust, [5, 5, 5] m/s over 10 wing spans at
t = 100 s, flown into at the airspeed.

Metrics (ours: the seed reports its results as plots): RMS and maximum error of V, gamma and
chi over the run after its first SETTLE_S (the start is level on a ground heading of 0, which in
the shear is 7.6 deg off the air-relative one the loops track); the peak deviation of alpha in the 20 s after the gust from its value just
before; the recovery time, from the gust to the last instant any error is outside 1 m/s,
0.5 deg of gamma or 1 deg of chi, within the 20 s hold the gust falls in (100-120 s; inf if
still outside at its end); and the time the thrust spends saturated (at 0 or F_max).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fcc.fixedwing.backstepping import FILTERED, THEOREM_1, THEOREM_2, Airframe, AircraftState, \
    BacksteppingController
from sim_bridge.dynamics.fixedwing import FixedWing, FixedWingDef
from sim_bridge.environment import Environment
from vocab.aero import Geometry

DT = 0.004
RECORD_EVERY = 5                      # 50 Hz records
LAWS = {THEOREM_1: "Theorem 1", THEOREM_2: "Theorem 2", FILTERED: "filtered"}
GUST_S = 100.0
START_SPEED, START_ALT = 120.0, 1000.0
BANDS = (1.0, math.radians(0.5), math.radians(1.0))      # recovery bands: V m/s, gamma, chi rad
RECOVERY_WINDOW_S = 20.0                                  # the profile's hold after the gust
SETTLE_S = 10.0


def ramp(t: float, t0: float, length: float) -> float:
    return 0.0 if t < t0 else 1.0 if t > t0 + length else 0.5 * (1 - math.cos(math.pi * (t - t0) / length))


def seed_profile(t: float, state=None, position=None):
    """(V_d m/s, gamma_d rad, chi_d rad) at t: the rebuild of Figs. 3-4 in the module docstring."""
    v = 120.0 + 30.0 * ramp(t, 20, 20) - 40.0 * ramp(t, 120, 20)
    gamma = math.radians(10.0 * (ramp(t, 30, 10) - ramp(t, 60, 10)) - 5.0 * (ramp(t, 150, 10) - ramp(t, 180, 10)))
    chi = math.radians(90.0 * ramp(t, 50, 30) - 120.0 * ramp(t, 130, 30))
    return v, gamma, chi


def disturbed(vdef: FixedWingDef, gust_s: float = GUST_S) -> Environment:
    """The seed's disturbances: a steady wind shear and the [5, 5, 5] m/s gust of 10 spans."""
    return Environment({"wind_speed": 5.0, "wind_dir_deg": 270.0, "shear": {"z0_m": 0.6096},
                        "gust": {"amplitude": [5.0, 5.0, 5.0], "length_m": 10 * vdef.span, "start_s": gust_s,
                                 "convected_by": "airspeed"}})


def airframe(v: FixedWingDef) -> Airframe:
    """The controller's knowledge of the aircraft: here the simulator's own coefficients."""
    return Airframe(v.aero, Geometry(v.span, v.chord, v.area), v.mass, v.inertia, v.max_thrust, v.thrust_tau,
                    (v.aileron.max_rad, v.elevator.max_rad, v.rudder.max_rad))


@dataclass
class Run:
    law: int
    t: list = field(default_factory=list)
    actual: list = field(default_factory=list)      # (V, gamma, chi) air-relative
    desired: list = field(default_factory=list)
    alpha: list = field(default_factory=list)
    beta: list = field(default_factory=list)
    mu: list = field(default_factory=list)
    thrust: list = field(default_factory=list)
    rates: list = field(default_factory=list)
    surfaces: list = field(default_factory=list)
    position: list = field(default_factory=list)    # NED m


def fly(vdef: FixedWingDef, law: int, seconds: float, env: Environment | None = None, wind_known: bool = True,
        params: dict | None = None, profile=seed_profile, start=(START_SPEED, START_ALT)) -> Run:
    """Fly ``profile(t, state, position)`` -> (V_d, gamma_d, chi_d) for ``seconds`` from a level start
    (``start`` = speed, altitude, and optionally a heading in rad); the record of the run."""
    body = FixedWing(vdef, alt0=0.0)
    body.start_level(*start)
    ctl = BacksteppingController(airframe(vdef), {"BS_LAW": law, **(params or {})})
    u, run, calm = [0.0] * 16, Run(law), (0.0, 0.0, 0.0)
    for k in range(round(seconds / DT)):
        t = k * DT
        wind = env.wind_ned(t, body.p, body.air_data(calm)[0]) if env else calm
        state = AircraftState(body.v, body.q, body.omega, -body.p[2], wind if wind_known else calm)
        cmd = profile(t, state, body.p)
        out = ctl.update(DT, state, *cmd)
        u[vdef.thrust_channel] = out.thrust / vdef.max_thrust
        for s, d in zip((vdef.aileron, vdef.elevator, vdef.rudder), out.surfaces):
            u[s.channel] = s.command(d)
        if k % RECORD_EVERY == 0:
            d = out.desired
            run.t.append(t)
            run.actual.append((d["speed"], d["gamma"], d["chi"]))
            run.desired.append(cmd)
            run.alpha.append(d["alpha"])
            run.beta.append(d["beta"])
            run.mu.append(d["mu"])
            run.thrust.append(out.thrust)
            run.rates.append(body.omega)
            run.surfaces.append(out.surfaces)
            run.position.append(body.p)
        body.step(DT, u, wind)
        if body.on_ground:
            break
    return run


def errors(run: Run) -> np.ndarray:
    """(V, gamma, chi) errors of every record, chi wrapped to +-pi."""
    e = np.asarray(run.actual) - np.asarray(run.desired)
    e[:, 2] = (e[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return e


def metrics(run: Run, vdef: FixedWingDef, gust_s: float | None = None) -> dict:
    e, t = errors(run), np.asarray(run.t)
    out = {"law": LAWS[run.law]}
    settled = e[t >= SETTLE_S]
    for i, (name, scale) in enumerate((("V", 1.0), ("gamma", 180 / math.pi), ("chi", 180 / math.pi))):
        out[f"{name}_rms"] = float(np.sqrt(np.mean(settled[:, i] ** 2)) * scale)
        out[f"{name}_max"] = float(np.max(np.abs(settled[:, i])) * scale)
    thrust = np.asarray(run.thrust)
    saturated = (thrust <= 0.0) | (thrust >= vdef.max_thrust)
    out["thrust_saturated_s"] = float(np.sum(saturated) * DT * RECORD_EVERY)
    if gust_s is not None:
        alpha = np.degrees(np.asarray(run.alpha))
        before = alpha[np.searchsorted(t, gust_s) - 1]
        window = (t >= gust_s) & (t <= gust_s + 20.0)
        out["alpha_peak_dev_deg"] = float(np.max(np.abs(alpha[window] - before)))
        after = (t >= gust_s) & (t < gust_s + RECOVERY_WINDOW_S)
        outside = np.any(np.abs(e[after]) > np.asarray(BANDS), axis=1)
        out["recovery_s"] = (math.inf if outside[-1] else float(t[after][outside][-1] - gust_s + DT * RECORD_EVERY)
                             ) if outside.any() else 0.0
    return out
