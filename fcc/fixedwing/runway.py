"""Runway take-off and landing as path commands (V_d, gamma_d, chi_d and a phase), as ArduPlane and
PX4's fixed-wing navigators fly them.

Take-off (NAV_TAKEOFF, the TAKEOFF mode): the take-off roll along the runway heading from where
it starts (phase ROLL: the controller's ground laws, rotating at FW_ROT_SPD), then, from
FW_TKO_AGL above the field, a climb-out straight ahead at FW_TKO_CLIMB (phase FLY) until the
target altitude is within FW_TKO_ACC_V: then it is reached.

Landing (NAV_LAND): a straight final approach from where the landing begins (the previous
waypoint) to the aim point, at FW_LND_AIRSPD. The glide path descends at FW_LND_ANG to the aim
point: its height h_gs = d tan(FW_LND_ANG) at a distance d before it, capped by the height the
approach starts at (the aircraft flies level until it meets the glide path). The flight-path
command is the glide slope plus a correction proportional to the height error (FWG_K_H, as in
level flight). Below FW_LND_FLALT the flare: the sink rate commanded falls linearly with height
from the glide slope's to FW_LND_SINK at the runway, the speed command to FW_LND_FL_SPD x the
approach speed (the engine idles). Touchdown -- the height within FW_LND_TD_H of the field --
starts the roll-out (phase ROLLOUT: engine idle, nose down, brakes FW_LND_BRAKE, steering on
the approach line); the landing is done when the aircraft has stopped (below STOPPED m/s).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from fcc.fixedwing.guidance import Leg
from fcc.fixedwing.phases import FLARE, FLY, ROLL, ROLLOUT
from vocab.params import Param

PARAMS = (
    Param("FW_ROT_SPD", 50.0, 10.0, 150.0, "Take-off: rotation airspeed (m/s)"),
    Param("FW_TKO_PITCH", 8.0, 0.0, 20.0, "Take-off: pitch attitude held from rotation to lift-off (deg)"),
    Param("FW_TKO_AGL", 10.0, 0.5, 100.0, "Take-off: height above the field where the climb-out begins (m)"),
    Param("FW_TKO_CLIMB", 8.0, 1.0, 20.0, "Take-off: climb-out flight-path angle (deg)"),
    Param("FW_TKO_ACC_V", 10.0, 1.0, 100.0, "Take-off: done within this height of the target altitude (m)"),
    Param("FW_LND_ANG", 3.0, 1.0, 10.0, "Landing: glide slope (deg)"),
    Param("FW_LND_AIRSPD", 65.0, 3.0, 150.0, "Landing: approach airspeed (m/s)"),
    Param("FW_LND_FLALT", 8.0, 0.2, 50.0, "Landing: flare height above the field (m)"),
    Param("FW_LND_SINK", 0.6, 0.1, 3.0, "Landing: sink rate at touchdown the flare aims for (m/s)"),
    Param("FW_LND_FL_SPD", 0.85, 0.5, 1.0, "Landing: speed command in the flare, fraction of the approach speed"),
    Param("FW_LND_TD_H", 0.5, 0.05, 3.0, "Landing: height above the field that counts as touchdown (m)"),
    Param("FW_LND_BRAKE", 0.6, 0.0, 1.0, "Landing: wheel brakes in the roll-out (0..1)"),
)
STOPPED = 3.0                    # m/s: a roll-out slower than this is over


@dataclass
class Command:
    """One step's path command; ``line``: the centreline (north, east, course) the ground laws follow."""
    speed: float
    gamma: float
    chi: float
    phase: int
    line: tuple = (math.nan, math.nan, math.nan)
    brake: float = 0.0
    down: float = math.nan        # the path's altitude here (NED down), for an altitude loop


def fly_path(follower, path, pos) -> Command:
    """The command that follows a Leg or an Orbit in flight."""
    return Command(*follower.command(path, pos, path.speed), FLY, down=-path.alt)


