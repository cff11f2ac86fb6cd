"""Seed 002's flight (Sec. 8.2), flown in SITL: the flying wing hand-launched, over two waypoints 20 m
apart at 10 m/s, two loiter turns, and a belly landing at home (missions/flying_wing_two_points.waypoints),
with a set of PID gains, a simulator whose coefficients may differ from the FCC's, and wind.

The thesis flew its two points "at an altitude of about two metres" with a GPS of < 9 m accuracy;
ours fly at 15 m above the launch (the loiter's turns and the landing's glide need the room).

A case:
- ``gains``: the FCC's pitch and roll PID gains, {"pitch": (K_P, K_I, K_D), "roll": (...)}, as
  sitl/experiments/flying_wing_gains.py designs them (None: the airframe's, the robust set);
- ``aero``: simulator coefficients scaled, e.g. {"C_mq": 0.9} -- the vehicle file changed and the
  FCC not told (its airframe keeps the nominal model);
- ``env``: the simulator's wind (sim_bridge/environment.py);
- ``params``: any other FCC parameters.
``fly(case, instance, out_dir) -> dict`` flies it and returns gcs_tools.mission_eval.wing_flight's
figures, the items reached and whether it ended landed and disarmed.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gcs_tools import missionfile
from gcs_tools.mission_eval import wing_flight
from sitl.flight import MissionPlan, fly_mission, run_flight
from sitl.processes import SitlConfig

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "flying_wing_two_points.waypoints"
VEHICLE = ROOT / "sim_bridge" / "vehicles" / "flying_wing.toml"
CRUISE = 10.0
PREFIX = {"pitch": "FWP_PIT", "roll": "FWP_ROL"}


@dataclass
class Case:
    name: str
    gains: dict | None = None
    aero: dict = field(default_factory=dict)
    env: dict = field(default_factory=dict)
    seed: int = 0
    params: dict = field(default_factory=dict)

    def fcc_args(self) -> list[str]:
        """The FCC's --param flags for the gains and the other parameters."""
        gains = {f"{PREFIX[loop]}_{k}": v for loop, g in (self.gains or {}).items() for k, v in zip("PID", g)}
        return [f"--param={name}={value:.6g}" for name, value in (gains | self.params).items()]


def vehicle_file(aero: dict, folder: Path) -> str:
    """The simulator's vehicle: the flying wing, or a copy with coefficients scaled (``aero``)."""
    if not aero:
        return "flying_wing"
    text = VEHICLE.read_text()
    for key, factor in aero.items():
        pattern = re.compile(rf"^{key} = (\S+)$", re.M)
        value = float(pattern.search(text).group(1))
        text = pattern.sub(f"{key} = {value * factor:.6g}", text)
    path = folder / ("flying_wing_" + "_".join(f"{k}{v:g}" for k, v in aero.items()) + ".toml")
    path.write_text(text)
    return str(path)


def fly(case: Case, instance: int, out_dir) -> dict:
    out_dir = Path(out_dir)
    run = out_dir / re.sub(r"[^A-Za-z0-9.+-]+", "_", case.name.replace("%", "pct"))
    run.mkdir(parents=True, exist_ok=True)
    items = missionfile.read(MISSION).items
    cfg = SitlConfig(vehicle=vehicle_file(case.aero, run), airframe="flying_wing", instance=instance,
                     run_dir=str(run), env=case.env, seed=case.seed, fcc_args=case.fcc_args())
    records = {}

    def script(gcs, plan, rec):
        records["rec"] = rec
        try:
            fly_mission(gcs, plan, rec)
        finally:                           # a mission that times out keeps what it reached
            rec.reached = list(gcs.reached)
    summary = run_flight(cfg, MissionPlan(path=str(MISSION), items=items, mission_timeout_s=300), script=script)
    result = {"case": case.name, "error": summary.get("error"), "reached": summary.get("reached", []),
              "disarmed": "disarmed" in summary.get("phases", {}), "speedup": summary.get("speedup")}
    truth_path = run / "truth.npz"
    if truth_path.exists():
        truth = dict(np.load(truth_path))
        result.update(wing_flight(truth, items, records["rec"].reached, CRUISE))
        result["truth"] = str(truth_path)
    return result
