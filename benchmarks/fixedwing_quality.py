"""Seed 001's results from our runs: the A-37 under Theorem 1, Theorem 2 and the filtered law.

    python benchmarks/fixedwing_quality.py [--out DIR] [--seconds 200]

Flies sitl/experiments/backstepping.py's profile (our rebuild of Figs. 3-4) with each law in calm
air and in the wind shear with the gust at 100 s, prints the table -- RMS and maximum V, gamma, chi
errors, peak alpha deviation after the gust, recovery time, thrust saturation time -- and what the
seed claims beside what we measured, and writes the figures in the seed's form to DIR (default
runs/fixedwing_quality): desired and actual V, gamma, chi (Figs. 3-4, 9), tracking errors
(Figs. 8, 10, 12), aerodynamic angles (Figs. 5, 11), body rates (Fig. 6), thrust and saturation
(Fig. 8) and surfaces. Also the in-process speed (simulated seconds per wall second) of the
aircraft and its controller alone; the lockstep SITL figure of the FCC flying the A-37 is
``python benchmarks/lockstep_speed.py --vehicle a37``.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from sim_bridge.vehicle import load_vehicle  # noqa: E402
from sitl.experiments import backstepping as bs  # noqa: E402

COLUMNS = (("V_rms", "V rms m/s", 2), ("V_max", "V max", 2), ("gamma_rms", "gam rms deg", 3),
           ("gamma_max", "gam max", 2), ("chi_rms", "chi rms deg", 2), ("chi_max", "chi max", 2),
           ("alpha_peak_dev_deg", "alpha dev deg", 2), ("recovery_s", "recover s", 1),
           ("thrust_saturated_s", "F_T sat s", 1))


def table(rows) -> str:
    head = f"{'law':<11}{'air':<10}" + "".join(f"{label:>14}" for _, label, _ in COLUMNS)
    lines = [head]
    for air, m in rows:
        cells = "".join(f"{m[k]:>14.{n}f}" if k in m else f"{'-':>14}" for k, _, n in COLUMNS)
        lines.append(f"{m['law']:<11}{air:<10}{cells}")
    return "\n".join(lines)


def claims(rows) -> str:
    by = {(m["law"], air): m for air, m in rows}
    t1, t2, tf = (by[(law, "gust")] for law in ("Theorem 1", "Theorem 2", "filtered"))
    calm = by[("Theorem 1", "calm")]
    verdicts = [
        ("Theorem 1 tracks V nearly perfectly unless the thrust saturates (Sec. VI-B)",
         f"V rms {calm['V_rms']:.2f} m/s, the largest errors while F_T sits at 0 or F_max "
         f"({calm['thrust_saturated_s']:.0f} s of the run)"),
        ("after the gust Theorem 1 oscillates for over 20 s; Theorem 2 settles faster",
         f"recovery Theorem 1 {t1['recovery_s']:.1f} s, Theorem 2 {t2['recovery_s']:.1f} s: "
         + ("holds in order, not in size" if t2["recovery_s"] < t1["recovery_s"] else "does not hold")),
        ("Theorem 1's maximum deviation is smaller than Theorem 2's",
         f"gamma max {t1['gamma_max']:.2f} vs {t2['gamma_max']:.2f} deg, chi max {t1['chi_max']:.2f} vs "
         f"{t2['chi_max']:.2f} deg: " + _both(t1["gamma_max"] <= t2["gamma_max"], t1["chi_max"] <= t2["chi_max"])),
        ("the filtered law reduces the alpha deviation and improves disturbance rejection",
         f"alpha dev filtered {tf['alpha_peak_dev_deg']:.2f} vs Theorem 1 {t1['alpha_peak_dev_deg']:.2f} deg; "
         f"recovery {tf['recovery_s']:.1f} s: "
         + ("holds" if tf["alpha_peak_dev_deg"] < t1["alpha_peak_dev_deg"] and tf["recovery_s"] <= t1["recovery_s"]
            else "holds for alpha only" if tf["alpha_peak_dev_deg"] < t1["alpha_peak_dev_deg"] else "does not hold")),
    ]
    return "\n".join(f"- seed: {c}\n  ours: {v}" for c, v in verdicts)


def _both(a: bool, b: bool) -> str:
    return "holds" if a and b else "does not hold" if not (a or b) else "mixed: holds for one angle only"


def figures(runs, out: str) -> list:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    os.makedirs(out, exist_ok=True)
    written = []
    for air, group in runs.items():
        fig, ax = plt.subplots(4, 2, figsize=(13, 12), sharex=True)
        for run in group:
            t, a, d, e = np.asarray(run.t), np.asarray(run.actual), np.asarray(run.desired), bs.errors(run)
            label = bs.LAWS[run.law]
            ax[0, 0].plot(t, a[:, 0], label=label)
            ax[1, 0].plot(t, np.degrees(a[:, 1]), label=label)
            ax[2, 0].plot(t, np.degrees(a[:, 2]), label=label)
            ax[0, 1].plot(t, e[:, 0], label=label)
            ax[1, 1].plot(t, np.degrees(e[:, 1:]), label=[f"{label} gamma", f"{label} chi"])
            ax[2, 1].plot(t, np.degrees(np.column_stack([run.alpha, run.beta, run.mu])),
                          label=[f"{label} alpha", f"{label} beta", f"{label} mu"])
            ax[3, 0].plot(t, np.asarray(run.thrust) / 1000.0, label=label)
            ax[3, 1].plot(t, np.degrees(np.asarray(run.rates)), label=[f"{label} p", f"{label} q", f"{label} r"])
        d = np.asarray(group[0].desired)
        ax[0, 0].plot(t, d[:, 0], "k--", label="desired")
        ax[1, 0].plot(t, np.degrees(d[:, 1]), "k--", label="desired")
        ax[2, 0].plot(t, np.degrees(d[:, 2]), "k--", label="desired")
        titles = (("V (m/s), Fig. 3", "V error (m/s), Figs. 8/10"), ("gamma (deg), Fig. 4", "gamma, chi errors (deg), Fig. 12"),
                  ("chi (deg), Fig. 4", "alpha, beta, mu (deg), Figs. 5/11"), ("thrust (kN), Fig. 8", "body rates (deg/s), Fig. 6"))
        for row, (left, right) in enumerate(titles):
            ax[row, 0].set_title(left)
            ax[row, 1].set_title(right)
            for col in (0, 1):
                ax[row, col].grid(True)
                ax[row, col].legend(fontsize=6)
        ax[3, 0].set_xlabel("t (s)")
        ax[3, 1].set_xlabel("t (s)")
        fig.suptitle(f"A-37, back-stepping, {'calm air' if air == 'calm' else 'wind shear and gust at 100 s'}")
        fig.tight_layout()
        path = os.path.join(out, f"a37_{air}.png")
        fig.savefig(path, dpi=90)
        plt.close(fig)
        written.append(path)
    return written


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/fixedwing_quality")
    ap.add_argument("--seconds", type=float, default=200.0)
    args = ap.parse_args()
    vdef = load_vehicle("a37")
    rows, runs, sim_s, wall_s = [], {"calm": [], "gust": []}, 0.0, 0.0
    for air in ("calm", "gust"):
        for law in bs.LAWS:
            w0 = time.perf_counter()
            run = bs.fly(vdef, law, args.seconds, bs.disturbed(vdef) if air == "gust" else None)
            wall_s += time.perf_counter() - w0
            sim_s += run.t[-1]
            runs[air].append(run)
            rows.append((air, bs.metrics(run, vdef, bs.GUST_S if air == "gust" else None)))
    print(f"seed 001, A-37, {args.seconds:.0f} s profile (sitl/experiments/backstepping.py), controller given the "
          "true state and wind\n")
    print(table(rows))
    print("\nwhat the seed claims, and what we measured:")
    print(claims(rows))
    for path in figures(runs, args.out):
        print(f"figure: {path}")
    print(f"\nin-process speed (aircraft + controller, one core, 250 Hz): {sim_s / wall_s:.1f}x real time")
    return 0 if all(math.isfinite(m["V_rms"]) for _, m in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
