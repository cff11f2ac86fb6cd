"""The simulator's true vehicle in the terms of the identification: ``sitl tune --truth``.

The launcher's part of tuning: ``gcs tune`` identifies and designs from a
flight log alone (gcs_tools/tune), as it would for a real vehicle; in SITL
the true constants are known, and this module -- which may read the
simulator's vehicle file and the FCC's airframe, as the launcher composes
both -- puts them beside the identified ones (``truth_table``).

For an identified model to be judged, the same quantities are derived from
``sim_bridge/vehicles/<name>.toml`` (the physics) and the FCC's airframe
(mixer geometry, ``fcc/airframes``) and rate gain K_w (``MIX_RATE_*``):

Rate-stabilised axis (linearised about hover, small signals; the mixer's
thrust linearisation makes a motor's thrust change follow its command
change through the rotor lag): with b the angular acceleration of delta = 1
through the mixer column (sum lever_i T_max col_i / I, as
docs/control_design.md), d = c_rot / I the rate damping of the airframe and
tau the motor lag,

    omega / delta = b / ((tau s + 1)(s + d) + b K_w)
                  = (b/tau) / (s^2 + (1/tau + d) s + (d + b K_w)/tau)

-- the Table 7 pitch form with b1 = 0 (no zero). The lag is asymmetric
(tau_up, tau_down) and a differential command moves half the thrust each
way; ``lag='mean'`` (default) uses (tau_up + tau_down)/2, 'down' the slow
one (docs/control_design.md's worst case). The DC gain b/(d + b K_w) does
not depend on the lag. For yaw the first-order form of Table 7 is the same
model without the motor lag, b/(s + d + b K_w), its pole the rate-loop
bandwidth; a first-order fit absorbs the lag and lands in between.

Translational model (Eq. 2-4): C_thr = n T_max / m (u_thr linear in
thrust), C_lon, C_lat, C_down from the vehicle's [drag] table.

Throttle (step 1's thrust model, a_down/u_thr = -C_thr/(tau s + 1)): C_thr
as above and tau the mean of tau_up and tau_down. A collective command moves
every rotor the same way, so a sine runs half its time on each lag: the
motors are not one linear lag, and the fitted tau lands between the two.
"""
from __future__ import annotations

import math
import os

import numpy as np

from fcc.airframes import AirframeError, load_airframe
from fcc.multirotor.control.mixer import allocation
from gcs_tools.tune.pipeline import KW_PARAM, TuneError, TuneResult
from sim_bridge.vehicle import load_vehicle

__all__ = ["axis_constants", "true_rate_model", "true_drag", "true_thrust_model", "compare",
           "rate_model_quantities", "identified_vs_true", "check_vehicle", "truth_table"]

AXES = {"roll": 0, "pitch": 1, "yaw": 2}
RATE_PARAMS = ("MIX_RATE_P", "MIX_RATE_Q", "MIX_RATE_R")


def axis_constants(vehicle: str = "quad_x", airframe: str | None = None) -> dict:
    """Per axis: b (rad/s^2 per unit delta), d (1/s), from the vehicle and the FCC mixer."""
    veh = load_vehicle(vehicle)
    af = load_airframe(airframe or vehicle)
    cols = allocation(af.rotors)
    t = veh.max_thrust
    out = {}
    for name, axis in AXES.items():
        col = cols[axis]
        torque = 0.0
        for r, c in zip(veh.rotors, col):
            lever = (-r.position[1], r.position[0], veh.moment_constant * r.spin)[axis]
            torque += lever * t * c
        out[name] = dict(b=torque / veh.inertia[axis], d=veh.rot_damping / veh.inertia[axis])
    out["tau_up"], out["tau_down"] = veh.tau_up, veh.tau_down
    return out


def true_rate_model(axis: str, kw: float, vehicle: str = "quad_x", airframe: str | None = None,
                    lag: str = "mean", order: int | None = None) -> dict:
    """The true delta -> rate model of one axis ('roll', 'pitch', 'yaw') with the mixer's
    rate gain ``kw``. ``order`` 2 (default roll/pitch) or 1 (default yaw, no motor lag).
    Returns num, den (monic), b, d, tau, dc_gain, wn, zeta."""
    k = axis_constants(vehicle, airframe)
    b, d = k[axis]["b"], k[axis]["d"]
    tau = {"mean": 0.5 * (k["tau_up"] + k["tau_down"]), "down": k["tau_down"], "up": k["tau_up"]}[lag]
    order = order or (1 if axis == "yaw" else 2)
    if order == 2:
        num = np.array([b / tau])
        den = np.array([1.0, 1.0 / tau + d, (d + b * kw) / tau])
        wn = math.sqrt(den[2])
        zeta = den[1] / (2 * wn)
    else:
        num, den = np.array([b]), np.array([1.0, d + b * kw])
        wn, zeta = den[1], 1.0
    return dict(num=num, den=den, b=b, d=d, tau=tau, kw=kw, dc_gain=b / (d + b * kw), wn=wn, zeta=zeta)


