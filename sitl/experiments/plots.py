"""PNG figures of the seed-004 experiments (matplotlib, headless).

Each function takes already-loaded logs and writes one PNG; the figure
numbers refer to seed 004.
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sitl.experiments.signals import AXES, true_accel_lld  # noqa: E402

COLOURS = {"FL": "tab:blue", "FF-PID": "tab:red"}
MARGIN_S = 0.5


def accel_steps_figure(path: str, plan, runs: dict) -> None:
    """Fig. 8: command and true response per axis, the segments of each axis
    end to end; ``runs`` maps a controller name to (truth, phases)."""
    fig, axes = plt.subplots(len(plan.axes), 1, figsize=(12, 3.2 * len(plan.axes)), squeeze=False)
    responses = {name: (true_accel_lld(truth), phases) for name, (truth, phases) in runs.items()}
    for row, axis in zip(axes[:, 0], plan.axes):
        segs = [(i, s) for i, s in enumerate(plan.segments) if s.axis == axis]
        offset = 0.0
        for i, seg in segs:
            rel = np.arange(-MARGIN_S, seg.duration + MARGIN_S, 0.01)
            row.plot(offset + rel, [seg.command(t) for t in rel], "k-", lw=1.2,
                     label="command" if i == segs[0][0] else None)
            for name, ((t, acc), phases) in responses.items():
                if f"seg{i}" not in phases:
                    continue
                rel_t = t - phases[f"seg{i}"]
                inside = (rel_t >= -MARGIN_S) & (rel_t < seg.duration + MARGIN_S)
                row.plot(offset + rel_t[inside], acc[inside, AXES.index(axis)], color=COLOURS.get(name),
                         lw=0.9, label=name if i == segs[0][0] else None)
            offset += seg.duration + 2 * MARGIN_S
        row.set_ylabel(f"a_{axis} (m/s²)")
        row.grid(alpha=0.3)
        row.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("segment time, segments end to end (s)")
    fig.suptitle("Linear-acceleration steps and ramps: FL vs FF-PID (true response; cf. seed 004 Fig. 8)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def observer_figure(path: str, fcc_log: dict, truth: dict, window: tuple, hover_mask) -> None:
    """Figs. 3-4: measured vs Luenberger-estimated acceleration over ``window``
    (s) against truth, and the error histograms over the hover samples."""
    t = fcc_log["AccelEstimate.t_us"] * 1e-6
    tt, acc = true_accel_lld(truth)
    fig, axes = plt.subplots(2, 3, figsize=(14, 7))
    inside = (t >= window[0]) & (t <= window[1])
    for j, axis in enumerate(AXES):
        meas, est = fcc_log[f"AccelEstimate.meas_{axis}"], fcc_log[f"AccelEstimate.{axis}"]
        true = np.interp(t, tt, acc[:, j])
        top = axes[0, j]
        top.plot(t[inside], meas[inside], color="0.6", lw=0.8, label="measured")
        top.plot(t[inside], est[inside], "tab:blue", lw=1.0, label="observer")
        top.plot(t[inside], true[inside], "k--", lw=0.8, label="truth")
        top.set_title(f"a_{axis}")
        top.set_xlabel("t (s)")
        top.legend(fontsize=8)
        bottom = axes[1, j]
        e_meas, e_est = (meas - true)[hover_mask], (est - true)[hover_mask]
        bins = np.linspace(-4 * e_meas.std(), 4 * e_meas.std(), 60)
        bottom.hist(e_meas, bins=bins, color="0.6", alpha=0.7, label=f"measured σ {e_meas.std():.3f}")
        bottom.hist(e_est, bins=bins, color="tab:blue", alpha=0.6, label=f"observer σ {e_est.std():.3f}")
        bottom.axvline(0.0, color="k", lw=0.8)
        bottom.set_xlabel(f"error vs truth, a_{axis} (m/s²), hover")
        bottom.legend(fontsize=8)
    fig.suptitle("Luenberger acceleration observer (cf. seed 004 Figs. 3-4)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def platform_figures(run_dir: str, truth: dict, comp: dict) -> list:
    """Figs. 12-13 of the moving-platform landing; the PNG paths."""
    return [_platform_paths(f"{run_dir}/fig12_platform_paths.png", truth, comp),
            _tracking(f"{run_dir}/fig13_platform_tracking.png", truth, comp["t"], comp["a_cmd"], comp["v_cmd"],
                      "Moving-platform landing: acceleration and velocity tracking (cf. seed 004 Fig. 13)")]


def _platform_paths(path: str, truth: dict, comp: dict) -> str:
    t, p, m = truth["t"], truth["pos"], truth["platform_pos"]
    active = (t >= comp["t"][0] - 2.0) if len(comp["t"]) else np.ones(len(t), dtype=bool)
    fig, ax = plt.subplots(figsize=(8, 7))
    ax.plot(m[active, 1], m[active, 0], "r-", lw=1.5, label="marker (truth)")
    est = comp["p_cur"] + comp["r_est"]
    ax.plot(est[:, 1], est[:, 0], "r:", lw=1.0, label="marker (companion's estimate)")
    ax.plot(p[active, 1], p[active, 0], "b-", lw=1.2, label="vehicle (truth)")
    for k in np.nonzero(active)[0][::100]:          # every 2 s at 50 Hz: equal instants joined
        ax.plot([m[k, 1], p[k, 1]], [m[k, 0], p[k, 0]], "k--", lw=0.5)
    td = truth.get("deck_touchdowns")
    if td is not None and len(td):
        k = np.searchsorted(t, td[0, 0])
        ax.plot(p[k, 1], p[k, 0], "kx", ms=10, label=f"touchdown, {np.hypot(td[0, 2], td[0, 3]):.3f} m from marker")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.axis("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Paths of the marker and the vehicle (cf. seed 004 Fig. 12)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _tracking(path: str, truth: dict, t_cmd, a_cmd, v_cmd, title: str) -> str:
    """Commanded vs true acceleration and velocity per NED axis over the commanded span."""
    t, vel = truth["t"], truth["vel"]
    acc = np.gradient(vel, t, axis=0)
    inside = (t >= t_cmd[0]) & (t <= t_cmd[-1]) if len(t_cmd) else np.zeros(len(t), dtype=bool)
    fig, axes = plt.subplots(3, 2, figsize=(13, 8), sharex=True)
    for j, name in enumerate(("north", "east", "down")):
        a_ax, v_ax = axes[j]
        a_ax.plot(t_cmd, a_cmd[:, j], "k-", lw=0.9, label="command")
        a_ax.plot(t[inside], acc[inside, j], "tab:blue", lw=0.8, label="true")
        a_ax.set_ylabel(f"a_{name} (m/s²)")
        v_ax.plot(t_cmd, v_cmd[:, j], "k-", lw=0.9, label="command")
        v_ax.plot(t[inside], vel[inside, j], "tab:blue", lw=0.8, label="true")
        v_ax.set_ylabel(f"v_{name} (m/s)")
        for ax in (a_ax, v_ax):
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("t (s)")
    axes[-1, 1].set_xlabel("t (s)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def pick_place_figures(run_dir: str, truth: dict, fcc_log: dict, target_ned) -> list:
    """Figs. 16-17 of the pick-and-place mission; the PNG paths."""
    t_cmd = fcc_log["TrajectorySetpoint.t_us"] * 1e-6
    v_cmd = np.stack([fcc_log[f"TrajectorySetpoint.v{a}"] for a in "xyz"], axis=1)
    ta = fcc_log["AccelSetpoint.t_us"] * 1e-6
    yaw = np.interp(ta, fcc_log["VehicleAttitude.t_us"] * 1e-6, fcc_log["VehicleAttitude.yaw"])
    lon, lat, down = (fcc_log[f"AccelSetpoint.{a}"] for a in ("lon", "lat", "down"))
    a_ned = np.stack([np.cos(yaw) * lon - np.sin(yaw) * lat, np.sin(yaw) * lon + np.cos(yaw) * lat, down], axis=1)
    a_cmd = np.stack([np.interp(t_cmd, ta, a_ned[:, j]) for j in range(3)], axis=1)
    return [_pick_place_path(f"{run_dir}/fig16_pick_place_path.png", truth, target_ned),
            _tracking(f"{run_dir}/fig17_pick_place_tracking.png", truth, t_cmd, a_cmd, v_cmd,
                      "Pick and place: acceleration and velocity tracking (cf. seed 004 Fig. 17)")]


def _pick_place_path(path: str, truth: dict, target_ned) -> str:
    t, p = truth["t"], truth["pos"]
    obj, held = truth["object_pos"][:, 0], truth["object_attached"][:, 0]
    fig = plt.figure(figsize=(13, 5.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(p[:, 1], p[:, 0], -p[:, 2], "b-", lw=1.0, label="vehicle")
    ax.plot(obj[:, 1], obj[:, 0], -obj[:, 2], "r-", lw=1.5, label="object")
    ax.scatter([target_ned[1]], [target_ned[0]], [0.0], c="k", marker="x", s=60, label="target")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_zlabel("height (m)")
    ax.legend(fontsize=8)
    ax.set_title("Flight path (cf. seed 004 Fig. 16)")
    side = fig.add_subplot(1, 2, 2)
    side.plot(t, -p[:, 2], "b-", lw=1.0, label="vehicle height")
    side.plot(t, -obj[:, 2], "r-", lw=1.0, label="object height")
    side.fill_between(t, 0, held * max(1.0, -p[:, 2].min()), color="r", alpha=0.1, label="object held")
    final = truth["object_final_pos"][0]
    placed = np.hypot(final[0] - target_ned[0], final[1] - target_ned[1])
    side.set_title(f"object placed {placed:.3f} m from the target")
    side.set_xlabel("t (s)")
    side.set_ylabel("height (m)")
    side.grid(alpha=0.3)
    side.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
