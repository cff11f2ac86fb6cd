"""``gcs tune``: the seed-004 tuning procedure (section 3.3, steps 1-5) on one FCC flight log.

The identification flight (fcc/control/sysid.py: DO_SYSID excitations at the
mixer input while the loops keep flying, LOG_RATE_HZ 250) leaves in
``fcc_log.npz`` everything the procedure needs; this module takes it from
there with the building blocks of this package:

1. Rate models (Step 1, Appendix A): for each of roll, pitch, yaw, the span
   where ``SysIdStatus.active`` ran on that axis (runs on one axis less than
   ``merge_gap_s`` apart joined, the longest span kept), padded
   (``pad_before_s``, ``pad_after_s``: the loops settling, never into another
   axis's excitation, never off the ground). Input ``ActuatorControls.<axis>``
   (the total mixer input: controller output plus excitation), output
   ``VehicleAttitude.p/q/r`` interpolated onto the input's time stamps (the
   logger writes both in the same tick; a non-uniform span is resampled by
   sysid). ``sysid.fit_pitch_roll`` / ``fit_yaw`` with a fitted trim offset
   and delay. An axis without an excitation is skipped (a note); roll takes
   the pitch gains only when asked (``roll_from_pitch``, the seed's symmetry).

   The data are closed loop (the attitude PID acts on the measured angle).
   The output-error fit stays unbiased for white measurement noise because
   the model is strictly proper (the error at k depends on inputs up to k-1,
   which the noise at k cannot have reached); coloured noise or turbulence
   biases it, which is why the excitation should dominate the controller's
   share of the input.

   Throttle (a thrust excitation, axis 4): ``ActuatorControls.thrust`` ->
   ``VehicleLocalPosition.az`` (the measured NED acceleration, down), first
   order with a delay, ``a_down/u_thr = -C_thr/(tau s + 1)``: the plant of
   the FL vertical loop (the FL inverts C_thr, the motors' lag tau remains).
   Our addition: Table 7 has no throttle row. Linearised Eq. 4 about hover
   with a motor lag is -C_thr s/((tau s + 1)(s + C_down)) -- the vertical
   drag's zero and pole at s ~ 0 and C_down (0.16 1/s on the X8), far below
   the chirp's 0.3 Hz, cancel there, so the first order is what the data
   can show. Its gain is the small-signal C_thr, its pole 1/tau; the FL
   vertical loop's margins (``loops.fl_v``) are computed with it.

2. Drag (Step 4, Appendix B): ``dragfit.fit_drag`` on the samples in the air
   (``VehicleStatus.landed_state`` 2, ``airborne_margin_s`` clear of take-off
   and landing) outside the roll/pitch/yaw identification windows, with
   ``VehicleLocalPosition`` a/v, ``VehicleAttitude`` Euler angles and
   ``ActuatorControls.thrust`` as u_thr. C_thr from the hover samples
   (``c_thr='hover'``, the paper), falling back to the joint Eq. 4 fit when
   the log has no hover. Thrust excitations (axis 4) are kept in the drag
   data (``drag_thrust_excitation``): climbing and sinking is what the C_down
   line needs. With a thrust model from step 1, u_thr first passes through
   its motor lag and delay at unit gain (``drag_motor_lag``; our addition:
   Eq. 4 takes the thrust as proportional to u_thr at every instant, and the
   lag's error is correlated with v_down, so it biased C_down: on the SITL
   X8, -5.5 % without, -1.8 % with, the residual RMSE 0.106 -> 0.046 m/s^2).

3. Design (Steps 2-3, 5): ``design.design_attitude_pid`` (robust over the
   +/-10 % models by default, seed 002) and ``design_yaw_ffpi``, with K_w =
   the ``MIX_RATE_P/Q/R`` flown and F_f, w_c as flown; the identified delay
   is in the model (Pade), plus ``extra_delay_s`` (default half a 250 Hz
   sample: the zero-order hold of the FCC's output). Observer, FL and
   position gains keep the bandwidths flown unless given: the observer's
   w_obs = OBS_L + C (Eq. 30) with the flown C, re-derived with the
   identified C; FL PI by Eq. 22 from the flown K_P (and K_I/K_P, F_f);
   position PD from the flown (w_n, zeta). The values flown come from the
   log's ``param.<NAME>`` (the FCC writes them at the end of the flight);
   a log without them falls back to the FCC's defaults (a note), and then
   FL/position gains are written only when given.

4. Output (``write_outputs``): the parameter file (paramfile, QGC format
   unless .json/.toml), PNGs (rate fits, drag fit, designed loops, the log's
   time line with the spans used) and ``summary.json``; with a simulator
   vehicle (``truth_table``) the identified-vs-true table.

``tune_from_log(log, options) -> TuneResult`` is steps 1-3 on a dict of log
arrays (``load_log`` reads a run folder or an ``.npz``); a problem the user
can fix raises :class:`TuneError` (the CLI prints it as one line).
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, fields

import numpy as np

from vocab.sysid import AXES, SIGNALS
from gcs_tools import flight_log
from gcs_tools.errors import GcsError
from gcs_tools.tune import design, dragfit, paramfile, sysid

__all__ = ["TuneError", "TuneOptions", "Segment", "TuneResult", "load_log", "flown_params", "find_segments",
           "rate_data", "drag_data", "tune_from_log", "markdown_table", "write_outputs",
           "finish_outputs", "plot_timeline", "options_from", "REQUIRED_TOPICS"]

RATE_FIELD = {"roll": "p", "pitch": "q", "yaw": "r"}
OUTPUT = {"roll": ("VehicleAttitude", "p"), "pitch": ("VehicleAttitude", "q"), "yaw": ("VehicleAttitude", "r"),
          "thrust": ("VehicleLocalPosition", "az")}         # what step 1 fits each mixer input to
KW_PARAM = {"roll": "MIX_RATE_P", "pitch": "MIX_RATE_Q", "yaw": "MIX_RATE_R"}
ATT_PREFIX = {"roll": "ATT_R", "pitch": "ATT_P"}
IN_AIR = 2                            # MAV_LANDED_STATE_IN_AIR
MIN_RATE_HZ = 100.0                   # below: the log cannot resolve the rate dynamics (an error)
MIN_SEGMENT_S = 5.0
REQUIRED_TOPICS = {
    "rates": ("ActuatorControls.t_us", "ActuatorControls.roll", "ActuatorControls.pitch", "ActuatorControls.yaw",
              "VehicleAttitude.t_us", "VehicleAttitude.p", "VehicleAttitude.q", "VehicleAttitude.r"),
    "drag": ("VehicleLocalPosition.t_us", "VehicleLocalPosition.vx", "VehicleLocalPosition.vy",
             "VehicleLocalPosition.vz", "VehicleLocalPosition.ax", "VehicleLocalPosition.ay",
             "VehicleLocalPosition.az", "VehicleAttitude.t_us", "VehicleAttitude.roll", "VehicleAttitude.pitch",
             "VehicleAttitude.yaw", "ActuatorControls.t_us", "ActuatorControls.thrust", "VehicleStatus.t_us",
             "VehicleStatus.landed_state"),
}


YAW_ORDER2_GAIN = 2.0         # a second-order yaw model must halve the MSE to replace Table 7's first order


class TuneError(GcsError):
    """The log cannot give what was asked (missing topics, no excitation, a fit that failed)."""


@dataclass
class TuneOptions:
    """What ``tune_from_log`` does; None = keep the value flown (``param.*`` in the log)."""

    roll_from_pitch: bool = False     # no roll excitation: roll takes the pitch gains (seed's symmetry)
    yaw_order: int | None = None      # 1: Table 7's b0/(s + a0); 2: b0/(s^2 + a1 s + a0); None: the better
    rates: bool = True                # False: drag (and observer) only, no excitation needed
    drag: bool = True
    # step 1
    pad_before_s: float = 0.5
    pad_after_s: float = 1.5
    merge_gap_s: float = 2.0
    fit_delay: bool = True
    max_delay_s: float = 0.05
    # step 4
    c_thr: object = "hover"           # 'hover', 'joint' or a number
    drag_intercept: bool = True
    drag_thrust_excitation: bool = True
    drag_motor_lag: bool = True       # u_thr through the identified motor lag (step 1's thrust model)
    airborne_margin_s: float = 1.0
    # steps 2-3
    robust: bool = True
    frac: float = 0.1
    perturb: str = "both"
    pm_min: float = 45.0
    gm_min_db: float = 6.0
    extra_delay_s: float = 0.5 * design.FCC_DT
    yaw_ki_min: float = 0.0           # the reference-step ISE drives the yaw K_I to this bound
    method: str = "complex_rf"
    seed: int = 0
    # step 5
    obs_bw_h: float | None = None     # rad/s
    obs_bw_v: float | None = None
    fl_bw_h: float | None = None      # rad/s (FL_H_KP)
    fl_bw_v: float | None = None
    pos_wn_h: float | None = None     # rad/s
    pos_zeta_h: float | None = None
    pos_wn_v: float | None = None
    pos_zeta_v: float | None = None


@dataclass
class Segment:
    """One identification span of an axis, in log seconds."""

    axis: str
    start: float                      # first active sample
    end: float                        # last active sample
    window: tuple                     # (t0, t1) fitted: padded and clipped
    signals: tuple                    # signal names seen
    amplitude: float                  # max |SysIdStatus.value|
    runs: int                         # excitation runs joined

    @property
    def duration(self) -> float:
        return self.end - self.start


@dataclass
class TuneResult:
    """Steps 1-3 of one log: models, gains, FCC parameters and what was noted on the way."""

    options: TuneOptions
    flown: dict                       # parameter values flown (from the log, else defaults)
    flown_from_log: bool
    log_rate_hz: float
    duration_s: float
    segments: dict = field(default_factory=dict)        # axis -> Segment used
    rates: dict = field(default_factory=dict)           # axis -> sysid.TFFit
    thrust: object = None                                # sysid.TFFit: u_thr -> a_down (first order)
    drag: object = None                                  # dragfit.DragFit
    drag_samples: int = 0
    designs: dict = field(default_factory=dict)         # 'roll'/'pitch'/'yaw' -> design.PIDDesign
    copied: dict = field(default_factory=dict)          # axis -> axis its gains are copied from
    loops: dict = field(default_factory=dict)           # fl_h, fl_v, pos_h, pos_v: gains and margins
    params: dict = field(default_factory=dict)          # FCC name -> value (checked)
    notes: list = field(default_factory=list)
    truth: list | None = None                           # identified-vs-true rows (sitl tune --truth)
    truth_vehicle: str | None = None
    timeline: dict = field(default_factory=dict)        # for plot_timeline

    def changes(self) -> dict:
        """{name: (flown, new)} of the parameters produced."""
        return {n: (self.flown.get(n), v) for n, v in self.params.items()}

    def summary(self) -> dict:
        """Everything, JSON-ready (inf/nan as null)."""
        rates = {}
        for axis, fit in self.rates.items():
            wn, zeta = fit.wn_zeta
            rates[axis] = dict(self._fit_entry(axis, fit), wn=wn, zeta=zeta, kw=self.flown[KW_PARAM[axis]])
        thrust = None if self.thrust is None else dict(self._fit_entry("thrust", self.thrust),
                                                       c_thr=-self.thrust.dc_gain, tau_s=self.thrust.time_constant)
        drag = None
        if self.drag is not None:
            d = self.drag
            drag = dict(C_thr=d.c_thr, c_thr_method=d.c_thr_method, u_hover=d.u_hover, hover_samples=d.n_hover,
                        samples=self.drag_samples,
                        **{f"C_{f.axis}": dict(value=f.c, std=f.c_std, intercept=f.intercept, rmse=f.rmse, r2=f.r2)
                           for f in (d.lon, d.lat, d.down)})
        designs = {}
        for axis, dsg in self.designs.items():
            entry = dict(kind=dsg.kind, kp=dsg.kp, ki=dsg.ki, kd=dsg.kd, ff=dsg.ff, wc=dsg.wc, kff=dsg.kff,
                         robust=dsg.robust, method=dsg.method, cost=dsg.cost, ise=dsg.ise,
                         models={k: v for k, v in dsg.reports.items() if not k.startswith("_")})
            designs[axis] = entry
        out = dict(log_rate_hz=self.log_rate_hz, duration_s=self.duration_s, params_from_log=self.flown_from_log,
                   rates=rates, thrust=thrust, copied=self.copied, drag=drag, designs=designs, loops=self.loops,
                   params=self.params, changes={n: dict(flown=a, new=b) for n, (a, b) in self.changes().items()},
                   notes=self.notes)
        if self.truth is not None:
            out["truth"] = dict(vehicle=self.truth_vehicle, rows=self.truth)
        return _jsonable(out)

    def _fit_entry(self, axis: str, fit) -> dict:
        seg = self.segments[axis]
        topic, name = OUTPUT[axis]
        return dict(tf=fit.text(), num=list(fit.num), den=list(fit.den), delay_s=fit.delay, offset=fit.offset,
                    mse=fit.mse, rmse=fit.rmse, fit_percent=fit.fit_percent, dc_gain=fit.dc_gain,
                    input=f"ActuatorControls.{axis}", output=f"{topic}.{name}", samples=len(fit.t),
                    segment=dict(start_s=seg.start, end_s=seg.end, window_s=list(seg.window),
                                 signals=list(seg.signals), amplitude=seg.amplitude, runs=seg.runs))

    def text(self) -> str:
        """The human summary ``gcs tune`` prints."""
        lines = [f"log: {self.duration_s:.1f} s at {self.log_rate_hz:.0f} Hz, parameters flown "
                 f"{'from the log' if self.flown_from_log else 'unknown (FCC defaults assumed)'}"]
        for axis in ("roll", "pitch", "yaw"):
            if axis in self.rates:
                fit, seg = self.rates[axis], self.segments[axis]
                lines.append(f"{axis:<6} {fit.text()}  MSE {fit.mse:.4g} (rad/s)^2, fit {fit.fit_percent:.1f} %  "
                             f"[{seg.start:.1f}-{seg.end:.1f} s, {'+'.join(seg.signals)}, amplitude "
                             f"{seg.amplitude:.3g}]")
            elif axis in self.copied:
                lines.append(f"{axis:<6} gains copied from {self.copied[axis]}")
        if self.thrust is not None:
            fit = self.thrust
            lines.append(f"thrust {fit.text()}  a_down per u_thr: C_thr {-fit.dc_gain:.4g}, motor lag "
                         f"{fit.time_constant * 1e3:.1f} ms, MSE {fit.mse:.4g} (m/s^2)^2, fit {fit.fit_percent:.1f} %")
        if self.drag is not None:
            d = self.drag
            lines.append(f"drag   C_thr {d.c_thr:.4g} ({d.c_thr_method})  "
                         + "  ".join(f"C_{f.axis} {f.c:.4g} (RMSE {f.rmse:.3g})" for f in (d.lon, d.lat, d.down))
                         + f"  [{self.drag_samples} samples]")
        for axis, dsg in self.designs.items():
            rep = dsg.reports["nominal"]
            pm = min(v["pm_deg"] for v in rep.values() if isinstance(v, dict) and "pm_deg" in v)
            gm = min(v["gm_db"] for v in rep.values() if isinstance(v, dict) and "gm_db" in v)
            gains = (f"K_P {dsg.kp:.4g}, K_I {dsg.ki:.4g}, K_D {dsg.kd:.4g}" if dsg.kind == "pid"
                     else f"K_FF {dsg.kff:.4g}, K_P {dsg.kp:.4g}, K_I {dsg.ki:.4g}")
            lines.append(f"gains  {axis:<5} {gains}  (nominal PM {pm:.0f} deg, GM {gm:.1f} dB, overshoot "
                         f"{rep['step']['Overshoot']:.0f} %)")
        if self.params:
            width = max(len(n) for n in self.params)
            lines.append("parameters:")
            for n, (old, new) in sorted(self.changes().items()):
                was = "" if old is None else f"   (flown {old:.6g})"
                lines.append(f"  {n:<{width}}  {new:.6g}{was}")
        if self.truth is not None:
            lines.append(f"identified vs true ({self.truth_vehicle}):")
            lines.append(markdown_table(self.truth))
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if x is None or isinstance(x, str):
        return x
    return str(x)


# -- reading the log --

def load_log(path) -> dict:
    """The arrays of an FCC flight log: a run folder, its ULog or an ``fcc_log.npz``
    (gcs_tools/flight_log.py)."""
    try:
        return flight_log.fcc_log(path)
    except flight_log.LogError as exc:
        raise TuneError(str(exc)) from None


def _require(log, what: str) -> None:
    missing = [k for k in REQUIRED_TOPICS[what] if k not in log]
    if missing:
        topics = sorted({k.split(".")[0] for k in missing})
        raise TuneError(f"the log lacks {', '.join(missing[:6])}{' ...' if len(missing) > 6 else ''} "
                        f"(topics {', '.join(topics)}): not an FCC flight log, or logged without them")


def _topic_time(log, topic: str):
    """(t s, index of the rows kept): time stamps deduplicated (the logger repeats the latest
    message when none came in a tick), increasing."""
    t_us = np.asarray(log[f"{topic}.t_us"], float)
    ok = np.isfinite(t_us)
    idx = np.flatnonzero(ok)
    if not len(idx):
        return np.zeros(0), idx
    _, first = np.unique(t_us[idx], return_index=True)
    idx = idx[np.sort(first)]
    idx = idx[np.argsort(t_us[idx], kind="stable")]
    return t_us[idx] * 1e-6, idx


def _field(log, topic, name, idx):
    return np.asarray(log[f"{topic}.{name}"], float)[idx]


def _hold(t_src, x, t, tol: float = 0.0):
    """x at times t: the latest sample at or before each (``tol`` s of jitter allowed)."""
    i = np.searchsorted(t_src, np.asarray(t) + tol, side="right") - 1
    out = np.asarray(x, float)[np.clip(i, 0, len(t_src) - 1)]
    return np.where(i >= 0, out, np.nan)


def flown_params(log) -> tuple[dict, bool]:
    """({name: value} of every FCC parameter, True) from the log's ``param.<NAME>`` arrays, or
    the FCC's table defaults (False) for a log written without them. Names the log has
    that the FCC no longer knows are kept as well."""
    table = paramfile.fcc_param_table()
    values = {n: float(p.default) for n, p in table.items()}
    logged = {k[len("param."):]: float(np.asarray(v)) for k, v in log.items() if k.startswith("param.")}
    values.update(logged)
    return values, bool(logged)


def _airborne(log, t, margin_s: float):
    """In the air (landed_state 2) and ``margin_s`` away from any other state."""
    ts, idx = _topic_time(log, "VehicleStatus")
    if not len(ts):
        return np.zeros(len(t), bool)
    state = _field(log, "VehicleStatus", "landed_state", idx)
    air = _hold(ts, state, t) == IN_AIR
    if margin_s > 0 and air.any():
        # erode: distance (in time) to the nearest sample not in the air
        bad_t = t[~air]
        if len(bad_t):
            j = np.searchsorted(bad_t, t)
            before = np.abs(t - bad_t[np.clip(j - 1, 0, len(bad_t) - 1)])
            after = np.abs(bad_t[np.clip(j, 0, len(bad_t) - 1)] - t)
            air &= np.minimum(before, after) > margin_s
    return air


def find_segments(log, options: TuneOptions | None = None) -> tuple[dict, list]:
    """({axis: [Segment, ...] longest first}, notes) from SysIdStatus: the active samples of
    each axis, runs less than ``merge_gap_s`` apart joined, windows padded and clipped."""
    o = options or TuneOptions()
    if "SysIdStatus.t_us" not in log or "SysIdStatus.active" not in log:
        return {}, ["the log has no SysIdStatus topic: no identification excitation was flown"]
    ts, idx = _topic_time(log, "SysIdStatus")
    active = _field(log, "SysIdStatus", "active", idx) > 0.5
    axis_no = np.round(_field(log, "SysIdStatus", "axis", idx))
    signal_no = np.round(_field(log, "SysIdStatus", "signal", idx))
    value = _field(log, "SysIdStatus", "value", idx) if "SysIdStatus.value" in log else np.full(len(ts), np.nan)
    raw = []                                            # (axis, start, end, signals, amplitude, runs)
    for no, name in AXES.items():
        sel = np.flatnonzero(active & (axis_no == no))
        if not len(sel):
            continue
        breaks = np.flatnonzero(np.diff(ts[sel]) > o.merge_gap_s)
        for part in np.split(sel, breaks + 1):
            # runs inside one span: a restart shows as an inactive row between actives
            runs = 1 + int(np.sum(~active[part[0]:part[-1] + 1]))
            sigs = tuple(SIGNALS.get(int(s), f"signal {int(s)}") for s in dict.fromkeys(signal_no[part]))
            amp = float(np.nanmax(np.abs(value[part]))) if np.isfinite(value[part]).any() else math.nan
            raw.append((name, float(ts[part[0]]), float(ts[part[-1]]), sigs, amp, runs))
    raw.sort(key=lambda r: r[1])
    # windows: padded, not into another axis's excitation, within the same stretch in the air
    t_att, _ = _topic_time(log, "ActuatorControls") if "ActuatorControls.t_us" in log else (np.zeros(0), None)
    air = _airborne(log, t_att, 0.0) if len(t_att) and "VehicleStatus.t_us" in log else None
    segs, notes = {}, []
    for name, start, end, sigs, amp, runs in raw:
        lo, hi = start - o.pad_before_s, end + o.pad_after_s
        for other in raw:               # half way to another axis's excitation at most
            if other[0] != name and other[2] < start:
                lo = max(lo, 0.5 * (other[2] + start))
            if other[0] != name and other[1] > end:
                hi = min(hi, 0.5 * (other[1] + end))
        if air is not None and len(t_att):
            ground = t_att[~air]
            before, after = ground[ground < start], ground[ground > end]
            if len(before):
                lo = max(lo, before[-1] + 1e-6)
            if len(after):
                hi = min(hi, after[0] - 1e-6)
        segs.setdefault(name, []).append(Segment(name, start, end, (lo, hi), sigs, amp, runs))
    for name, lst in segs.items():
        lst.sort(key=lambda s: -s.duration)
        if len(lst) > 1:
            notes.append(f"{name}: {len(lst)} separate excitation spans; the longest "
                         f"({lst[0].start:.1f}-{lst[0].end:.1f} s) is fitted")
    return segs, notes


def rate_data(log, axis: str, window) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, u, y) of one axis in ``window`` (s): u = ActuatorControls.<axis> at its time
    stamps, y = its ``OUTPUT`` (a VehicleAttitude body rate, or for thrust the
    vertical acceleration) interpolated there."""
    topic, name = OUTPUT[axis]
    tu, iu = _topic_time(log, "ActuatorControls")
    ty, iy = _topic_time(log, topic)
    sel = (tu >= window[0]) & (tu <= window[1])
    t = tu[sel]
    u = _field(log, "ActuatorControls", axis, iu)[sel]
    y = np.interp(t, ty, _field(log, topic, name, iy), left=np.nan, right=np.nan)
    ok = np.isfinite(u) & np.isfinite(y)
    return t[ok], u[ok], y[ok]


