"""Experiment 3 of seed 004 (section 4.3, Figs. 14-17): picking up and replacing an object.

The flight is an ordinary mission (missions/pick_and_place.waypoints: DO_GRIPPER
grab over the object, descend, climb, fly to the target, descend, DO_GRIPPER
release) on the X8 with its magnetic gripper, and the object is a world
object of the simulator (sim_bridge/world.py: it attaches within the
magnet's reach, adds its mass while carried, falls when released). Figures
from ground truth:

- object_from_target_m: where the object came to rest, horizontal distance
  from the target;
- descent errors: the vehicle's horizontal distance from the object (pick)
  and from the target (place) while it descends onto them -- from the
  moment it is within DESCENT_RADIUS_M and DESCENT_BELOW_M under its
  highest altitude there, until the object attaches (is released).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs_tools import flight_log
from sim_bridge.table import Table
from sitl.experiments.plots import pick_place_figures

DESCENT_RADIUS_M = 1.0
DESCENT_BELOW_M = 1.0


@dataclass
class PickPlacePlan:
    """The scenario's [experiment] table (kind = "pick_and_place")."""
    object_name: str
    target_ned: tuple


def plan_from_table(table: dict, world: dict, source) -> PickPlacePlan:
    t = Table(table, "[experiment] ", source)
    t.string("kind")
    names = [o["name"] for o in world.get("objects", [])]
    plan = PickPlacePlan(object_name=t.string("object", choices=names or ("(none in [world])",)),
                         target_ned=t.vector("target_ned", 2))
    t.done()
    return plan


def measure(plan: PickPlacePlan, truth: dict, run_dir: str) -> dict:
    """The figures and PNGs from a finished run's ground truth and the FCC log in ``run_dir``."""
    k = list(truth["object_names"]).index(plan.object_name)
    final = truth["object_final_pos"][k]
    held = truth["object_attached"][:, k]
    t, p = truth["t"], truth["pos"]
    changes = t[np.nonzero(np.diff(held.astype(int)))[0] + 1]
    out = {"experiment": "pick_and_place", "object_final_ned": [float(v) for v in final],
           "object_attached_s": [float(c) for c in changes]}
    figures = {"object_from_target_m": float(np.hypot(final[0] - plan.target_ned[0], final[1] - plan.target_ned[1])),
               "picked_up": bool(len(changes)), "released": len(changes) >= 2}
    if len(changes) >= 1:
        figures.update(_descent("pick", t, p, truth["object_pos"][0, k, :2], changes[0]))
    if len(changes) >= 2:
        figures.update(_descent("place", t, p, np.asarray(plan.target_ned), changes[1]))
    out["figures"] = figures
    try:
        out["pngs"] = pick_place_figures(run_dir, truth, flight_log.fcc_log(run_dir), plan.target_ned)
    except flight_log.LogError:
        out["pngs"] = []
    return out


def _descent(name: str, t, p, point, end_s: float) -> dict:
    """Horizontal error from ``point`` while descending onto it, up to ``end_s``."""
    d = np.hypot(p[:, 0] - point[0], p[:, 1] - point[1])
    near = (d < DESCENT_RADIUS_M) & (t <= end_s)
    if not near.any():
        return {}
    start = np.nonzero(near & (-p[:, 2] < (-p[near, 2]).max() - DESCENT_BELOW_M))[0]
    if not len(start):
        return {}
    window = near & (t >= t[start[0]])
    return {f"{name}_descent_rms_m": float(np.sqrt(np.mean(d[window] ** 2))),
            f"{name}_descent_max_m": float(d[window].max())}
