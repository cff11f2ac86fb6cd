"""Navigator: turns the commander's mode into a target for guidance.

Mode -> behaviour (fcc.multirotor.behaviours): TAKEOFF climbs to the take-off
altitude above home and reports ``reached``; LOITER holds (after a take-off
the take-off point, after a reposition the requested point, otherwise where
the mode began); LAND descends where it is; RTL returns home and lands;
MISSION runs the stored mission (fcc.navigation.mission). On the ground the
target follows the vehicle. OFFBOARD publishes nothing: setpoints come from
the companion computer.
"""
from __future__ import annotations

import math

from fcc.commander import ON_GROUND
from fcc.multirotor.behaviours import Goto, Land, Limits, Rtl, Takeoff, target
from fcc.navigation.mission import MissionRunner, mission_status, new_request
from fcc.topics import (GripperCommand, HomeRequest, Mission, MissionSetCurrent, NavRequest,
                        NavTarget, SysIdRequest, VehicleAttitude, VehicleLocalPosition, VehicleStatus)
from vocab.params import Param
from vocab import modes

PARAMS = (
    Param("NAV_CRUISE", 5.0, 0.5, 20.0, "Horizontal cruise speed (m/s)"),
    Param("NAV_VUP_MAX", 3.0, 0.5, 10.0, "Maximum climb speed (m/s)"),
    Param("NAV_VDN_MAX", 1.5, 0.3, 5.0, "Maximum descent speed (m/s)"),
    Param("NAV_TKO_SPEED", 1.5, 0.3, 5.0, "Take-off climb speed (m/s)"),
    Param("NAV_LAND_SPEED", 0.5, 0.1, 2.0, "Final landing descent speed (m/s)"),
    Param("NAV_LAND_SPD_HI", 1.5, 0.2, 5.0, "Landing descent speed above NAV_LAND_ALT (m/s)"),
    Param("NAV_LAND_ALT", 4.0, 0.5, 50.0, "Altitude above home where landing slows down (m)"),
    Param("NAV_ACC_RAD", 0.5, 0.05, 20.0, "Default horizontal acceptance radius of a waypoint (m)"),
    Param("NAV_ACC_RAD_V", 0.3, 0.05, 5.0, "Vertical acceptance radius (m)"),
    Param("NAV_RTL_ALT", 15.0, 1.0, 500.0, "RTL climbs to this height above home if lower (m)"),
    Param("NAV_CORNER_DEV", 0.0, 0.0, 20.0,
          "How far the path may pass from a waypoint it turns at without stopping (m); 0 = stop at each. "
          "Default 0: measured at 5 m/s, 0.1/0.3 m gave 0.8/1.0 m cross-track (tracking-loop overshoot)"),
    Param("MIS_END_ACTION", 0, 0, 2, "After the last mission item: 0 hold, 1 land, 2 return to launch",
          integer=True),
)