def drag_data(log, exclude=(), margin_s: float = 1.0) -> dict:
    """The Appendix B arrays on the VehicleLocalPosition time stamps: t, accel and
    velocity (N x 3, NED), roll, pitch, yaw, u_thr, and ``mask`` = in the air (with
    ``margin_s``), finite, outside the ``exclude`` windows [(t0, t1), ...]."""
    _require(log, "drag")
    t, ip = _topic_time(log, "VehicleLocalPosition")
    acc = np.column_stack([_field(log, "VehicleLocalPosition", f"a{c}", ip) for c in "xyz"])
    vel = np.column_stack([_field(log, "VehicleLocalPosition", f"v{c}", ip) for c in "xyz"])
    ta, ia = _topic_time(log, "VehicleAttitude")
    roll = np.interp(t, ta, _field(log, "VehicleAttitude", "roll", ia), left=np.nan, right=np.nan)
    pitch = np.interp(t, ta, _field(log, "VehicleAttitude", "pitch", ia), left=np.nan, right=np.nan)
    yaw = np.interp(t, ta, np.unwrap(_field(log, "VehicleAttitude", "yaw", ia)), left=np.nan, right=np.nan)
    tc, ic = _topic_time(log, "ActuatorControls")
    u_thr = _hold(tc, _field(log, "ActuatorControls", "thrust", ic), t, tol=1e-4) if len(tc) else \
        np.full(len(t), np.nan)
    mask = _airborne(log, t, margin_s)
    for lo, hi in exclude:
        mask &= ~((t >= lo) & (t <= hi))
    finite = np.all(np.isfinite(acc), axis=1) & np.all(np.isfinite(vel), axis=1) & np.isfinite(roll) \
        & np.isfinite(pitch) & np.isfinite(yaw) & np.isfinite(u_thr)
    mask &= finite
    # the fit needs finite values everywhere (the hover window filter runs over all samples)
    fill = lambda x: np.where(np.isfinite(x), x, 0.0)   # noqa: E731
    return dict(t=t, accel=fill(acc), vel=fill(vel), roll=fill(roll), pitch=fill(pitch), yaw=fill(yaw),
                u_thr=fill(u_thr), mask=mask)


