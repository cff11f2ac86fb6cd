"""Helpers for tests that fly the real SITL (one process by default, two with processes=2)."""
from __future__ import annotations

import numpy as np

from sitl.flight import HoverPlan, run_flight
from sitl.processes import SitlConfig


def fly_hover(tmp_path, name: str, instance: int, **cfg_kw) -> tuple[dict, dict]:
    """Take off to 10 m, hover 20 s, land; returns (summary, truth arrays)."""
    plan = HoverPlan(takeoff_alt=cfg_kw.pop("takeoff_alt", 10.0), hover_s=cfg_kw.pop("hover_s", 20.0))
    cfg = SitlConfig(instance=instance, run_dir=str(tmp_path / name), **cfg_kw)
    summary = run_flight(cfg, plan)
    assert summary["ok"], (summary.get("error"), summary.get("fcc_log_tail"), summary.get("sim_log_tail"))
    truth = dict(np.load(tmp_path / name / "truth.npz"))
    return summary, truth
