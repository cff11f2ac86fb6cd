"""The ground-station side of the MAVLink parameter protocol (devguide ``services/parameter.md``),
and parameter files.

- ``get(name)``: PARAM_REQUEST_READ by name -> PARAM_VALUE.
- ``set(name, value)``: reads the parameter first (its type, and that it
  exists), sends PARAM_SET in that type, and takes the PARAM_VALUE echo as
  the answer; an echo with another value, or a PARAM_ERROR, is a refusal.
- ``list()``: PARAM_REQUEST_LIST; when the stream stops with values missing,
  those are requested by index (PARAM_REQUEST_READ), as the devguide says.

Each request is resent when no answer comes within ``timeout_s``, at most
``retries`` times.

Integer parameters travel in PARAM_VALUE's float. How depends on the
autopilot: ArduPilot casts (C_CAST), everyone else -- PX4, and this FCC,
which advertises MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE -- copies the
integer's bytes into the float. We decide from the HEARTBEAT's autopilot,
as MAVSDK does.

Parameter files are QGroundControl's (``# comments``, then ``sysid compid
NAME VALUE TYPE`` tab-separated); ``load`` also reads MAVProxy's ``NAME
VALUE`` lines.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

from gcs_tools.errors import FileFormatError, GcsError
from gcs_tools.link import enum_name, mavlink as C
from gcs_tools.missionfile import float32, float32_text

REAL32 = C.MAV_PARAM_TYPE_REAL32
INT_LAYOUTS = {C.MAV_PARAM_TYPE_UINT8: "<B", C.MAV_PARAM_TYPE_INT8: "<b", C.MAV_PARAM_TYPE_UINT16: "<H",
               C.MAV_PARAM_TYPE_INT16: "<h", C.MAV_PARAM_TYPE_UINT32: "<I", C.MAV_PARAM_TYPE_INT32: "<i"}
BY_NAME = -1
NAME_LEN = 16                    # PARAM_*.param_id is char[16]: longer names would be cut, not refused
STATUSTEXT_WAIT_S = 0.3          # how long a refusal waits for the vehicle's STATUSTEXT reason


class ParamError(GcsError):
    """The vehicle has no such parameter, refused a value, or did not answer."""


class ParamFileError(FileFormatError):
    """A parameter file that can't be read: ``path:line: what is wrong``."""


@dataclass(frozen=True)
class Param:
    name: str
    value: float                 # decoded: an integer parameter's value is integral
    type: int                    # MAV_PARAM_TYPE

    @property
    def integer(self) -> bool:
        return self.type in INT_LAYOUTS

    @property
    def text(self) -> str:
        return str(int(self.value)) if self.integer else float32_text(self.value)


