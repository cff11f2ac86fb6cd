"""The PARABOLA mode (ours: PX4 AUTO sub-mode 20, vocab/modes.py): a parabolic flight as a crew flies it.

Requested by DO_SET_MODE (custom main 4, sub 20) when FWZ_ENABLE is set (an airframe whose model has
seed 003's structure: fcc/fixedwing/parabolic.py). From where the mode begins, on its course:

- level: FWZ_LEVEL_S of level flight at the mode's start height and FW_AIRSPD_TRIM;
- pull-up: the flight-path command ramps (a cosine, FWZ_PULL_S) to FWZ_PULL_DEG, the normal
  controller (phase FLY) flying it;
- ballistic (phase BALLISTIC, from the climb angle's arrival): seed 003's feedback linearisation
  on the parabola from here -- its push-over first (ParabolicController.inject);
- pull-out, from FWZ_EXIT_DEG: the flight-path command ramps back to level over FWZ_PULL_S (phase
  FLY); level again, the mode is done (NavTarget.reached: the commander switches to LOITER).

Abort (ours, the box a parabolic-flight crew keeps to): in the ballistic phase, an angle of attack
outside [FWZ_ALPHA_MIN, FWZ_ALPHA_MAX], a load factor outside [FWZ_LOAD_MIN, FWZ_LOAD_MAX] (the
accelerometer's -z, g) or an airspeed outside [FWZ_SPD_MIN, FWZ_SPD_MAX] ends it at once in the
pull-out, with a STATUSTEXT saying why.
"""
from __future__ import annotations

import math

from fcc.fixedwing.phases import BALLISTIC, FLY
from fcc.fixedwing.runway import Command
from vocab.atmosphere import G0
from vocab.params import Param

PARAMS = (
    Param("FWZ_ENABLE", 0, 0, 1, "PARABOLA mode available: 1 yes (seed 003; the airframe's model must suit it)",
          integer=True),
    Param("FWZ_LEVEL_S", 5.0, 0.0, 120.0, "Parabola: level flight before the pull-up (s)"),
    Param("FWZ_PULL_DEG", 45.0, 10.0, 70.0, "Parabola: the pull-up's climb angle, where 0 g begins (deg)"),
    Param("FWZ_PULL_S", 10.0, 1.0, 60.0, "Parabola: the pull-up's and pull-out's ramp time (s)"),
    Param("FWZ_EXIT_DEG", -45.0, -70.0, -5.0, "Parabola: the flight-path angle where 0 g ends (deg)"),
    Param("FWZ_ALPHA_MIN", -10.0, -30.0, 0.0, "Parabola abort box: lowest angle of attack (deg)"),
    Param("FWZ_ALPHA_MAX", 15.0, 0.0, 30.0, "Parabola abort box: highest angle of attack (deg)"),
    Param("FWZ_LOAD_MIN", -1.0, -5.0, 0.0, "Parabola abort box: lowest load factor (g)"),
    Param("FWZ_LOAD_MAX", 2.5, 1.0, 9.0, "Parabola abort box: highest load factor (g)"),
    Param("FWZ_SPD_MIN", 70.0, 1.0, 500.0, "Parabola abort box: lowest airspeed (m/s)"),
    Param("FWZ_SPD_MAX", 230.0, 1.0, 500.0, "Parabola abort box: highest airspeed (m/s)"),
)
NAN = math.nan


def _ramp(t: float, t0: float, length: float) -> float:
    return 0.0 if t < t0 else 1.0 if t > t0 + length else 0.5 * (1 - math.cos(math.pi * (t - t0) / length))


class Parabola:
    """The manoeuvre from ``start`` (north, east, down) on course ``chi`` at ``speed``; ``observe`` each step."""

    def __init__(self, start, chi: float, speed: float, t0: float, p):
        self.start, self.chi, self.speed, self.t0 = tuple(start), chi, speed, t0
        r = math.radians
        self.pull, self.exit = r(p["FWZ_PULL_DEG"]), r(p["FWZ_EXIT_DEG"])
        self.level_s, self.ramp_s = p["FWZ_LEVEL_S"], p["FWZ_PULL_S"]
        self.box = ((r(p["FWZ_ALPHA_MIN"]), r(p["FWZ_ALPHA_MAX"])), (p["FWZ_LOAD_MIN"], p["FWZ_LOAD_MAX"]),
                    (p["FWZ_SPD_MIN"], p["FWZ_SPD_MAX"]))
        self.phase, self.t = "level", t0
        self._from, self._t_ramp = 0.0, None       # the ramp's start angle and time
        self.finished = False

    @property
    def segment(self):
        return self

    def observe(self, t: float, v_ned, air, imu) -> str:
        """Advance the phase on the estimate; returns a STATUSTEXT to send ('' for none)."""
        self.t = t
        gamma = math.atan2(-v_ned[2], math.hypot(v_ned[0], v_ned[1]))
        if self.phase == "level" and t >= self.t0 + self.level_s:
            self.phase, self._t_ramp, self._from = "pull-up", t, 0.0
            return "Parabola: pull-up"
        if self.phase == "pull-up" and gamma >= self.pull - 0.005:
            self.phase = "ballistic"
            return "Parabola: 0 g"
        if self.phase == "ballistic":
            why = self._outside(air, imu)
            if why or gamma <= self.exit:
                self.phase, self._t_ramp, self._from = "pull-out", t, gamma
                return f"Parabola aborted: {why}" if why else "Parabola: pull-out"
        if self.phase == "pull-out" and t > self._t_ramp + self.ramp_s and abs(gamma) < math.radians(2.0):
            self.finished = True
        return ""

    def _outside(self, air, imu) -> str:
        (a_lo, a_hi), (n_lo, n_hi), (v_lo, v_hi) = self.box
        load = -imu.az / G0 if imu is not None else 0.0
        if air is not None and not a_lo <= air.alpha <= a_hi:
            return f"alpha {math.degrees(air.alpha):.1f} deg"
        if not n_lo <= load <= n_hi:
            return f"load factor {load:.2f} g"
        if air is not None and not v_lo <= air.tas <= v_hi:
            return f"airspeed {air.tas:.0f} m/s"
        return ""

    def command(self, t, pos, ground_speed, follower) -> Command:
        if self.phase == "ballistic":
            return Command(self.speed, 0.0, self.chi, BALLISTIC)
        if self.phase == "level":
            return Command(self.speed, 0.0, self.chi, FLY, down=self.start[2])
        goal = self.pull if self.phase == "pull-up" else 0.0
        gamma = self._from + (goal - self._from) * _ramp(self.t, self._t_ramp, self.ramp_s)
        return Command(self.speed, gamma, self.chi, FLY)