def _log_rate(log) -> float:
    t, _ = _topic_time(log, "ActuatorControls")
    if len(t) < 3:
        return math.nan
    return 1.0 / float(np.median(np.diff(t)))


# -- the procedure --

def tune_from_log(log: dict, options: TuneOptions | None = None) -> TuneResult:
    """Steps 1-3 (and 5) of the seed-004 procedure on the arrays of an FCC flight log."""
    o = options or TuneOptions()
    if o.rates:
        _require(log, "rates")
    if o.drag:
        _require(log, "drag")
    if not o.rates and not o.drag:
        raise TuneError("nothing to do: neither rates nor drag asked for")
    ki = paramfile.fcc_param_table()["YAW_R_KI"]
    if not ki.min <= o.yaw_ki_min <= ki.max:
        raise TuneError(f"yaw K_I minimum {o.yaw_ki_min:g} outside YAW_R_KI's range [{ki.min:g}, {ki.max:g}]")
    flown, from_log = flown_params(log)
    t_all, _ = _topic_time(log, "ActuatorControls") if "ActuatorControls.t_us" in log else (np.zeros(0), None)
    if len(t_all) < 10:
        raise TuneError("the log has no ActuatorControls samples (the vehicle never flew)")
    res = TuneResult(options=o, flown=flown, flown_from_log=from_log, log_rate_hz=_log_rate(log),
                     duration_s=float(t_all[-1] - t_all[0]))
    if not from_log:
        res.notes.append("the log has no param.* values: the FCC defaults are assumed for the gains flown "
                         "(MIX_RATE_*, OBS_L_*, ...); FL and position gains are written only when given")
    segs, notes = find_segments(log, o)
    res.notes += notes
    res.timeline["segments"] = [s for lst in segs.values() for s in lst]

    if o.rates:
        _identify(log, segs, o, res)
    if o.drag:
        exclude = [s.window for lst in segs.values() for s in lst
                   if s.axis != "thrust" or not o.drag_thrust_excitation]
        _fit_drag(log, exclude, o, res)
    if not res.rates and res.drag is None:
        raise TuneError("nothing could be identified from the log: " + "; ".join(res.notes))
    _design(res, o)
    return res


