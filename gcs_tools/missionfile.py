"""Mission files: QGC WPL 110 (``.waypoints``) and QGroundControl ``.plan``.

``read(path)`` gives a :class:`MissionPlan`: the items as the FCC takes them
on the wire (``vocab.mission_items.MissionItem``, MISSION_ITEM_INT: seq 0 is
the first real item, x/y integers -- degE7 in the global frames, metres x
1e4 in LOCAL_NED and MISSION, as ``MissionItem.from_msg`` scales them) and
the file's home position, if it has one. ``write(path, items, home)`` picks
the format by extension. Anything wrong in a file raises
:class:`MissionFileError` naming the file and line.

Exactness. param1..4 and z are float32 on the wire, so they are read as the
float32 the vehicle will store (a file's ``10.1`` is the 10.100000381 that
comes back in a download) and written as the shortest decimal that reads
back to the same float32. x/y are integers written as exact fixed-point
decimals (7 or 4 places). So ``read(write(items)) == items`` for every item
that came from a file or from a vehicle.

QGC WPL 110 and its home row. Columns ``INDEX CURRENT FRAME COMMAND P1 P2
P3 P4 LAT LON ALT AUTOCONTINUE``, tab-separated (any whitespace is read, as
pymavlink's ``MAVWPLoader`` does; ``#`` comments and blank lines are
skipped). By ArduPilot convention row 0 is home and the mission starts at
row 1; QGroundControl takes row 0 of every WPL 110 file as the planned home
("ArduPilot file, planned home position is already in position 0",
``MissionController::_loadTextMissionFile``); Mission Planner writes it as
``0 1 0 16 ... lat lon alt_amsl 1``, ArduPilot's autotest missions with
CURRENT 0. Files written by tools for autopilots without a home row (PX4
through MAVProxy, hand-written ones) start with a real item instead, most
often a takeoff in frame 3. **Rule:** row 0 is home when it is in frame 0
(GLOBAL, absolute altitude) and its command is NAV_WAYPOINT (16) or 0 (what
older Mission Planner writes there; pymavlink maps it to 16); otherwise
row 0 is the first item. CURRENT is not used: writers disagree on it. The
one file this misreads is a home-less mission whose first item is an
absolute-altitude waypoint; QGC reads that one the same way. With a home
row, DO_JUMP targets count rows (home = 0) and are shifted down by one.
``write`` always writes a home row, so QGC, Mission Planner and
ArduPilot read our files right; an unknown home is written as lat = lon =
0 and read back as no home (nothing flies from the Gulf of Guinea).

QGC ``.plan`` (JSON, ``fileType`` "Plan"): ``mission.items`` of type
"SimpleItem" with ``command``, ``frame``, ``params`` (7 numbers, null =
NaN; 5-7 are lat, lon, alt), ``autoContinue`` and ``doJumpId``; a DO_JUMP's
param1 names the ``doJumpId`` of its target (QGC numbers items from 1,
home being 0). "ComplexItem"s (survey, corridor scan, ...) are QGC's own
generators and are refused: QGC expands them only when it uploads.
``mission.plannedHomePosition`` is ``[lat, lon, alt_amsl]``.
"""
from __future__ import annotations

import bisect
import json
import json.decoder
import json.scanner
import math
import os
import struct
from dataclasses import dataclass, field, replace
from decimal import Decimal, InvalidOperation

import numpy as np

from gcs_tools.errors import FileFormatError
from vocab.mission_items import FRAME_GLOBAL, FRAME_LOCAL_NED, FRAME_MISSION, MissionItem, mavlink

WPL_HEADER = "QGC WPL 110"
WPL_COLUMNS = ("INDEX", "CURRENT", "FRAME", "COMMAND", "P1", "P2", "P3", "P4", "LAT", "LON", "ALT",
               "AUTOCONTINUE")
HOME_COMMANDS = (0, mavlink.MAV_CMD_NAV_WAYPOINT)
PLAN_VEHICLE_TYPE = mavlink.MAV_TYPE_QUADROTOR      # QGC uses it for offline editing only
PLAN_FIRMWARE_TYPE = mavlink.MAV_AUTOPILOT_GENERIC  # what the FCC reports in its HEARTBEAT
INT32 = (-2**31, 2**31 - 1)


class MissionFileError(FileFormatError):
    """A mission file that can't be read: ``path:line: what is wrong``."""


@dataclass(frozen=True)
class Home:
    """A planned home position: lat/lon degE7, alt metres AMSL (float32, like an item's z)."""

    lat: int
    lon: int
    alt: float


@dataclass
class MissionPlan:
    """What a mission file holds: the items (seq from 0) and the planned home, if it has one."""

    items: list = field(default_factory=list)
    home: Home | None = None


# -- numbers --

