"""Flight reports from a run folder: the figures ``gcs log summary`` prints
and the PNG ``gcs log plot`` draws.

A run folder (``runs/<command>-<instance>/``) holds the FCC's flight log
(its ULog, or ``fcc_log.npz``) -- what the vehicle *believed*: its estimate, set points
and commands (fcc/logger.py) -- and, from the simulator, ``truth.npz`` (or ``truth.ulg``) --
what really happened (sim_bridge/truth_log.py). In lockstep the FCC's clock
is the simulator's, so both share one time axis, in seconds.

Cross-track and acceleration-tracking figures come from the log (they
judge the controller against what it knew); path length and touchdowns
need the truth and are left out without it. The planned path is placed
with the spherical model of vocab/geodesy.py, which the FCC and the
simulator both use: about the simulator's home when the
truth is drawn, about the FCC's reference point (its first GPS fix) when
only the estimate is.
"""
from __future__ import annotations

import os

import numpy as np

from gcs_tools import flight_log, missionfile
from gcs_tools.errors import GcsError
from gcs_tools.mission_eval import expected_reached, max_tilt_deg, planned_points
from vocab import modes
from vocab.geodesy import DEFAULT_HOME
from vocab.mission_items import FRAME_LOCAL_NED, GLOBAL_FRAMES, mavlink as C

TRUTH_LOG, REPORT = "truth.npz", "report.png"
ON_GROUND = C.MAV_LANDED_STATE_ON_GROUND
ACCEL_AXES = ("lon", "lat", "down")
POSITION = "VehicleLocalPosition"


# -- reading a run --

def load(path: str) -> tuple[dict, dict | None, str]:
    """(FCC log, truth or None, the log's path) from a run folder, a ULog or an ``fcc_log.npz``
    (gcs_tools/flight_log.py); the truth is read when it lies in the log's run folder."""
    log_path = flight_log.fcc_log_path(path)
    log = flight_log.fcc_log(log_path)
    if not len(log.get(f"{POSITION}.t_us", ())):
        raise GcsError(f"{log_path}: no position samples (the FCC logged nothing)")
    return log, _truth_near(log_path), log_path


def _truth_near(log_path: str) -> dict | None:
    """The truth of the run a log belongs to: beside an fcc_log.npz, two folders up from a ULog
    (``RUN/state/log/NNNN.ulg``)."""
    folder = os.path.dirname(os.path.abspath(log_path))
    run = os.path.dirname(os.path.dirname(folder)) if log_path.endswith(".ulg") else folder
    if not any(os.path.isfile(os.path.join(run, name)) for name in (TRUTH_LOG, "truth.ulg")):
        return None
    return flight_log.truth(run)


def times(log: dict, topic: str) -> np.ndarray:
    return log[f"{topic}.t_us"] * 1e-6


def hold(log: dict, name: str, t: np.ndarray) -> np.ndarray:
    """``name`` ('Topic.field') at times ``t``: the latest sample at or before
    each (topics start logging at different ticks, so rows don't line up)."""
    t_src = times(log, name.split(".")[0])
    if not len(t_src):
        return np.full(len(t), np.nan)
    i = np.searchsorted(t_src, t, side="right") - 1
    return log[name][np.clip(i, 0, len(t_src) - 1)]


def airborne(log: dict, t: np.ndarray) -> np.ndarray:
    """Armed and off the ground: where tracking errors mean something (on the
    ground the loops idle whatever their set points say)."""
    return (hold(log, "VehicleStatus.armed", t) > 0.5) & (hold(log, "VehicleStatus.landed_state", t) != ON_GROUND)


def home_z(log: dict) -> float:
    """Local z of home (the take-off point, set at arming): heights are above it."""
    valid = log["VehicleStatus.home_valid"] > 0.5
    return float(log["VehicleStatus.home_z"][valid][-1]) if valid.any() else float(log[f"{POSITION}.z"][0])


def on_leg(xtrack: np.ndarray) -> np.ndarray:
    """Samples flown along a leg: the cascade writes exactly 0 when it has no
    leg (no start point), a measured distance is never exactly 0."""
    return np.isfinite(xtrack) & (xtrack != 0.0)


