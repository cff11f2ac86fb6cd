"""Fixed-wing navigator: the commander's mode -> a FlightPathSetpoint for fcc/fixedwing/control.py.

As PX4's fixed-wing navigator and ArduPlane fly them:

- TAKEOFF: the runway take-off along the heading at the mode's start to COM_TKO_ALT above home
  (fcc/fixedwing/runway.py), or with FW_LAUN_DETCN_ON the hand launch (fcc/fixedwing/launch.py,
  its detector fed from the IMU here), then ``reached`` (the commander switches to LOITER);
- LOITER: a circle of FWN_LOITER_R about where the mode began, at that height (a reposition
  request moves its centre, as PX4's DO_REPOSITION does for a plane); with the GPS lost (the
  commander's failsafe) the circle starts where the aircraft is, its centre abeam on the right,
  so it rolls straight into a steady turn on dead reckoning -- PX4's GPS-failure loiter is a
  fixed-bank circle from where it is too -- instead of first turning out to a circle about
  itself (a 60-75 deg bank there, which dead reckoning follows worst);
- MISSION: the stored mission (fcc/fixedwing/mission.py) from its current item; after the last
  item, a loiter where it ended. A new current item (MISSION_SET_CURRENT) re-plans from it at
  once in the air, but not on the runway: during a take-off (roll and climb-out) it is flown
  once the take-off is done, and after a touchdown it waits for the next start -- a plane on
  its wheels cannot turn towards a waypoint (ours; flown at once, the roll veered off the
  runway);
- RTL: with a landing sequence in the mission (DO_LAND_START) the mission from there; without
  one, home at FWN_RTL_ALT above it (climbing first if lower) and a loiter over home;
- LAND: the landing sequence if the mission has one, otherwise straight in to home;
- PARABOLA (ours, FWZ_ENABLE): a parabolic flight from here on this course (fcc/fixedwing/parabola.py),
  then ``reached`` (the commander switches to LOITER);
- TRACK (ours, FWG_ENABLE): seed 000's manoeuvre on this course (fcc/fixedwing/track.py), then
  ``reached``.

Published each step: the FlightPathSetpoint, NavTarget (the point flown to, ``reached``, and the
take-off and landing flags the commander acts on), TrajectorySetpoint (its height and the
cross-track error, for NAV_CONTROLLER_OUTPUT) and, with a mission, MissionStatus. On the ground
and not taking off: phase IDLE.
"""
from __future__ import annotations

import math

from fcc.commander import ON_GROUND
from fcc.fixedwing import guidance
from fcc.fixedwing.guidance import Leg, Orbit, PathFollower, cross_track, passed
from fcc.fixedwing.launch import HandLaunch, LaunchDetector
from fcc.fixedwing.parabola import Parabola
from fcc.fixedwing.mission import FixedWingMission, land_start
from fcc.fixedwing.phases import FLY, IDLE
from fcc.fixedwing.runway import Command, Landing, Takeoff, fly_path
from fcc.fixedwing.track import Track
from fcc.navigation.mission import local_point, mission_status, new_request
from fcc.topics import (AirData, FlightPathSetpoint, HealthStatus, Mission, MissionSetCurrent, NavRequest, NavTarget,
                        SensorImu, TrajectorySetpoint, VehicleAttitude, VehicleLocalPosition, VehicleStatus)
from vocab import modes
from vocab.params import Param

PARAMS = (
    Param("FWN_RTL_ALT", 300.0, 5.0, 3000.0, "Fixed-wing RTL: height above home to return at (m)"),
)
NAN = math.nan
SEV_INFO = 6


class _Follow:
    """A Leg or Orbit flown for good (a loiter), or a Leg then an Orbit about its end (a return)."""

    def __init__(self, *paths):
        self.paths = list(paths)

    def command(self, t, pos, ground_speed, follower) -> Command:
        if len(self.paths) > 1 and passed(self.paths[0], pos):
            self.paths.pop(0)
        return fly_path(follower, self.paths[0], pos)

    @property
    def segment(self):
        return self.paths[0]

    finished = False


class _Single:
    """One runway segment (Takeoff or Landing) as a mode flies it."""

    def __init__(self, segment):
        self.segment = segment
        self.finished = False

    def command(self, t, pos, ground_speed, follower) -> Command:
        cmd = self.segment.command(pos, follower)
        self.finished = self.finished or self.segment.done(pos, ground_speed)
        return cmd


