"""Offboard control: SET_POSITION_TARGET_LOCAL_NED from a companion computer.

The type mask picks what is commanded (POSITION_TARGET_TYPEMASK: a set bit
means 'ignore'); position, velocity and acceleration may be mixed.
Acceleration setpoints bypass the position loop and go straight to the FL
controller (seed 004: the vision computer sends A_cmd). Frames: LOCAL_NED,
and BODY_NED (vectors rotated by the heading; a position is an offset from
where the vehicle is). Like PX4, OFFBOARD can only be entered while
setpoints are flowing, and when they stop for OFB_TIMEOUT -- in the
sender's own clock, so a wall-clock client at any speed-up is judged
fairly -- the vehicle falls back to hold.

A commanded component must be finite and within OFB_LIMIT (1e5: m, m/s,
m/s^2, rad, rad/s); a setpoint with one beyond is dropped and counted
(``rejected``), as a malformed message would be -- passed on, an inf would
be refused by the control chain as a task fault, i.e. an emergency landing
ordered by a bad packet. NaN in a commanded field means 'not commanded',
as PX4 reads it.
"""
from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc.commander import SEV_WARNING  # noqa: E402
from fcc.model import lld_to_ned  # noqa: E402
from fcc.topics import OffboardSetpoint, VehicleAttitude, VehicleLocalPosition  # noqa: E402
from vocab.params import Param  # noqa: E402

PARAMS = (
    Param("OFB_TIMEOUT", 0.5, 0.05, 10.0, "Offboard setpoint timeout, in the sender's clock (s)"),
)
NAN = math.nan
OFB_LIMIT = 1e5
FRAMES = (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_NED)


def _pick(mask: int, bits, values):
    return tuple(NAN if mask & bit else v for bit, v in zip(bits, values))


class OffboardService:
    def __init__(self, bus, params):
        self.bus = bus
        self.timeout_us = int(params["OFB_TIMEOUT"] * 1e6)
        self.rejected = 0
        self._last = None        # (endpoint, its clock at the last setpoint)

    def configure(self, p) -> None:
        self.timeout_us = int(p["OFB_TIMEOUT"] * 1e6)

    def register(self, router) -> None:
        router.register("SET_POSITION_TARGET_LOCAL_NED", self.handle)
        router.add_ticker(self.tick)

    def handle(self, msg, ep) -> None:
        att = self.bus.get(VehicleAttitude)
        pos = self.bus.get(VehicleLocalPosition)
        if msg.coordinate_frame not in FRAMES or att is None or pos is None:
            self.rejected += 1
            return
        m = msg.type_mask
        x, y, z = _pick(m, (1, 2, 4), (msg.x, msg.y, msg.z))
        vx, vy, vz = _pick(m, (8, 16, 32), (msg.vx, msg.vy, msg.vz))
        ax, ay, az = _pick(m, (64, 128, 256), (msg.afx, msg.afy, msg.afz))
        yaw, = _pick(m, (1024,), (msg.yaw,))
        yaw_rate, = _pick(m, (2048,), (msg.yaw_rate,))
        if any(v == v and not abs(v) <= OFB_LIMIT for v in (x, y, z, vx, vy, vz, ax, ay, az, yaw, yaw_rate)):
            self.rejected += 1
            return
        if msg.coordinate_frame == mavlink.MAV_FRAME_BODY_NED:
            x, y = lld_to_ned(x, y, att.yaw)
            x, y, z = x + pos.x, y + pos.y, z + pos.z
            vx, vy = lld_to_ned(vx, vy, att.yaw)
            ax, ay = lld_to_ned(ax, ay, att.yaw)
        self._last = (ep, ep.now_us())
        self.bus.publish(OffboardSetpoint(t_us=pos.t_us, x=x, y=y, z=z, vx=vx, vy=vy, vz=vz, ax=ax, ay=ay,
                                          az=az, yaw=yaw, yaw_rate=yaw_rate, valid=True))

    def tick(self, now_us: int) -> None:
        if self._last is None:
            return
        ep, t = self._last
        if ep.now_us() - t > self.timeout_us:
            self._last = None
            sp = self.bus.get(OffboardSetpoint)
            sp.valid = False
            self.bus.emit(SEV_WARNING, "Offboard setpoints lost")