def accel_pair(log: dict, axis: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, command, response) on one lon/lat/down axis: AccelSetpoint against the
    observed AccelEstimate the FL loop feeds back."""
    t = times(log, "AccelSetpoint")
    return t, log[f"AccelSetpoint.{axis}"], hold(log, f"AccelEstimate.{axis}", t)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


# -- summary --

def summary(path: str) -> dict:
    """The figures of one flight, JSON-ready (those the log can't give are left out)."""
    log, truth, log_path = load(path)
    out = {"log": log_path, **_flight(log), **_cross_track(log), **_accel_tracking(log)}
    if truth is not None:
        out.update(_truth(truth))
    return out


def _flight(log: dict) -> dict:
    t = times(log, POSITION)
    t_status = times(log, "VehicleStatus")
    armed = log["VehicleStatus.armed"] > 0.5
    speed = np.hypot(log[f"{POSITION}.vx"], log[f"{POSITION}.vy"])
    euler = np.column_stack([log["VehicleAttitude.roll"], log["VehicleAttitude.pitch"]])
    return {"duration_s": float(t[-1] - t[0]),
            "armed_s": float(np.sum(np.diff(t_status, append=t_status[-1:])[armed])),
            "max_altitude_m": float(np.max(home_z(log) - log[f"{POSITION}.z"])),
            "max_horizontal_speed_mps": float(speed.max()),
            "max_tilt_deg": max_tilt_deg({"euler": euler})}


def _cross_track(log: dict) -> dict:
    xtrack = log.get("TrajectorySetpoint.xtrack")
    if xtrack is None or not on_leg(xtrack).any():
        return {}
    e = np.abs(xtrack[on_leg(xtrack)])
    return {"max_cross_track_m": float(e.max()), "rms_cross_track_m": _rms(e)}


def _accel_tracking(log: dict) -> dict:
    errors = {}
    for axis in ACCEL_AXES:
        t, command, response = accel_pair(log, axis)
        flying = airborne(log, t)
        if flying.any():
            errors[axis] = _rms(command[flying] - response[flying])
    return {"accel_rms_error_mps2": errors} if errors else {}


def _truth(truth: dict) -> dict:
    pos = truth["pos"]
    steps = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    return {"truth_path_length_m": float(steps.sum()),
            "touchdowns": [{"t_s": float(t), "speed_mps": float(v)} for t, v in truth["touchdowns"]]}


def format_summary(s: dict) -> str:
    """The human summary ``gcs log summary`` prints."""
    lines = [f"flight log {s['log']}",
             f"  duration {s['duration_s']:.1f} s, armed {s['armed_s']:.1f} s",
             f"  max altitude {s['max_altitude_m']:.1f} m above home, max horizontal speed "
             f"{s['max_horizontal_speed_mps']:.1f} m/s, max tilt {s['max_tilt_deg']:.1f} deg"]
    if "max_cross_track_m" in s:
        lines.append(f"  cross-track error on legs: max {s['max_cross_track_m']:.3f} m, "
                     f"RMS {s['rms_cross_track_m']:.3f} m")
    if "accel_rms_error_mps2" in s:
        axes = ", ".join(f"{axis} {e:.3f}" for axis, e in s["accel_rms_error_mps2"].items())
        lines.append(f"  acceleration tracking RMS error (airborne): {axes} m/s^2")
    if "truth_path_length_m" in s:
        touchdowns = s["touchdowns"]
        last = f", last at {touchdowns[-1]['speed_mps']:.2f} m/s" if touchdowns else ""
        lines.append(f"  ground truth: path length {s['truth_path_length_m']:.1f} m, "
                     f"{len(touchdowns)} touchdown(s){last}")
    return "\n".join(lines)


# -- the PNG report --

DPI = 100
COLORS = {"truth": "tab:blue", "estimate": "tab:orange", "set point": "black", "planned": "black",
          "measured": "0.6"}      # black dashed: what was asked for (the plan, a set point, a command)
MODE_COLORS = ("tab:green", "tab:purple", "tab:olive", "tab:cyan", "tab:brown", "tab:pink")


def plot(path: str, mission: str | None = None, out: str | None = None):
    """Draw the report of the run at ``path`` (with the planned path of the
    ``mission`` file) and save it as a PNG, by default ``report.png`` in the
    run folder; returns (figure, where it went)."""
    log, truth, log_path = load(path)
    out = out or os.path.join(os.path.dirname(log_path), REPORT)
    items = missionfile.read(mission).items if mission else None
    title = f"Flight report: {log_path}" + (f"  --  mission {mission}" if mission else "")
    fig = report_figure(log, truth, items, title)
    fig.savefig(out, dpi=DPI)
    return fig, out


def report_figure(log: dict, truth: dict | None, items, title: str):
    """Eight panels: the path top-down and in 3-D, then against time altitude,
    horizontal speed, cross-track error and acceleration command vs response
    per axis. Matplotlib's object API on an Agg canvas: no display, no pyplot
    global state; imported here, as only plots need it (it takes a while)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(16, 20), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(4, 6, height_ratios=(1.6, 1, 1, 1))
    path = track(log, truth)
    plan = planned(items, path["origin"], path["start"]) if items else None
    _top_down(fig.add_subplot(grid[0, :3]), path, plan)
    _three_d(fig.add_subplot(grid[0, 3:], projection="3d"), path, plan)
    first = fig.add_subplot(grid[1, :3])
    timed = [first, fig.add_subplot(grid[1, 3:], sharex=first), fig.add_subplot(grid[2, :], sharex=first),
             *(fig.add_subplot(grid[3, 2 * i:2 * i + 2], sharex=first) for i in range(len(ACCEL_AXES)))]
    _altitude(timed[0], log, path)
    _speed(timed[1], log, truth)
    _cross_track_panel(timed[2], log)
    for ax, axis in zip(timed[3:], ACCEL_AXES):
        _accel_panel(ax, log, axis)
    spans = mode_spans(log)
    for ax in timed:
        _shade(ax, spans, label=ax is timed[0])
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:      # an old log without cross-track has nothing to name
            ax.legend(loc="best", fontsize="small")
    fig.suptitle(title, fontsize="x-large")
    return fig


def track(log: dict, truth: dict | None) -> dict:
    """The path to draw: the truth when there is one (simulator frame, about its
    home), else the estimate (the FCC's frame, about its first GPS fix).
    'origin' is the frame's geodetic origin (to place the mission in it),
    'start' where the vehicle armed; 'alt' is the height above it."""
    if truth is not None:
        t, ned, origin, source = truth["t"], truth["pos"], DEFAULT_HOME, "truth"
    else:
        t = times(log, POSITION)
        ned = np.column_stack([log[f"{POSITION}.{a}"] for a in "xyz"])
        origin = tuple(float(log[f"{POSITION}.ref_{k}"][-1]) for k in ("lat", "lon", "alt"))
        source = "estimate"
    start = ned[min(int(np.searchsorted(t, _armed_at(log))), len(t) - 1)]
    return {"t": t, "north": ned[:, 0], "east": ned[:, 1], "alt": start[2] - ned[:, 2], "start": start,
            "origin": origin, "source": source}


def _armed_at(log: dict) -> float:
    t = times(log, "VehicleStatus")
    armed = np.flatnonzero(log["VehicleStatus.armed"] > 0.5)
    return float(t[armed[0]] if len(armed) else t[0])


def planned(items, origin, start) -> tuple[list[int], np.ndarray]:
    """The mission as flown in order (DO_JUMP repeats included), from the
    take-off point: the seq of each NAV point and (north, east, height) rows,
    the take-off point first."""
    points = planned_points(items, (start[0], start[1]), origin)
    order = [seq for seq in expected_reached(items) if seq in points]
    rows = [(start[0], start[1], 0.0)] + [(*points[seq], _item_height(items[seq], origin[2])) for seq in order]
    return order, np.array(rows)


def _item_height(item, origin_alt: float) -> float:
    """Height of a NAV item above the take-off point: LAND and RTL end on the
    ground, absolute altitudes count from the origin's, local NED z points down."""
    if item.command in (C.MAV_CMD_NAV_LAND, C.MAV_CMD_NAV_RETURN_TO_LAUNCH):
        return 0.0
    if item.frame in GLOBAL_FRAMES:
        return item.z - origin_alt
    return -item.z if item.frame == FRAME_LOCAL_NED else item.z


def mode_spans(log: dict) -> list[tuple[float, float, str]]:
    """(start, end, mode name) of each stretch flown armed in one mode."""
    t = times(log, "VehicleStatus")
    armed = log["VehicleStatus.armed"] > 0.5
    names = [modes.name(int(m), int(s)) if a else None
             for m, s, a in zip(log["VehicleStatus.main_mode"], log["VehicleStatus.sub_mode"], armed)]
    change = [0] + [i for i in range(1, len(names)) if names[i] != names[i - 1]] + [len(names)]
    return [(float(t[a]), float(t[min(b, len(t) - 1)]), names[a]) for a, b in zip(change, change[1:])
            if names[a] is not None]


def _shade(ax, spans, label: bool) -> None:
    """Shade the time panels by flight mode, named once (in the first panel's legend)."""
    colors = {}
    for t0, t1, name in spans:
        first = name not in colors
        colors.setdefault(name, MODE_COLORS[len(colors) % len(MODE_COLORS)])
        ax.axvspan(t0, t1, color=colors[name], alpha=0.15, lw=0, label=f"mode {name}" if label and first else None)


def _top_down(ax, path: dict, plan) -> None:
    ax.plot(path["east"], path["north"], color=COLORS[path["source"]], lw=1.5, label=f"flown ({path['source']})")
    if plan is not None:
        order, rows = plan
        ax.plot(rows[:, 1], rows[:, 0], "--o", color=COLORS["planned"], lw=1.2, ms=6, mfc="none",
                label="planned")
        for (n, e), seqs in _labels(order, rows[1:]).items():
            ax.annotate(seqs, (e, n), textcoords="offset points", xytext=(6, 6), color=COLORS["planned"],
                        fontweight="bold")
    ax.plot(path["start"][1], path["start"][0], "k^", ms=9, label="take-off")
    numbered = " (waypoints numbered by mission seq)" if plan is not None else ""
    ax.set(title=f"Path, top-down{numbered}", xlabel="east (m)", ylabel="north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best")


def _labels(order, rows) -> dict:
    """'2, 6, 7' at a point several items share (a loop's start and end, a land
    where the last waypoint was): one label, not a pile of overprinted ones."""
    at = {}
    for seq, (n, e, _) in zip(order, rows):
        at.setdefault((round(n, 1), round(e, 1)), {})[str(seq)] = None
    return {point: ", ".join(seqs) for point, seqs in at.items()}


def _three_d(ax, path: dict, plan) -> None:
    ax.plot(path["east"], path["north"], path["alt"], color=COLORS[path["source"]], lw=1.5,
            label=f"flown ({path['source']})")
    if plan is not None:
        rows = plan[1]
        ax.plot(rows[:, 1], rows[:, 0], rows[:, 2], "--o", color=COLORS["planned"], ms=4, mfc="none",
                label="planned")
    ax.set(title="Path, 3-D", xlabel="east (m)", ylabel="north (m)", zlabel="height (m)")
    ax.locator_params(nbins=5)                 # fewer ticks: short 3-D axes crowd their labels
    ax.set_box_aspect(_box(np.array([np.ptp(path[k]) for k in ("east", "north", "alt")])))
    ax.legend(loc="upper left")


def _box(spans: np.ndarray) -> np.ndarray:
    """True proportions, but no axis under a third of the longest: a hover
    (10 m up, centimetres across) stays a readable box, not a needle."""
    return np.maximum(spans, max(spans.max(), 1.0) / 3)


def _altitude(ax, log: dict, path: dict) -> None:
    t = times(log, POSITION)
    ground = home_z(log)
    ax.plot(t, ground - log[f"{POSITION}.z"], color=COLORS["estimate"], label="estimate")
    ax.plot(times(log, "TrajectorySetpoint"), ground - log["TrajectorySetpoint.z"], "--",
            color=COLORS["set point"], lw=1, label="set point")
    if path["source"] == "truth":
        ax.plot(path["t"], path["alt"], color=COLORS["truth"], lw=1, label="truth")
    ax.set(title="Height above take-off point", ylabel="height (m)")


def _speed(ax, log: dict, truth: dict | None) -> None:
    ax.plot(times(log, POSITION), np.hypot(log[f"{POSITION}.vx"], log[f"{POSITION}.vy"]),
            color=COLORS["estimate"], label="estimate")
    ax.plot(times(log, "TrajectorySetpoint"), np.hypot(log["TrajectorySetpoint.vx"], log["TrajectorySetpoint.vy"]),
            "--", color=COLORS["set point"], lw=1, label="set point")
    if truth is not None:
        ax.plot(truth["t"], np.hypot(truth["vel"][:, 0], truth["vel"][:, 1]), color=COLORS["truth"], lw=1,
                label="truth")
    ax.set(title="Horizontal speed", ylabel="speed (m/s)")


def _cross_track_panel(ax, log: dict) -> None:
    xtrack = log.get("TrajectorySetpoint.xtrack")
    if xtrack is not None and on_leg(xtrack).any():
        ax.plot(times(log, "TrajectorySetpoint"), np.where(on_leg(xtrack), xtrack, np.nan),
                color=COLORS["estimate"], label="estimate (+ = right of the leg)")
    else:
        ax.text(0.5, 0.5, "no leg flown" if xtrack is not None else "no cross-track in this log",
                transform=ax.transAxes, ha="center", va="center", color="0.4")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set(title="Cross-track error while flying a leg", ylabel="cross-track (m)")


def _accel_panel(ax, log: dict, axis: str) -> None:
    """Airborne only, as the RMS figure: on the ground the idle loop's command means nothing."""
    t, command, response = accel_pair(log, axis)
    flying = airborne(log, t)
    ax.plot(t, np.where(flying, hold(log, f"AccelEstimate.meas_{axis}", t), np.nan), color=COLORS["measured"],
            lw=0.5, label="measured (IMU)")
    ax.plot(t, np.where(flying, response, np.nan), color=COLORS["estimate"], lw=1, label="response (observer)")
    ax.plot(t, np.where(flying, command, np.nan), "--", color=COLORS["set point"], lw=1, label="command")
    ax.set(title=f"Acceleration {axis}, airborne: command vs response", ylabel=f"a_{axis} (m/s²)")
