"""System-identification excitation (seed 004 section 3.3, Step 1; Appendix A).

The identification flight excites the rate-stabilised vehicle at the mixer
input -- aileron, elevator, rudder or throttle, the paper's delta -- while
the position and attitude loops keep flying it, like ArduPilot's SYSID mode
(which adds its chirp at the rate-controller output). The flight log then
holds the total mixer input (ActuatorControls) and the body rates
(VehicleAttitude), which ``gcs tune`` fits (gcs_tools/tune).

Started by MAV_CMD_USER_1 ("DO_SYSID", ours: MAVLink has no standard
identification command), as a command or a mission item:

    param1  axis: 1 roll, 2 pitch, 3 yaw, 4 thrust (0: stop)
    param2  signal: 0 chirp, 1 doublets, 2 3-2-1-1
    param3  amplitude, mixer-input units (0: SID_AMP)
    param4  duration s (0: SID_T_S)
    param5  chirp start frequency Hz / doublet and 3-2-1-1 unit time s (0: SID_F0_HZ / SID_UNIT_S)
    param6  chirp end frequency Hz (0: SID_F1_HZ)

(a mission item carries param1-4 only: frequencies from the parameters; a
LOITER_TIME after it holds the vehicle while it runs). Signals, t from the
start, T the duration, A the amplitude:

    chirp     A w(t) sin(2 pi (f0 t + (f1 - f0) t^2 / (2 T))), w a 1 s cosine
              fade in and out (a linear sweep; our choice of shape)
    doublets  +A for u, -A for u, 0 for 2u, repeated
    3-2-1-1   +A 3u, -A 2u, +A u, -A u, 0 for 3u, repeated (Appendix A's
              multistep; the 3u rest lets the loops settle in between)

It runs only while armed and in the air, and stops at T, on a stop request,
or when the vehicle lands or disarms. While it runs SysIdStatus.active is 1
and .value is what is added to the axis.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from fcc.topics import SysIdRequest, SysIdStatus, VehicleStatus
from vocab.params import Param
from vocab.sysid import AXES, SIGNALS

AMP_MAX = 0.5                   # mixer-input units: a request's and SID_AMP's bound
DURATION_MAX_S = 300.0
PARAMS = (
    Param("SID_AMP", 0.05, 0.0, AMP_MAX, "Identification excitation amplitude, mixer-input units"),
    Param("SID_T_S", 20.0, 1.0, DURATION_MAX_S, "Identification excitation duration (s)"),
    Param("SID_F0_HZ", 0.3, 0.01, 20.0, "Chirp start frequency (Hz)"),
    Param("SID_F1_HZ", 10.0, 0.05, 40.0,
          "Chirp end frequency (Hz): above the quad's second rate pole (~6.5 Hz); ending at 6 Hz cost 6 % of w_n"),
    Param("SID_UNIT_S", 0.3, 0.02, 10.0, "Doublet / 3-2-1-1 unit time (s)"),
)
FADE_S = 1.0
MIN_DURATION_S = 2 * FADE_S
IN_AIR = 2                      # MAV_LANDED_STATE_IN_AIR
SEV_INFO = 6
_DOUBLET = ((1, 1.0), (1, -1.0), (2, 0.0))                         # (units, level)
_MULTISTEP = ((3, 1.0), (2, -1.0), (1, 1.0), (1, -1.0), (3, 0.0))


def _pattern(levels, t: float, unit: float) -> float:
    period = sum(n for n, _ in levels) * unit
    phase = t % period
    for n, level in levels:
        if phase < n * unit:
            return level
        phase -= n * unit
    return 0.0


def excitation(signal: int, t: float, duration: float, f0: float, f1: float, unit: float) -> float:
    """The unit-amplitude excitation t seconds into a run (0 outside it)."""
    if not 0.0 <= t < duration:
        return 0.0
    if signal == 1:
        return _pattern(_DOUBLET, t, unit)
    if signal == 2:
        return _pattern(_MULTISTEP, t, unit)
    fade = min(1.0, t / FADE_S, (duration - t) / FADE_S)
    w = 0.5 - 0.5 * math.cos(math.pi * fade)
    return w * math.sin(2.0 * math.pi * (f0 * t + 0.5 * (f1 - f0) * t * t / duration))


@dataclass(frozen=True)
class Run:
    axis: int
    signal: int
    amp: float
    start_us: int
    duration: float
    f0: float
    f1: float
    unit: float


class SysIdModule:
    """One task at the attitude rate, before it: SysIdRequest in, SysIdStatus out."""

    def __init__(self, bus, p):
        self.bus = bus
        self.configure(p)
        self._run = None
        self._request = None

    def configure(self, p) -> None:
        self.defaults = (p["SID_AMP"], p["SID_T_S"], p["SID_F0_HZ"], p["SID_F1_HZ"], p["SID_UNIT_S"])

    def update(self, now_us: int) -> None:
        req = self.bus.get(SysIdRequest)
        if req is not self._request:          # a new request (commands and missions both publish them)
            self._request = req
            self._start(req, now_us)
        run = self._run
        if run is None:            # idle: this is the whole per-tick cost
            return
        status = self.bus.get(VehicleStatus)
        if status is None or not status.armed or status.landed_state != IN_AIR:
            self._stop(now_us, "SysId stopped: not in the air")
            return
        t = (now_us - run.start_us) * 1e-6
        if t >= run.duration:
            self._stop(now_us, f"SysId done: {AXES[run.axis]} {SIGNALS[run.signal]}")
            return
        value = run.amp * excitation(run.signal, t, run.duration, run.f0, run.f1, run.unit)
        self.bus.publish(SysIdStatus(t_us=now_us, axis=run.axis, signal=run.signal, active=True, value=value))

    def _start(self, req, now_us: int) -> None:
        if self._run is not None:
            self._stop(now_us, "SysId stopped")
        if req.axis == 0:
            return
        amp, duration, f0, f1, unit = self.defaults
        # param5 is the chirp's start frequency, or the unit time of the step signals
        f0, unit = (req.f0 or f0, unit) if req.signal == 0 else (f0, req.f0 or unit)
        self._run = Run(req.axis, req.signal, req.amp or amp, now_us, max(req.duration or duration, MIN_DURATION_S),
                        f0, req.f1 or f1, unit)
        r = self._run
        self.bus.emit(SEV_INFO, f"SysId: {AXES[r.axis]} {SIGNALS[r.signal]}, amplitude {r.amp:g}, {r.duration:g} s")

    def _stop(self, now_us: int, text: str) -> None:
        run, self._run = self._run, None
        self.bus.publish(SysIdStatus(t_us=now_us, axis=run.axis, signal=run.signal, active=False, value=0.0))
        self.bus.emit(SEV_INFO, text)


def validate_request(axis, signal, amp, duration) -> str | None:
    """Why a DO_SYSID request is refused, or None."""
    if axis not in (0, *AXES):
        return f"axis {axis!r} is not 0-4"
    if signal not in SIGNALS:
        return f"signal {signal!r} is not 0 (chirp), 1 (doublets) or 2 (3-2-1-1)"
    if not (0.0 <= amp <= AMP_MAX and 0.0 <= duration <= DURATION_MAX_S):
        return f"amplitude must be in [0, {AMP_MAX:g}] and duration in [0, {DURATION_MAX_S:g}] s"
    return None
