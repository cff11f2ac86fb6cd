"""Experiment 2 of seed 004 (section 4.2, Eq. 32, Figs. 9-13): landing on a moving platform.

Three processes, as on the real vehicle: sim_bridge (with a platform, its
marker and the camera: sim_bridge/world.py), the FCC, and the companion
(``python -m companion``: marker filter + Eq. 32, acceleration setpoints
over MAVLink offboard). The companion holds the FCC in GCS lockstep at
``COMPANION_SYNC_HZ`` of sim time: it reacts to what it saw at T at T,
like a vision computer with a 20 ms control period.

Figures, from ground truth: the first touchdown on the deck, its position
relative to the marker (horizontal distance) and the relative velocity
(horizontal and vertical speed of the vehicle relative to the deck).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field, fields

import numpy as np

from companion.landing import LandingGains
from sim_bridge.table import Table
from sitl.experiments.plots import platform_figures
from sitl.processes import SitlConfig, SitlProcesses

COMPANION_SYNC_HZ = 50.0
COMPANION_WALL_TIMEOUT_S = 600.0


@dataclass
class PlatformPlan:
    """The scenario's [experiment] table (kind = "moving_platform"); the scenario's
    [world] (its platform) reaches the simulator with the scenario's other settings."""
    takeoff_alt: float = 8.0
    timeout_s: float = 120.0
    gains: dict = field(default_factory=dict)     # LandingGains fields


def plan_from_table(table: dict, world: dict, source) -> PlatformPlan:
    t = Table(table, "[experiment] ", source)
    t.string("kind")
    if "platform" not in world:
        t.fail("kind", "moving_platform needs a [world.platform]")
    g = t.table("gains", optional=True)
    gains = {f.name: g.number(f.name, positive=False, default=f.default) for f in fields(LandingGains)}
    g.done()
    plan = PlatformPlan(takeoff_alt=t.number("takeoff_alt", default=8.0),
                        timeout_s=t.number("timeout_s", default=120.0), gains=gains)
    t.done()
    return plan


def run_experiment(plan: PlatformPlan, cfg: SitlConfig) -> dict:
    """Fly it; the touchdown figures and the PNGs of Figs. 12-13."""
    out, truth = fly_moving_platform(cfg, plan.gains, plan.takeoff_alt, plan.timeout_s)
    out["experiment"] = "moving_platform"
    out["figures"] = {k: out[k] for k in ("touchdown_from_marker_m", "touchdown_rel_speed_h", "touchdown_v_down")
                      if k in out}
    log_path = os.path.join(cfg.run_dir, "companion.npz")
    out["pngs"] = []
    if truth is not None and os.path.exists(log_path):
        out["pngs"] = platform_figures(cfg.run_dir, truth, dict(np.load(log_path, allow_pickle=True)))
    return out


def fly_moving_platform(cfg: SitlConfig, gains: dict, takeoff_alt: float,
                        timeout_s: float = 120.0) -> tuple[dict, dict | None]:
    """Run sim + FCC + companion until the companion ends: the figures and the
    companion's result, and the ground truth (None if the simulator wrote none)."""
    cfg.gcs_on_sim_clock, cfg.gcs_sync_hz, cfg.speed = True, COMPANION_SYNC_HZ, 0.0
    companion_log = os.path.join(cfg.run_dir, "companion.npz")
    wall0 = time.monotonic()
    with SitlProcesses(cfg) as procs:
        result = _run_companion(cfg, gains, takeoff_alt, timeout_s, companion_log)
    out = {"companion": result, "ok": bool(result.get("ok")), "wall_time_s": round(time.monotonic() - wall0, 2)}
    if result.get("error"):
        out["error"] = result["error"]
        out["fcc_log_tail"] = procs.log_tail("fcc.log")
    truth = dict(np.load(procs.truth_path)) if os.path.exists(procs.truth_path) else None
    if truth is not None:
        out.update(touchdown_figures(truth))
        out["sim_time_s"] = float(truth["t"][-1])
    return out, truth


def _run_companion(cfg, gains, takeoff_alt, timeout_s, log_path) -> dict:
    cmd = [sys.executable, "-m", "companion", "--instance", str(cfg.instance), "--gains", json.dumps(gains),
           "--takeoff-alt", str(takeoff_alt), "--timeout", str(timeout_s), "--log", log_path]
    with open(os.path.join(cfg.run_dir, "companion.log"), "w") as log:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, text=True)
        try:
            stdout, _ = proc.communicate(timeout=COMPANION_WALL_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            return {"ok": False, "error": f"companion still running after {COMPANION_WALL_TIMEOUT_S:g} s wall"}
    lines = stdout.strip().splitlines()
    try:
        return json.loads(lines[-1])
    except (IndexError, json.JSONDecodeError):
        return {"ok": False, "error": f"companion exited {proc.returncode} without a result"}


def touchdown_figures(truth: dict) -> dict:
    """The first deck touchdown: distance from the marker centre and relative speeds."""
    rows = truth.get("deck_touchdowns", np.zeros((0, 6)))
    if not len(rows):
        return {"deck_touchdowns": 0}
    t, v_down, dn, de, vn, ve = rows[0]
    return {"deck_touchdowns": int(len(rows)), "touchdown_t": float(t),
            "touchdown_from_marker_m": float(np.hypot(dn, de)),
            "touchdown_rel_pos_ne": [float(dn), float(de)],
            "touchdown_rel_speed_h": float(np.hypot(vn, ve)), "touchdown_v_down": float(v_down),
            "on_deck_at_end": bool(_on_deck_at_end(truth))}


def _on_deck_at_end(truth: dict) -> bool:
    """Still riding the deck when the run ended: at deck height, within 0.75 m of the marker."""
    p, m = truth["pos"][-1], truth["platform_pos"][-1]
    return abs(p[2] - m[2]) < 0.05 and np.hypot(p[0] - m[0], p[1] - m[1]) < 0.75