def _identify(log, segs, o: TuneOptions, res: TuneResult) -> None:
    rate_axes = [a for a in ("roll", "pitch", "yaw") if a in segs]
    if not rate_axes:
        raise TuneError("no identification excitation found in the log (SysIdStatus never active on roll, "
                        "pitch or yaw): fly DO_SYSID manoeuvres with LOG_RATE_HZ 250, or tune the drag only")
    if not res.log_rate_hz >= MIN_RATE_HZ:
        raise TuneError(f"the log is sampled at {res.log_rate_hz:.0f} Hz: too slow for the rate models "
                        "(fly the identification with LOG_RATE_HZ 250, or tune the drag only)")
    for axis in ("roll", "pitch", "yaw"):
        if axis not in segs:
            res.notes.append(f"{axis}: no excitation in the log, not identified"
                             + (" (gains copied from pitch)" if axis == "roll" and o.roll_from_pitch else ""))
            continue
        fit = _fit_axis(log, axis, segs[axis][0], o, res)
        if fit is not None:
            res.rates[axis] = fit
    if "thrust" in segs:
        res.thrust = _fit_axis(log, "thrust", segs["thrust"][0], o, res)
    else:
        res.notes.append("thrust: no excitation in the log, the motor lag not identified")


def _fit_axis(log, axis: str, seg: Segment, o: TuneOptions, res: TuneResult):
    """The step 1 model of one mixer input on its span (None, with a note, when it cannot be fitted)."""
    t, u, y = rate_data(log, axis, seg.window)
    if len(t) < 50:
        res.notes.append(f"{axis}: only {len(t)} samples in {seg.window[0]:.1f}-{seg.window[1]:.1f} s, "
                         "not identified")
        return None
    if seg.duration < MIN_SEGMENT_S:
        res.notes.append(f"{axis}: the excitation ran only {seg.duration:.1f} s (>= {MIN_SEGMENT_S:g} s advised)")
    kw = dict(offset=True, delay=None if o.fit_delay else 0.0, max_delay=o.max_delay_s)
    try:
        if axis == "yaw":
            fit = _fit_yaw(t, u, y, o, res, kw)
        elif axis == "thrust":
            fit = sysid.fit_tf(t, u, y, 0, 1, **kw)
        else:
            fit = sysid.fit_pitch_roll(t, u, y, **kw)
    except ValueError as exc:
        res.notes.append(f"{axis}: identification failed: {exc}")
        return None
    if not fit.success:
        res.notes.append(f"{axis}: the output-error fit did not converge ({fit.message})")
    if fit.fit_percent < 50.0:
        res.notes.append(f"{axis}: poor fit ({fit.fit_percent:.0f} %): more excitation amplitude, or a "
                         "calmer flight")
    res.segments[axis] = seg
    return fit


