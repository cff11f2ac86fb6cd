"""Experiment 1 of seed 004 (section 4.1, Fig. 8): FL against FF-PID on
linear-acceleration steps and ramps.

A scripted companion streams SET_POSITION_TARGET_LOCAL_NED acceleration
setpoints (type mask: acceleration only) in OFFBOARD mode -- the same path
the seed's vision computer uses -- so the acceleration command goes straight
to the controller under test (``ACC_CTRL`` 0 = FL, 1 = FF-PID). Yaw is held
at 0, so lon/lat/down are north/east/down.

Each *segment* excites one axis with a symmetric doublet that ends where
it started, at rest (zero net velocity and displacement):

    step:  +A for H, -A for 2H, +A for H                     (edges A, 2A, 2A)
    ramp:  the same levels, each reached by a ramp of R seconds: 0 -> A,
           A for H, A -> -A, -A for 2H + R, -A -> A, A for H, A -> 0
           (the middle level R longer keeps it symmetric, so the net
           velocity and displacement stay zero), 4H + 5R long

Between segments an offboard position setpoint holds the vehicle where the
experiment started (``settle_s``), so every segment starts in a settled
hover. The response is the TRUE acceleration (the simulator's velocity,
differentiated), rotated into lon/lat/down by the true heading.

Metrics per step (first edge 0 -> A and second edge A -> -A):
rise time 10 -> 90 % of the edge, overshoot beyond the edge's target in %
of the edge, steady-state error = |mean(command - response)| over the
last SS_WINDOW_S of the hold (holds of 3 s: a first-order loop of bandwidth
K_P = 3/s has settled to 1e-4 of the edge by then, so what is left is the
steady-state error, not the tail of the transient). Per axis: the RMS of command - response
over all of that axis's segments. The seed reports none of these numbers
(Fig. 8 is a plot); the definitions here are ours.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_tools import flight_log
from gcs_tools.simgcs import MASK_ACCEL, MASK_POSITION, SimClockGcs
from sim_bridge.table import Table
from sitl.experiments.plots import accel_steps_figure, observer_figure
from sitl.experiments.signals import AXES, in_windows, true_accel_lld
from sitl.flight import FlightRecord, run_flight
from sitl.processes import SitlConfig
from vocab import modes

CONTROLLERS = {"FL": 0, "FF-PID": 1}       # ACC_CTRL values
SYNC_HZ = 50.0                  # the command stream's rate: GCS-lockstep barriers per sim second
LOG_HZ = 50
SS_WINDOW_S = 0.5               # the last 0.5 s of a hold counts as steady state


@dataclass(frozen=True)
class Segment:
    axis: str
    shape: str          # "step" | "ramp"
    amp: float          # m/s^2 (down: positive = downwards)
    hold_s: float
    ramp_s: float = 0.0

    @property
    def duration(self) -> float:
        return 4 * self.hold_s + (5 * self.ramp_s if self.shape == "ramp" else 0.0)

    def command(self, t: float) -> float:
        """The commanded acceleration t seconds into the segment."""
        a, h = self.amp, self.hold_s
        if t < 0 or t >= self.duration:
            return 0.0
        if self.shape == "step":
            return a if t < h or t >= 3 * h else -a
        return float(np.interp(t, self._knots(), (0.0, a, a, -a, -a, a, a, 0.0)))

    def _knots(self):
        h, r = self.hold_s, self.ramp_s
        return (0.0, r, r + h, 2 * r + h, 3 * r + 3 * h, 4 * r + 3 * h, 4 * r + 4 * h, 5 * r + 4 * h)

    def edges(self):
        """(start s, end s, value before, target) of each held level."""
        a, h = self.amp, self.hold_s
        if self.shape == "step":
            return ((0.0, h, 0.0, a), (h, 3 * h, a, -a), (3 * h, 4 * h, -a, a))
        k = self._knots()
        return ((k[1], k[2], 0.0, a), (k[3], k[4], a, -a), (k[5], k[6], -a, a))


@dataclass
class AccelStepPlan:
    """The excitation (scenario table ``[experiment]``, kind = "accel_steps")."""
    amplitudes: tuple = (1.0, 3.0, 5.0)      # horizontal, m/s^2 (5.0: 27 deg, ~41 deg with the drag at speed)
    down_amplitudes: tuple = (1.0, 3.0)
    hold_s: float = 3.0
    down_hold_s: float = 2.0
    ramp_s: float = 1.0
    settle_s: float = 5.0
    altitude: float = 40.0
    axes: tuple = AXES
    controllers: tuple = tuple(CONTROLLERS)
    arm_timeout_s: float = 60.0
    segments: list = field(init=False)

    def __post_init__(self):
        self.segments = [Segment(axis, shape, amp, self.down_hold_s if axis == "down" else self.hold_s,
                                 self.ramp_s if shape == "ramp" else 0.0)
                         for axis in self.axes
                         for amp in (self.down_amplitudes if axis == "down" else self.amplitudes)
                         for shape in ("step", "ramp")]


def plan_from_table(table: dict, source) -> AccelStepPlan:
    """The scenario's [experiment] table (kind = "accel_steps"); ValueError names the key."""
    t = Table(table, "[experiment] ", source)
    t.string("kind")
    d = AccelStepPlan()
    plan = AccelStepPlan(
        amplitudes=t.numbers("amplitudes", default=d.amplitudes),
        down_amplitudes=t.numbers("down_amplitudes", default=d.down_amplitudes),
        hold_s=t.number("hold_s", default=d.hold_s), down_hold_s=t.number("down_hold_s", default=d.down_hold_s),
        ramp_s=t.number("ramp_s", default=d.ramp_s), settle_s=t.number("settle_s", default=d.settle_s),
        altitude=t.number("altitude", default=d.altitude), axes=t.strings("axes", AXES, default=d.axes),
        controllers=t.strings("controllers", tuple(CONTROLLERS), default=d.controllers))
    t.done()
    return plan