class FixedWingNavigator:
    def __init__(self, bus, params):
        self.bus = bus
        self.configure(params)
        self._mode = None
        self.activity = None
        self.mission = None            # the FixedWingMission flown in MISSION (its progress is reported)
        self._version = None
        self._serials = {"set_current": 0, "request": 0}
        self._next_item = 0            # where MISSION starts (set-current requests move it)
        self._replan = False           # a set-current request waiting for the runway to be left
        self._phase = IDLE             # the phase of the last command
        self._speed = None
        self._now_us = 0

    def configure(self, p) -> None:
        self.p = p
        self.follower = PathFollower({q.name: p[q.name] for q in guidance.PARAMS})
        self.trim, self.radius, self.rtl_alt = p["FW_AIRSPD_TRIM"], p["FWN_LOITER_R"], p["FWN_RTL_ALT"]
        self.hand_launch = bool(p["FW_LAUN_DETCN_ON"])
        self.launch = LaunchDetector(p)
        self.field_below_home = p["FW_LAUN_HGT"] if self.hand_launch else 0.0

    def items(self):
        m = self.bus.get(Mission)
        return m.items if m is not None else ()

    def update(self, now_us: int) -> None:
        status, pos = self.bus.get(VehicleStatus), self.bus.get(VehicleLocalPosition)
        att = self.bus.get(VehicleAttitude)
        if status is None or pos is None or att is None:
            return
        self._follow_mission_changes()
        self._now_us = now_us
        if status.armed:
            self.launch.update(now_us, self.bus.get(SensorImu))
        else:
            self.launch.reset()
        mode = (status.main_mode, status.sub_mode)
        here = (pos.x, pos.y, pos.z)
        landing = isinstance(getattr(self.activity, "segment", None), Landing)
        if not status.armed or (status.landed_state == ON_GROUND and mode not in (modes.TAKEOFF, modes.MISSION)
                                and not landing):
            self._mode, self.activity = None, None
            self._publish(now_us, Command(0.0, 0.0, att.yaw, IDLE), here, here, False)
            return
        t = now_us * 1e-6
        if mode != self._mode:
            self._mode = mode
            self.activity = self._enter(mode, status, here, att.yaw)
        self._requests(here)
        if isinstance(self.activity, Parabola):
            text = self.activity.observe(t, (pos.vx, pos.vy, pos.vz), self.bus.get(AirData), self.bus.get(SensorImu))
            if text:
                self.bus.emit(SEV_INFO, text)
        cmd = self.activity.command(t, here, math.hypot(pos.vx, pos.vy), self.follower)
        if cmd is None:                             # the mission is over: loiter where it ended
            self.activity = self._loiter(here)
            cmd = self.activity.command(t, here, 0.0, self.follower)
        if self._speed and cmd.phase == FLY:
            cmd.speed = self._speed
        self._phase = cmd.phase
        self._publish(now_us, cmd, here, self._target(here), self.activity.finished)

    def _takeoff(self, start, chi, ground_down, alt_down, speed) -> Takeoff:
        """The runway take-off, or the hand launch (FW_LAUN_DETCN_ON)."""
        if self.hand_launch:
            return HandLaunch(start, chi, ground_down, alt_down, speed, self.p, self.launch, lambda: self._now_us)
        return Takeoff(start, chi, ground_down, alt_down, speed, self.p)

    def _enter(self, mode, status, here, yaw):
        home = (status.home_x, status.home_y, status.home_z + self.field_below_home)
        if mode == modes.PARABOLA:
            pos = self.bus.get(VehicleLocalPosition)
            return Parabola(here, math.atan2(pos.vy, pos.vx), self.trim, self._now_us * 1e-6, self.p)
        if mode == modes.TRACK:
            pos = self.bus.get(VehicleLocalPosition)
            return Track(math.atan2(pos.vy, pos.vx), self.trim, self._now_us * 1e-6, self.p)
        if mode == modes.TAKEOFF:
            return _Single(self._takeoff(here[:2], yaw, home[2], status.home_z - status.takeoff_alt, self.trim))
        if mode == modes.MISSION:
            return self._start_mission(self._next_item, status, here, yaw)
        if mode in (modes.RTL, modes.LAND):
            ls = land_start(self.items())
            if ls is not None:
                return self._start_mission(ls, status, here, yaw)
            if mode == modes.LAND:
                return _Single(Landing(here, home, self.p))
            alt = max(home[2] - here[2], self.rtl_alt) - home[2]
            return _Follow(Leg(here[:2], home[:2], alt, self.trim), Orbit(home[:2], self.radius, True, alt, self.trim))
        health = self.bus.get(HealthStatus)
        if health is not None and health.gps_lost:
            return self._loiter(here, (here[0] - self.radius * math.sin(yaw), here[1] + self.radius * math.cos(yaw)))
        return self._loiter(here)

    def _loiter(self, here, centre=None, alt=None):
        centre = here[:2] if centre is None else centre
        return _Follow(Orbit(centre, self.radius, True, -here[2] if alt is None else alt, self.trim))

    def _start_mission(self, start, status, here, yaw):
        pos = self.bus.get(VehicleLocalPosition)
        self.mission = FixedWingMission(self.items(), here, lambda item: local_point(item, pos, status), self.trim,
                                        self.p, start=start, heading=yaw,
                                        field_down=status.home_z + self.field_below_home,
                                        home_ne=(status.home_x, status.home_y),
                                        on_ground=status.landed_state == ON_GROUND, takeoff=self._takeoff)
        return self.mission

    def _follow_mission_changes(self) -> None:
        """A new mission restarts at item 0; set-current requests move where MISSION (re)starts."""
        m = self.bus.get(Mission)
        version = m.version if m is not None else None
        if version != self._version:
            self._version, self._next_item, self.mission = version, 0, None
            if self._mode == modes.MISSION:
                self._mode = None
        req = new_request(self.bus, MissionSetCurrent, self._serials, "set_current")
        if req is not None:
            self._next_item, self._replan = req.seq, True
        if self._replan and not self._on_runway():
            self._replan = False
            if self._mode == modes.MISSION:
                self._mode = None                   # re-plan from the new current item

    def _on_runway(self) -> bool:
        """Taking off, or landed after a landing's touchdown (the mission's own runway segments)."""
        seg = getattr(self.mission, "segment", None) if self._mode == modes.MISSION else None
        return isinstance(seg, Takeoff) or (isinstance(seg, Landing) and self._phase != FLY)

    def _requests(self, here) -> None:
        req = new_request(self.bus, NavRequest, self._serials, "request")
        if req is None:
            return
        if req.kind == "speed":
            self._speed = req.speed if req.speed > 0 else None
        elif req.kind == "reposition":
            self.activity = self._loiter(here, (req.x, req.y), -(here[2] if math.isnan(req.z) else req.z))

    def _target(self, here):
        seg = getattr(self.activity, "segment", None)
        if isinstance(seg, Leg):
            return (*seg.b, -seg.alt)
        if isinstance(seg, Orbit):
            return (*seg.centre, -seg.alt)
        if isinstance(seg, Landing):
            return seg.aim
        if isinstance(seg, Takeoff):
            return (*seg.start, seg.alt)
        return here

    def _publish(self, now_us, cmd: Command, here, target, reached: bool) -> None:
        seg = getattr(self.activity, "segment", None)
        bus = self.bus
        bus.publish(FlightPathSetpoint(t_us=now_us, speed=cmd.speed, gamma=cmd.gamma, chi=cmd.chi, phase=cmd.phase,
                                       line_n=cmd.line[0], line_e=cmd.line[1], line_chi=cmd.line[2], brake=cmd.brake,
                                       down=cmd.down))
        bus.publish(NavTarget(t_us=now_us, x=target[0], y=target[1], z=target[2], vx=NAN, vy=NAN, vz=NAN,
                              yaw=cmd.chi, speed_h=cmd.speed, speed_up=0.0, speed_down=0.0, reached=reached,
                              takeoff=isinstance(seg, Takeoff), landing=isinstance(seg, Landing), from_x=NAN,
                              from_y=NAN, speed_end=0.0))
        leg = seg.leg if isinstance(seg, (Takeoff, Landing)) else seg
        xtrack = cross_track(leg, here) if isinstance(leg, Leg) else 0.0
        bus.publish(TrajectorySetpoint(t_us=now_us, x=target[0], y=target[1], z=target[2], vx=NAN, vy=NAN,
                                       vz=-cmd.speed * math.sin(cmd.gamma), ax=0.0, ay=0.0, az=0.0, yaw=cmd.chi,
                                       yaw_rate=0.0, xtrack=xtrack))
        if self.mission is not None:
            bus.publish(mission_status(now_us, self.mission, self._version))