def _fit_yaw(t, u, y, o: TuneOptions, res: TuneResult, kw: dict):
    """Table 7's first-order yaw model, or a second-order one (no zero) when asked, or
    -- by default -- when it explains the data YAW_ORDER2_GAIN times better (lower
    MSE): a motor lag comparable to the yaw rate loop's time constant (the X8's 0.05 s
    against ~0.18 s) makes rudder -> r second order, and a first-order fit then puts
    the lag into a delay and misses the DC gain (18 % seen)."""
    first = sysid.fit_yaw(t, u, y, **kw) if o.yaw_order in (None, 1) else None
    second = sysid.fit_tf(t, u, y, 0, 2, **kw) if o.yaw_order in (None, 2) else None
    if first is None or (second is not None and second.mse * YAW_ORDER2_GAIN < first.mse):
        if first is not None:
            res.notes.append(f"yaw: second-order model used (MSE {second.mse:.3g} against {first.mse:.3g} for "
                             "Table 7's first order: the motor lag shows)")
        return second
    return first


def _fit_drag(log, exclude, o: TuneOptions, res: TuneResult) -> None:
    d = drag_data(log, exclude, o.airborne_margin_s)
    if res.thrust is not None and o.drag_motor_lag and len(d["t"]) > 1:
        lag = res.thrust
        d["u_thr"] = sysid.simulate_tf(lag.den[-1:], lag.den, float(np.median(np.diff(d["t"]))), d["u_thr"],
                                       lag.delay)
    res.timeline["drag"] = (d["t"], d["mask"])
    n = int(d["mask"].sum())
    res.drag_samples = n
    if n < 100:
        res.notes.append(f"drag: only {n} samples in the air outside the identification windows, not fitted")
        return
    args = (d["t"], d["accel"], d["vel"], d["roll"], d["pitch"], d["yaw"], d["u_thr"])
    try:
        res.drag = dragfit.fit_drag(*args, c_thr=o.c_thr, intercept=o.drag_intercept, mask=d["mask"])
    except ValueError as exc:
        if o.c_thr == "hover" and "no hover" in str(exc):
            res.notes.append("drag: no hover in the log, C_thr from the joint Eq. 4 fit instead")
            try:
                res.drag = dragfit.fit_drag(*args, c_thr="joint", intercept=o.drag_intercept, mask=d["mask"])
            except ValueError as exc2:
                res.notes.append(f"drag: not fitted: {exc2}")
        else:
            res.notes.append(f"drag: not fitted: {exc}")