class ParamClient:
    def __init__(self, link, timeout_s: float = 1.0, retries: int = 3):
        self.link = link
        self.timeout_s = timeout_s
        self.retries = retries
        hb = link.heartbeat
        self.bytewise = hb is None or hb.autopilot != C.MAV_AUTOPILOT_ARDUPILOTMEGA

    # -- wire encoding --

    def decode(self, raw: float, ptype: int) -> float:
        layout = INT_LAYOUTS.get(ptype)
        if layout is None or not self.bytewise:
            return raw
        return float(struct.unpack_from(layout, struct.pack("<f", raw))[0])

    def encode(self, value: float, ptype: int) -> float:
        layout = INT_LAYOUTS.get(ptype)
        if layout is None or not self.bytewise:
            return float(value)
        return struct.unpack("<f", struct.pack(layout, int(value)).ljust(4, b"\0"))[0]

    def _param(self, msg) -> Param:
        return Param(msg.param_id, self.decode(msg.param_value, msg.param_type), msg.param_type)

    # -- operations --

    def get(self, name: str, what: str = "") -> Param:
        """``name``'s value; ``what`` names the operation in errors (default 'get NAME')."""
        what = what or f"get {name}"
        if len(name.encode()) > NAME_LEN:
            raise ParamError(f"{what}: parameter names have at most {NAME_LEN} characters")
        self.link.flush(("PARAM_VALUE", "PARAM_ERROR"))
        request = C.MAVLink_param_request_read_message(*self._target, name.encode(), BY_NAME)
        reply = self._exchange(request, name, what)
        if reply.get_type() == "PARAM_ERROR":
            raise ParamError(self._refusal(what, reply))
        return self._param(reply)

    def set(self, name: str, value: float) -> Param:
        """Set ``name`` to ``value``; the vehicle's confirmed Param."""
        what = f"set {name} {value:g}"
        current = self.get(name, what)
        if current.integer and not float(value).is_integer():
            raise ParamError(f"{what}: {name} is an integer parameter")
        try:
            wanted = int(value) if current.integer else float32(value)
        except ValueError as exc:
            raise ParamError(f"{what}: {value:g} {exc}") from None
        request = C.MAVLink_param_set_message(*self._target, name.encode(), self.encode(wanted, current.type),
                                              current.type)
        reply = self._exchange(request, name, what)
        if reply.get_type() == "PARAM_ERROR":
            raise ParamError(self._refusal(what, reply))
        echo = self._param(reply)
        if echo.value != wanted:
            raise ParamError(f"{what}: refused, the vehicle kept {echo.text}" + self._reason())
        return echo

    def list(self) -> list:
        """Every parameter, in the vehicle's index order."""
        self.link.flush(("PARAM_VALUE", "PARAM_ERROR"))
        got, count, retries = {}, None, 0
        self.link.send(C.MAVLink_param_request_list_message(*self._target))
        while count is None or len(got) < count:
            msg = self.link.recv("PARAM_VALUE", self.timeout_s)
            if msg is not None:
                count, retries = msg.param_count, 0
                if 0 <= msg.param_index < count:
                    got[msg.param_index] = self._param(msg)
                continue
            retries += 1
            if retries > self.retries:
                raise ParamError(f"list: {len(got)} of {count if count is not None else '?'} parameters, "
                                 f"then no answer after {self.retries} retries")
            self._request_missing(got, count)
        return [got[i] for i in range(count)]

    def _request_missing(self, got: dict, count: int | None) -> None:
        if count is None:
            self.link.send(C.MAVLink_param_request_list_message(*self._target))
            return
        for index in range(count):
            if index not in got:
                self.link.send(C.MAVLink_param_request_read_message(*self._target, b"", index))

    # -- exchange --

    @property
    def _target(self) -> tuple[int, int]:
        return self.link.target_system, self.link.target_component

    def _exchange(self, msg, name: str, what: str):
        """Send ``msg`` until a PARAM_VALUE or PARAM_ERROR about ``name`` comes."""
        for _ in range(self.retries + 1):
            self.link.send(msg)
            reply = self.link.recv(("PARAM_VALUE", "PARAM_ERROR"), self.timeout_s, lambda m: m.param_id == name)
            if reply is not None:
                return reply
        raise ParamError(f"{what}: no answer after {self.retries} retries")

    def _refusal(self, what: str, error) -> str:
        return f"{what}: {enum_name('MAV_PARAM_ERROR', error.error)}" + self._reason()

    def _reason(self) -> str:
        """The vehicle's STATUSTEXT (a warning or worse) explaining a refusal, if one comes at once."""
        text = self.link.recv("STATUSTEXT", STATUSTEXT_WAIT_S, lambda m: m.severity <= C.MAV_SEVERITY_WARNING)
        return f" ({text.text})" if text is not None else ""


# -- parameter files --

def write_file(path, params, sysid: int, compid: int) -> None:
    lines = [f"# Onboard parameters for Vehicle {sysid}", "#",
             "# Vehicle-Id Component-Id Name Value Type"]
    lines += [f"{sysid}\t{compid}\t{p.name}\t{p.text}\t{p.type}" for p in params]
    try:
        with open(path, "w", encoding="utf-8") as f:
            f.write("\n".join(lines) + "\n")
    except OSError as exc:
        raise ParamFileError(path, exc.strerror or str(exc)) from None


def read_file(path) -> list:
    """[(line, NAME, value)] of a QGC or MAVProxy parameter file."""
    try:
        with open(path, encoding="utf-8") as f:
            lines = f.read().splitlines()
    except FileNotFoundError:
        raise ParamFileError(path, "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParamFileError(path, getattr(exc, "strerror", None) or str(exc)) from None
    return [_param_line(line, n, path) for n, line in enumerate(lines, 1)
            if line.strip() and not line.lstrip().startswith("#")]


def _param_line(line: str, n: int, path) -> tuple[int, str, float]:
    cols = line.split()
    if len(cols) not in (2, 5):
        raise ParamFileError(path, f"expected 'SYSID COMPID NAME VALUE TYPE' (QGC) or 'NAME VALUE' (MAVProxy), "
                                   f"found {len(cols)} columns", n)
    name, text = cols[-3:-1] if len(cols) == 5 else cols
    try:
        return n, name, float(text)
    except ValueError:
        raise ParamFileError(path, f"{name}: value {text!r} is not a number", n) from None
