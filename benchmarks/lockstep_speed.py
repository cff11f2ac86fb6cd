"""Lockstep speed: sim-seconds per wall-second for a 60 s hover.

Flies take-off, a 60 s hover and a landing with every loop at its default
rate (IMU/estimator/attitude/mixer 250 Hz, FL 125 Hz, position 50 Hz,
navigator 10 Hz, GCS 50 Hz, GCS lockstep 10 Hz), sensor noise on, and
prints the real-time factor of the hover alone and of the whole flight.

    python benchmarks/lockstep_speed.py [--no-pin] [--vehicle x8] [--profile]

``--profile`` runs both processes under cProfile (slower) and prints where
their time goes.
"""
from __future__ import annotations

import argparse
import os
import pstats
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from sitl.flight import HoverPlan, run_flight  # noqa: E402
from sitl.processes import SitlConfig  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default="quad_x")
    ap.add_argument("--hover", type=float, default=60.0)
    ap.add_argument("--no-pin", action="store_true")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--instance", type=int, default=7)
    args = ap.parse_args()
    run_dir = tempfile.mkdtemp(prefix="lockstep-bench-")
    cfg = SitlConfig(vehicle=args.vehicle, instance=args.instance, pin=not args.no_pin, run_dir=run_dir,
                     profile=args.profile)
    s = run_flight(cfg, HoverPlan(takeoff_alt=10.0, hover_s=args.hover))
    if not s.get("ok"):
        print("flight failed:", s.get("error"))
        return 1
    print(f"vehicle {args.vehicle}, pinned to one core: {not args.no_pin}, profiled: {args.profile}")
    print(f"hover  {args.hover:.0f} s sim: {s['hover_speedup']:.1f}x real time")
    print(f"flight {s['sim_time_s']:.1f} s sim in {s['wall_time_s']:.1f} s wall: {s['speedup']:.1f}x real time")
    print(f"FCC load {s['fcc']['load']:.3f} of the 4 ms period, overruns {s['fcc']['overruns']}")
    if args.profile:
        for name in ("fcc", "sim_bridge"):
            print(f"\n=== {name}: top functions by own time ===")
            pstats.Stats(os.path.join(run_dir, f"{name}.prof")).sort_stats("tottime").print_stats(18)
    return 0


if __name__ == "__main__":
    sys.exit(main())