def _design(res: TuneResult, o: TuneOptions) -> None:
    f = res.flown
    common = dict(robust=o.robust, frac=o.frac, perturb=o.perturb, pm_min=o.pm_min, gm_min_db=o.gm_min_db,
                  method=o.method, seed=o.seed)
    for axis, fit in res.rates.items():
        kw = f[KW_PARAM[axis]]
        model, delay = _design_model(fit, o)
        try:
            if axis == "yaw":
                res.designs[axis] = design.design_yaw_ffpi(model, kw, ff=f["YAW_R_FF"], delay=delay,
                                                           ki_min=o.yaw_ki_min, **common)
            else:
                pre = ATT_PREFIX[axis]
                res.designs[axis] = design.design_attitude_pid(model, kw, ff=f[f"{pre}_FF"], wc=f[f"{pre}_WC"],
                                                               delay=delay, **common)
        except ValueError as exc:
            res.notes.append(f"{axis}: no gains designed: {exc}")
    if "roll" not in res.designs and "pitch" in res.designs and o.roll_from_pitch:
        res.copied["roll"] = "pitch"

    kwargs = {}
    if "pitch" in res.designs:
        kwargs["pitch"] = res.designs["pitch"]
    if "roll" in res.designs:
        kwargs["roll"] = res.designs["roll"]
    if "yaw" in res.designs:
        kwargs["yaw"] = res.designs["yaw"]
    if res.drag is not None:
        kwargs["drag"] = res.drag
        c = res.drag.params()
        # Eq. 30: keep the error bandwidth flown, w = L + C (C flown), re-derive L with the identified C
        w_h = o.obs_bw_h if o.obs_bw_h is not None else \
            f["OBS_L_H"] + 0.5 * (f["MDL_C_LON"] + f["MDL_C_LAT"])
        w_v = o.obs_bw_v if o.obs_bw_v is not None else f["OBS_L_V"] + f["MDL_C_DOWN"]
        kwargs["obs_bw_h"], kwargs["obs_bw_v"] = w_h, w_v
        res.loops["observer"] = dict(w_obs_h=w_h, w_obs_v=w_v, c_h=0.5 * (c["MDL_C_LON"] + c["MDL_C_LAT"]),
                                     c_v=c["MDL_C_DOWN"])
    known = res.flown_from_log
    for ax in ("H", "V"):
        bw = getattr(o, f"fl_bw_{ax.lower()}")
        if bw is not None or known:
            kp0 = f[f"FL_{ax}_KP"]
            ratio = f[f"FL_{ax}_KI"] / kp0 if kp0 > 0 else 0.0
            kwargs[f"fl_{ax.lower()}"] = design.fl_pi_gains(bw if bw is not None else kp0, ratio, f[f"FL_{ax}_FF"])
        wn, zeta = getattr(o, f"pos_wn_{ax.lower()}"), getattr(o, f"pos_zeta_{ax.lower()}")
        if wn is not None or zeta is not None or known:
            kwargs[f"pos_{ax.lower()}"] = (wn if wn is not None else f[f"POS_{ax}_WN"],
                                           zeta if zeta is not None else f[f"POS_{ax}_ZETA"])
    try:
        params = paramfile.fcc_params(**kwargs)
    except ValueError as exc:
        raise TuneError(f"the tuned parameters are out of the FCC's bounds: {exc}") from None
    if "roll" not in res.designs and not res.copied.get("roll"):
        params = {k: v for k, v in params.items() if not k.startswith("ATT_R_")}   # fcc_params copies pitch
    res.params = params
    _loop_reports(res, kwargs)


