"""The TRACK mode (ours: PX4 AUTO sub-mode 21, vocab/modes.py): seed 000's manoeuvre (Rademakers et al.,
Sec. 4.5.1), flown by the gain-scheduled LQR (fcc/fixedwing/gain_scheduled.py).

Requested by DO_SET_MODE (custom main 4, sub 21) on an airframe with FWG_ENABLE. The paper's flight
path, in the scheduling variables gamma = (u, w) -- the body-axes forward and downward airspeeds --
about the schedule's nominal point (u_0, w_0):

- hold: FWG_HOLD_S at the initial point (u_0 + FWG_U0, w_0 + FWG_W0), reached from the nominal point
  the aircraft held before the mode over the first half of it (a cosine blend, ours: a step there
  asked the true trims' pitch to jump 2 deg and w swung 2.4 m/s out of the schedule);
- accelerate: FWG_ACC_S of constant forward and downward accelerations FWG_AU and FWG_AW (m/s^2);
- hold: FWG_END_S at where that leaves it -- the steady state the paper reads its error in;

then the mode is done (NavTarget.reached: the commander switches to LOITER). The paper's numbers
are lost from the scan ("a step of 5 .. 5 m/s acceleration"); the defaults are ours, sized to keep
the whole path inside the fighter's schedules (its true-trim grid ends at the level trim's w: no
true trim lies above it). The course is held at the mode's start, wings level, as the paper's
longitudinal study has it (v = p = r = 0).
"""
from __future__ import annotations

import math

from fcc.fixedwing.phases import TRACK
from fcc.fixedwing.runway import Command
from vocab.params import Param

PARAMS = (
    Param("FWG_ENABLE", 0, 0, 1, "TRACK mode available: 1 yes (seed 000; the airframe's controller is 'gainsched')",
          integer=True),
    Param("FWG_U0", -0.08, -5.0, 5.0, "Track: the initial point's u off the schedule's nominal (m/s)"),
    Param("FWG_W0", -0.04, -5.0, 5.0, "Track: the initial point's w off the schedule's nominal (m/s)"),
    Param("FWG_AU", 0.008, -1.0, 1.0, "Track: forward acceleration of the step (m/s^2)"),
    Param("FWG_AW", 0.0015, -1.0, 1.0, "Track: downward acceleration of the step (m/s^2)"),
    Param("FWG_HOLD_S", 30.0, 0.0, 600.0, "Track: hold at the initial point before the step (s)"),
    Param("FWG_ACC_S", 20.0, 0.0, 600.0, "Track: duration of the acceleration step (s)"),
    Param("FWG_END_S", 60.0, 0.0, 600.0, "Track: hold after the step (s)"),
)
MANOEUVRE = tuple(p.name for p in PARAMS[1:])


def reference(t: float, nominal, p) -> tuple[float, float, float, float]:
    """(u_d, w_d, u_d', w_d') at ``t`` s into the manoeuvre about ``nominal`` (u, w); ``p``: the FWG_* values."""
    u0, w0 = nominal[0] + p["FWG_U0"], nominal[1] + p["FWG_W0"]
    if t < p["FWG_HOLD_S"]:
        half = 0.5 * p["FWG_HOLD_S"]
        blend = 0.5 * (1.0 - math.cos(math.pi * t / half)) if t < half else 1.0
        rate = 0.5 * math.pi / half * math.sin(math.pi * t / half) if t < half else 0.0
        return (nominal[0] + p["FWG_U0"] * blend, nominal[1] + p["FWG_W0"] * blend,
                p["FWG_U0"] * rate, p["FWG_W0"] * rate)
    ramp = min(t - p["FWG_HOLD_S"], p["FWG_ACC_S"])
    rates = (p["FWG_AU"], p["FWG_AW"]) if ramp < p["FWG_ACC_S"] else (0.0, 0.0)
    return u0 + p["FWG_AU"] * ramp, w0 + p["FWG_AW"] * ramp, *rates


def duration(p) -> float:
    return p["FWG_HOLD_S"] + p["FWG_ACC_S"] + p["FWG_END_S"]


class Track:
    """The manoeuvre as a navigator activity: phase TRACK on course ``chi`` from ``t0`` for its duration."""

    def __init__(self, chi: float, speed: float, t0: float, p):
        self.chi, self.speed, self.t0 = chi, speed, t0
        self.length = duration(p)
        self.finished = False

    @property
    def segment(self):
        return self

    def command(self, t, pos, ground_speed, follower) -> Command:
        self.finished = self.finished or t >= self.t0 + self.length
        return Command(self.speed, 0.0, self.chi, TRACK)
