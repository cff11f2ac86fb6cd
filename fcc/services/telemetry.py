"""Telemetry streams: which message, how often, built from which topics.

A stream's rate is in the clock of the endpoint it goes to (DESIGN.md,
'Time'): a real ground station gets 1 Hz heartbeats in its own seconds at
any speed-up; a scripted one on the sim clock gets them per sim second.
Rates are per endpoint, as MAVLink's SET_MESSAGE_INTERVAL is per link.
Units convert to MAVLink's (degE7, mm, cdeg, cm/s) only here.
"""
from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc.topics import (ActuatorControls, AirData, AttitudeSetpoint, NavTarget, SensorBaro, SensorBattery,  # noqa: E402
                        SensorGps, SensorImu, SensorMag, TaskFault, TrajectorySetpoint, VehicleAttitude,
                        VehicleLocalPosition, VehicleStatus)
from vocab import modes  # noqa: E402
from vocab.geodesy import ned_to_geodetic  # noqa: E402

MAV_STATE_STANDBY, MAV_STATE_ACTIVE = 3, 4
BASE_CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
BASE_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
UINT16_MAX = 65535
FLIGHT_SW_VERSION = 0x00010000     # 0.1.0, MAVLink's major.minor.patch.type byte layout
UID = 0x5053594E                   # 'PSYN': fixed, so a client's per-vehicle caches stay valid
SENSOR_TIMEOUT_US = 500_000

S = mavlink  # MAV_SYS_STATUS_SENSOR bits
SENSORS = {  # bit -> topic whose freshness is its health
    S.MAV_SYS_STATUS_SENSOR_3D_GYRO: SensorImu, S.MAV_SYS_STATUS_SENSOR_3D_ACCEL: SensorImu,
    S.MAV_SYS_STATUS_SENSOR_3D_MAG: SensorMag, S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE: SensorBaro,
    S.MAV_SYS_STATUS_SENSOR_GPS: SensorGps,
}
CONTROL_BITS = (S.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                | S.MAV_SYS_STATUS_SENSOR_YAW_POSITION | S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                | S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                | S.MAV_SYS_STATUS_AHRS | S.MAV_SYS_STATUS_LOGGING)
PREARM = S.MAV_SYS_STATUS_PREARM_CHECK
BATTERY_BIT = S.MAV_SYS_STATUS_SENSOR_BATTERY


def statustext(severity: int, text: str):
    return mavlink.MAVLink_statustext_message(severity, text.encode()[:50])


class Stream:
    """One periodic message; ``build()`` returns it, or None when it has nothing to say."""

    def __init__(self, msg_id: int, rate_hz: float, build):
        self.msg_id = msg_id
        self.default_us = int(1e6 / rate_hz) if rate_hz > 0 else 0
        self.build = build
        self._period = {}
        self._next = {}

    def interval_us(self, ep) -> int:
        return self._period.get(ep, self.default_us)

    def set_interval(self, ep, interval_us: int) -> None:
        """SET_MESSAGE_INTERVAL semantics: 0 = default rate, -1 = off."""
        self._period[ep] = self.default_us if interval_us == 0 else max(0, interval_us)
        self._next[ep] = ep.now_us()
        ep.next_stream_us = 0            # the router looks at every stream again

    def send_if_due(self, ep, now: int) -> float:
        """``now``: the endpoint's clock (read once per endpoint per run of
        the streams task). Returns when this stream is next due (inf: off)."""
        period = self._period.get(ep, self.default_us)
        if period <= 0:
            return math.inf
        due = self._next.get(ep, 0)
        if now < due:
            return due
        due = due + period if now - due < period else now + period
        self._next[ep] = due
        msg = self.build()
        if msg is not None:
            ep.send(msg)
        return due


