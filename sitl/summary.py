"""Flight summary from the simulator's ground truth (never from the FCC's estimate).

Reference points in the truth frame: the take-off point is where the
vehicle stood when it armed; the hover set point is that point raised by the
take-off altitude. Position errors therefore include everything a user
would see from outside: control error *and* estimator drift.
"""
from __future__ import annotations

import json
import math
import os

import numpy as np

from gcs_tools.mission_eval import evaluate, max_tilt_deg, wing_flight


def _window(t, t0, t1):
    return (t >= t0) & (t <= t1)


def hover_errors(truth, t0: float, t1: float, origin, altitude: float) -> dict:
    sel = _window(truth["t"], t0, t1)
    pos = truth["pos"][sel]
    if not len(pos):
        return {}
    dh = np.hypot(pos[:, 0] - origin[0], pos[:, 1] - origin[1])
    dz = pos[:, 2] - (origin[2] - altitude)
    return {
        "hover_rms_horizontal_m": float(np.sqrt(np.mean(dh ** 2))),
        "hover_max_horizontal_m": float(dh.max()),
        "hover_rms_altitude_m": float(np.sqrt(np.mean(dz ** 2))),
        "hover_max_altitude_m": float(np.abs(dz).max()),
    }


def summarise(procs, plan, rec) -> dict:
    out = {"vehicle": procs.cfg.vehicle, "seed": procs.cfg.seed, "phases": rec.phases,
           "wall_time_s": round(rec.wall_s, 3), "ok": rec.error is None,
           "events": [(round(t, 2), sev, text) for t, sev, text in rec.events], "sys_status": rec.sys_status}
    if os.path.exists(procs.fcc_report):
        with open(procs.fcc_report) as f:
            report = json.load(f)
        out["fcc"] = {k: report[k] for k in ("load", "long_loops", "hil_bad_frames", "hil_bad_samples",
                                             "estimator_rejected", "task_faults")}
        out["fcc"]["overruns"] = sum(t["overruns"] for t in report["scheduler"])
        out["fcc"]["stalls"] = sum(t["stalls"] for t in report["scheduler"])
    if not os.path.exists(procs.truth_path):
        out["ok"] = False
        out.setdefault("error", "no ground-truth log (simulator did not finish)")
        return out
    truth = dict(np.load(procs.truth_path))
    t = truth["t"]
    out["sim_time_s"] = float(t[-1]) if len(t) else 0.0
    out["speedup"] = round(out["sim_time_s"] / rec.wall_s, 2) if rec.wall_s else None
    out["max_tilt_deg"] = max_tilt_deg(truth)
    w = rec.phase_wall
    if "hover_start" in w and "hover_end" in w and w["hover_end"] > w["hover_start"]:
        out["hover_speedup"] = round((rec.phases["hover_end"] - rec.phases["hover_start"])
                                     / (w["hover_end"] - w["hover_start"]), 2)
    if "takeoff_done" in w and w["takeoff_done"] > w["armed"]:
        out["climb_speedup"] = round((rec.phases["takeoff_done"] - rec.phases["armed"])
                                     / (w["takeoff_done"] - w["armed"]), 2)
    armed_at = rec.phases.get("armed")
    if armed_at is None or not len(t):
        return out
    origin = truth["pos"][np.searchsorted(t, armed_at).clip(0, len(t) - 1)]
    out["takeoff_point_ned"] = [float(v) for v in origin]
    if "hover_end" in rec.phases:
        out.update(hover_errors(truth, rec.phases["hover_start"], rec.phases["hover_end"],
                                origin, plan.takeoff_alt))
    if hasattr(plan, "items"):
        out["mission"] = plan.path
        out.update(evaluate(truth, plan.items, rec, origin))
        if not truth["on_ground"][0]:                 # thrown from the hand (or started in the air)
            out["wing"] = wing_flight(truth, plan.items, rec.reached)
    if "disarmed" in rec.phases:
        end = truth["pos"][np.searchsorted(t, rec.phases["disarmed"]).clip(0, len(t) - 1)]
        out["touchdown_distance_m"] = float(math.hypot(end[0] - origin[0], end[1] - origin[1]))
    if len(truth["touchdowns"]):
        out["touchdown_speed_mps"] = float(truth["touchdowns"][-1][1])
    return out


