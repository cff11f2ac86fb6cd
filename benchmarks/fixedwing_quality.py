"""Seed 001's results from our runs: the A-37 under Theorem 1, Theorem 2 and the filtered law.

    python benchmarks/fixedwing_quality.py [--out DIR] [--seconds 200]
    python benchmarks/fixedwing_quality.py --vehicle flying_wing [--out DIR]

``--vehicle flying_wing`` (seed 002) prints the flying wing's open-loop modes, its PID gains found
by Complex-RF (nominal and robust) and their step figures on every model, and draws the pole map
and the step responses (sitl/experiments/flying_wing_gains.py). Then it flies the thesis' mission
in lockstep SITL (sitl/experiments/flying_wing_mission.py: hand launch, two waypoints 20 m apart,
two loiter turns, belly landing) with each gain set on the nominal simulator and on simulators
whose C_mq and C_lp are off by +-10 % (the FCC not told), then in 3 m/s of wind with turbulence,
then in a rising crosswind, and prints the mission errors per case (ground truth) and draws the
paths over the map with the waypoints' acceptance circles (``--no-missions``: the design only).

``--vehicle fx_tipn`` (seed 000) runs the gain-schedule design tool (gcs_tools/design/gainsched.py) on two
airframes, the A-37 (elevator) and the fighter (nozzle pitch), with the pitch held and free, and prints
each schedule's figures and the paper's Table 1 (the manoeuvre's operating points and their residual
accelerations); then flies the paper's manoeuvre in one process on the true state
(sitl/experiments/gain_scheduled.py) under the four laws -- the paper's as written, the paper's with
the trims read at the reference, true trims, true trims with integral action -- in the design's fixed
atmosphere and in the real one, and through the whole stack (missions/scenarios/fighter_track*.toml),
prints the errors side by side with the steady-state error the residuals predict, and draws them.

``--vehicle zero_g`` (seed 003) flies the parabolic flight in one process on the true state
(sitl/experiments/parabolic.py): the ballistic phase alone from the paper's entry, then the whole
manoeuvre (level, pull-up, push-over, ballistic, pull-out) in calm air, with state noise, in
turbulence, and both; prints the microgravity figures beside the paper's and draws the manoeuvre.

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


def flying_wing(out: str, missions: bool = True) -> int:
    """Seed 002: the model's open-loop modes, the gains (nominal and robust) and their step figures
    on the three models of each loop (sitl/experiments/flying_wing_gains.py), with figures."""
    from sim_bridge.dynamics.linear import modes, period
    from sitl.experiments import flying_wing_gains as fwg
    m = modes(load_vehicle("flying_wing"), fwg.SPEED, fwg.ALT)
    print(f"seed 002, flying wing, open-loop modes at {fwg.SPEED:g} m/s (sim_bridge/dynamics/linear.py):")
    for name, z in m.named().items():
        z = complex(z)
        text = f"{z.real:+.3f} +- {abs(z.imag):.3f}j, period {period(z):.2f} s" if z.imag else f"{z.real:+.3f}"
        print(f"  {name:<13}{text}  ({'stable' if z.real < 0 else 'UNSTABLE'})")
    result = fwg.run()
    print("\ngains (C = Kp + Ki/s + Kd s/(s/50 + 1), surface rad per rad); the thesis' Tables 7.1/7.2 were lost "
          "in the scan")
    print(f"{'loop':<7}{'set':<9}{'Kp':>9}{'Ki':>9}{'Kd':>9}{'cost':>10}")
    for loop, r in result.items():
        for name, g in r["gains"].items():
            print(f"{loop:<7}{name:<9}{g['kp']:>9.4f}{g['ki']:>9.4f}{g['kd']:>9.4f}{g['cost']:>10.4f}")
    print(f"\nstep responses (2 % settling); constraints: pm >= {fwg.PM_MIN:g} deg, |gm| >= {fwg.GM_MIN_DB:g} dB")
    print(f"{'loop':<7}{'set':<9}{'model':<14}{'overshoot %':>12}{'settle s':>10}{'rise s':>8}{'SSE':>8}"
          f"{'pm deg':>8}{'gm dB':>8}")
    for loop, r in result.items():
        for name, per in r["steps"].items():
            for label, f in per.items():
                print(f"{loop:<7}{name:<9}{label:<14}{f['overshoot_pct']:>12.1f}{f['settling_s']:>10.2f}"
                      f"{f['rise_s']:>8.2f}{f['sse']:>8.4f}{f['pm_deg']:>8.1f}{f['gm_db']:>8.1f}")
    for path in wing_figures(m, result, out):
        print(f"figure: {path}")
    if missions:
        wing_missions(result, out)
    return 0


MISSION_COLUMNS = (("cross_track_rms", "xt rms", 2), ("cross_track_max", "xt max", 2),
                   ("height_err_rms", "h rms", 2), ("height_err_max", "h max", 2),
                   ("airspeed_err_rms", "V rms", 2), ("airspeed_err_max", "V max", 2),
                   ("loiter_radius_err_rms", "R rms", 2), ("touchdown_past_aim_m", "td past", 1),
                   ("touchdown_off_line_m", "td off", 2), ("touchdown_sink_mps", "sink", 2), ("slide_m", "slide", 1))
SIM_CASES = (("nominal", {}), ("C_mq -10 %", {"C_mq": 0.9}), ("C_mq +10 %", {"C_mq": 1.1}),
             ("C_lp -10 %", {"C_lp": 0.9}), ("C_lp +10 %", {"C_lp": 1.1}),
             ("both -10 %", {"C_mq": 0.9, "C_lp": 0.9}), ("both +10 %", {"C_mq": 1.1, "C_lp": 1.1}))
CROSSWINDS = (2.0, 4.0, 6.0, 7.0, 8.0)


def _wind(speed: float, from_deg: float) -> dict:
    """A steady wind with Dryden turbulence of the same W20 (sim_bridge/environment.py)."""
    return {"wind_speed": speed, "wind_dir_deg": from_deg, "turbulence": {"w20": speed}}


def _legs_ok(r) -> bool:
    """Both waypoints reached, never more than 5 m (their acceptance radius) off a leg."""
    return {1, 2} <= set(r.get("reached", ())) and r.get("cross_track_max", math.inf) < 5.0


def _done(r) -> bool:
    """Every item reached, landed and disarmed."""
    return not r.get("error") and bool(r.get("disarmed")) and r.get("reached") == [0, 1, 2, 3, 4]


def mission_table(rows) -> str:
    head = f"{'case':<34}{'legs':<5}{'done':<5}" + "".join(f"{label:>9}" for _, label, _ in MISSION_COLUMNS)
    lines = [head, "-" * len(head)]
    for r in rows:
        cells = "".join(f"{r[k]:>9.{n}f}" if k in r else f"{'-':>9}" for k, _, n in MISSION_COLUMNS)
        lines.append(f"{r['case']:<34}{'yes' if _legs_ok(r) else 'NO':<5}{'yes' if _done(r) else 'NO':<5}{cells}")
    return "\n".join(lines)


def wing_missions(result, out: str, instance: int = 590) -> list:
    """Fly the cases, print the tables, draw the paths; returns the rows. The legs are judged on the
    waypoints' 5 m acceptance radius, the mission on landing and disarming within 300 s."""
    from sitl.experiments.flying_wing_mission import Case, fly
    sets = {name: {loop: (g["kp"], g["ki"], g["kd"]) for loop, g in ((lp, result[lp]["gains"][name])
                                                                     for lp in ("pitch", "roll"))}
            for name in ("nominal", "robust")}
    cases = [Case(f"{gains} gains, sim {label}", sets[gains], aero) for label, aero in SIM_CASES
             for gains in ("nominal", "robust")]
    cases += [Case(f"{gains} gains, wind 3 m/s from {d}", sets[gains], env=_wind(3.0, deg), seed=1)
              for d, deg in (("E", 90.0), ("N", 0.0)) for gains in ("nominal", "robust")]
    cases += [Case(f"robust gains, crosswind {w:g} m/s", sets["robust"], env=_wind(w, 90.0), seed=2)
              for w in CROSSWINDS]
    folder = os.path.join(out, "flying_wing_missions")
    w0 = time.perf_counter()
    rows = [fly(c, instance, folder) for c in cases]
    print(f"\nseed 002's mission in lockstep SITL ({len(rows)} flights, {time.perf_counter() - w0:.0f} s wall): "
          "errors from ground truth on the legs after the take-off (cross-track xt, height h above the launch, "
          "airspeed V vs 10 m/s; m, m/s), the loiter's radius R, the belly touchdown (m past the aim at home, "
          "m off the approach line, sink m/s, slide m)")
    print(mission_table(rows))
    sweep = rows[-len(CROSSWINDS):]
    for what, ok in (("the waypoint legs survive", _legs_ok), ("the whole mission survives", _done)):
        passed = [f"{w:g}" for w, r in zip(CROSSWINDS, sweep) if ok(r)]
        print(f"crosswind from the east (across the legs and the approach, turbulence of the same W20) {what}: "
              f"{', '.join(passed) or 'none'} m/s of {', '.join(f'{w:g}' for w in CROSSWINDS)}")
    for path in mission_figures(rows, out):
        print(f"figure: {path}")
    return rows


