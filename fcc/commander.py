"""Commander: arming, flight modes and the landed state -- one state machine.

Ground stations ask (arm, take off, land, change mode); the commander
decides, checks, and publishes :class:`VehicleStatus`. It never computes
setpoints: the navigator turns the mode into targets.

Pre-arm checks: 3-D GPS fix, attitude estimate converged, position estimate
valid. Home is first set when the position estimate becomes valid (so a
ground station sees HOME_POSITION before arming, as MAVSDK's health check
wants) and again at arming, unless a ground station set it (DO_SET_HOME).
After touching down in a landing (LAND, RTL, or a mission's land item) the
vehicle disarms itself.

A failed task (fcc/task_faults.py, the TaskFault topic) is a failsafe like
the others: LAND or worse switches to LAND (the fallback tasks fly it when
the failed task is in the control chain), STOP disarms at once; arming is
refused until reboot, and so is any mode change while the fallback flies.
"""
from __future__ import annotations

import math

from fcc.land_detector import LandDetector
from fcc.task_faults import Reaction
from fcc.topics import (FallbackState, HealthStatus, HomeRequest, Mission, NavRequest, NavTarget,
                        OffboardSetpoint, SensorBattery, SensorGps, TaskFault, VehicleAttitude,
                        VehicleLocalPosition, VehicleStatus)
from vocab.params import Param
from vocab import modes

SEV_EMERGENCY, SEV_CRITICAL, SEV_WARNING, SEV_NOTICE, SEV_INFO = 0, 2, 4, 5, 6
MAV_STATE_CRITICAL, MAV_STATE_EMERGENCY, MAV_STATE_TERMINATION = 5, 6, 7
AVAILABLE = (modes.LOITER, modes.LAND, modes.TAKEOFF, modes.RTL, modes.MISSION, modes.OFFBOARD)
ON_GROUND, IN_AIR, TAKEOFF, LANDING = 1, 2, 3, 4

PARAMS = (
    Param("COM_TKO_ALT", 2.5, 0.5, 500.0, "Default take-off altitude above home when none is given (m)"),
    Param("COM_DISARM_LAND", 1.0, 0.0, 20.0, "Disarm this long after landing is detected (s); 0 = at once"),
)


# failsafe cause -> (STATUSTEXT, mode): the multirotor's; a vehicle class may replace entries
FAILSAFE_ACTIONS = {
    "battery_critical": ("Critical battery: landing here", modes.LAND),
    "gps_lost": ("GPS lost: landing on attitude and baro", modes.LAND),
}