class Navigator:
    def __init__(self, bus, params):
        self.bus = bus
        self.configure(params)
        self._mode = None
        self.behaviour = None
        self.runner = None
        self._mission_version = None
        self._serials = {"set_current": 0, "request": 0}
        self._speed = None

    def configure(self, p) -> None:
        self.lim = Limits(p)
        self.end_action = int(p["MIS_END_ACTION"])

    def mission_items(self):
        mission = self.bus.get(Mission)
        return mission.items if mission is not None else ()

    def update(self, now_us: int) -> None:
        status = self.bus.get(VehicleStatus)
        pos = self.bus.get(VehicleLocalPosition)
        att = self.bus.get(VehicleAttitude)
        if status is None or pos is None or att is None:
            return
        self._follow_mission_changes(status)
        mode = (status.main_mode, status.sub_mode)
        on_ground = status.landed_state == ON_GROUND
        landing = self.behaviour is not None and self.behaviour.t.landing
        if not status.armed or (on_ground and mode not in (modes.TAKEOFF, modes.MISSION) and not landing):
            self._mode, self.behaviour = None, None
            self._publish(now_us, target(pos.x, pos.y, pos.z, att.yaw, self.lim.cruise, self.lim))
            return
        if mode != self._mode:
            self.behaviour = self._enter(mode, status, pos, att)
            self._mode = mode
        self._requests(status, pos, att)
        self._publish(now_us, self._step(now_us, mode, status, pos, att))

    def _step(self, now_us, mode, status, pos, att) -> NavTarget | None:
        if mode == modes.OFFBOARD:
            return None
        if mode == modes.MISSION and self.runner is not None:
            self.behaviour = self.runner.step(now_us, pos, status, att.yaw) or self._hold(pos, att)
            self._publish_actions(now_us)
        else:
            self.behaviour.step(now_us, pos, status)
        t = self.behaviour.t
        if self._speed:
            t.speed_h = self._speed
        return t

    def _enter(self, mode, status, pos, att):
        previous = self.behaviour
        lim = self.lim
        if mode == modes.TAKEOFF:
            return Takeoff(pos, status.home_z - status.takeoff_alt, att.yaw, lim)
        if mode == modes.LAND:
            return Land(pos.x, pos.y, att.yaw, lim)
        if mode == modes.RTL:
            return Rtl(pos, status, att.yaw, lim)
        if mode == modes.MISSION:
            self._start_runner()
            return self._hold_here(pos, att)
        if mode == modes.LOITER and isinstance(previous, Takeoff):
            t = previous.t
            return Goto(t.x, t.y, t.z, t.yaw, lim, forever=True)
        return self._hold_here(pos, att)

    def _hold_here(self, pos, att) -> Goto:
        return Goto(pos.x, pos.y, pos.z, att.yaw, self.lim, forever=True)

    def _hold(self, pos, att) -> Goto:
        """Hold at the last target (a mission waiting on a delay, or at its end)."""
        b = self.behaviour
        if b is not None and b.t.landing:
            return b                  # touched down: stay a landing until the commander disarms
        if b is None or math.isnan(b.t.z):
            return self._hold_here(pos, att)
        if isinstance(b, Goto) and b.forever:
            return b
        t = b.t
        return Goto(t.x, t.y, t.z, t.yaw, self.lim, forever=True)

    def _start_runner(self) -> None:
        start = self.runner.current if self.runner is not None and not self.runner.finished else 0
        self.runner = MissionRunner(self.mission_items(), start, self.lim, self.end_action)

    def _follow_mission_changes(self, status) -> None:
        """A new mission restarts at item 0; set-current requests move the runner."""
        mission = self.bus.get(Mission)
        version = mission.version if mission is not None else None
        if version != self._mission_version:
            self._mission_version = version
            self.runner = MissionRunner(self.mission_items(), 0, self.lim, self.end_action)
            if self._mode == modes.MISSION:
                self._mode = None
        req = new_request(self.bus, MissionSetCurrent, self._serials, "set_current")
        if req is not None:
            if self.runner is None:
                self.runner = MissionRunner(self.mission_items(), req.seq, self.lim, self.end_action)
            self.runner.set_current(req.seq)

    def _requests(self, status, pos, att) -> None:
        req = new_request(self.bus, NavRequest, self._serials, "request")
        if req is None:
            return
        if req.kind == "speed":
            self._speed = req.speed if req.speed > 0 else None
        elif req.kind == "reposition":
            keep = self.behaviour.t if self.behaviour is not None else None
            z = req.z if not math.isnan(req.z) else (keep.z if keep is not None else pos.z)
            yaw = req.yaw if not math.isnan(req.yaw) else att.yaw
            self.behaviour = Goto(req.x, req.y, z, yaw, self.lim, speed=req.speed if req.speed > 0 else None,
                                  forever=True)

    def _publish_actions(self, now_us) -> None:
        for kind, args in self.runner.actions:
            self._serials[kind] = self._serials.get(kind, 0) + 1
            if kind == "home":
                self.bus.publish(HomeRequest(t_us=now_us, x=args[0], y=args[1], z=args[2],
                                             serial=self._serials[kind]))
            elif kind == "sysid":
                self.bus.publish(SysIdRequest(t_us=now_us, axis=args[0], signal=args[1], amp=args[2],
                                              duration=args[3], f0=0.0, f1=0.0, serial=self._serials[kind]))
            else:
                self.bus.publish(GripperCommand(t_us=now_us, instance=args[0], action=args[1],
                                                serial=self._serials[kind]))
        self.runner.actions.clear()

    def _publish(self, now_us, t) -> None:
        if self.runner is not None:
            self.bus.publish(mission_status(now_us, self.runner, self._mission_version))
        if t is not None:
            t.t_us = now_us
            self.bus.publish(t)