def mission_figures(rows, out: str) -> list:
    """The paths over the map with the waypoints' acceptance circles and the loiter circle, and height."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pymavlink.dialects.v20 import common as mavlink

    from gcs_tools import missionfile
    from gcs_tools.mission_eval import planned_points
    from sitl.experiments.flying_wing_mission import MISSION
    items = missionfile.read(MISSION).items
    points = planned_points(items, (0.0, 0.0))
    shown = [r for r in rows if "truth" in r and ("sim nominal" in r["case"] or "wind 3 m/s from E" in r["case"])]
    fig, (ax, ax_h) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1, 1.4]})
    for r in shown:
        truth = np.load(r["truth"])
        ax.plot(truth["pos"][:, 1], truth["pos"][:, 0], lw=1, label=r["case"])
        ax_h.plot(truth["t"], -truth["pos"][:, 2], lw=1, label=r["case"])
    for item in items:
        if item.seq not in points:
            continue
        n, e = points[item.seq]
        radius = item.param3 if item.command == 18 else item.param2
        if radius:
            loiter = item.command == mavlink.MAV_CMD_NAV_LOITER_TURNS
            ax.add_patch(plt.Circle((e, n), abs(radius), fill=False, ls="--" if loiter else "-", zorder=5,
                                    color="k", lw=1.5 if loiter else 1.0))
        ax.plot(e, n, "k+")
        ax.annotate(f"{item.seq}", (e, n), textcoords="offset points", xytext=(4, 4))
    ax.set(title="path (north up): acceptance circles (5 m), loiter (25 m, dashed)", xlabel="east (m)",
           ylabel="north (m)", aspect="equal")
    ax.grid(True)
    ax_h.axhline(16.8, color="k", lw=0.8, ls=":")
    ax_h.set(title="height above the grass (the legs at 15 m above the hand, 16.8 m)", xlabel="t (s)",
             ylabel="height (m)")
    ax_h.grid(True)
    ax_h.legend(fontsize=7)
    path = os.path.join(out, "flying_wing_mission.png")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return [path]


def wing_figures(m, result, out: str) -> list:
    import matplotlib
    matplotlib.use("Agg")
    import control as ct
    import matplotlib.pyplot as plt

    from sitl.experiments import flying_wing_gains as fwg
    os.makedirs(out, exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, (title, poles) in zip(axes, (("longitudinal", m.longitudinal), ("lateral", m.lateral))):
        ax.plot([z.real for z in poles], [z.imag for z in poles], "x", markersize=10)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set(title=f"{title} poles (Appendix C's map)", xlabel="real (1/s)", ylabel="imaginary (rad/s)")
        ax.grid(True)
    for name, z in m.named().items():
        z = complex(z)
        axes[0 if name in ("phugoid", "short_period") else 1].annotate(name, (z.real, z.imag))
    paths = [os.path.join(out, "flying_wing_modes.png")]
    fig.tight_layout()
    fig.savefig(paths[0], dpi=90)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    t = np.arange(0.0, fwg.HORIZON_S, fwg.DT)
    for ax, (loop, r) in zip(axes, result.items()):
        for name, g in r["gains"].items():
            for label, (num, den) in r["models"].items():
                _, cl = fwg.closed_loop((g["kp"], g["ki"], g["kd"]), (np.asarray(num), np.asarray(den)))
                y = ct.step_response(ct.tf(*cl), T=t).outputs
                ax.plot(t, y, "-" if name == "robust" else "--", label=f"{name}, {label}")
        ax.set(title=f"{loop}: unit step, nominal (--) and robust (-) gains", xlabel="t (s)", ylabel=loop)
        ax.grid(True)
        ax.legend(fontsize=7)
    paths.append(os.path.join(out, "flying_wing_steps.png"))
    fig.tight_layout()
    fig.savefig(paths[1], dpi=90)
    plt.close(fig)
    return paths


PARABOLA_COLUMNS = (("micro_g_s", "<0.01g s", 2), ("accel_g_max_after_5s", "|a| max g", 4),
                    ("accel_g_rms_after_5s", "|a| rms g", 4), ("pos_err_max_m", "pos err m", 3),
                    ("vel_err_after_5s_mps", "vel err m/s", 4), ("load_g_max", "n max g", 2))


def zero_g(out: str) -> int:
    """Seed 003: the parabolic flight's cases, the table and the figure."""
    from sim_bridge.environment import Environment
    from sitl.experiments import parabolic as pb
    v = load_vehicle("zero_g")
    noise = {"v": 0.05, "angle": 0.002, "rate": 0.002}
    turbulence = {"turbulence": {"w20": 7.7}}
    rows, runs, w0 = [], {}, time.perf_counter()
    for name, pert in (("ballistic only, exact entry", 0.0), ("ballistic only, 0.02 perturbed", 0.02)):
        rows.append((name, pb.metrics(pb.fly(v, 20.0, perturbation=pert))))
    for name, env, sigma in (("manoeuvre, calm", None, None), ("manoeuvre, state noise", None, noise),
                             ("manoeuvre, light turbulence", turbulence, None),
                             ("manoeuvre, turbulence + noise", turbulence, noise)):
        run = pb.fly_manoeuvre(v, 60.0, env=Environment(env, seed=3) if env else None, noise=sigma)
        runs[name] = run
        rows.append((name, pb.manoeuvre_metrics(run)))
    rows.append(("SITL: PARABOLA mode, FCC estimate", _parabola_sitl(os.path.join(out, "parabola_sitl"))))
    print(f"seed 003, parabolic flight of the zero_g transport (true state, {time.perf_counter() - w0:.0f} s wall): "
          "ballistic figures from t_in (the manoeuvre: the push-over's end)")
    head = f"{'case':<34}" + "".join(f"{label:>12}" for _, label, _ in PARABOLA_COLUMNS) + "  aborted"
    print(head)
    for name, m in rows:
        cells = "".join(f"{m[k]:>12.{n}f}" if k in m else f"{'-':>12}" for k, _, n in PARABOLA_COLUMNS)
        print(f"{name:<34}{cells}  {m.get('aborted') or '-'}")
    print("the paper (true state, no actuator limits, 15 s): position error < 0.1 m, velocity error < 1e-3 m/s; "
          "state noise: white, v 0.05 m/s, angles 0.002 rad, rates 0.002 rad/s (a stand-in for an estimator); "
          "turbulence: MIL-F-8785C, W20 7.7 m/s, unknown to the controllers; SITL: the FCC's estimate from the "
          "simulator's sensors, calm air (missions/scenarios/parabola.toml)")
    print(f"figure: {parabola_figure(runs, out)}")
    return 0