def stream(gcs: SimClockGcs, seconds: float, send) -> None:
    """Call ``send(t)`` at every barrier for ``seconds`` of sim time (t from 0)."""
    start = gcs.sim_s

    def tick():
        t = gcs.sim_s - start
        if t >= seconds:
            return True
        send(t)
        return False
    gcs.wait(tick, seconds + 5.0, "setpoint stream")


def fly_accel_steps(gcs: SimClockGcs, plan: AccelStepPlan, rec: FlightRecord) -> None:
    """Take off, enter OFFBOARD, fly every segment from a settled hover, land."""
    gcs.wait_heartbeat()
    gcs.arm(plan.arm_timeout_s)
    rec.mark("armed", gcs)
    gcs.take_off(plan.altitude, 90.0)
    lp = gcs.latest["LOCAL_POSITION_NED"]
    home = (lp.x, lp.y, lp.z)
    hold = lambda t: gcs.setpoint(MASK_POSITION, pos=home)   # noqa: E731
    stream(gcs, 1.0, hold)
    main, sub = modes.OFFBOARD
    result = gcs.command_ok(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub)
    if result != mavlink.MAV_RESULT_ACCEPTED:
        raise RuntimeError(f"OFFBOARD refused (MAV_RESULT {result})")
    rec.mark("offboard", gcs)
    k = AXES.index
    for i, seg in enumerate(plan.segments):
        stream(gcs, plan.settle_s, hold)
        rec.mark(f"seg{i}", gcs)

        def accel(t, seg=seg):
            acc = [0.0, 0.0, 0.0]
            acc[k(seg.axis)] = seg.command(t)
            gcs.setpoint(MASK_ACCEL, acc=acc)
        stream(gcs, seg.duration, accel)
    stream(gcs, plan.settle_s, hold)
    rec.mark("experiment_end", gcs)
    gcs.command_ok(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan)
    gcs.wait(lambda: not gcs.armed, 120.0, "landed and disarmed")
    rec.mark("disarmed", gcs)


# -- analysis ----------------------------------------------------------------------

def edge_metrics(t: np.ndarray, y: np.ndarray, start: float, end: float, before: float, target: float) -> dict:
    """Rise time, overshoot and steady-state error of one held level (times relative to t)."""
    inside = (t >= start) & (t < end)
    tt, yy = t[inside] - start, y[inside]
    size = target - before
    frac = (yy - before) / size
    rise = _crossing(tt, frac, 0.9) - _crossing(tt, frac, 0.1)
    ss = (t >= end - SS_WINDOW_S) & (t < end)
    return {"rise_s": rise, "overshoot_pct": max(0.0, float(frac.max() - 1.0) * 100.0),
            "ss_error": float(abs(np.mean(target - y[ss])))}


def _crossing(t, frac, level) -> float:
    above = np.nonzero(frac >= level)[0]
    return float(t[above[0]]) if len(above) else math.nan


def analyse(truth: dict, plan: AccelStepPlan, phases: dict) -> dict:
    """Per axis: each segment's edge metrics and the RMS tracking error, on truth."""
    t, acc = true_accel_lld(truth)
    out = {}
    for i, seg in enumerate(plan.segments):
        t0 = phases.get(f"seg{i}")
        if t0 is None:
            continue
        col = acc[:, AXES.index(seg.axis)]
        rel = t - t0
        inside = (rel >= 0) & (rel < seg.duration)
        err = np.array([seg.command(x) for x in rel[inside]]) - col[inside]
        axis = out.setdefault(seg.axis, {"segments": [], "_err": []})
        axis["_err"].append(err)
        axis["segments"].append({
            "shape": seg.shape, "amp": seg.amp,
            "edges": [edge_metrics(rel, col, *e) for e in seg.edges()],
            "rms": float(np.sqrt(np.mean(err ** 2)))})
    for axis in out.values():
        err = np.concatenate(axis.pop("_err"))
        axis["rms"] = float(np.sqrt(np.mean(err ** 2)))
        edges = [e for s in axis["segments"] for e in s["edges"]]
        steps = [e for s in axis["segments"] if s["shape"] == "step" for e in s["edges"]]
        axis["ss_error_max"] = max(e["ss_error"] for e in edges)
        axis["ss_error_mean"] = float(np.mean([e["ss_error"] for e in edges]))
        axis["rise_s_mean"] = float(np.nanmean([e["rise_s"] for e in steps]))
        axis["overshoot_pct_max"] = max(e["overshoot_pct"] for e in steps)
    return out