class Commander:
    """``land_detector``: the vehicle class's (``observe(bus, now_us, armed) -> landed``, ``landed``,
    ``ground_contact``, ``reset``, ``configure``), the multirotor's by default; ``failsafe_actions``:
    the class's replacements for FAILSAFE_ACTIONS entries."""

    def __init__(self, bus, params, land_detector=None, failsafe_actions=None, extra_modes=()):
        self.bus = bus
        self.extra_modes = tuple(extra_modes)        # modes the vehicle class adds (a fixed-wing's PARABOLA)
        self.land_detector = land_detector or LandDetector(params)
        self.failsafe_actions = FAILSAFE_ACTIONS | dict(failsafe_actions or {})
        self.configure(params)
        self.armed = False
        self.mode = modes.LOITER
        self.home = None
        self.home_from_gcs = False
        self.takeoff_alt = params["COM_TKO_ALT"]
        self._landed_since = None
        self._request_serial = 0
        self._home_serial = 0
        self.first_takeoff = None     # where the vehicle first armed: the emergency return point (seed 004)
        self.failsafe = ""
        self._triggered = set()
        self.system_status = 0

    def configure(self, p) -> None:
        self.land_detector.configure(p)
        self.bat_low_cell = p["BAT_LOW_CELL"] if p["FS_BAT_ENABLE"] else 0.0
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
        bat = self.bus.get(SensorBattery)
        if bat is not None and bat.cells and bat.voltage / bat.cells < self.bat_low_cell:
            return f"battery low ({bat.voltage:.2f} V)"
        health = self.bus.get(HealthStatus)
        if health is not None and health.imu_lost:
            return "IMU not responding"
        fault = self.bus.get(TaskFault)
        if fault is not None and fault.reaction >= Reaction.LAND:
            return f"task {fault.task} failed (reboot to clear)"
        return None

    def arm(self, force: bool = False):
        if self.armed:
            return True, "already armed"
        failure = None if force else self.prearm_failure()
        if failure:
            self.bus.emit(SEV_CRITICAL, f"Arming denied: {failure}")
            return False, failure
        if not self.home_from_gcs:
            self._home_here()
        if self.first_takeoff is None and self.home is not None:
            self.first_takeoff = self.home[:3]
        self.failsafe = ""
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
        self._triggered.clear()
        if self.system_status != MAV_STATE_TERMINATION:
            self.system_status = 0
        self.bus.emit(SEV_INFO, "Disarmed")
        return True, ""

    def takeoff(self, altitude: float | None = None):
        if not self.armed:
            return False, "not armed"
        if self._fallback_flies():
            return False, "a control task failed: the fallback is landing"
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

    def _fallback_flies(self) -> bool:
        """A failed control task: fcc/multirotor/control/fallback.py flies the landing."""
        fault = self.bus.get(TaskFault)
        return fault is not None and fault.reaction >= Reaction.DESCEND

    def set_mode(self, main: int, sub: int):
        wanted = (main, sub)
        if wanted not in AVAILABLE + self.extra_modes:
            return False, f"mode {modes.name(main, sub)} not available"
        if self._fallback_flies() and self.armed:
            return False, "a control task failed: the fallback is landing"
        if wanted == modes.TAKEOFF:
            return self.takeoff()
        if wanted in (modes.LAND, modes.RTL) and not self.armed:
            return False, "not armed"
        if wanted == modes.MISSION and not self._have_mission():
            return False, "no mission uploaded"
        if wanted == modes.OFFBOARD and not self._offboard_alive():
            return False, "no offboard setpoints"
        self._set_mode(wanted)
        return True, ""

    def _offboard_alive(self) -> bool:
        sp = self.bus.get(OffboardSetpoint)
        return sp is not None and sp.valid

    def start_mission(self):
        if not self._have_mission():
            return False, "no mission uploaded"
        self._set_mode(modes.MISSION)
        return True, ""

    def _have_mission(self) -> bool:
        mission = self.bus.get(Mission)
        return mission is not None and len(mission.items) > 0

    def reposition(self, x: float, y: float, z: float, yaw: float, speed: float):
        """Go to a point and hold there (MAV_CMD_DO_REPOSITION: PX4 switches to hold)."""
        if not self.armed or self.land_detector.landed:
            return False, "not flying"
        if self._fallback_flies():
            return False, "a control task failed: the fallback is landing"
        self._set_mode(modes.LOITER)
        self._request("reposition", x=x, y=y, z=z, yaw=yaw, speed=speed)
        return True, ""

    def change_speed(self, speed: float):
        if not (speed <= 0 or 0.1 <= speed <= 30.0):
            return False, f"speed {speed:g} m/s outside 0.1..30"
        self._request("speed", speed=speed)
        return True, ""

    def set_home(self, x: float | None = None, y: float | None = None, z: float | None = None):
        """DO_SET_HOME: here (no arguments) or the given local point."""
        if x is None:
            if not self._home_here():
                return False, "no position estimate"
        else:
            yaw = self.home[3] if self.home else 0.0
            self.home = (x, y, z, yaw)
        self.home_from_gcs = True
        self.bus.emit(SEV_INFO, "Home set")
        return True, ""

    def _mission_home(self) -> None:
        """A mission's DO_SET_HOME (via the navigator)."""
        req = self.bus.get(HomeRequest)
        if req is None or req.serial == self._home_serial:
            return
        self._home_serial = req.serial
        if math.isnan(req.x):
            self.set_home()
        else:
            self.set_home(req.x, req.y, req.z)

    def _home_here(self) -> bool:
        pos = self.bus.get(VehicleLocalPosition)
        att = self.bus.get(VehicleAttitude)
        if pos is None or att is None or not (pos.xy_valid and pos.z_valid):
            return False
        self.home = (pos.x, pos.y, pos.z, att.yaw)
        return True

    def _request(self, kind: str, **fields) -> None:
        self._request_serial += 1
        values = dict(x=math.nan, y=math.nan, z=math.nan, yaw=math.nan, speed=0.0)
        values.update(fields)
        self.bus.publish(NavRequest(kind=kind, serial=self._request_serial, **values))

    def _set_mode(self, mode) -> None:
        if mode != self.mode:
            self.mode = mode
            self.bus.emit(SEV_INFO, f"Mode {modes.name(*mode)}")

    # -- the periodic task --

    def update(self, now_us: int) -> None:
        landed = self.land_detector.observe(self.bus, now_us, self.armed)
        fallback = self.bus.get(FallbackState) if self._fallback_flies() else None
        if fallback is not None:     # its detector knows the take-over's braking is no touchdown
            landed = fallback.landed
        if self.home is None:
            self._home_here()
        self._mission_home()
        if self.armed:
            self._failsafes(landed)
        if self.armed:              # again: a failsafe (IMU lost) may just have disarmed
            self._auto_transitions(now_us, landed)
        self.bus.publish(self._status(now_us, landed))

    # -- failsafes: each cause acts once per flight; a later mode change by a
    # ground station (link back) takes over, as ArduPilot and PX4 allow --

    def _failsafes(self, landed: bool) -> None:
        self._task_fault()
        h = self.bus.get(HealthStatus)
        if h is None or not self.armed:
            return
        if h.imu_lost:
            self._trigger("imu_lost", "IMU lost: motors stopped", SEV_EMERGENCY, MAV_STATE_TERMINATION, None)
            self.disarm(force=True)
            return
        if landed:
            return
        if h.battery_critical:
            self._act("battery_critical", SEV_EMERGENCY, MAV_STATE_EMERGENCY)
        elif h.battery_low:
            self._trigger("battery_low", "Low battery: returning to the take-off point", SEV_CRITICAL, MAV_STATE_CRITICAL,
                          modes.RTL)
        if h.gcs_lost:
            self._trigger("gcs_lost", "GCS link lost: emergency return", SEV_CRITICAL, MAV_STATE_CRITICAL,
                          modes.RTL)
        if h.gps_lost:
            self._act("gps_lost", SEV_EMERGENCY, MAV_STATE_EMERGENCY)
        if h.fence_breach:
            self._trigger("geofence", "Geofence breach: returning", SEV_CRITICAL, MAV_STATE_CRITICAL, modes.RTL)

    def _act(self, cause: str, severity: int, state: int) -> None:
        text, mode = self.failsafe_actions[cause]
        self._trigger(cause, text, severity, state, mode)

    def _task_fault(self) -> None:
        """A failed task: its STATUSTEXT went out from fcc/task_faults.py (this
        very module may be the one that failed), so no text here."""
        fault = self.bus.get(TaskFault)
        if fault is None or fault.reaction < Reaction.LAND:
            return
        cause = f"task_fault:{Reaction(fault.reaction).name.lower()}"     # a worse reaction acts again
        if fault.reaction >= Reaction.STOP:
            self._trigger(cause, None, SEV_EMERGENCY, MAV_STATE_TERMINATION, None)
            self.disarm(force=True)
            return
        state = MAV_STATE_EMERGENCY if fault.reaction >= Reaction.DESCEND else MAV_STATE_CRITICAL
        self._trigger(cause, None, SEV_CRITICAL, state, modes.LAND)

    def _trigger(self, cause: str, text: str | None, severity: int, state: int, mode) -> None:
        if cause in self._triggered:
            return
        self._triggered.add(cause)
        if mode == modes.LAND and self.mode == modes.LAND:
            mode = None                 # already landing: a worse cause doesn't restart it
        if mode == modes.RTL and (self.failsafe in ("battery_critical", "gps_lost")
                                  or self.failsafe.startswith("task_fault")):
            mode = None                 # landing in place beats returning
        self.failsafe = cause
        self.system_status = max(self.system_status, state)
        if text is not None:
            self.bus.emit(severity, text)
        if mode is not None:
            self._set_mode(mode)

    def _auto_transitions(self, now_us: int, landed: bool) -> None:
        target = self.bus.get(NavTarget)
        if self.mode == modes.OFFBOARD and not self._offboard_alive():
            self.bus.emit(SEV_WARNING, "Offboard lost: holding position")
            self._set_mode(modes.LOITER)
        if self.mode == modes.TAKEOFF and target is not None and target.reached:
            self.bus.emit(SEV_INFO, "Takeoff complete")
            self._set_mode(modes.LOITER)
        if self.mode in (modes.PARABOLA, modes.TRACK) and target is not None and target.reached:
            self._set_mode(modes.LOITER)
        if landed and (self._fallback_flies() or target is not None and target.landing):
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
        target = self.bus.get(NavTarget)
        if self.mode == modes.LAND or self._fallback_flies() or (target is not None and target.landing):
            return LANDING
        return IN_AIR

    def _return_point(self):
        """RTL goes home; an emergency return goes to the first take-off position."""
        if self.failsafe in ("battery_low", "gcs_lost") and self.first_takeoff is not None:
            return self.first_takeoff
        return self.home[:3] if self.home else (math.nan,) * 3

    def _status(self, now_us: int, landed: bool) -> VehicleStatus:
        hx, hy, hz, hyaw = self.home if self.home else (math.nan,) * 4
        rx, ry, rz = self._return_point()
        health = self.bus.get(HealthStatus)
        return VehicleStatus(
            t_us=now_us, armed=self.armed, main_mode=self.mode[0], sub_mode=self.mode[1],
            landed_state=self._landed_state(landed), ground_contact=self.land_detector.ground_contact,
            home_x=hx, home_y=hy, home_z=hz, home_yaw=hyaw, home_valid=self.home is not None,
            takeoff_alt=self.takeoff_alt, prearm_ok=self.armed or self.prearm_failure() is None,
            return_x=rx, return_y=ry, return_z=rz, failsafe=self.failsafe, system_status=self.system_status,
            battery_ok=not (health and (health.battery_low or health.battery_critical)))
