"""Navigator: turns the commander's mode into a target for guidance.

TAKEOFF climbs straight up from where the vehicle stands to the take-off
altitude above home and reports ``reached``; LOITER holds (after a take-off,
the take-off point; otherwise where the mode began); LAND holds the
horizontal position and descends by velocity, fast above NAV_LAND_ALT and
slowly for the touchdown. On the ground the target follows the vehicle.
"""
from __future__ import annotations

import math

from fcc import modes
from fcc.commander import ON_GROUND
from fcc.params import Param
from fcc.topics import NavTarget, VehicleAttitude, VehicleLocalPosition, VehicleStatus

NAN = math.nan

PARAMS = (
    Param("NAV_CRUISE", 5.0, 0.5, 20.0, "Horizontal cruise speed (m/s)"),
    Param("NAV_VUP_MAX", 3.0, 0.5, 10.0, "Maximum climb speed (m/s)"),
    Param("NAV_VDN_MAX", 1.5, 0.3, 5.0, "Maximum descent speed (m/s)"),
    Param("NAV_TKO_SPEED", 1.5, 0.3, 5.0, "Take-off climb speed (m/s)"),
    Param("NAV_LAND_SPEED", 0.5, 0.1, 2.0, "Final landing descent speed (m/s)"),
    Param("NAV_LAND_SPD_HI", 1.5, 0.2, 5.0, "Landing descent speed above NAV_LAND_ALT (m/s)"),
    Param("NAV_LAND_ALT", 4.0, 0.5, 50.0, "Altitude above home where landing slows down (m)"),
    Param("NAV_ACC_RAD_V", 0.3, 0.05, 5.0, "Vertical acceptance radius (m)"),
)


class Navigator:
    def __init__(self, bus, params):
        self.bus = bus
        self.configure(params)
        self._mode = None
        self._target = None

    def configure(self, p) -> None:
        self.cruise = p["NAV_CRUISE"]
        self.v_up = p["NAV_VUP_MAX"]
        self.v_down = p["NAV_VDN_MAX"]
        self.tko_speed = p["NAV_TKO_SPEED"]
        self.land_speed = p["NAV_LAND_SPEED"]
        self.land_speed_hi = p["NAV_LAND_SPD_HI"]
        self.land_alt = p["NAV_LAND_ALT"]
        self.acc_rad_v = p["NAV_ACC_RAD_V"]

    def update(self, now_us: int) -> None:
        status = self.bus.get(VehicleStatus)
        pos = self.bus.get(VehicleLocalPosition)
        att = self.bus.get(VehicleAttitude)
        if status is None or pos is None or att is None:
            return
        mode = (status.main_mode, status.sub_mode)
        if not status.armed or (status.landed_state == ON_GROUND and mode != modes.TAKEOFF):
            self._mode = None
            target = self._hold(pos, att.yaw)
        elif mode != self._mode:
            target = self._enter(mode, status, pos, att)
            self._mode = mode
        else:
            target = self._target
        if mode == modes.LAND and target is not None:
            target.vz = self._land_speed(status, pos)
        if mode == modes.TAKEOFF and target is not None:
            target.reached = abs(pos.z - target.z) < self.acc_rad_v
        self._target = target
        target.t_us = now_us
        self.bus.publish(target)

    def _enter(self, mode, status, pos, att) -> NavTarget:
        previous = self._target
        if mode == modes.TAKEOFF:
            return self._make(pos.x, pos.y, status.home_z - status.takeoff_alt, att.yaw, up=self.tko_speed)
        if mode == modes.LOITER and self._mode == modes.TAKEOFF and previous is not None:
            return self._make(previous.x, previous.y, previous.z, previous.yaw)
        if mode == modes.LAND:
            target = self._make(pos.x, pos.y, NAN, att.yaw)
            target.vz = self._land_speed(status, pos)
            return target
        return self._hold(pos, att.yaw)

    def _land_speed(self, status, pos) -> float:
        height = status.home_z - pos.z
        return self.land_speed_hi if height > self.land_alt else self.land_speed

    def _hold(self, pos, yaw) -> NavTarget:
        return self._make(pos.x, pos.y, pos.z, yaw)

    def _make(self, x, y, z, yaw, up=None) -> NavTarget:
        return NavTarget(x=x, y=y, z=z, vx=0.0, vy=0.0, vz=0.0, yaw=yaw, speed_h=self.cruise,
                         speed_up=self.v_up if up is None else up, speed_down=self.v_down, reached=False)