MIN_DELAY_S = 1e-4      # a fitted delay below this is none (a Pade of it would be needlessly stiff)


def _design_model(fit, o: TuneOptions):
    """((num, den), delay) the gains are designed on: the fitted delay plus ``extra_delay_s``."""
    delay = (fit.delay if fit.delay >= MIN_DELAY_S else 0.0) + o.extra_delay_s
    return (fit.num, fit.den), (delay if delay >= MIN_DELAY_S else 0.0)


def _loop_reports(res: TuneResult, kw: dict) -> None:
    """Margins of the outer loops: FL around the attitude closed loop (horizontal) or the
    identified motor lag (vertical, unit gain: the FL divides by C_thr), position around FL."""
    import control as ct
    inner = {"h": None, "v": None}
    att = res.designs.get("pitch") or res.designs.get("roll")
    if att is not None:
        axis = "pitch" if "pitch" in res.designs else "roll"
        num, den = design.with_delay(*_design_model(res.rates[axis], res.options))
        m = design._Loops(num, den, res.flown[KW_PARAM[axis]], "pid", att.ff, att.wc)
        inner["h"] = ct.tf(*m.loops(att.x)[1])
    if res.thrust is not None:
        (num, den), delay = _design_model(res.thrust, res.options)
        inner["v"] = ct.tf(*design.with_delay((den[-1:], den), delay))
    for ax in ("h", "v"):
        g = kw.get(f"fl_{ax}")
        fl_cl = None
        if g is not None:
            rep = design.fl_loop_report(*g, inner[ax])
            res.loops[f"fl_{ax}"] = dict(kp=g[0], ki=g[1], ff=g[2], **rep)
            fl_cl = design.fl_closed_loop(*g)
        p = kw.get(f"pos_{ax}")
        if p is not None:
            kp, kd = design.position_pd(*p)
            rep = design.position_loop_report(*p, fl_cl)
            res.loops[f"pos_{ax}"] = dict(wn=p[0], zeta=p[1], kp=kp, kd=kd, **rep)


# -- outputs --

def markdown_table(rows, digits: int = 4) -> str:
    """The comparison as a markdown table."""
    lines = ["| quantity | identified | true | error |", "| --- | --- | --- | --- |"]
    for r in rows:
        err = "" if not math.isfinite(r["error_pct"]) else f"{r['error_pct']:+.1f} %"
        lines.append(f"| {r['quantity']} | {r['identified']:.{digits}g} | {r['true']:.{digits}g} | {err} |")
    return "\n".join(lines)


