"""Mission items as the FCC stores and flies them.

A :class:`MissionItem` mirrors MISSION_ITEM_INT (the only form on the wire;
legacy MISSION_ITEM is converted on arrival): ``x``/``y`` are degE7 in the
global frames and metres x 1e4 in LOCAL_NED, ``z`` metres. Items are
validated when uploaded, so an item the vehicle can't fly is refused with
its exact MAV_MISSION_RESULT instead of being discovered in flight.
"""
from __future__ import annotations

import os
from dataclasses import asdict, dataclass

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

FRAME_GLOBAL = mavlink.MAV_FRAME_GLOBAL
FRAME_LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED
FRAME_MISSION = mavlink.MAV_FRAME_MISSION
FRAME_GLOBAL_REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
FRAME_GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT
FRAME_GLOBAL_REL_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
GLOBAL_FRAMES = (FRAME_GLOBAL, FRAME_GLOBAL_INT)
RELATIVE_FRAMES = (FRAME_GLOBAL_REL, FRAME_GLOBAL_REL_INT)


@dataclass(frozen=True)
class MissionItem:
    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    autocontinue: int = 1
    mission_type: int = 0

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_msg(cls, msg) -> "MissionItem":
        """From MISSION_ITEM_INT, or legacy MISSION_ITEM (float lat/lon degrees)."""
        if msg.get_type() == "MISSION_ITEM" and msg.frame not in (FRAME_LOCAL_NED, FRAME_MISSION):
            x, y = int(round(msg.x * 1e7)), int(round(msg.y * 1e7))
        elif msg.get_type() == "MISSION_ITEM":
            x, y = int(round(msg.x * 1e4)), int(round(msg.y * 1e4))
        else:
            x, y = msg.x, msg.y
        return cls(seq=msg.seq, frame=msg.frame, command=msg.command, param1=msg.param1, param2=msg.param2,
                   param3=msg.param3, param4=msg.param4, x=x, y=y, z=msg.z, autocontinue=msg.autocontinue,
                   mission_type=getattr(msg, "mission_type", 0))

    def to_msg(self, target_system: int, target_component: int, current: int = 0):
        return mavlink.MAVLink_mission_item_int_message(
            target_system, target_component, self.seq, self.frame, self.command, current, self.autocontinue,
            self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z, self.mission_type)

    @property
    def lat_deg(self) -> float:
        return self.x * 1e-7

    @property
    def lon_deg(self) -> float:
        return self.y * 1e-7