def _parabola_sitl(run_dir: str) -> dict:
    """missions/scenarios/parabola.toml through the whole stack: its figures from ground truth."""
    from sitl.scenario_run import run_scenario
    summary = run_scenario("parabola", instance=591, run_dir=run_dir)
    return summary.get("figures", {})


def parabola_figure(runs: dict, out: str) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    os.makedirs(out, exist_ok=True)
    fig, axes = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    for name, run in runs.items():
        if "noise" in name and "turbulence" not in name:
            continue
        t = np.array(run.t)
        axes[0].plot(t, [-p[2] for p in run.pos], label=name)
        axes[1].semilogy(t, np.maximum(run.accel_g, 1e-5), label=name)
        axes[2].plot(t, run.gamma_deg, label=name)
        axes[3].plot(t, run.alpha_deg, label=name)
    axes[1].axhline(0.01, color="k", ls=":", lw=0.8)
    for ax, label in zip(axes, ("height m", "|a| at the CG, g", "flight-path angle deg", "alpha deg")):
        ax.set_ylabel(label)
        ax.grid(True)
    run = runs["manoeuvre, calm"]
    for ax in axes:
        ax.axvspan(run.t_in, run.exit_s, color="0.9", zorder=0)
    axes[0].legend(fontsize=8)
    axes[0].set_title("seed 003: level, pull-up, push-over, ballistic (shaded, calm), pull-out")
    axes[-1].set_xlabel("t (s)")
    path = os.path.join(out, "zero_g_parabola.png")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