def true_drag(vehicle: str = "quad_x") -> dict:
    """The FCC model parameters the simulator's vehicle really has."""
    veh = load_vehicle(vehicle)
    return {"MDL_C_THR": veh.n_motors * veh.max_thrust / veh.mass, "MDL_C_LON": veh.drag[0],
            "MDL_C_LAT": veh.drag[1], "MDL_C_DOWN": veh.drag[2]}


def true_thrust_model(vehicle: str = "quad_x") -> dict:
    """The throttle model's quantities the simulator's vehicle has: C_thr (minus its DC gain), tau (mean lag)."""
    veh = load_vehicle(vehicle)
    return {"C_thr": true_drag(vehicle)["MDL_C_THR"], "tau": 0.5 * (veh.tau_up + veh.tau_down)}


def compare(identified: dict, truth: dict) -> list[dict]:
    """Rows (quantity, identified, true, error %) for the keys both have."""
    rows = []
    for key, true in truth.items():
        if key not in identified:
            continue
        ident = float(identified[key])
        err = 100.0 * (ident - true) / abs(true) if true else math.nan
        rows.append(dict(quantity=key, identified=ident, true=float(true), error_pct=err))
    return rows


def rate_model_quantities(num, den) -> dict:
    """Comparable figures of a rate model: DC gain, w_n, zeta (or the pole), coefficients."""
    num, den = np.atleast_1d(num), np.atleast_1d(den)
    out = {"dc_gain": num[-1] / den[-1]}
    if len(den) == 3:
        wn = math.sqrt(den[2])
        out.update(wn=wn, zeta=den[1] / (2 * wn), a1=den[1], a0=den[2], b0=num[-1])
        out["b1"] = num[0] if len(num) == 2 else 0.0
    else:
        out.update(pole=den[-1], b0=num[-1])
    return out


def identified_vs_true(rate_fits: dict | None = None, kw: dict | None = None, drag=None,
                       vehicle: str = "quad_x", airframe: str | None = None, lag: str = "mean",
                       thrust=None) -> list[dict]:
    """The comparison table of a whole identification: ``rate_fits`` {'roll'|'pitch'|'yaw':
    sysid.TFFit}, ``kw`` {axis: the MIX_RATE_* gain flown}, ``drag`` a dragfit.DragFit
    (or a dict of MDL_* values), ``thrust`` the first-order throttle TFFit. Rows named
    '<axis> dc_gain', '<axis> wn', ..., 'thrust C_thr', 'thrust tau' and MDL_*."""
    rows = []
    for axis, fit in (rate_fits or {}).items():
        order = len(fit.den) - 1
        tr = true_rate_model(axis, kw[axis], vehicle, airframe, lag, order=order)
        ident = rate_model_quantities(fit.num, fit.den)
        true = rate_model_quantities(tr["num"], tr["den"])
        keys = ("dc_gain", "wn", "zeta") if order == 2 else ("dc_gain", "pole")
        rows += [dict(r, quantity=f"{axis} {r['quantity']}")
                 for r in compare({k: ident[k] for k in keys}, {k: true[k] for k in keys})]
    if thrust is not None:
        ident = {"C_thr": -float(thrust.dc_gain), "tau": thrust.time_constant}
        rows += [dict(r, quantity=f"thrust {r['quantity']}") for r in compare(ident, true_thrust_model(vehicle))]
    if drag is not None:
        rows += compare(drag.params() if hasattr(drag, "params") else dict(drag), true_drag(vehicle))
    return rows


def check_vehicle(vehicle: str, airframe: str | None = None) -> str:
    """The FCC airframe of a simulator vehicle (name or .toml; default the same name);
    TuneError when either does not load."""
    if airframe is None:
        airframe = os.path.splitext(os.path.basename(str(vehicle)))[0]
    try:
        load_vehicle(vehicle)
        load_airframe(airframe)
    except (ValueError, AirframeError, OSError) as exc:
        raise TuneError(f"--truth {vehicle}: {exc}") from None
    return airframe


def truth_table(res: TuneResult, vehicle: str, airframe: str | None = None, lag: str = "mean") -> list:
    """The identified-vs-true rows for a simulator vehicle (name or .toml); stored in ``res.truth``.
    Copied gains are not compared."""
    airframe = check_vehicle(vehicle, airframe)
    kw = {axis: res.flown[KW_PARAM[axis]] for axis in res.rates}
    try:
        rows = identified_vs_true(res.rates, kw, res.drag, vehicle=vehicle, airframe=airframe, lag=lag,
                                        thrust=res.thrust)
    except (ValueError, AirframeError, OSError) as exc:
        raise TuneError(f"--truth {vehicle}: {exc}") from None
    res.truth, res.truth_vehicle = rows, str(vehicle)
    return rows