def format_summary(s: dict) -> str:
    """The human summary ``sitl fly`` prints."""
    lines = [f"SITL flight: {s['vehicle']} seed {s['seed']} -- {'OK' if s.get('ok') else 'FAILED'}"]
    if "sim_time_s" in s:
        lines.append(f"  sim time {s['sim_time_s']:.1f} s in {s['wall_time_s']:.1f} s wall "
                     f"({s.get('speedup') or 0:.1f}x real time)")
    if "hover_rms_horizontal_m" in s:
        lines.append(f"  hover error  horizontal RMS {s['hover_rms_horizontal_m']:.3f} m "
                     f"(max {s['hover_max_horizontal_m']:.3f}), altitude RMS {s['hover_rms_altitude_m']:.3f} m "
                     f"(max {s['hover_max_altitude_m']:.3f})")
    if "reached" in s:
        order = "in order" if s["reached_in_order"] else f"OUT OF ORDER (expected {s['expected_reached']})"
        lines.append(f"  mission {s['mission']}: {len(s['reached'])} items reached {order}"
                     + (f", DO_JUMP repeats {s['jumps']}" if s["jumps"] else ""))
    w = s.get("wing", {})
    if "max_cross_track_m" in s and "cross_track_max" not in w:    # a wing's loiters are no leg's deviation
        lines.append(f"  cross-track error max {s['max_cross_track_m']:.3f} m, RMS {s['rms_cross_track_m']:.3f} m")
    if "land_error_m" in s:
        lines.append(f"  landed {s['land_error_m']:.3f} m from the mission's land point")
    if "runway_past_aim_m" in s:
        lines.append(f"  runway touchdown {s['runway_past_aim_m']:.1f} m past the aim point, "
                     f"{s['runway_off_centreline_m']:+.2f} m off the centreline (right +), "
                     f"sink {s['runway_sink_mps']:.2f} m/s")
    if "cross_track_max" in w:
        lines.append(f"  legs: cross-track RMS {w['cross_track_rms']:.2f} m (max {w['cross_track_max']:.2f}), height "
                     f"RMS {w['height_err_rms']:.2f} m (max {w['height_err_max']:.2f}); largest bank "
                     f"{w.get('bank_max_deg', 0.0):.0f} deg")
    if "loiter_radius_err_rms" in w:
        lines.append(f"  loiter radius error RMS {w['loiter_radius_err_rms']:.2f} m")
    if "touchdown_past_aim_m" in w:
        lines.append(f"  belly touchdown {w['touchdown_past_aim_m']:.1f} m past the aim, "
                     f"{w['touchdown_off_line_m']:+.2f} m off the approach (right +), sink "
                     f"{w['touchdown_sink_mps']:.2f} m/s, slid {w['slide_m']:.1f} m")
    if "touchdown_distance_m" in s:
        lines.append(f"  touchdown {s['touchdown_distance_m']:.3f} m from the take-off point"
                     + (f" at {s['touchdown_speed_mps']:.2f} m/s" if "touchdown_speed_mps" in s else ""))
    if "max_tilt_deg" in s:
        lines.append(f"  max tilt {s['max_tilt_deg']:.1f} deg")
    if "fcc" in s:
        f = s["fcc"]
        lines.append(f"  FCC load {f['load']:.2f}, overruns {f['overruns']} (host stalls {f['stalls']}), "
                     f"long loops {f['long_loops']}")
        refused = [f"{n} {k} estimator samples" for k, n in f["estimator_rejected"].items() if n]
        if f["hil_bad_samples"]:
            refused.insert(0, f"{f['hil_bad_samples']} simulator sample groups")
        if refused:
            lines.append("  refused as non-finite: " + ", ".join(refused))
        faults = f["task_faults"]
        if faults["errors"]:
            lines.append(f"  TASK FAULT: {faults['first']} raised ({faults['errors']} exceptions), "
                         f"reaction {faults['reaction']}; tracebacks in fcc.log")
    if s.get("error"):
        lines.append(f"  error: {s['error']}")
    return "\n".join(lines)
