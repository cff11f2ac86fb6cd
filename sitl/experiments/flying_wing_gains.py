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

The design itself -- closed loop, objective, constraints, the Complex-RF search, the step figures -- is
gcs_tools/tune/fixedwing.py's, where ``gcs tune``'s fixed-wing path runs it on the transfer functions it
identifies from a flight log (this module adds the simulator's linear model and the servo lag; gcs_tools may
not import the simulator, so the shared part lives there).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from gcs_tools.tune.fixedwing import (DT, GAIN_MAX, GM_MIN_DB, HORIZON_S, PM_MIN, W_C, closed_loop, design,
                                      feasible, step_error_cost, step_figures)
from sim_bridge.dynamics.linear import transfer_function
from sim_bridge.vehicle import load_vehicle

__all__ = ["SPEED", "ALT", "SERVO_TAU", "PERTURBED", "FRACTION", "plants", "run",
           # the design, gcs_tools/tune/fixedwing.py's, under the names the benchmarks and tests use
           "DT", "GAIN_MAX", "GM_MIN_DB", "HORIZON_S", "PM_MIN", "W_C", "closed_loop", "design", "feasible",
           "step_error_cost", "step_figures"]

SPEED, ALT = 10.0, 100.0
SERVO_TAU = 0.05                          # s: a hobby servo's 60 deg in about 0.1 s, as a first-order lag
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
