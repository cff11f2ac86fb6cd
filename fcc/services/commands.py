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
from fcc.services.telemetry import statustext  # noqa: E402

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FORCE_MAGIC = 21196  # param2 of COMPONENT_ARM_DISARM that forces it (PX4/ArduPilot)


class CommandService:
    def __init__(self, commander):
        self.commander = commander
        self.table = {
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            mavlink.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            mavlink.MAV_CMD_NAV_LAND: lambda c: commander.land(),
            mavlink.MAV_CMD_DO_SET_MODE: self._set_mode,
        }

    def add(self, command: int, fn) -> None:
        """Another service handles ``command``: ``fn(msg) -> (accepted, reason)``."""
        self.table[command] = fn

    def register(self, router) -> None:
        router.register("COMMAND_LONG", self.handle)
        router.register("COMMAND_INT", self.handle)

    def handle(self, msg, ep) -> None:
        fn = self.table.get(msg.command)
        if fn is None:
            result, reason = UNSUPPORTED, ""
        else:
            ok, reason = fn(msg)
            result = ACCEPTED if ok else DENIED
        ep.send(mavlink.MAVLink_command_ack_message(
            msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        if result == DENIED and reason:
            ep.send(statustext(SEV_WARNING, f"Command {msg.command} denied: {reason}"))

    def _arm_disarm(self, c):
        force = int(c.param2) == FORCE_MAGIC
        if c.param1 == 1:
            return self.commander.arm(force)
        if c.param1 == 0:
            return self.commander.disarm(force)
        return False, f"param1 must be 0 or 1, got {c.param1:g}"

    def _takeoff(self, c):
        alt = c.z if msg_is_int(c) else c.param7
        return self.commander.takeoff(None if math.isnan(alt) or alt <= 0 else alt)

    def _set_mode(self, c):
        if not int(c.param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return False, "only custom modes (PX4 main/sub) are supported"
        return self.commander.set_mode(int(c.param2), int(c.param3))


def msg_is_int(msg) -> bool:
    return msg.get_msgId() == mavlink.MAVLINK_MSG_ID_COMMAND_INT