def hover_windows(plan: AccelStepPlan, phases: dict, settled_after_s: float = 3.0) -> list:
    """(start, end) of the settled part of each position hold before a segment."""
    return [(phases[f"seg{i}"] - plan.settle_s + settled_after_s, phases[f"seg{i}"])
            for i in range(len(plan.segments)) if f"seg{i}" in phases]


def observer_stats(fcc_log: dict, truth: dict, windows) -> dict:
    """Seed 004 Figs. 3-4: measured vs Luenberger-estimated acceleration
    against truth over ``windows`` (hover, where the error is noise rather
    than lag), per axis: mean error (bias), standard deviation, and the
    noise reduction std(measured - truth) / std(estimate - truth)."""
    t = fcc_log["AccelEstimate.t_us"] * 1e-6
    inside = in_windows(t, windows)
    tt, acc = true_accel_lld(truth)
    out = {}
    for j, axis in enumerate(AXES):
        true = np.interp(t[inside], tt, acc[:, j])
        e_meas = fcc_log[f"AccelEstimate.meas_{axis}"][inside] - true
        e_est = fcc_log[f"AccelEstimate.{axis}"][inside] - true
        out[axis] = {"meas_bias": float(e_meas.mean()), "meas_std": float(e_meas.std()),
                     "est_bias": float(e_est.mean()), "est_std": float(e_est.std()),
                     "noise_reduction": float(e_meas.std() / e_est.std()) if e_est.std() > 0 else math.inf}
    return out


def run_experiment(plan: AccelStepPlan, cfg: SitlConfig) -> dict:
    """Fly the plan once per controller (runs in cfg.run_dir/<controller>);
    the metrics, the observer figures (FL run) and the PNGs."""
    out = {"experiment": "accel_steps", "controllers": {}, "pngs": []}
    runs = {}
    for name in plan.controllers:
        c = replace(cfg, run_dir=os.path.join(cfg.run_dir, name), gcs_sync_hz=SYNC_HZ,
                    fcc_args=[*cfg.fcc_args, "--param", f"ACC_CTRL={CONTROLLERS[name]}",
                              "--param", f"LOG_RATE_HZ={LOG_HZ}"])
        summary = run_flight(c, plan, script=fly_accel_steps)
        result = {k: summary.get(k) for k in ("ok", "error", "sim_time_s", "wall_time_s", "max_tilt_deg", "phases")}
        truth_path = os.path.join(c.run_dir, "truth.npz")
        if os.path.exists(truth_path):
            truth = dict(np.load(truth_path))
            result["axes"] = analyse(truth, plan, summary["phases"])
            runs[name] = (truth, summary["phases"], c.run_dir)
        out["controllers"][name] = result
    out["ok"] = all(r["ok"] for r in out["controllers"].values())
    out["figures"] = headline(out["controllers"])
    _observer(out, plan, runs, cfg.run_dir)
    if runs:
        png = os.path.join(cfg.run_dir, "fig8_accel_steps.png")
        accel_steps_figure(png, plan, {n: r[:2] for n, r in runs.items()})
        out["pngs"].append(png)
    return out


def headline(controllers: dict) -> dict:
    """The figures a scenario's [expect] judges: FL's largest steady-state
    error over every held level, and FF-PID's mean over FL's."""
    def ss(name, key):
        axes = controllers.get(name, {}).get("axes") or {}
        values = [a[key] for a in axes.values()]
        return (max(values) if key == "ss_error_max" else float(np.mean(values))) if values else math.nan
    fl_mean, ff_mean = ss("FL", "ss_error_mean"), ss("FF-PID", "ss_error_mean")
    return {"fl_ss_error_max": ss("FL", "ss_error_max"), "fl_ss_error_mean": fl_mean,
            "ffpid_ss_error_max": ss("FF-PID", "ss_error_max"), "ffpid_ss_error_mean": ff_mean,
            "ss_ratio": ff_mean / fl_mean if fl_mean > 0 else math.nan}


def _observer(out: dict, plan: AccelStepPlan, runs: dict, run_dir: str) -> None:
    """Observer statistics and Figs. 3-4 from the FL run (the first run if no FL)."""
    name = "FL" if "FL" in runs else next(iter(runs), None)
    if name is None:
        return
    truth, phases, run_dir_of = runs[name]
    try:
        log = flight_log.fcc_log(run_dir_of)
    except flight_log.LogError:
        return
    windows = hover_windows(plan, phases)
    out["observer"] = {"controller": name, **observer_stats(log, truth, windows)}
    png = os.path.join(run_dir, "fig3_4_observer.png")
    t = log["AccelEstimate.t_us"] * 1e-6
    first = phases.get("seg0", t[0])
    observer_figure(png, log, truth, (first - 2.0, first + plan.segments[0].duration + 2.0), in_windows(t, windows))
    out["pngs"].append(png)
