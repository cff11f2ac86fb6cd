"""Task costs: what each row of the FCC's task table really takes, per run.

Flies the nominal flights (the bundled square and survey missions, and a
take-off / 20 s hover / landing on each vehicle) in SITL with ``python -m
fcc --task-times``, which records every run's thread CPU time (what the host
stole is not the code's cost), and prints per task the p50, p99, p99.9 of
those (microseconds) beside the runs, mean and max of the wall time,
the budget in the task table, the overruns counted, and the budget the rule
below asks for.

The budgets of fcc/app.py's task table are set from this output:

    budget = 2 x p99.9, rounded up to 10 us      (p99.9: the largest over the nominal flights)

Twice, because the machines this runs on differ by ~2x in speed (README,
'Speed'); p99.9 rather than the maximum, because the host disturbs a run
now and then whatever it does (fcc/scheduler.py: steal, counted as stalls;
jitter charged to the thread, covered by SCHED_JITTER_US). The table's
last columns count overruns and stalls; on a quiet machine a nominal
flight has no overrun.

    python benchmarks/task_costs.py [--instance 7] [--flights square,survey,hover_quad_x,hover_x8]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from gcs_tools import missionfile  # noqa: E402
from sitl.flight import HoverPlan, MissionPlan, fly_hover, fly_mission, run_flight  # noqa: E402
from sitl.processes import SitlConfig  # noqa: E402

FLIGHTS = {
    "square": ("quad_x", "missions/square.waypoints"),
    "survey": ("quad_x", "missions/survey.plan"),
    "hover_quad_x": ("quad_x", None),
    "hover_x8": ("x8", None),
}
STATS = ("runs", "mean_us", "p50_us", "p99_us", "p999_us", "max_us", "budget_us", "overruns", "stalls")


def fly(name: str, instance: int) -> list[dict]:
    vehicle, mission = FLIGHTS[name]
    run_dir = tempfile.mkdtemp(prefix=f"task-costs-{name}-")
    cfg = SitlConfig(vehicle=vehicle, instance=instance, run_dir=run_dir, fcc_args=["--task-times"])
    if mission:
        summary = run_flight(cfg, MissionPlan(mission, missionfile.read(mission).items), script=fly_mission)
    else:
        summary = run_flight(cfg, HoverPlan(takeoff_alt=10.0, hover_s=20.0), script=fly_hover)
    if not summary.get("ok"):
        raise SystemExit(f"{name}: flight failed: {summary.get('error')}")
    with open(os.path.join(run_dir, "fcc_report.json")) as f:
        return json.load(f)["scheduler"]


def rule(p999_us: float) -> int:
    return int(math.ceil(2.0 * p999_us / 10.0) * 10)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instance", type=int, default=7)
    ap.add_argument("--flights", default=",".join(FLIGHTS), help="comma-separated, from " + ", ".join(FLIGHTS))
    args = ap.parse_args()
    worst: dict[str, dict] = {}
    for name in args.flights.split(","):
        rows = fly(name, args.instance)
        print(f"\n{name}:")
        print(f"  {'task':<12}" + "".join(f"{s:>11}" for s in STATS))
        for r in rows:
            print(f"  {r['name']:<12}" + "".join(f"{r.get(s, '-'):>11}" for s in STATS))
            w = worst.setdefault(r["name"], {"p999_us": 0.0, "budget_us": r["budget_us"], "overruns": 0})
            w["p999_us"] = max(w["p999_us"], r.get("p999_us", 0.0))
            w["overruns"] += r["overruns"]
    print("\nbudget rule: 2 x the largest p99.9, rounded up to 10 us")
    print(f"  {'task':<12}{'max p99.9':>11}{'budget':>11}{'rule':>11}{'overruns':>11}")
    for task, w in worst.items():
        print(f"  {task:<12}{w['p999_us']:>11}{w['budget_us']:>11}{rule(w['p999_us']):>11}{w['overruns']:>11}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
