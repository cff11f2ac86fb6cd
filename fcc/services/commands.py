"""COMMAND_LONG / COMMAND_INT: every command gets exactly one COMMAND_ACK.

Known commands go to the commander through a dispatch table; unknown ones
are answered MAV_RESULT_UNSUPPORTED, refused ones DENIED with a STATUSTEXT
saying why (the MAVLink command protocol, devguide 'services/command').
"""
from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc.commander import SEV_WARNING  # noqa: E402
from fcc.mission.validate import ALT_RANGE_M, MAX_SPEED_M_S  # noqa: E402
from fcc.services.telemetry import statustext  # noqa: E402
from fcc.control import sysid  # noqa: E402
from fcc.topics import GripperCommand, SysIdRequest, VehicleLocalPosition, VehicleStatus  # noqa: E402
from vocab import modes  # noqa: E402
from vocab.geodesy import geodetic_to_ned  # noqa: E402

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FORCE_MAGIC = 21196  # param2 of COMPONENT_ARM_DISARM that forces it (PX4/ArduPilot)
MAV_CMD_DO_SYSID = mavlink.MAV_CMD_USER_1   # ours: identification excitation (fcc/control/sysid.py)


class CommandService:
    def __init__(self, commander, bus, reboot=None):
        self.commander = commander
        self.bus = bus
        self.reboot = reboot
        self.table = {
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            mavlink.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            mavlink.MAV_CMD_NAV_LAND: lambda c, ep: commander.land(),
            mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda c, ep: commander.set_mode(*modes.RTL),
            mavlink.MAV_CMD_DO_SET_MODE: self._set_mode,
            mavlink.MAV_CMD_MISSION_START: lambda c, ep: commander.start_mission(),
            mavlink.MAV_CMD_DO_REPOSITION: self._reposition,
            mavlink.MAV_CMD_DO_CHANGE_SPEED: lambda c, ep: commander.change_speed(c.param2),
            mavlink.MAV_CMD_DO_SET_HOME: self._set_home,
            mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: self._reboot,
            mavlink.MAV_CMD_DO_GRIPPER: self._gripper,
            MAV_CMD_DO_SYSID: self._sysid,
        }
        self._serials = {GripperCommand: 0, SysIdRequest: 0}

    def add(self, command: int, fn) -> None:
        """Another service handles ``command``: ``fn(msg, ep) -> (accepted, reason)``;
        ``accepted`` may also be a MAV_RESULT (int) for answers other than
        ACCEPTED/DENIED."""
        self.table[command] = fn

    def register(self, router) -> None:
        router.register("COMMAND_LONG", self.handle)
        router.register("COMMAND_INT", self.handle)
        router.register("SET_MODE", self._set_mode_message)

    def _set_mode_message(self, msg, ep) -> None:
        """Legacy SET_MODE (MAVProxy's ``mode N``): custom_mode in the PX4
        encoding. No COMMAND_ACK exists for it; the HEARTBEAT shows the
        result, a refusal is explained in a STATUSTEXT."""
        if not msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            reason = "only custom modes (PX4 main/sub) are supported"
        else:
            ok, reason = self.commander.set_mode(*modes.decode(msg.custom_mode))
            if ok:
                return
        ep.send(statustext(SEV_WARNING, f"SET_MODE refused: {reason}"))

    def handle(self, msg, ep) -> None:
        fn = self.table.get(msg.command)
        if fn is None:
            result, reason = UNSUPPORTED, ""
        else:
            try:
                ok, reason = fn(msg, ep)
                result = ok if type(ok) is int else (ACCEPTED if ok else DENIED)
            except InvalidParams as exc:
                result, reason = DENIED, str(exc)
            except (ValueError, TypeError, OverflowError) as exc:   # NaN/inf where a number was needed
                result, reason = mavlink.MAV_RESULT_FAILED, f"bad parameters ({exc})"
        ep.send(mavlink.MAVLink_command_ack_message(
            msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        if result != ACCEPTED and reason:
            ep.send(statustext(SEV_WARNING, f"Command {msg.command} denied: {reason}"))

    def _arm_disarm(self, c, ep):
        force = c.param2 == FORCE_MAGIC
        if c.param1 == 1:
            return self.commander.arm(force)
        if c.param1 == 0:
            return self.commander.disarm(force)
        return False, f"param1 must be 0 or 1, got {c.param1:g}"

    def _publish(self, topic, **fields) -> None:
        self._serials[topic] += 1
        self.bus.publish(topic(t_us=0, serial=self._serials[topic], **fields))

    def _gripper(self, c, ep):
        """DO_GRIPPER as a command (a companion's), like the mission item."""
        if c.param2 not in (mavlink.GRIPPER_ACTION_RELEASE, mavlink.GRIPPER_ACTION_GRAB):
            return False, f"gripper action must be 0 (release) or 1 (grab), got {c.param2:g}"
        self._publish(GripperCommand, instance=int(c.param1), action=int(c.param2))
        return True, ""

    def _sysid(self, c, ep):
        """DO_SYSID (MAV_CMD_USER_1): start or stop an identification excitation, in the air only."""
        why = sysid.validate_request(c.param1, c.param2, c.param3, c.param4)
        if why:
            return False, f"DO_SYSID: {why}"
        axis, signal = int(c.param1), int(c.param2)
        status = self.bus.get(VehicleStatus)
        if axis and (status is None or status.landed_state != sysid.IN_AIR):
            return False, "DO_SYSID: not in the air"
        f0, f1 = (0.0, 0.0) if msg_is_int(c) else (c.param5, c.param6)
        if not (0.0 <= f0 <= 40.0 and 0.0 <= f1 <= 40.0):
            return False, "DO_SYSID: param5/param6 must be in [0, 40]"
        self._publish(SysIdRequest, axis=axis, signal=signal, amp=c.param3, duration=c.param4, f0=f0, f1=f1)
        return True, ""

    def _takeoff(self, c, ep):
        alt = c.z if msg_is_int(c) else c.param7
        return self.commander.takeoff(None if math.isnan(alt) or alt <= 0 else alt)

    def _global_to_local(self, c):
        """(x, y, z) local NED of a command's position: COMMAND_INT x/y degE7
        in its frame, COMMAND_LONG param5/6 degrees and param7 AMSL. NaN
        lat/lon (or 0 in COMMAND_INT) = keep; NaN altitude = keep."""
        pos = self.bus.get(VehicleLocalPosition)
        if pos is None or pos.ref_lat is None:
            return None
        if msg_is_int(c):
            lat, lon, alt = (c.x * 1e-7, c.y * 1e-7, c.z) if (c.x or c.y) else (math.nan, math.nan, c.z)
            relative = c.frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
        else:
            lat, lon, alt, relative = c.param5, c.param6, c.param7, False
        st = self.bus.get(VehicleStatus)
        if math.isnan(alt):
            z = math.nan
        elif relative:
            z = (st.home_z if st and st.home_valid else 0.0) - alt
        else:
            z = pos.ref_alt - alt
        _check_position(lat, lon, alt)
        if math.isnan(lat) or math.isnan(lon):
            return math.nan, math.nan, z
        x, y, _ = geodetic_to_ned((pos.ref_lat, pos.ref_lon, pos.ref_alt), lat, lon, pos.ref_alt)
        return x, y, z

    def _reposition(self, c, ep):
        where = self._global_to_local(c)
        if where is None:
            return False, "no position estimate"
        x, y, z = where
        pos = self.bus.get(VehicleLocalPosition)
        if math.isnan(x):
            x, y = pos.x, pos.y
        if math.isinf(c.param4) or not (math.isnan(c.param1) or c.param1 <= MAX_SPEED_M_S):
            raise InvalidParams("yaw/speed out of range")
        yaw = math.radians(c.param4) if not math.isnan(c.param4) else math.nan
        return self.commander.reposition(x, y, z, yaw, c.param1)

    def _set_home(self, c, ep):
        if c.param1 == 1:
            return self.commander.set_home()
        where = self._global_to_local(c)
        if where is None or any(math.isnan(v) for v in where):
            return False, "home needs latitude, longitude and altitude"
        return self.commander.set_home(*where)

    def _reboot(self, c, ep):
        if c.param1 != 1:
            return UNSUPPORTED, "only 'reboot autopilot' (param1 = 1) is supported"
        if self.commander.armed:
            return False, "refusing to reboot while armed"
        if self.reboot is None:
            return UNSUPPORTED, ""
        self.reboot()
        return True, ""

    def _set_mode(self, c, ep):
        if not int(c.param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return False, "only custom modes (PX4 main/sub) are supported"
        if c.param2 >= 65536:     # a whole PX4 custom_mode (pymavlink/MAVProxy's ``mode N``)
            return self.commander.set_mode(*modes.decode(int(c.param2)))
        return self.commander.set_mode(int(c.param2), int(c.param3))


class InvalidParams(ValueError):
    """A command's parameters are out of their range: COMMAND_ACK DENIED with the reason."""


def _check_position(lat: float, lon: float, alt: float) -> None:
    """NaN means 'keep'; anything else must be a place on Earth at a flyable
    altitude (the mission validator's range): an inf reaching the guidance
    would be refused there as a task fault, i.e. an emergency landing."""
    if not (math.isnan(lat) or -90.0 <= lat <= 90.0) or not (math.isnan(lon) or -180.0 <= lon <= 180.0):
        raise InvalidParams("lat/lon out of range")
    if not (math.isnan(alt) or ALT_RANGE_M[0] <= alt <= ALT_RANGE_M[1]):
        raise InvalidParams("altitude out of range")


def msg_is_int(msg) -> bool:
    return msg.get_msgId() == mavlink.MAVLINK_MSG_ID_COMMAND_INT
