"""Seed 002's gains: PID loops pitch-from-elevator and roll-from-aileron found by Complex-RF.

The thesis (ch. 7) optimises a PID on each of its two transfer functions for the least summed
squared error of the unit step response, with Complex-RF (Appendix E, gcs_tools/tune/complex_rf.py),
once on the nominal model (Table 7.1) and once on three models together -- the nominal one and
the ones with C_mq (pitch) or C_lp (roll) 10 % lower and higher -- for robustness (Table 7.2).
Both tables lost their numbers in the scan, so our gains stand alone.

Here, per loop:
- the plant: the simulator's own model of the flying wing linearised at the cruise, 10 m/s at
  100 m (sim_bridge/dynamics/linear.py), surface deflection (rad) -> angle (rad), the sign taken so
  that a positive command is a positive torque (PX4's convention: the elevator's sign flips),
  behind a servo of first-order lag SERVO_TAU (ours: the thesis' transfer functions have none,
  and without it the optimum is a 20 ms rise time that no hobby servo gives);
- the controller: C(s) = K_P + K_I / s + K_D s / (s / W_C + 1), unity feedback, the derivative
  filtered at W_C = 50 rad/s (ours: the thesis' D is unfiltered);
- the objective: the thesis' sumsqr(y - 1) of the closed loop's unit step, sum_k e_k^2 dt over
  HORIZON_S at DT (the Simulink run is lost; 10 s is seven of the Dutch roll's periods);
- the constraints (ours, as the multirotor's design, gcs_tools/tune/design.py): closed loop
  stable, phase margin >= PM_MIN and a gain margin of at least GM_MIN_DB either way on every
  model -- the roll loop's plant is unstable (the Dutch roll), so its margin is the gain
  *reduction* that destabilises it (python-control's gm < 1) -- the gains in [0, GAIN_MAX];
- robust: the sum of the objectives over the three models, the constraints on all.
Step figures per gain set and model: overshoot (%), 2 % settling time and rise time (python-control).
"""
from __future__ import annotations

import dataclasses
import math

import control as ct
import numpy as np
from scipy import signal

from gcs_tools.tune.complex_rf import complex_rf
from gcs_tools.tune.design import fast_margins, pid_poly
from gcs_tools.tune.sysid import discretize_zoh
from sim_bridge.dynamics.linear import transfer_function
from sim_bridge.vehicle import load_vehicle

SPEED, ALT = 10.0, 100.0
W_C = 50.0
SERVO_TAU = 0.05                          # s: a hobby servo's 60 deg in about 0.1 s, as a first-order lag
HORIZON_S, DT = 10.0, 0.01
PM_MIN, GM_MIN_DB = 45.0, 6.0
GAIN_MAX = (5.0, 10.0, 1.0)              # K_P, K_I, K_D (rad of surface per rad, per rad s, per rad/s)
PERTURBED = {"pitch": "C_mq", "roll": "C_lp"}
FRACTION = 0.10


def plants(vehicle: str = "flying_wing", loop: str = "pitch") -> dict:
    """{label: (num, den)}: the nominal model and the two with the loop's derivative off by +-10 %."""
    vdef = load_vehicle(vehicle)
    key = PERTURBED[loop]
    out = {}
    for label, factor in (("nominal", 1.0), (f"{key} -10 %", 1.0 - FRACTION), (f"{key} +10 %", 1.0 + FRACTION)):
        v = dataclasses.replace(vdef, aero={**vdef.aero, key: vdef.aero[key] * factor})
        num, den = transfer_function(v, SPEED, ALT, loop)
        sign = 1.0 if num[-1] / den[-1] > 0 else -1.0
        out[label] = (sign * num, np.polymul(den, [SERVO_TAU, 1.0]))
    return out


def closed_loop(gains, plant):
    cn, cd = pid_poly(gains[0], gains[1], 0.0, gains[2], W_C)
    gn, gd = plant
    ln, ld = np.polymul(cn, gn), np.polymul(cd, gd)
    return (ln, ld), (ln, np.polyadd(ld, ln))


def step_error_cost(cl) -> float:
    """sum_k e_k^2 dt of the unit step over HORIZON_S, the response sampled exactly (zero-order hold)."""
    num, den = cl
    b, a, _ = discretize_zoh(num / den[0], den / den[0], DT)
    e = 1.0 - signal.lfilter(b, a, np.ones(int(round(HORIZON_S / DT))))
    return float(np.sum(e * e) * DT)


def _feasible(gains, models) -> bool:
    for plant in models.values():
        (ln, ld), (num, den) = closed_loop(gains, plant)
        if np.any(np.real(np.roots(den)) >= 0.0):
            return False
        gm, pm, _, _ = fast_margins(ln, ld)
        if pm < PM_MIN or abs(20 * math.log10(gm)) < GM_MIN_DB:
            return False
    return True


def design(models: dict, seed: int = 2, max_evals: int = 800) -> dict:
    """The gains minimising the summed objective over ``models`` within the constraints."""
    def cost(x):
        return sum(step_error_cost(closed_loop(x, p)[1]) for p in models.values())

    lo, hi = np.zeros(3), np.array(GAIN_MAX)
    start = next((x for x in _starts() if _feasible(x, models)), None)
    if start is None:        # the roll loop is open-loop unstable: zero gains are no start
        raise ValueError("no stabilising gains with the required margins on the start grid")
    res = complex_rf(cost, lo, hi, feasible=lambda x: _feasible(x, models), x0=start, rng=seed,
                     max_evals=max_evals, restarts=3, tol_func=1e-7, tol_x=1e-5)
    return {"kp": float(res.x[0]), "ki": float(res.x[1]), "kd": float(res.x[2]), "cost": float(res.fun),
            "evaluations": int(res.nfev)}


def _starts():
    """A coarse grid of gains, smallest first, to find a feasible first point for the search."""
    for kp in (0.05, 0.1, 0.2, 0.5, 1.0, 2.0):
        for kd in (0.0, 0.02, 0.05, 0.1, 0.2):
            for ki in (0.0, 0.1 * kp, kp):
                yield np.array([kp, ki, kd])


def step_figures(gains, plant) -> dict:
    (ln, ld), cl = closed_loop(gains, plant)
    info = ct.step_info(ct.tf(*cl), T=np.arange(0.0, 3 * HORIZON_S, DT), SettlingTimeThreshold=0.02)
    gm, pm, _, _ = fast_margins(ln, ld)
    return {"overshoot_pct": float(info["Overshoot"]), "settling_s": float(info["SettlingTime"]),
            "rise_s": float(info["RiseTime"]), "sse": step_error_cost(cl), "pm_deg": pm,
            "gm_db": 20 * math.log10(gm) if math.isfinite(gm) else math.inf}


def run(vehicle: str = "flying_wing") -> dict:
    """Both loops, nominal and robust designs, and every design's step figures on every model."""
    out = {}
    for loop in PERTURBED:
        models = plants(vehicle, loop)
        sets = {"nominal": design({"nominal": models["nominal"]}), "robust": design(models)}
        out[loop] = {"models": {k: (list(n), list(d)) for k, (n, d) in models.items()}, "gains": sets,
                     "steps": {name: {label: step_figures((g["kp"], g["ki"], g["kd"]), p)
                                      for label, p in models.items()} for name, g in sets.items()}}
    return out
