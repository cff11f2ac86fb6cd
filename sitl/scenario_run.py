"""Fly a scenario file (missions/scenarios/*.toml) and judge its expectations.

The scenario sets up the simulator (vehicle, seed, environment, sensors,
battery, faults) and the FCC's parameters; the scripted ground station
flies the mission as ``sitl fly`` does (sitl.flight.fly_mission: it ends
when the mission does or the vehicle disarms -- a failsafe landing) and
keeps its heartbeat off while a ``gcs_link`` fault is active (that is how a
lost radio looks to the FCC). The ``[expect]`` table is then checked against
ground truth and the STATUSTEXTs the ground station received.
"""
from __future__ import annotations

import json
import math

import numpy as np

from gcs_tools import missionfile
from sim_bridge.faults import FaultSchedule
from sim_bridge.scenario import load_scenario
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
    if "max_sim_s" in exp:
        out["max_sim_s"] = {"ok": summary.get("sim_time_s", math.inf) <= exp["max_sim_s"],
                            "measured": summary.get("sim_time_s")}
    if exp.get("outcome") == "mission_complete":
        out["outcome"] = {"ok": bool(summary.get("reached_in_order")), "measured": summary.get("reached")}
    return out


def run_scenario(path, instance: int = 0, run_dir: str | None = None, pin: bool = True,
                 gcs_heartbeat: bool = True) -> dict:
    """Fly a scenario; ``gcs_heartbeat`` False: a ground station that never
    sends a HEARTBEAT (the link-loss failsafe must then never arm)."""
    scenario = load_scenario(path)
    items = missionfile.read(scenario.mission).items
    cfg = SitlConfig(vehicle=scenario.vehicle, instance=instance, seed=scenario.seed, env=scenario.env,
                     sensors=scenario.sensors, pin=pin, run_dir=run_dir or f"runs/scenario-{scenario.name}",
                     fcc_args=scenario.param_args(),
                     sim_args=["--battery", json.dumps(scenario.battery),
                               "--faults-json", json.dumps([f.as_dict() for f in scenario.faults])])
    link_down = FaultSchedule(scenario.faults).active_gcs_link_drop if gcs_heartbeat else (lambda t: True)
    plan = MissionPlan(str(scenario.mission), items)
    summary = run_flight(cfg, plan, script=fly_mission, link_down=link_down)
    summary["scenario"] = scenario.name
    truth_path = f"{cfg.run_dir}/truth.npz"
    try:
        truth = dict(np.load(truth_path))
    except OSError:
        summary["expect"] = {}
        summary["passed"] = False
        return summary
    summary["expect"] = judge(scenario, summary, truth, summary.get("events", []))
    summary["passed"] = bool(summary.get("ok")) and all(v["ok"] for v in summary["expect"].values())
    return summary
