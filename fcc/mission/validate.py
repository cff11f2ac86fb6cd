"""Mission item validation: the rules an uploaded item must pass, and the
exact MAV_MISSION_RESULT when it fails.

The mission protocol (MAVLink devguide ``services/mission.md``, 'Errors')
answers a bad item with a MISSION_ACK carrying the error, cancels the upload
and leaves the stored mission as it was; so each rule below maps to one
MAV_MISSION_RESULT a ground station can show. Checks run in this order and
the first failure is the answer:

1. The command is one the navigator flies (``RULES``), else
   ``MAV_MISSION_UNSUPPORTED``.
2. The frame is one that command accepts, else ``MAV_MISSION_UNSUPPORTED_FRAME``:

   - NAV items with a position: GLOBAL, GLOBAL_RELATIVE_ALT, their ``_INT``
     variants (all degE7 in MISSION_ITEM_INT, as ``items.py`` stores them)
     and LOCAL_NED. Terrain frames are refused: the FCC has no terrain data.
   - NAV_RETURN_TO_LAUNCH: those, plus MISSION (QGC and MAVSDK send it in
     frame 2, Mission Planner in frame 3; it has no position).
   - DO_ and CONDITION_ items: MISSION (the devguide's frame for items whose
     param5..7 are not a position; QGC and MAVSDK use it) and the four global
     frames (Mission Planner and many WPL files put DO_ items in frame 0 or 3).
   - An item that needs a position may not use MISSION (devguide: 'Don't use
     MAV_FRAME_MISSION for mission items that contain positional data'):
     DO_SET_HOME with param1 = 0 in frame 2 is UNSUPPORTED_FRAME.
3. ``x``/``y`` fit int32 (the wire type; a legacy float MISSION_ITEM may not),
   else ``INVALID_PARAM5``/``INVALID_PARAM6``.
4. For items that carry a position:

   - global frames: latitude within +-90 deg, else ``INVALID_PARAM5``;
     longitude within +-180 deg, else ``INVALID_PARAM6``. lat = lon = 0
     means 'where the vehicle is' on NAV_TAKEOFF and NAV_LAND (PX4's
     convention) and is valid there; on any other item it is an unset
     position (the vehicle would fly to the Gulf of Guinea) and is refused
     with ``INVALID_PARAM5``.
   - altitude finite and within ``ALT_RANGE_M`` (LOCAL_NED: altitude = -z),
     else ``INVALID_PARAM7``. The range covers every elevation on Earth and
     any height a multirotor reaches; outside it the number is a unit error
     (mm for m) or garbage.
5. param1..param4 per command (``RULES``), else ``INVALID_PARAM1..4``. A
   parameter the command defines as a number must be a finite number (NaN
   is refused) unless the MAV_CMD definition gives NaN a meaning (yaw:
   'NaN = keep the current heading mode'); 'Empty' and 'Reserved'
   parameters are not checked, because clients fill them with 0 or NaN
   indifferently (MAVSDK sends NaN in all four of an RTL).

   ========================  =====================================================
   NAV_WAYPOINT              p1 hold time >= 0 s; p2 acceptance radius >= 0 m;
                             p3 pass radius finite; p4 yaw NaN or |yaw| <= 360 deg
   NAV_LOITER_UNLIM          p3 radius finite; p4 yaw NaN or |yaw| <= 360 deg
   NAV_LOITER_TIME           p1 loiter time >= 0 s; p3 radius finite;
                             p4 xtrack/yaw NaN or finite
   NAV_RETURN_TO_LAUNCH      no parameters
   NAV_LAND                  p1 abort altitude >= 0 m (0 = default);
                             p2 precision-land mode 0, 1 or 2; p4 yaw as above
   NAV_TAKEOFF               p1 pitch within +-90 deg; p4 yaw as above
   DO_JUMP                   p1 target: an integer item index in [0, count),
                             not the jump itself (a jump to itself would spin
                             without flying); p2 repeat: integer >= -1 (-1 = forever)
   DO_CHANGE_SPEED           p1 speed type 0..3 (SPEED_TYPE); p2 speed in
                             (0, 100] m/s, or -1 (no change) / -2 (default) as
                             MAV_CMD_DO_CHANGE_SPEED defines them; p3 throttle
                             in [0, 100] %, or -1 / -2 likewise
   DO_SET_HOME               p1 0 (use the item's position) or 1 (use here)
   DO_GRIPPER                p1 gripper id: integer 0..255 (MAVLink gives 1-6 or
                             a component id; ArduPilot ignores it and older WPL
                             files write 0); p2 action 0 release or 1 grab
                             (GRIPPER_ACTION_HOLD is refused: nothing to hold)
   USER_1 (DO_SYSID, ours)   p1 axis: integer 0..4; p2 signal: integer 0..2;
                             p3 amplitude in [0, 0.5]; p4 duration in [0, 300] s
                             (fcc/control/sysid.py)
   CONDITION_DELAY           p1 delay >= 0 s
   CONDITION_YAW             p1 angle in [0, 360] deg; p2 rate >= 0 deg/s;
                             p3 direction -1, 0 or 1; p4 relative 0 or 1
   ========================  =====================================================

The navigator reads the same fields; see ``fcc/navigation/mission.py``.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc.control import sysid  # noqa: E402
from vocab.mission_items import (FRAME_LOCAL_NED, FRAME_MISSION, GLOBAL_FRAMES, RELATIVE_FRAMES,  # noqa: E402
                               MissionItem)

C = mavlink
ACCEPTED = C.MAV_MISSION_ACCEPTED
PARAM_ERRORS = (C.MAV_MISSION_INVALID_PARAM1, C.MAV_MISSION_INVALID_PARAM2,
                C.MAV_MISSION_INVALID_PARAM3, C.MAV_MISSION_INVALID_PARAM4)
INVALID_X, INVALID_Y, INVALID_Z = (C.MAV_MISSION_INVALID_PARAM5_X, C.MAV_MISSION_INVALID_PARAM6_Y,
                                   C.MAV_MISSION_INVALID_PARAM7)
ALT_RANGE_M = (-1000.0, 10000.0)
MAX_SPEED_M_S = 100.0
INT32 = (-2**31, 2**31 - 1)

POSITION_FRAMES = frozenset((*GLOBAL_FRAMES, *RELATIVE_FRAMES, FRAME_LOCAL_NED))
DO_FRAMES = frozenset((FRAME_MISSION, *GLOBAL_FRAMES, *RELATIVE_FRAMES))
RTL_FRAMES = POSITION_FRAMES | {FRAME_MISSION}


# -- parameter predicates: (value, item, count) -> ok --

def _in(lo, hi, integer=False):
    def ok(v, item, count):
        return math.isfinite(v) and lo <= v <= hi and (not integer or v == int(v))
    return ok


def _choice(*values):
    return lambda v, item, count: v in values


def _either(*predicates):
    return lambda v, item, count: any(p(v, item, count) for p in predicates)


def _nan_or(predicate):
    return lambda v, item, count: math.isnan(v) or predicate(v, item, count)


def _jump_target(v, item, count):
    return _in(0, count - 1, integer=True)(v, item, count) and v != item.seq


NONNEG = _in(0.0, math.inf)
FINITE = _in(-math.inf, math.inf)
YAW = _nan_or(_in(-360.0, 360.0))
SPEED = lambda v, item, count: 0.0 < v <= MAX_SPEED_M_S  # noqa: E731 -- strictly positive (NaN fails)


@dataclass(frozen=True)
class Rule:
    """What one command accepts: frames, whether it carries a position, and
    a predicate (or None: not checked) per param1..param4."""

    frames: frozenset
    params: tuple = (None, None, None, None)
    position: bool = True
    here_ok: bool = False

    def needs_position(self, item: MissionItem) -> bool:
        return self.position


class SetHomeRule(Rule):
    """DO_SET_HOME carries a position only when param1 = 0 ('use the specified location')."""

    def needs_position(self, item: MissionItem) -> bool:
        return item.param1 == 0


RULES = {
    C.MAV_CMD_NAV_WAYPOINT: Rule(POSITION_FRAMES, (NONNEG, NONNEG, FINITE, YAW)),
    C.MAV_CMD_NAV_LOITER_UNLIM: Rule(POSITION_FRAMES, (None, None, FINITE, YAW)),
    C.MAV_CMD_NAV_LOITER_TIME: Rule(POSITION_FRAMES, (NONNEG, None, FINITE, _nan_or(FINITE))),
    C.MAV_CMD_NAV_LOITER_TURNS: Rule(POSITION_FRAMES, (NONNEG, None, FINITE, _nan_or(FINITE))),
    C.MAV_CMD_DO_LAND_START: Rule(DO_FRAMES, position=False),
    C.MAV_CMD_NAV_RETURN_TO_LAUNCH: Rule(RTL_FRAMES, position=False),
    C.MAV_CMD_NAV_LAND: Rule(POSITION_FRAMES, (NONNEG, _choice(0, 1, 2), None, YAW), here_ok=True),
    C.MAV_CMD_NAV_TAKEOFF: Rule(POSITION_FRAMES, (_in(-90.0, 90.0), None, None, YAW), here_ok=True),
    C.MAV_CMD_DO_JUMP: Rule(DO_FRAMES, (_jump_target, _in(-1, math.inf, integer=True), None, None),
                            position=False),
    C.MAV_CMD_DO_CHANGE_SPEED: Rule(DO_FRAMES, (_choice(0, 1, 2, 3), _either(SPEED, _choice(-1, -2)),
                                                _either(_in(0.0, 100.0), _choice(-1, -2)), None), position=False),
    C.MAV_CMD_DO_SET_HOME: SetHomeRule(DO_FRAMES, (_choice(0, 1), None, None, None)),
    C.MAV_CMD_DO_GRIPPER: Rule(DO_FRAMES, (_in(0, 255, integer=True), _choice(0, 1), None, None), position=False),
    C.MAV_CMD_CONDITION_DELAY: Rule(DO_FRAMES, (NONNEG, None, None, None), position=False),
    C.MAV_CMD_USER_1: Rule(DO_FRAMES, (_in(0, max(sysid.AXES), integer=True), _in(0, max(sysid.SIGNALS), integer=True),
                                       _in(0.0, sysid.AMP_MAX), _in(0.0, sysid.DURATION_MAX_S)), position=False),
    C.MAV_CMD_CONDITION_YAW: Rule(DO_FRAMES, (_in(0.0, 360.0), NONNEG, _choice(-1, 0, 1), _choice(0, 1)),
                                  position=False),
}


def validate(item: MissionItem, count: int) -> int:
    """MAV_MISSION_ACCEPTED, or the MAV_MISSION_RESULT of the first rule
    ``item`` breaks in a mission of ``count`` items (module docstring)."""
    rule = RULES.get(item.command)
    if rule is None:
        return C.MAV_MISSION_UNSUPPORTED
    positional = rule.needs_position(item)
    if item.frame not in rule.frames or (positional and item.frame == FRAME_MISSION):
        return C.MAV_MISSION_UNSUPPORTED_FRAME
    for value, error in ((item.x, INVALID_X), (item.y, INVALID_Y)):
        if not INT32[0] <= value <= INT32[1]:
            return error
    if positional:
        result = _check_position(item, rule.here_ok)
        if result != ACCEPTED:
            return result
    for predicate, value, error in zip(rule.params, (item.param1, item.param2, item.param3, item.param4),
                                       PARAM_ERRORS):
        if predicate is not None and not predicate(value, item, count):
            return error
    return ACCEPTED


def _check_position(item: MissionItem, here_ok: bool) -> int:
    if item.frame == FRAME_LOCAL_NED:
        altitude = -item.z
    else:
        altitude = item.z
        if item.x == 0 and item.y == 0 and not here_ok:
            return INVALID_X
        if not -90.0 <= item.lat_deg <= 90.0:
            return INVALID_X
        if not -180.0 <= item.lon_deg <= 180.0:
            return INVALID_Y
    if not (math.isfinite(altitude) and ALT_RANGE_M[0] <= altitude <= ALT_RANGE_M[1]):
        return INVALID_Z
    return ACCEPTED


def from_wire(msg, count: int) -> tuple[MissionItem | None, int]:
    """An uploaded MISSION_ITEM_INT / MISSION_ITEM as the stored item, with
    its verdict. A legacy MISSION_ITEM carries x/y as floats: NaN or infinity
    there has no integer form (``MissionItem.from_msg`` would raise), so it
    is refused here as INVALID_PARAM5/6 before conversion."""
    if msg.get_type() == "MISSION_ITEM":
        for value, error in ((msg.x, INVALID_X), (msg.y, INVALID_Y)):
            if not math.isfinite(value):
                return None, error
    item = MissionItem.from_msg(msg)
    return item, validate(item, count)
