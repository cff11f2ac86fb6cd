"""Commander: arming, flight modes and the landed state -- one state machine.

Ground stations ask (arm, take off, land, change mode); the commander
decides, checks, and publishes :class:`VehicleStatus`. It never computes
setpoints: the navigator turns the mode into targets.

Pre-arm checks: 3-D GPS fix, attitude estimate converged, position estimate
valid. Home is the estimated position at arming (ArduPilot and PX4 do the
same). After a landing is detected in LAND the vehicle disarms itself.
"""
from __future__ import annotations

import math

from fcc import modes
from fcc.land_detector import LandDetector
from fcc.params import Param
from fcc.topics import (AttitudeSetpoint, NavTarget, SensorGps, VehicleAttitude,
                        VehicleLocalPosition, VehicleStatus)

SEV_CRITICAL, SEV_WARNING, SEV_NOTICE, SEV_INFO = 2, 4, 5, 6
ON_GROUND, IN_AIR, TAKEOFF, LANDING = 1, 2, 3, 4

PARAMS = (
    Param("COM_TKO_ALT", 2.5, 0.5, 500.0, "Default take-off altitude above home when none is given (m)"),
    Param("COM_DISARM_LAND", 1.0, 0.0, 20.0, "Disarm this long after landing is detected (s); 0 = at once"),
)


class Commander:
    def __init__(self, bus, params):
        self.bus = bus
        self.land_detector = LandDetector(params)
        self.configure(params)
        self.armed = False
        self.mode = modes.LOITER
        self.home = None
        self.takeoff_alt = params["COM_TKO_ALT"]
        self._landed_since = None

    def configure(self, p) -> None:
        self.land_detector.configure(p)
        self.default_takeoff_alt = p["COM_TKO_ALT"]
        self.disarm_delay_us = int(p["COM_DISARM_LAND"] * 1e6)

    # -- requests from ground stations: each returns (accepted, reason) --

    def prearm_failure(self) -> str | None:
        gps = self.bus.get(SensorGps)
        att = self.bus.get(VehicleAttitude)
        pos = self.bus.get(VehicleLocalPosition)
        if gps is None or gps.fix_type < 3:
            return "no 3D GPS fix"
        if att is None or not att.converged:
            return "attitude estimate not converged"
        if pos is None or not (pos.xy_valid and pos.z_valid):
            return "position estimate not valid"
        return None

    def arm(self, force: bool = False):
        if self.armed:
            return True, "already armed"
        failure = None if force else self.prearm_failure()
        if failure:
            self.bus.emit(SEV_CRITICAL, f"Arming denied: {failure}")
            return False, failure
        pos = self.bus.get(VehicleLocalPosition)
        att = self.bus.get(VehicleAttitude)
        self.home = (pos.x, pos.y, pos.z, att.yaw) if pos and att else (0.0, 0.0, 0.0, 0.0)
        self.armed = True
        self.land_detector.reset()
        self.mode = modes.LOITER
        self.bus.emit(SEV_INFO, "Armed")
        return True, ""

    def disarm(self, force: bool = False):
        if not self.armed:
            return True, "already disarmed"
        if not force and not self.land_detector.landed:
            return False, "not landed (use force to disarm in flight)"
        self.armed = False
        self.mode = modes.LOITER
        self.bus.emit(SEV_INFO, "Disarmed")
        return True, ""

    def takeoff(self, altitude: float | None = None):
        if not self.armed:
            return False, "not armed"
        if altitude is not None and not (0.5 <= altitude <= 500.0):
            return False, f"take-off altitude {altitude:g} m outside 0.5..500 m"
        self.takeoff_alt = self.default_takeoff_alt if altitude is None else altitude
        self._set_mode(modes.TAKEOFF)
        return True, ""

    def land(self):
        if not self.armed:
            return False, "not armed"
        self._set_mode(modes.LAND)
        return True, ""

    def set_mode(self, main: int, sub: int):
        wanted = (main, sub)
        if wanted not in (modes.LOITER, modes.LAND, modes.TAKEOFF):
            return False, f"mode {modes.name(main, sub)} not available"
        if wanted == modes.TAKEOFF:
            return self.takeoff()
        if wanted == modes.LAND:
            return self.land()
        self._set_mode(wanted)
        return True, ""

    def _set_mode(self, mode) -> None:
        if mode != self.mode:
            self.mode = mode
            self.bus.emit(SEV_INFO, f"Mode {modes.name(*mode)}")

    # -- the periodic task --

    def update(self, now_us: int) -> None:
        pos = self.bus.get(VehicleLocalPosition)
        sp = self.bus.get(AttitudeSetpoint)
        thrust = sp.thrust if sp else 0.0
        vz = pos.vz if pos else 0.0
        landed = self.land_detector.update(now_us, self.armed, thrust, vz)
        if self.armed:
            self._auto_transitions(now_us, landed)
        self.bus.publish(self._status(now_us, landed))

    def _auto_transitions(self, now_us: int, landed: bool) -> None:
        target = self.bus.get(NavTarget)
        if self.mode == modes.TAKEOFF and target is not None and target.reached:
            self.bus.emit(SEV_INFO, "Takeoff complete")
            self._set_mode(modes.LOITER)
        if landed and self.mode == modes.LAND:
            if self._landed_since is None:
                self._landed_since = now_us
                self.bus.emit(SEV_INFO, "Landing detected")
            if now_us - self._landed_since >= self.disarm_delay_us:
                self._landed_since = None
                self.disarm(force=True)
        else:
            self._landed_since = None

    def _landed_state(self, landed: bool) -> int:
        if not self.armed or landed:
            return ON_GROUND
        if self.mode == modes.TAKEOFF:
            return TAKEOFF
        if self.mode == modes.LAND:
            return LANDING
        return IN_AIR

    def _status(self, now_us: int, landed: bool) -> VehicleStatus:
        hx, hy, hz, hyaw = self.home if self.home else (math.nan,) * 4
        return VehicleStatus(
            t_us=now_us, armed=self.armed, main_mode=self.mode[0], sub_mode=self.mode[1],
            landed_state=self._landed_state(landed), ground_contact=self.land_detector.ground_contact,
            home_x=hx, home_y=hy, home_z=hz, home_yaw=hyaw, home_valid=self.home is not None,
            takeoff_alt=self.takeoff_alt)