def plot_timeline(res: TuneResult, log: dict, path):
    """The log's time line: mixer inputs and body rates with the identification windows
    shaded, and the samples the drag fit used."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    tu, iu = _topic_time(log, "ActuatorControls")
    t0 = tu[0]
    axes_names = ("roll", "pitch", "yaw", "thrust")
    fig, axes = plt.subplots(5, 1, figsize=(12, 10), sharex=True)
    colours = {"roll": "C0", "pitch": "C1", "yaw": "C2", "thrust": "C4"}
    for ax, name in zip(axes, axes_names):
        if f"ActuatorControls.{name}" in log:
            ax.plot(tu - t0, _field(log, "ActuatorControls", name, iu), lw=0.6, color="0.3",
                    label=f"ActuatorControls.{name}")
        topic, out = OUTPUT[name]
        if f"{topic}.{out}" in log and f"{topic}.t_us" in log:
            ty, iy = _topic_time(log, topic)
            a2 = ax.twinx()
            a2.plot(ty - t0, _field(log, topic, out, iy), lw=0.5, color=colours[name], alpha=0.7)
            a2.set_ylabel(f"{out} ({'m/s^2' if name == 'thrust' else 'rad/s'})", color=colours[name], fontsize=8)
        ax.set_ylabel(name, fontsize=9)
        ax.grid(alpha=0.3)
        for s in res.timeline.get("segments", ()):
            if s.axis == name:
                used = res.segments.get(name) is s
                tag = "" if used else " (not fitted)"
                if name == "thrust":
                    in_drag = getattr(res.options, "drag_thrust_excitation", False)   # the fixed-wing path: none
                    tag += " (in the drag fit)" if in_drag else " (not in the drag fit)"
                ax.axvspan(s.window[0] - t0, s.window[1] - t0, color=colours[name], alpha=0.25 if used else 0.08)
                ax.text(s.start - t0, ax.get_ylim()[1], f" {'+'.join(s.signals)}{tag}", fontsize=7, va="top")
    ax = axes[4]
    if "drag" in res.timeline:
        t, mask = res.timeline["drag"]
        ax.fill_between(t - t0, 0, mask.astype(float), step="post", color="C3", alpha=0.4,
                        label=f"drag fit samples ({int(mask.sum())})")
    ts, idx = _topic_time(log, "VehicleStatus") if "VehicleStatus.t_us" in log else (np.zeros(0), None)
    if len(ts):
        ax.step(ts - t0, (_field(log, "VehicleStatus", "landed_state", idx) == IN_AIR) * 0.9, where="post",
                color="k", lw=0.8, label="in the air")
    ax.set_ylim(-0.05, 1.1)
    ax.set_yticks([])
    ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel("time since the first ActuatorControls sample (s)")
    axes[0].set_title("identification windows (shaded: fitted) and the drag-fit samples", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def write_outputs(res: TuneResult, out, report_dir, log: dict | None = None, fmt: str | None = None) -> dict:
    """The parameter file ``out`` (format from the extension, paramfile), the PNGs and
    ``summary.json`` in ``report_dir``. Returns {what: path}."""
    from gcs_tools.tune import report
    files = {}
    os.makedirs(report_dir, exist_ok=True)
    if res.params:
        folder = os.path.dirname(os.path.abspath(str(out)))
        os.makedirs(folder, exist_ok=True)
        paramfile.write_param_file(out, res.params, fmt=fmt,
                                   comment="gcs tune: seed-004 procedure on a flight log (gcs_tools/tune)")
        files["params"] = str(out)
    for axis, fit in res.rates.items():
        seg = res.segments[axis]
        files[f"rate_{axis}"] = str(report.plot_tf_fit(
            fit, os.path.join(report_dir, f"rate_{axis}.png"),
            f"{axis} ({'+'.join(seg.signals)}, {seg.start:.1f}-{seg.end:.1f} s)",
            f"ActuatorControls.{axis}", f"{RATE_FIELD[axis]} (rad/s)"))
    if res.thrust is not None:
        seg = res.segments["thrust"]
        files["rate_thrust"] = str(report.plot_tf_fit(
            res.thrust, os.path.join(report_dir, "rate_thrust.png"),
            f"thrust ({'+'.join(seg.signals)}, {seg.start:.1f}-{seg.end:.1f} s)", "ActuatorControls.thrust",
            "a_down (m/s^2)", "(m/s^2)^2"))
    if res.drag is not None:
        files["drag"] = str(report.plot_drag_fit(res.drag, os.path.join(report_dir, "drag.png")))
    if res.designs:
        names = {"roll": "roll angle", "pitch": "pitch angle", "yaw": "yaw rate"}
        files["designs"] = str(report.plot_designs({names[a]: d for a, d in res.designs.items()},
                                                   os.path.join(report_dir, "designs.png")))
    return finish_outputs(res, files, report_dir, log)


def finish_outputs(res, files: dict, report_dir, log: dict | None = None) -> dict:
    """The last step of ``write_outputs`` (and of the fixed-wing path's, fixedwing.write_outputs): the log's
    time line PNG (given ``log``) and ``summary.json`` (``res.summary()`` and the files) in ``report_dir``,
    added to ``files``, which is returned."""
    if log is not None:
        files["timeline"] = str(plot_timeline(res, log, os.path.join(report_dir, "timeline.png")))
    summary = res.summary()
    summary["files"] = dict(files)
    path = os.path.join(report_dir, "summary.json")
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(summary, fh, indent=1)
        fh.write("\n")
    files["summary"] = path
    return files


def options_from(options_class=TuneOptions, /, **kw):
    """TuneOptions (or another options dataclass, e.g. fixedwing.FixedWingOptions) from keyword
    arguments, those that are None left at their defaults (the CLI's way: an option not given
    keeps the default)."""
    names = {f.name for f in fields(options_class)}
    unknown = set(kw) - names
    if unknown:
        raise TypeError(f"unknown tuning options: {', '.join(sorted(unknown))}")
    base = options_class()
    return options_class(**{n: (kw[n] if kw.get(n) is not None else getattr(base, n)) for n in names})
