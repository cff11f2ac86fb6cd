"""Issue #7 end to end in SITL: identification flight -> ``gcs tune`` -> retuned flights.

On a vehicle the FCC was not told about (a scenario's ``vehicle`` with a
different ``airframe``, e.g. missions/vehicles/x8_unknown.toml flown with the
x8 airframe):

1. the identification mission (missions/identification.waypoints: DO_SYSID
   chirps on roll, pitch, yaw and throttle, drag legs, a climb) with LOG_RATE_HZ 250;
2. the seed-004 procedure on its flight log (gcs_tools/tune/pipeline.py,
   what ``gcs tune`` runs): rate and throttle models, C_thr/C_lon/C_lat/C_down, robust
   attitude and yaw gains, observer; the parameter file (.json, the FCC's own
   parameter file) and the PNG report; the identified numbers against the
   simulator's vehicle file (truth);
3. validation: a hover and the square mission flown with the airframe's
   default parameters and again with the tuned ones, the tuned file placed
   as the FCC's parameter file (``<state>/params.json``, loaded at boot).

Figures: the largest drag-constant error (%), the C_thr and motor-lag errors (%), and the
hover and mission figures of both validation sets.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

from gcs_tools import missionfile
from gcs_tools.tune import pipeline
from sitl import tune_truth
from sim_bridge.scenario import REPO_ROOT
from sim_bridge.table import Table
from sitl.flight import HoverPlan, MissionPlan, fly_hover, fly_mission, run_flight
from sitl.processes import SitlConfig

DRAG_NAMES = ("MDL_C_LON", "MDL_C_LAT", "MDL_C_DOWN")


@dataclass
class TunePlan:
    """The scenario's [experiment] table (kind = "tune")."""
    identification: Path
    validation: Path
    hover_s: float = 20.0
    takeoff_alt: float = 10.0


def plan_from_table(table: dict, source) -> TunePlan:
    t = Table(table, "[experiment] ", source)
    t.string("kind")
    paths = {}
    for key, default in (("identification", "missions/identification.waypoints"),
                         ("validation", "missions/square.waypoints")):
        text = t.string(key, default=default)
        path = Path(text) if Path(text).is_absolute() else REPO_ROOT / text
        if not path.is_file():
            t.fail(key, f"{text!r} not found")
        paths[key] = path
    plan = TunePlan(**paths, hover_s=t.number("hover_s", default=20.0),
                    takeoff_alt=t.number("takeoff_alt", default=10.0))
    t.done()
    return plan


def run_experiment(plan: TunePlan, cfg: SitlConfig) -> dict:
    out = {"experiment": "tune", "pngs": []}
    ident = _fly(cfg, "identify", MissionPlan(str(plan.identification), _items(plan.identification)), fly_mission,
                 extra=["--param", "LOG_RATE_HZ=250"])
    out["identification"] = _brief(ident)
    if not ident.get("ok"):
        return {**out, "ok": False, "error": f"identification flight: {ident.get('error')}"}
    log = pipeline.load_log(os.path.join(cfg.run_dir, "identify"))
    try:
        res = pipeline.tune_from_log(log)
    except pipeline.TuneError as exc:
        return {**out, "ok": False, "error": f"gcs tune: {exc}"}
    res.truth = tune_truth.truth_table(res, cfg.vehicle, cfg.airframe)
    params_file = os.path.join(cfg.run_dir, "tuned", "state", "params.json")
    files = pipeline.write_outputs(res, params_file, os.path.join(cfg.run_dir, "report"), log)
    out["pngs"] = [p for k, p in files.items() if p.endswith(".png")]
    out["tune"] = {"text": res.text(), "truth": res.truth, "params_file": params_file}
    out["validation"] = {label: _validate(cfg, plan, label) for label in ("default", "tuned")}
    out["figures"] = _figures(res.truth, out["validation"])
    out["ok"] = all(v["hover"].get("ok") and v["mission"].get("ok") for v in out["validation"].values())
    return out


def _items(path: Path) -> list:
    return missionfile.read(path).items


def _fly(cfg: SitlConfig, name: str, plan, script, extra=()) -> dict:
    run = replace(cfg, run_dir=os.path.join(cfg.run_dir, name), fcc_args=[*cfg.fcc_args, *extra])
    return run_flight(run, plan, script=script)


def _validate(cfg: SitlConfig, plan: TunePlan, label: str) -> dict:
    """Hover and mission with the airframe defaults, or with the tuned parameter file as the FCC's own."""
    results = {}
    for kind, flight, script in (("hover", HoverPlan(takeoff_alt=plan.takeoff_alt, hover_s=plan.hover_s), fly_hover),
                                 ("mission", MissionPlan(str(plan.validation), _items(plan.validation)), fly_mission)):
        run_dir = os.path.join(cfg.run_dir, label, kind)
        if label == "tuned":
            _install(os.path.join(cfg.run_dir, "tuned", "state", "params.json"), os.path.join(run_dir, "state"))
        results[kind] = _brief(run_flight(replace(cfg, run_dir=run_dir), flight, script=script))
    return results


def _install(params_file: str, state_dir: str) -> None:
    """The tuned file becomes the FCC's parameter file, read at boot (fcc/params.py)."""
    os.makedirs(state_dir, exist_ok=True)
    with open(params_file) as src, open(os.path.join(state_dir, "params.json"), "w") as dst:
        dst.write(src.read())


BRIEF = ("ok", "error", "sim_time_s", "wall_time_s", "hover_rms_horizontal_m", "hover_rms_altitude_m",
         "hover_max_horizontal_m", "max_cross_track_m", "rms_cross_track_m", "land_error_m", "touchdown_error_m")


def _brief(summary: dict) -> dict:
    return {k: summary[k] for k in BRIEF if k in summary}


def _figures(truth: list, validation: dict) -> dict:
    errors = {row["quantity"]: abs(float(row["error_pct"])) for row in truth}
    fig = {"drag_error_max_pct": max(errors[n] for n in DRAG_NAMES if n in errors),
           "c_thr_error_pct": errors.get("MDL_C_THR"), "motor_lag_error_pct": errors.get("thrust tau")}
    for label, runs in validation.items():
        for key in ("hover_rms_horizontal_m", "hover_rms_altitude_m"):
            fig[f"{label}_{key}"] = runs["hover"].get(key)
        for key in ("max_cross_track_m", "land_error_m"):
            fig[f"{label}_{key}"] = runs["mission"].get(key)
    return fig
