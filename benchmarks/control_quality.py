"""Control quality of seed 004's three experiments: FL and FF-PID side by side.

    .venv/bin/python benchmarks/control_quality.py [--only NAME ...] [--json FILE]

Flies the bundled experiment scenarios (missions/scenarios/: fl_vs_ffpid,
moving_platform, moving_platform_curve, pick_and_place). fl_vs_ffpid flies
both controllers itself; the others are flown once with the FL controller
(ACC_CTRL=0, as bundled) and once with the FF-PID baseline (ACC_CTRL=1).
Prints one table (figures from ground truth) and the PNGs each run wrote.
A run that fails (e.g. no landing detected) shows its error instead of
figures: that is a result too.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sitl.experiments.accel_steps import CONTROLLERS  # noqa: E402  (name -> ACC_CTRL)
from sitl.scenario_run import run_scenario  # noqa: E402
ROWS = {   # scenario -> (label, [(figure key, row label)])
    "moving_platform": ("moving platform, 2 m/s straight (Eq. 32)",
                        [("touchdown_from_marker_m", "touchdown from marker centre (m)"),
                         ("touchdown_rel_speed_h", "relative horizontal speed at touchdown (m/s)"),
                         ("touchdown_v_down", "vertical speed at touchdown (m/s)")]),
    "moving_platform_curve": ("moving platform, 2 m/s on a 20 m curve",
                              [("touchdown_from_marker_m", "touchdown from marker centre (m)"),
                               ("touchdown_rel_speed_h", "relative horizontal speed at touchdown (m/s)")]),
    "pick_and_place": ("pick and place, X8 + 0.5 kg (sec. 4.3)",
                       [("picked_up", "object picked up (1 = yes)"), ("released", "object released (1 = yes)"),
                        ("object_from_target_m", "object from target (m)"),
                        ("pick_descent_rms_m", "descent onto the object, RMS error (m)"),
                        ("place_descent_rms_m", "descent onto the target, RMS error (m)")]),
}


def _text(value) -> str:
    if isinstance(value, str):
        return value
    return "-" if value is None or math.isnan(value) else f"{value:.3f}"


def accel_rows(s: dict) -> list:
    ctl = s["controllers"]
    fig = s["figures"]
    rows = [("steady-state error, max over held levels (m/s^2)",
             {"FL": fig["fl_ss_error_max"], "FF-PID": fig["ffpid_ss_error_max"]}),
            ("steady-state error, mean (m/s^2)", {"FL": fig["fl_ss_error_mean"], "FF-PID": fig["ffpid_ss_error_mean"]})]
    for axis in ("lon", "lat", "down"):
        for key, label in (("rise_s_mean", "rise time"), ("overshoot_pct_max", "overshoot max (%)"),
                           ("rms", "RMS tracking error (m/s^2)")):
            rows.append((f"{axis}: {label}", {n: (r.get("axes") or {}).get(axis, {}).get(key) for n, r in ctl.items()}))
    obs = s.get("observer", {})
    for axis in ("lon", "lat", "down"):
        if axis in obs:
            rows.append((f"observer {axis} (FL run, hover): estimate bias (m/s^2)", {"FL": obs[axis]["est_bias"]}))
            rows.append((f"observer {axis} (FL run, hover): noise reduction (x)", {"FL": obs[axis]["noise_reduction"]}))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", help="scenario names to run (default: all four)")
    ap.add_argument("--json", help="also write every summary to this file")
    ap.add_argument("--instance", type=int, default=7)
    args = ap.parse_args(argv)
    names = args.only or ["fl_vs_ffpid", *ROWS]
    table, pngs, summaries = [], [], {}
    for name in names:
        if name == "fl_vs_ffpid":
            s = run_scenario(name, instance=args.instance, run_dir=f"runs/bench-quality/{name}")
            summaries[name] = s
            pngs += s.get("pngs", [])
            table.append(("accel steps and ramps, 3 m/s wind (Fig. 8)", accel_rows(s)))
            continue
        label, keys = ROWS[name]
        runs = {}
        for ctrl, value in CONTROLLERS.items():
            s = run_scenario(name, instance=args.instance, run_dir=f"runs/bench-quality/{name}-{ctrl}",
                             params={"ACC_CTRL": value})
            runs[ctrl] = s
            pngs += s.get("pngs", [])
        summaries[name] = runs
        rows = [(row, {c: (r.get("figures") or {}).get(k) for c, r in runs.items()}) for k, row in keys]
        rows.append(("run", {c: "ok" if r.get("ok") else f"FAILED: {r.get('error', '?')}"[:60]
                             for c, r in runs.items()}))
        table.append((label, rows))
    print(f"{'experiment / figure (truth)':60} {'FL':>10} {'FF-PID':>10}")
    for label, rows in table:
        print(label)
        for row, cells in rows:
            if any(isinstance(v, str) and v != "ok" for v in cells.values()):
                print(f"  {row:58} " + "  ".join(f"{c}: {v}" for c, v in cells.items()))
                continue
            print(f"  {row:58} {_text(cells.get('FL')):>10} {_text(cells.get('FF-PID')):>10}")
    for png in pngs:
        print(f"figure: {png}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summaries, f, indent=1, default=str)
    return 0


if __name__ == "__main__":
    sys.exit(main())