DESIGNS = (("a37", 100.0, 1000.0, 0.3, 0.15), ("fx_tipn", 150.0, 3000.0, 0.1, 0.05))  # vehicle, V, h, du, dw
TRACK_COLUMNS = (("e_theta_steady", "th ss rad", "{:>11.2e}"), ("e_u_steady", "u ss m/s", "{:>11.2e}"),
                 ("e_w_steady", "w ss m/s", "{:>11.2e}"), ("e_theta_max", "th max", "{:>9.4f}"),
                 ("e_u_max", "u max", "{:>8.3f}"), ("e_w_max", "w max", "{:>8.3f}"), ("climb_m", "climb m", "{:>8.0f}"))


def fx_tipn(out: str) -> int:
    """Seed 000: the design tool on two airframes, the laws on the manoeuvre, SITL, the figures."""
    from gcs_tools.design import gainsched as gs
    from sitl.experiments import gain_scheduled as exp
    os.makedirs(out, exist_ok=True)
    print("seed 000, the gain-schedule design (gcs design gainsched) on two airframes:")
    print(f"{'vehicle':<9}{'pitch':>7}{'input':>9}{'points':>8}{'r_c':>8}{'ball min':>10}{'ball max':>10}"
          f"{'du max':>11}{'dw max':>11}{'dq max':>11}{'wall s':>8}   (residual accelerations u', w', q')")
    for name, speed, alt, du, dw in DESIGNS:
        v = gs.load(f"sim_bridge/vehicles/{name}.toml", alt)
        nominal = gs.level(v, speed)
        for free in (False, True):
            w0 = time.perf_counter()
            d = gs.design(v, nominal, (nominal[0] - du, nominal[0] + du),
                          (nominal[1] - dw, nominal[1] + (0.0 if free else dw / 4)), free_theta=free)
            res = np.abs(d.table.residual).reshape(-1, 3).max(axis=0)
            centre = min(d.points, key=lambda p: math.dist(p.gamma, nominal))
            print(f"{name:<9}{'free' if free else 'held':>7}{'nozzle' if v.nozzle_x is not None else 'elevator':>9}"
                  f"{len(d.points):>8}{centre.r_c:>8.3f}{d.nominal_alpha.min():>10.4f}{d.nominal_alpha.max():>10.4f}"
                  f"{res[0]:>11.2e}{res[1]:>11.2e}{res[2]:>11.2e}{time.perf_counter() - w0:>8.1f}")
            if name == "fx_tipn":
                kind = "free" if free else "held"
                print(f"  figure: {gs.plot(d, os.path.join(out, f'fx_tipn_grid_{kind}.png'))}")
    _table1(exp)
    rows, runs = [], {}
    for law in exp.LAWS:
        for fixed in (True, False):
            run = exp.fly(law, fixed_air=fixed)
            runs[(law, fixed)] = run
            rows.append((f"{law}, {'fixed air' if fixed else 'atmosphere'}", exp.metrics(run)))
    for scenario in ("fighter_track", "fighter_track_trims"):
        from sitl.scenario_run import run_scenario
        s = run_scenario(scenario, instance=591, run_dir=os.path.join(out, scenario))
        rows.append((f"SITL {scenario} ({s.get('figures', {}).get('law', '?')})", s.get("figures", {})))
    print("\nthe manoeuvre (hold, forward and downward acceleration steps, hold; fcc/fixedwing/track.py), errors "
          "x - x_des from the step on, steady state = the last 10 s:")
    print(f"{'case':<44}" + "".join(f"{label:>{len(fmt.format(0.0))}}" for _, label, fmt in TRACK_COLUMNS))
    for name, m in rows:
        print(f"{name:<44}" + "".join(fmt.format(m[k]) if k in m else f"{'-':>{len(fmt.format(0.0))}}"
                                      for k, _, fmt in TRACK_COLUMNS))
    pred = exp.predicted_error("paper, U at ref")
    print(f"{'predicted by the residuals, -(A-BK)^-1 d':<44}{pred[0]:>11.2e}{pred[1]:>11.2e}{pred[2]:>11.2e}")
    print("fixed air: density and gravity held at 3000 m's, as the design model (and the paper) hold them; "
          "atmosphere: the seed's rho(h), which the schedule does not know; SITL: on the FCC's estimate")
    print(f"figure: {track_figure(runs, out)}")
    return 0


