"""Telemetry streams: which message, how often, built from which topics.

A stream's rate is in the clock of the endpoint it goes to (DESIGN.md,
'Time'): a real ground station gets 1 Hz heartbeats in its own seconds at
any speed-up; a scripted one on the sim clock gets them per sim second.
Units convert to MAVLink's (degE7, mm, cdeg, cm/s) only here.
"""
from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc import modes  # noqa: E402
from fcc.estimation.position import global_from_local  # noqa: E402
from fcc.topics import VehicleAttitude, VehicleLocalPosition, VehicleStatus  # noqa: E402

MAV_STATE_STANDBY, MAV_STATE_ACTIVE = 3, 4
BASE_CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
BASE_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def statustext(severity: int, text: str):
    return mavlink.MAVLink_statustext_message(severity, text.encode()[:50])


class Stream:
    """One periodic message; ``build()`` returns it, or None when it has nothing to say."""

    def __init__(self, name: str, rate_hz: float, build):
        self.name = name
        self.period_us = int(1e6 / rate_hz) if rate_hz > 0 else 0
        self.build = build
        self._next = {}

    def send_if_due(self, ep) -> None:
        if not self.period_us:
            return
        now = ep.now_us()
        due = self._next.get(ep, 0)
        if now < due:
            return
        self._next[ep] = due + self.period_us if now - due < self.period_us else now + self.period_us
        msg = self.build()
        if msg is not None:
            ep.send(msg)


class Telemetry:
    """Builders for the standard streams, reading the latest topics."""

    def __init__(self, bus, mav_type: int, boot_clock):
        self.bus = bus
        self.mav_type = mav_type
        self.boot_ms = lambda: boot_clock() // 1000

    def streams(self) -> list[Stream]:
        return [
            Stream("HEARTBEAT", 1.0, self.heartbeat),
            Stream("ATTITUDE", 10.0, self.attitude),
            Stream("LOCAL_POSITION_NED", 10.0, self.local_position),
            Stream("GLOBAL_POSITION_INT", 5.0, self.global_position),
            Stream("EXTENDED_SYS_STATE", 2.0, self.extended_sys_state),
        ]

    def heartbeat(self):
        st = self.bus.get(VehicleStatus)
        armed = bool(st and st.armed)
        custom = modes.encode(st.main_mode, st.sub_mode) if st else modes.encode(*modes.LOITER)
        return mavlink.MAVLink_heartbeat_message(
            self.mav_type, mavlink.MAV_AUTOPILOT_GENERIC, BASE_CUSTOM | (BASE_ARMED if armed else 0),
            custom, MAV_STATE_ACTIVE if armed else MAV_STATE_STANDBY, 3)

    def attitude(self):
        a = self.bus.get(VehicleAttitude)
        if a is None:
            return None
        return mavlink.MAVLink_attitude_message(self.boot_ms(), a.roll, a.pitch, a.yaw, a.p, a.q, a.r)

    def local_position(self):
        p = self.bus.get(VehicleLocalPosition)
        if p is None:
            return None
        return mavlink.MAVLink_local_position_ned_message(self.boot_ms(), p.x, p.y, p.z, p.vx, p.vy, p.vz)

    def global_position(self):
        p = self.bus.get(VehicleLocalPosition)
        a = self.bus.get(VehicleAttitude)
        st = self.bus.get(VehicleStatus)
        if p is None or a is None or not p.xy_valid:
            return None
        lat, lon, alt = global_from_local(p.x, p.y, p.z, p.ref_lat, p.ref_lon, p.ref_alt)
        home_z = st.home_z if st and st.home_valid else 0.0
        hdg = int(round(math.degrees(a.yaw) % 360.0 * 100)) % 36000
        return mavlink.MAVLink_global_position_int_message(
            self.boot_ms(), int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
            int(round((home_z - p.z) * 1000)), int(round(p.vx * 100)), int(round(p.vy * 100)),
            int(round(p.vz * 100)), hdg)

    def extended_sys_state(self):
        st = self.bus.get(VehicleStatus)
        landed = st.landed_state if st else 0
        return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)