class Telemetry:
    """Builders for the standard streams, reading the latest topics.

    ``load`` and ``comm_errors`` are callables the app provides (scheduler
    load 0..1, count of malformed frames and drops on all links).
    """

    def __init__(self, bus, mav_type: int, boot_clock, load=lambda: 0.0, comm_errors=lambda: 0):
        self.bus = bus
        self.mav_type = mav_type
        self.clock = boot_clock
        self.load = load
        self.comm_errors = comm_errors

    def boot_ms(self) -> int:
        return self.clock() // 1000

    def streams(self) -> list[Stream]:
        m = mavlink
        return [
            Stream(m.MAVLINK_MSG_ID_HEARTBEAT, 1.0, self.heartbeat),
            Stream(m.MAVLINK_MSG_ID_SYS_STATUS, 1.0, self.sys_status),
            Stream(m.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 1.0, self.extended_sys_state),
            Stream(m.MAVLINK_MSG_ID_ATTITUDE, 10.0, self.attitude),
            Stream(m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, 10.0, self.attitude_quaternion),
            Stream(m.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 10.0, self.local_position),
            Stream(m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 5.0, self.global_position),
            Stream(m.MAVLINK_MSG_ID_GPS_RAW_INT, 2.0, self.gps_raw),
            Stream(m.MAVLINK_MSG_ID_VFR_HUD, 4.0, self.vfr_hud),
            Stream(m.MAVLINK_MSG_ID_HOME_POSITION, 0.5, self.home_position),
            Stream(m.MAVLINK_MSG_ID_BATTERY_STATUS, 0.5, self.battery_status),
            Stream(m.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT, 2.0, self.nav_controller_output),
        ]

    def heartbeat(self):
        st = self.bus.get(VehicleStatus)
        armed = bool(st and st.armed)
        custom = modes.encode(st.main_mode, st.sub_mode) if st else modes.encode(*modes.LOITER)
        state = st.system_status if st and st.system_status else (MAV_STATE_ACTIVE if armed else MAV_STATE_STANDBY)
        return mavlink.MAVLink_heartbeat_message(
            self.mav_type, mavlink.MAV_AUTOPILOT_GENERIC, BASE_CUSTOM | (BASE_ARMED if armed else 0),
            custom, state, 3)

    def _sensor_health(self) -> tuple[int, int]:
        now = self.clock()
        present = healthy = 0
        for bit, topic in SENSORS.items():
            msg = self.bus.get(topic)
            present |= bit
            if msg is not None and now - msg.t_us < SENSOR_TIMEOUT_US:
                healthy |= bit
        gps = self.bus.get(SensorGps)
        if gps is None or gps.fix_type < 3:
            healthy &= ~S.MAV_SYS_STATUS_SENSOR_GPS
        return present, healthy

    def sys_status(self):
        present, healthy = self._sensor_health()
        att = self.bus.get(VehicleAttitude)
        st = self.bus.get(VehicleStatus)
        present |= CONTROL_BITS | PREARM
        healthy |= CONTROL_BITS if att is not None and att.converged else 0
        if st is not None and st.prearm_ok:
            healthy |= PREARM
        fault = self.bus.get(TaskFault)
        if fault is not None:                     # a failed task's part of the vehicle (fcc/task_faults.py)
            healthy &= ~fault.unhealthy
        errors = min(self.comm_errors(), UINT16_MAX)
        b = self.bus.get(SensorBattery)
        volt, amps, remaining = UINT16_MAX, -1, -1
        if b is not None and not math.isnan(b.voltage):
            present |= BATTERY_BIT
            volt, amps, remaining = int(b.voltage * 1000), _or(b.current * 100, -1), _or(b.remaining * 100, -1)
            if st is None or st.battery_ok:
                healthy |= BATTERY_BIT
        return mavlink.MAVLink_sys_status_message(
            present, present, healthy, min(1000, int(self.load() * 1000)), volt, amps, remaining,
            0, errors, 0, 0, 0, 0)

    def extended_sys_state(self):
        st = self.bus.get(VehicleStatus)
        landed = st.landed_state if st else 0
        return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)

    def attitude(self):
        a = self.bus.get(VehicleAttitude)
        if a is None:
            return None
        return mavlink.MAVLink_attitude_message(self.boot_ms(), a.roll, a.pitch, a.yaw, a.p, a.q, a.r)

    def attitude_quaternion(self):
        a = self.bus.get(VehicleAttitude)
        if a is None:
            return None
        return mavlink.MAVLink_attitude_quaternion_message(self.boot_ms(), a.qw, a.qx, a.qy, a.qz, a.p, a.q, a.r,
                                                           [0.0, 0.0, 0.0, 0.0])

    def local_position(self):
        p = self.bus.get(VehicleLocalPosition)
        if p is None:
            return None
        return mavlink.MAVLink_local_position_ned_message(self.boot_ms(), p.x, p.y, p.z, p.vx, p.vy, p.vz)

    def _global(self, x, y, z):
        p = self.bus.get(VehicleLocalPosition)
        return ned_to_geodetic((p.ref_lat, p.ref_lon, p.ref_alt), x, y, z)

    def _position(self):
        """(local position, status) when a global position exists, else None."""
        p = self.bus.get(VehicleLocalPosition)
        if p is None or not p.xy_valid or p.ref_lat is None:
            return None
        return p, self.bus.get(VehicleStatus)

    def global_position(self):
        have = self._position()
        a = self.bus.get(VehicleAttitude)
        if have is None or a is None:
            return None
        p, st = have
        lat, lon, alt = self._global(p.x, p.y, p.z)
        home_z = st.home_z if st and st.home_valid else 0.0
        return mavlink.MAVLink_global_position_int_message(
            self.boot_ms(), _i32(lat * 1e7), _i32(lon * 1e7), _i32(alt * 1000), _i32((home_z - p.z) * 1000),
            _i16(p.vx * 100), _i16(p.vy * 100), _i16(p.vz * 100), _cdeg(a.yaw))

    def gps_raw(self):
        g = self.bus.get(SensorGps)
        if g is None:
            return None
        speed = math.hypot(g.vn, g.ve)
        cog = _cdeg(math.atan2(g.ve, g.vn)) if speed > 0.2 else UINT16_MAX
        return mavlink.MAVLink_gps_raw_int_message(
            g.t_us, int(g.fix_type), _i32(g.lat_deg * 1e7), _i32(g.lon_deg * 1e7), _i32(g.alt_m * 1000),
            _u16(g.eph * 100), _u16(g.epv * 100), _u16(speed * 100), cog, int(g.satellites))

    def vfr_hud(self):
        have = self._position()
        a = self.bus.get(VehicleAttitude)
        if have is None or a is None:
            return None
        p, _ = have
        ctl = self.bus.get(ActuatorControls)
        _, _, alt = self._global(p.x, p.y, p.z)
        speed = math.hypot(p.vx, p.vy)
        air = self.bus.get(AirData)         # a fixed-wing's pitot; a multirotor reports its ground speed
        throttle = _fit(100 * (ctl.thrust if ctl else 0.0), 0, UINT16_MAX)
        return mavlink.MAVLink_vfr_hud_message(air.tas if air is not None and air.valid else speed, speed, _fit(math.degrees(a.yaw), -10**6, 10**6) % 360, throttle,
                                               alt, -p.vz)

    def home_position(self):
        have = self._position()
        if have is None or have[1] is None or not have[1].home_valid:
            return None
        _, st = have
        lat, lon, alt = self._global(st.home_x, st.home_y, st.home_z)
        yaw = st.home_yaw
        q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        return mavlink.MAVLink_home_position_message(
            _i32(lat * 1e7), _i32(lon * 1e7), _i32(alt * 1000),
            st.home_x, st.home_y, st.home_z, q, 0.0, 0.0, 0.0, self.clock())

    def nav_controller_output(self):
        """Guidance state: bearing and distance to the target, cross-track error."""
        sp = self.bus.get(TrajectorySetpoint)
        target = self.bus.get(NavTarget)
        p = self.bus.get(VehicleLocalPosition)
        att = self.bus.get(AttitudeSetpoint)
        if sp is None or target is None or p is None or att is None:
            return None
        dx, dy = target.x - p.x, target.y - p.y
        dist = 0.0 if math.isnan(dx) else math.hypot(dx, dy)
        bearing = 0 if math.isnan(dx) else int(round(math.degrees(math.atan2(dy, dx)))) % 360
        alt_err = 0.0 if math.isnan(sp.z) else p.z - sp.z
        return mavlink.MAVLink_nav_controller_output_message(
            math.degrees(att.roll), math.degrees(att.pitch), _cdeg(target.yaw) // 100 if not math.isnan(target.yaw)
            else 0, bearing, min(65535, int(dist)), alt_err, 0.0, sp.xtrack)

    def battery_status(self):
        """The simulator's battery as the FCC measures it; 'unknown' fields
        (MAVLink's values for that) until a reading arrives."""
        b = self.bus.get(SensorBattery)
        if b is None or b.cells == 0 or math.isnan(b.voltage):
            return mavlink.MAVLink_battery_status_message(
                0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, [UINT16_MAX] * 10,
                -1, -1, -1, -1)
        cell_mv = int(round(b.voltage * 1000 / b.cells))
        cells = [cell_mv] * int(b.cells) + [UINT16_MAX] * (10 - int(b.cells))
        return mavlink.MAVLink_battery_status_message(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, cells[:10],
            _or(b.current * 100, -1), int(b.consumed_mah), -1, _or(b.remaining * 100, -1))

    def autopilot_version(self, capabilities: int):
        return mavlink.MAVLink_autopilot_version_message(
            capabilities, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, UID, [0] * 18)


def _fit(value: float, lo: int, hi: int, unknown: int = 0) -> int:
    """A value for an integer field: rounded and held in the field's range, NaN as ``unknown``.
    An estimate driven far off by bad sensor data must not make a stream's packing raise (the
    streams task would fault and the vehicle land): found by fuzzing the simulator link."""
    if math.isnan(value):
        return unknown
    return lo if value <= lo else hi if value >= hi else int(round(value))


def _i32(value: float) -> int:
    return _fit(value, -2**31, 2**31 - 1)


def _i16(value: float) -> int:
    return _fit(value, -2**15, 2**15 - 1)


def _u16(value: float) -> int:
    return _fit(value, 0, UINT16_MAX, unknown=UINT16_MAX)


def _or(value: float, unknown: int) -> int:
    return unknown if math.isnan(value) else int(round(value))


def _cdeg(angle_rad: float) -> int:
    """A heading in centidegrees 0..35999; UINT16_MAX (unknown) when it is not a number."""
    if not math.isfinite(angle_rad):
        return UINT16_MAX
    return int(round(math.degrees(angle_rad) % 360.0 * 100)) % 36000