class Takeoff:
    """The take-off from ``start`` (north, east) on course ``chi``, field at ``ground_down`` (NED down),
    climbing to ``alt_down``; ``speed``: the climb-out airspeed."""

    def __init__(self, start, chi: float, ground_down: float, alt_down: float, speed: float, p):
        self.start, self.chi, self.ground, self.alt, self.speed = tuple(start), chi, ground_down, alt_down, speed
        self.tko_agl, self.climb = p["FW_TKO_AGL"], math.radians(p["FW_TKO_CLIMB"])
        self.acc_v = p["FW_TKO_ACC_V"]
        self.airborne = False

    @property
    def leg(self) -> Leg:
        ahead = (self.start[0] + 1e4 * math.cos(self.chi), self.start[1] + 1e4 * math.sin(self.chi))
        return Leg(self.start, ahead, -self.alt, self.speed)

    def command(self, pos, follower) -> Command:
        line = (*self.start, self.chi)
        if not self.airborne and self.ground - pos[2] < self.tko_agl:
            return Command(self.speed, self.climb, self.chi, ROLL, line, down=self.alt)
        self.airborne = True
        _, gamma, chi = follower.command(self.leg, pos, self.speed)
        return Command(self.speed, min(gamma, self.climb), chi, FLY, line, down=self.alt)

    def done(self, pos, ground_speed: float) -> bool:
        return self.airborne and pos[2] - self.alt <= self.acc_v


class Landing:
    """The approach from ``start`` (north, east, down) to the aim point ``aim`` (north, east, down: the
    field), glide path, flare, touchdown and roll-out."""

    def __init__(self, start, aim, p):
        self.start, self.aim = tuple(start), tuple(aim)
        self.angle = math.radians(p["FW_LND_ANG"])
        self.speed, self.flare_h = p["FW_LND_AIRSPD"], p["FW_LND_FLALT"]
        self.sink, self.flare_speed = p["FW_LND_SINK"], p["FW_LND_FL_SPD"] * p["FW_LND_AIRSPD"]
        self.td_h, self.brake, self.k_h = p["FW_LND_TD_H"], p["FW_LND_BRAKE"], p["FWG_K_H"]
        self.chi = math.atan2(aim[1] - start[1], aim[0] - start[0])
        self.touched = False

    @property
    def leg(self) -> Leg:
        return Leg(self.start[:2], self.aim[:2], -self.aim[2], self.speed)

    def glide_height(self, pos) -> float:
        """The glide path's height above the field (m) abreast ``pos``."""
        leg = self.leg
        ln, le = leg.b[0] - leg.a[0], leg.b[1] - leg.a[1]
        before = -((pos[0] - leg.b[0]) * ln + (pos[1] - leg.b[1]) * le) / (math.hypot(ln, le) or 1.0)
        return max(0.0, min(self.aim[2] - self.start[2], before * math.tan(self.angle)))

    def command(self, pos, follower) -> Command:
        line = (*self.aim[:2], self.chi)
        height = self.aim[2] - pos[2]
        if self.touched or height < self.td_h:
            self.touched = True
            return Command(0.0, 0.0, self.chi, ROLLOUT, line, self.brake)
        _, _, chi = follower.command(self.leg, pos, self.speed)
        if height > self.flare_h:
            climb = self.k_h * (self.glide_height(pos) - height) / self.speed
            return Command(self.speed, -self.angle + climb, chi, FLY, line, down=self.aim[2] - self.glide_height(pos))
        sink0 = self.speed * math.sin(self.angle)
        sink = self.sink + (sink0 - self.sink) * height / self.flare_h
        return Command(self.flare_speed, -math.asin(sink / self.speed), chi, FLARE, line, down=self.aim[2])

    def done(self, pos, ground_speed: float) -> bool:
        return self.touched and ground_speed < STOPPED
