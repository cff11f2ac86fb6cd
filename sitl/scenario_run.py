"""Fly a scenario file (missions/scenarios/*.toml) and judge its expectations.

The scenario sets up the simulator (vehicle, seed, environment, sensors,
battery, faults, world) and the FCC's parameters. A mission scenario: the
scripted ground station flies the mission as ``sitl fly`` does
(sitl.flight.fly_mission: it ends when the mission does or the vehicle
disarms -- a failsafe landing) and keeps its heartbeat off while a
``gcs_link`` fault is active (that is how a lost radio looks to the FCC).
An ``[experiment]`` scenario runs that experiment instead (sitl.experiments;
pick_and_place is a mission plus its measurements). The ``[expect]`` table
is then checked against ground truth, the experiment's figures and the
STATUSTEXTs the ground station received.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_tools import missionfile
from sim_bridge.faults import FaultSchedule
from sim_bridge.scenario import FIGURE_LIMITS, Scenario, load_scenario
from sitl import experiments
from sitl.experiments import pick_place
from sitl.flight import MissionPlan, fly_mission, run_flight
from sitl.processes import SitlConfig



def _truth_at(truth, t_s: float):
    t = truth["t"]
    return truth["pos"][np.searchsorted(t, t_s).clip(0, len(t) - 1)]


def _failsafe_time(scenario, events) -> float:
    """When the FCC reacted (its STATUSTEXT), else when the first fault began:
    'lands in place' is judged from where the landing started."""
    wanted = scenario.expect.get("statustext", "").lower()
    for t, _, text in events:
        if wanted and wanted in text.lower():
            return t
    return min(f.at_s for f in scenario.faults)


def judge(scenario, summary: dict, truth, events) -> dict:
    """Each [expect] key -> {'ok': bool, 'measured': value}."""
    exp, out = scenario.expect, {}
    origin = summary.get("takeoff_point_ned")
    end = truth["pos"][-1] if len(truth["t"]) else None
    if "disarmed" in exp:
        out["disarmed"] = {"ok": ("disarmed" in summary["phases"]) == exp["disarmed"],
                           "measured": "disarmed" in summary["phases"]}
    if "statustext" in exp:
        texts = [text for _, _, text in events]
        hit = next((t for t in texts if exp["statustext"].lower() in t.lower()), None)
        out["statustext"] = {"ok": hit is not None, "measured": hit or texts[-5:]}
    if "touchdown_from_home_max_m" in exp and origin is not None and end is not None:
        d = math.hypot(end[0] - origin[0], end[1] - origin[1])
        out["touchdown_from_home_max_m"] = {"ok": d <= exp["touchdown_from_home_max_m"], "measured": round(d, 3)}
    if "touchdown_from_fault_max_m" in exp and end is not None:
        p = _truth_at(truth, _failsafe_time(scenario, events))
        d = math.hypot(end[0] - p[0], end[1] - p[1])
        out["touchdown_from_fault_max_m"] = {"ok": d <= exp["touchdown_from_fault_max_m"], "measured": round(d, 3)}
    if "touchdown_speed_max" in exp:
        v = summary.get("touchdown_speed_mps", math.inf)
        out["touchdown_speed_max"] = {"ok": v <= exp["touchdown_speed_max"], "measured": round(v, 3)}
    if "land_error_max_m" in exp:
        v = summary.get("land_error_m", math.inf)
        out["land_error_max_m"] = {"ok": v <= exp["land_error_max_m"], "measured": round(v, 3)}
    if "unhealthy" in exp:
        out["unhealthy"] = _unhealthy(exp["unhealthy"], summary.get("sys_status"))
    if "max_sim_s" in exp:
        out["max_sim_s"] = {"ok": summary.get("sim_time_s", math.inf) <= exp["max_sim_s"],
                            "measured": summary.get("sim_time_s")}
    if exp.get("outcome") == "mission_complete":
        out["outcome"] = {"ok": bool(summary.get("reached_in_order")), "measured": summary.get("reached")}
    out.update(judge_figures(exp, summary.get("figures", {})))
    return out


def _sys_status_bit(name: str) -> int:
    return getattr(mavlink, f"MAV_SYS_STATUS_{name}", None) or getattr(mavlink, f"MAV_SYS_STATUS_SENSOR_{name}")


def _unhealthy(names, sys_status) -> dict:
    """Each named bit present and not healthy in the last SYS_STATUS seen."""
    if sys_status is None:
        return {"ok": False, "measured": "no SYS_STATUS received"}
    present, health = sys_status["present"], sys_status["health"]
    bad = [n for n in names if not (present & _sys_status_bit(n)) or health & _sys_status_bit(n)]
    return {"ok": not bad, "measured": f"health 0x{health:08x}" + (f", still healthy: {bad}" if bad else "")}


def judge_figures(exp: dict, figures: dict) -> dict:
    """The experiment keys of [expect] against the experiment's figures (missing = failed)."""
    out = {}
    for key, (figure, bound) in FIGURE_LIMITS.items():
        if key in exp:
            value = figures.get(figure, math.nan)
            ok = value <= exp[key] if bound == "max" else value >= exp[key]
            out[key] = {"ok": bool(ok), "measured": round(value, 4)}
    return out


def run_scenario(path, instance: int = 0, run_dir: str | None = None, pin: bool = True,
                 gcs_heartbeat: bool = True, params: dict | None = None) -> dict:
    """Fly a scenario (a file, a bundled name, or a loaded Scenario); ``gcs_heartbeat`` False: a
    ground station that never sends a HEARTBEAT (the link-loss failsafe must then never arm);
    ``params``: FCC parameters on top of the scenario's (e.g. ACC_CTRL=1)."""
    scenario = path if isinstance(path, Scenario) else load_scenario(path)
    if params:
        scenario = dataclasses.replace(scenario, params={**scenario.params, **params})
    plan = experiments.plan_for(scenario)
    cfg = SitlConfig(vehicle=scenario.vehicle, airframe=scenario.airframe, instance=instance, seed=scenario.seed,
                     env=scenario.env,
                     sensors=scenario.sensors, pin=pin, run_dir=run_dir or f"runs/scenario-{scenario.name}",
                     fcc_args=scenario.fcc_args(), sim_args=scenario.extra_sim_args())
    fly_itself = experiments.runner_for(plan)
    if fly_itself is not None:
        summary = fly_itself(plan, cfg)
        return _verdict(scenario, summary, judge_figures(scenario.expect, summary.get("figures", {})))
    summary = _fly_mission(scenario, cfg, gcs_heartbeat)
    truth_path = f"{cfg.run_dir}/truth.npz"
    try:
        truth = dict(np.load(truth_path))
    except OSError:
        return _verdict(scenario, summary, {})
    if isinstance(plan, pick_place.PickPlacePlan):
        summary.update(pick_place.measure(plan, truth, cfg.run_dir))
    return _verdict(scenario, summary, judge(scenario, summary, truth, summary.get("events", [])))


def _fly_mission(scenario, cfg: SitlConfig, gcs_heartbeat: bool) -> dict:
    items = missionfile.read(scenario.mission).items
    link_down = FaultSchedule(scenario.faults).active_gcs_link_drop if gcs_heartbeat else (lambda t: True)
    return run_flight(cfg, MissionPlan(str(scenario.mission), items), script=fly_mission, link_down=link_down)


def _verdict(scenario, summary: dict, expect: dict) -> dict:
    summary["scenario"] = scenario.name
    summary["expect"] = expect
    summary["passed"] = bool(summary.get("ok")) and all(v["ok"] for v in expect.values())
    return summary