def _table1(exp) -> None:
    """The paper's Table 1 for our fighter: the manoeuvre's first and last points on the paper's schedule,
    their states and the residual accelerations left there."""
    from fcc.airframes import load_airframe
    from fcc.fixedwing import track
    p = exp.parameters("paper")
    sched = load_airframe("fx_tipn").aircraft.schedules[0]
    print("\nTable 1 (ours): the manoeuvre's operating points on the paper's schedule (pitch held) and the "
          "accelerations left there")
    print(f"{'point':<10}{'theta rad':>11}{'u m/s':>10}{'w m/s':>9}{'du m/s2':>11}{'dw m/s2':>11}"
          f"{'dq rad/s2':>12}")
    for name, t in (("initial", p["FWG_HOLD_S"]), ("final", track.duration(p))):
        u, w, _, _ = track.reference(t, sched.nominal, p)
        wts = sched.weights((u, w))
        res = sum(wt * sched.residual[i, j] for (i, j), wt in wts)
        theta = sum(wt * sched.x[i, j, 0] for (i, j), wt in wts)
        print(f"{name:<10}{theta:>11.4f}{u:>10.3f}{w:>9.4f}{res[0]:>11.2e}{res[1]:>11.2e}{res[2]:>12.2e}")


def track_figure(runs: dict, out: str) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sitl.experiments import gain_scheduled as exp
    fig, axes = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    for (law, fixed), run in runs.items():
        if not fixed:
            continue
        t, e = np.array(run.t), exp.errors(run)
        for i, ax in enumerate(axes[:3]):
            ax.plot(t, e[:, i], label=law)
        axes[3].plot(t, np.array(run.x)[:, 2], label=law)
    run = runs[("paper", True)]
    axes[3].plot(run.t, np.array(run.x_des)[:, 2], "k:", label="w_des")
    for ax, label in zip(axes, ("e theta rad", "e u m/s", "e w m/s", "w m/s")):
        ax.set_ylabel(label)
        ax.grid(True)
    axes[0].legend(fontsize=8)
    axes[0].set_title("seed 000: the manoeuvre on the true state, fixed air (Figs. 8-9's form)")
    axes[-1].set_xlabel("t (s)")
    path = os.path.join(out, "fx_tipn_track.png")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/fixedwing_quality")
    ap.add_argument("--seconds", type=float, default=200.0)
    ap.add_argument("--vehicle", choices=("a37", "flying_wing", "zero_g", "fx_tipn"), default="a37",
                    help="a37: seed 001's experiment; flying_wing: seed 002's model, gains and mission; "
                         "zero_g: seed 003's parabolic flight; fx_tipn: seed 000's gain schedule")
    ap.add_argument("--no-missions", action="store_true", help="flying_wing: the design only, no SITL flights")
    args = ap.parse_args()
    if args.vehicle == "flying_wing":
        return flying_wing(args.out, missions=not args.no_missions)
    if args.vehicle == "zero_g":
        return zero_g(args.out)
    if args.vehicle == "fx_tipn":
        return fx_tipn(args.out)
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