def float32(value: float) -> float:
    """``value`` as the float32 the wire carries; ValueError beyond its range."""
    try:
        return struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:
        raise ValueError("is out of float32 range") from None


def real32(text) -> float:
    """A number in a file (text or JSON) as a float32."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ValueError("is not a number") from None
    except OverflowError:            # a JSON integer beyond any float
        raise ValueError("is out of float32 range") from None
    return float32(value)


def uint(bits: int):
    """A parser of unsigned integers that fit ``bits`` (the wire field's width)."""
    def parse(text) -> int:
        try:
            value = int(text)
        except (TypeError, ValueError):
            raise ValueError("is not an integer") from None
        if not 0 <= value < 2**bits:
            raise ValueError(f"is out of range 0..{2**bits - 1}")
        return value
    return parse


def float32_text(value: float) -> str:
    """The shortest decimal that reads back as the same float32 ('10', '0.1', 'nan')."""
    return np.format_float_positional(np.float32(value), trim="-")


def xy_digits(frame: int) -> int:
    """Decimal places of x/y in a file: degE7 in global frames, metres x 1e4 in local ones."""
    return 4 if frame in (FRAME_LOCAL_NED, FRAME_MISSION) else 7


def scaled_int(value, digits: int) -> int:
    """A decimal (text or JSON number) as an integer in units of 10**-digits,
    exactly. NaN becomes 0: MISSION_ITEM_INT has no NaN, and QGC sends 0."""
    try:
        number = Decimal(str(value))
    except InvalidOperation:
        raise ValueError("is not a number") from None
    if number.is_nan():
        return 0
    if not (number.is_finite() and INT32[0] <= (scaled := int(round(number.scaleb(digits)))) <= INT32[1]):
        raise ValueError("does not fit MISSION_ITEM_INT (int32)")
    return scaled


def fixed_text(value: int, digits: int) -> str:
    """An integer in units of 10**-digits as an exact decimal (473977420, 7 -> '47.3977420')."""
    whole, frac = divmod(abs(value), 10**digits)
    return f"{'-' if value < 0 else ''}{whole}.{frac:0{digits}d}"


def _parsed(path, line: int, what: str, parse, value):
    """``parse(value)``, or a MissionFileError saying which field of which line is bad
    (the parsers raise ValueError('is not a number') and the like)."""
    try:
        return parse(value)
    except ValueError as exc:
        raise MissionFileError(path, f"{what}: {value!r} {exc}", line) from None


def _jump_shift(item: MissionItem, offset: int) -> MissionItem:
    """DO_JUMP targets move by ``offset`` where a format numbers items differently."""
    if item.command != mavlink.MAV_CMD_DO_JUMP:
        return item
    return replace(item, param1=item.param1 + offset)


# -- reading and writing files --

def read(path) -> MissionPlan:
    """The mission in ``path``: JSON (a .plan, or any file that starts like JSON) or WPL."""
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except FileNotFoundError:
        raise MissionFileError(path, "no such file") from None
    except UnicodeDecodeError:
        raise MissionFileError(path, "not a text file") from None
    except OSError as exc:
        raise MissionFileError(path, exc.strerror or str(exc)) from None
    is_json = str(path).lower().endswith(".plan") or text.lstrip().startswith(("{", "["))
    return parse_plan(text, path) if is_json else parse_wpl(text, path)


def write(path, items, home: Home | None = None) -> None:
    """Write ``items`` (and ``home``) as ``.plan`` or ``.waypoints``/``.txt``, by extension."""
    text = formatter(path)(items, home)
    try:
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
    except OSError as exc:
        raise MissionFileError(path, exc.strerror or str(exc)) from None


def formatter(path):
    """The format function ``write`` uses for ``path`` (checked before a
    download, so a bad name fails before the vehicle is asked)."""
    ext = os.path.splitext(str(path))[1].lower()
    if ext == ".plan":
        return format_plan
    if ext in (".waypoints", ".txt"):
        return format_wpl
    raise MissionFileError(path, "unknown mission file type: use .waypoints or .plan")


# -- QGC WPL 110 --

def parse_wpl(text: str, path="<text>") -> MissionPlan:
    lines = text.splitlines()
    header = lines[0].strip() if lines else ""
    if header != WPL_HEADER:
        raise MissionFileError(path, f"first line must be '{WPL_HEADER}', found {header!r}", 1)
    rows = [(n, _wpl_row(line, n, path)) for n, line in enumerate(lines[1:], 2)
            if line.strip() and not line.lstrip().startswith("#")]
    for expected, (n, (index, _)) in enumerate(rows):
        if index != expected:
            raise MissionFileError(path, f"INDEX {index}, expected {expected} (rows are numbered 0, 1, 2, ...)", n)
    items = [item for _, (_, item) in rows]
    home = None
    if items and items[0].frame == FRAME_GLOBAL and items[0].command in HOME_COMMANDS:
        first = items.pop(0)
        home = Home(first.x, first.y, first.z) if (first.x, first.y) != (0, 0) else None
        items = [_jump_shift(item, -1) for item in items]
    return MissionPlan([replace(item, seq=seq) for seq, item in enumerate(items)], home)


def _wpl_row(line: str, n: int, path) -> tuple[int, MissionItem]:
    """(INDEX, item) of one row."""
    cols = line.split()
    if len(cols) != len(WPL_COLUMNS):
        raise MissionFileError(path, f"expected {len(WPL_COLUMNS)} tab-separated columns "
                                     f"({' '.join(WPL_COLUMNS)}), found {len(cols)}", n)
    value = dict(zip(WPL_COLUMNS, cols))
    ints = {name: _parsed(path, n, name, uint(bits), value[name])
            for name, bits in (("INDEX", 16), ("CURRENT", 8), ("FRAME", 8), ("COMMAND", 16), ("AUTOCONTINUE", 8))}
    reals = [_parsed(path, n, name, real32, value[name]) for name in ("P1", "P2", "P3", "P4", "ALT")]
    digits = xy_digits(ints["FRAME"])
    x, y = (_parsed(path, n, name, lambda v: scaled_int(v, digits), value[name]) for name in ("LAT", "LON"))
    return ints["INDEX"], MissionItem(seq=0, frame=ints["FRAME"], command=ints["COMMAND"], param1=reals[0],
                                      param2=reals[1], param3=reals[2], param4=reals[3], x=x, y=y, z=reals[4],
                                      autocontinue=ints["AUTOCONTINUE"])


def format_wpl(items, home: Home | None = None) -> str:
    home = home or Home(0, 0, 0.0)
    home_row = MissionItem(seq=0, frame=FRAME_GLOBAL, command=mavlink.MAV_CMD_NAV_WAYPOINT,
                           x=home.lat, y=home.lon, z=home.alt)
    rows = [_wpl_line(0, 1, home_row)]
    rows += [_wpl_line(index, 0, _jump_shift(item, +1)) for index, item in enumerate(items, 1)]
    return "\n".join([WPL_HEADER, *rows]) + "\n"


def _wpl_line(index: int, current: int, item: MissionItem) -> str:
    digits = xy_digits(item.frame)
    cols = [str(index), str(current), str(item.frame), str(item.command),
            *(float32_text(p) for p in (item.param1, item.param2, item.param3, item.param4)),
            fixed_text(item.x, digits), fixed_text(item.y, digits), float32_text(item.z), str(item.autocontinue)]
    return "\t".join(cols)


# -- QGC .plan --

class _JsonObject(dict):
    """A JSON object that remembers the line it starts on, for error messages."""

    line = 1


def _load_json(text: str, path):
    """``json.loads`` whose objects know their line (the pure-Python scanner
    lets us wrap object parsing; the C one does not)."""
    starts = [0] + [i + 1 for i, c in enumerate(text) if c == "\n"]

    def parse_object(s_and_end, *args):
        obj, end = json.decoder.JSONObject(s_and_end, *args)
        located = _JsonObject(obj)
        located.line = bisect.bisect_right(starts, s_and_end[1] - 1)
        return located, end

    decoder = json.JSONDecoder()
    decoder.parse_object = parse_object
    decoder.scan_once = json.scanner.py_make_scanner(decoder)
    try:
        return decoder.decode(text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(path, f"not valid JSON: {exc.msg} (column {exc.colno})", exc.lineno) from None


def _member(obj, key: str, kind, path, what: str):
    """``obj[key]``, checked to be of ``kind`` (bool is not a number here)."""
    value = obj.get(key) if isinstance(obj, dict) else None
    ok = isinstance(value, kind) and not (isinstance(value, bool) and kind is not bool)
    if not ok:
        line = obj.line if isinstance(obj, _JsonObject) else None
        raise MissionFileError(path, f"{what}: '{key}' missing or not {_KIND_NAMES.get(kind, kind)}", line)
    return value


_NUMBER = (int, float)
_KIND_NAMES = {dict: "an object", list: "a list", int: "an integer", bool: "true or false"}


def parse_plan(text: str, path="<text>") -> MissionPlan:
    doc = _load_json(text, path)
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise MissionFileError(path, "not a QGC plan: 'fileType' must be \"Plan\"", getattr(doc, "line", 1))
    mission = _member(doc, "mission", dict, path, "plan")
    raw_items = _member(mission, "items", list, path, "mission")
    parsed = [_plan_item(raw, i, path) for i, raw in enumerate(raw_items)]
    jump_ids = {jump_id: seq for seq, (_, jump_id, _) in enumerate(parsed) if jump_id is not None}
    items = [_resolve_jump(item, jump_ids, line, path) for item, _, line in parsed]
    return MissionPlan([replace(item, seq=seq) for seq, item in enumerate(items)], _plan_home(mission, path))


def _plan_item(raw, i: int, path) -> tuple[MissionItem, int | None, int]:
    """(item, its doJumpId, its line) of mission item ``i``."""
    what = f"mission item {i}"
    line = getattr(raw, "line", None)
    if not isinstance(raw, dict):
        raise MissionFileError(path, f"{what} is not an object", line)
    kind = raw.get("type")
    if kind == "ComplexItem":
        raise MissionFileError(path, f"{what} is a ComplexItem ({raw.get('complexItemType', '?')}): not supported; "
                                     "convert it to waypoints in QGC, or save the mission as .waypoints", line)
    if kind != "SimpleItem":
        raise MissionFileError(path, f"{what}: unknown item type {kind!r} (expected \"SimpleItem\")", line)
    frame = _parsed(path, line, f"{what} frame", uint(8), _member(raw, "frame", int, path, what))
    params = _member(raw, "params", list, path, what)
    if len(params) != 7 or not all(p is None or (isinstance(p, _NUMBER) and not isinstance(p, bool)) for p in params):
        raise MissionFileError(path, f"{what}: 'params' must be 7 numbers or null", line)
    p = [math.nan if v is None else v for v in params]
    digits = xy_digits(frame)
    item = MissionItem(
        seq=i, frame=frame,
        command=_parsed(path, line, f"{what} command", uint(16), _member(raw, "command", int, path, what)),
        param1=_parsed(path, line, f"{what} param1", real32, p[0]),
        param2=_parsed(path, line, f"{what} param2", real32, p[1]),
        param3=_parsed(path, line, f"{what} param3", real32, p[2]),
        param4=_parsed(path, line, f"{what} param4", real32, p[3]),
        x=_parsed(path, line, f"{what} latitude", lambda v: scaled_int(v, digits), p[4]),
        y=_parsed(path, line, f"{what} longitude", lambda v: scaled_int(v, digits), p[5]),
        z=_parsed(path, line, f"{what} altitude", real32, p[6]),
        autocontinue=int(_member(raw, "autoContinue", bool, path, what)))
    jump_id = _member(raw, "doJumpId", int, path, what) if "doJumpId" in raw else None
    return item, jump_id, line


def _resolve_jump(item: MissionItem, jump_ids: dict, line, path) -> MissionItem:
    """A DO_JUMP's param1 from the target's doJumpId to its item index (QGC's load does the same)."""
    if item.command != mavlink.MAV_CMD_DO_JUMP:
        return item
    if item.param1 not in jump_ids:
        raise MissionFileError(path, f"DO_JUMP to doJumpId {float32_text(item.param1)}: no item has that doJumpId",
                               line)
    return replace(item, param1=float(jump_ids[item.param1]))


def _plan_home(mission: dict, path) -> Home | None:
    home = mission.get("plannedHomePosition")
    if home is None:
        return None
    if not (isinstance(home, list) and len(home) == 3 and all(isinstance(v, _NUMBER) for v in home)):
        raise MissionFileError(path, "mission: 'plannedHomePosition' must be [lat, lon, alt]", mission.line)
    lat, lon, alt = (_parsed(path, mission.line, "plannedHomePosition", parse, v)
                     for parse, v in zip((lambda v: scaled_int(v, 7), lambda v: scaled_int(v, 7), real32), home))
    return Home(lat, lon, alt) if (lat, lon) != (0, 0) else None


def format_plan(items, home: Home | None = None) -> str:
    home = home or Home(0, 0, 0.0)
    doc = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "pysitl gcs_tools",
        "mission": {
            "firmwareType": PLAN_FIRMWARE_TYPE,
            "vehicleType": PLAN_VEHICLE_TYPE,
            "items": [_plan_json(item, seq) for seq, item in enumerate(items)],
            "plannedHomePosition": [home.lat / 1e7, home.lon / 1e7, _json_number(home.alt)],
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return json.dumps(doc, indent=4) + "\n"


def _plan_json(item: MissionItem, seq: int) -> dict:
    """One SimpleItem; doJumpId = seq + 1 as QGC numbers them, DO_JUMP param1 likewise."""
    scale = 10.0 ** xy_digits(item.frame)
    item = _jump_shift(item, +1)
    params = [_json_number(p) for p in (item.param1, item.param2, item.param3, item.param4)]
    params += [item.x / scale, item.y / scale, _json_number(item.z)]
    return {"autoContinue": bool(item.autocontinue), "command": item.command, "doJumpId": seq + 1,
            "frame": item.frame, "params": params, "type": "SimpleItem"}


def _json_number(value: float):
    """A float32 value for JSON: its shortest decimal, NaN as null (QGC's convention)."""
    return None if math.isnan(value) else float(float32_text(value))
