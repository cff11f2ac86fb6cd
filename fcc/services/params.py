"""The MAVLink parameter protocol (devguide 'services/parameter') over the ParamStore.

- PARAM_REQUEST_LIST: every parameter as PARAM_VALUE, in ParamStore order
  (sorted names: ``param_index`` is the position, ``param_count`` the size),
  to the endpoint that asked. The list is paced on that endpoint's own clock
  (LIST_MSGS_PER_MS, at most LIST_BURST per GCS task run): a real client gets
  the same rate at any speed-up, and a UDP socket never sees the whole table
  in one tick (the devguide asks for pauses between messages). A new request
  on the same endpoint restarts its list, as PX4 and ArduPilot do.
- PARAM_REQUEST_READ by name (``param_index`` -1) or by index: PARAM_VALUE to
  the requester; an unknown name or index gets PARAM_ERROR DOES_NOT_EXIST and
  a STATUSTEXT (the devguide's advice for clients without PARAM_ERROR).
- PARAM_SET: the store validates (bounds, NaN), applies (modules reconfigure)
  and persists. Whether accepted or not, the current value is broadcast as
  PARAM_VALUE to every endpoint, so every ground station's cache stays right
  and a client that never heard of PARAM_ERROR still sees its set fail. A
  refusal also sends PARAM_ERROR (VALUE_OUT_OF_RANGE) and a STATUSTEXT with
  the reason to the sender; an unknown name has no value to echo, so it gets
  PARAM_ERROR DOES_NOT_EXIST and the STATUSTEXT only.

Integer encoding. PARAM_VALUE/PARAM_SET carry a float. Integer parameters
(``Param.integer``) go out as MAV_PARAM_TYPE_INT32 encoded **byte-wise**: the
int32's bytes reinterpreted as the float (MAVLink's default encoding, PX4's),
advertised by CAPABILITY_BITS (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)
in AUTOPILOT_VERSION. Byte-wise because it is what the two GUI/API clients
decode for a MAV_AUTOPILOT_GENERIC vehicle: QGroundControl reads the value
through ``mavlink_param_union_t``, MAVSDK casts only for ArduPilot and
reinterprets bytes for every other autopilot. MAVProxy decodes byte-wise only
for MAV_AUTOPILOT_PX4, so it shows an integer parameter's raw float (ACC_CTRL
= 1 as 1.4e-45; 0 is 0.0 either way), and its ``param set ACC_CTRL 1`` is
applied but reported "Failed" (the echo does not compare equal); float
parameters are unaffected.
An incoming PARAM_SET is decoded by the type it declares: REAL32 as a plain
float (what MAVProxy and pymavlink send for any parameter), the integer types
byte-wise; the value is then checked against the parameter's own type and
bounds. (Integers whose bytes form a signalling NaN would not survive
pymavlink's float field; no integer parameter's range comes near them.)
"""
from __future__ import annotations

import os
import struct

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc.commander import SEV_WARNING  # noqa: E402
from fcc.services.telemetry import statustext  # noqa: E402

CAPABILITY_BITS = mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
LIST_MSGS_PER_MS = 1.0   # PARAM_VALUEs per ms of the endpoint's clock while listing
LIST_BURST = 20          # most PARAM_VALUEs of a list in one GCS task run
BY_NAME = -1             # PARAM_REQUEST_READ.param_index meaning "use param_id"

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32
DOES_NOT_EXIST = mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST
OUT_OF_RANGE = mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE

# byte-wise layouts (little-endian, as in mavlink_param_union_t) of the integer types
_INT_LAYOUT = {
    mavlink.MAV_PARAM_TYPE_UINT8: "<B", mavlink.MAV_PARAM_TYPE_INT8: "<b",
    mavlink.MAV_PARAM_TYPE_UINT16: "<H", mavlink.MAV_PARAM_TYPE_INT16: "<h",
    mavlink.MAV_PARAM_TYPE_UINT32: "<I", INT32: "<i",
}


def encode(value: float, integer: bool) -> tuple[float, int]:
    """(param_value, param_type) for the wire."""
    if integer:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0], INT32
    return value, REAL32


def decode(param_value: float, param_type: int) -> float:
    """The number a PARAM_SET means; ValueError for types a float cannot carry."""
    if param_type == REAL32:
        return param_value
    layout = _INT_LAYOUT.get(param_type)
    if layout is None:
        raise ValueError(f"param_type {param_type} not supported")
    return float(struct.unpack_from(layout, struct.pack("<f", param_value))[0])


def printable(param_id: str) -> str:
    """A received name made safe to echo (garbage bytes arrive as U+FFFD)."""
    return "".join(c if c.isascii() and c.isprintable() else "?" for c in param_id)[:16]


class _ListJob:
    """A PARAM_REQUEST_LIST being answered on one endpoint: the next index and
    the send credit earned on the endpoint's clock."""

    __slots__ = ("next", "credit", "last_us")

    def __init__(self, now_us: int):
        self.next = 0
        self.credit = 1.0  # the first value goes out on the next tick even if the clock stands
        self.last_us = now_us


class ParamService:
    """The protocol over one ParamStore, answering through ``router``."""

    CAPABILITY_BITS = CAPABILITY_BITS  # what the FCC ORs into AUTOPILOT_VERSION.capabilities

    def __init__(self, params, router):
        self.params = params
        self.router = router
        self.names = list(params)  # the table is invariant: index = position
        self.index = {name: i for i, name in enumerate(self.names)}
        self.lists: dict = {}      # endpoint -> _ListJob

    def register(self) -> None:
        self.router.register("PARAM_REQUEST_LIST", self._request_list)
        self.router.register("PARAM_REQUEST_READ", self._request_read)
        self.router.register("PARAM_SET", self._set)
        self.router.add_ticker(self.tick)

    def value_msg(self, name: str):
        value, ptype = encode(self.params[name], self.params.table[name].integer)
        return mavlink.MAVLink_param_value_message(name.encode(), value, ptype, len(self.names),
                                                   self.index[name])

    def tick(self, now_us: int) -> None:
        """Send the share of each running list that its endpoint's clock allows."""
        for ep, job in list(self.lists.items()):
            t = ep.now_us()
            job.credit = min(job.credit + (t - job.last_us) * LIST_MSGS_PER_MS * 1e-3, LIST_BURST)
            job.last_us = t
            batch = self.names[job.next: job.next + int(job.credit)]
            for name in batch:
                ep.send(self.value_msg(name))
            job.next += len(batch)
            job.credit -= len(batch)
            if job.next >= len(self.names):
                del self.lists[ep]

    def _request_list(self, msg, ep) -> None:
        self.lists[ep] = _ListJob(ep.now_us())

    def _request_read(self, msg, ep) -> None:
        if msg.param_index == BY_NAME:
            name = msg.param_id if msg.param_id in self.index else None
        else:
            name = self.names[msg.param_index] if 0 <= msg.param_index < len(self.names) else None
        if name is None:
            what = printable(msg.param_id) if msg.param_index == BY_NAME else f"index {msg.param_index}"
            self._refuse(msg, ep, msg.param_index, DOES_NOT_EXIST, f"no parameter {what}")
            return
        ep.send(self.value_msg(name))

    def _set(self, msg, ep) -> None:
        name = msg.param_id
        if name not in self.index:
            self._refuse(msg, ep, BY_NAME, DOES_NOT_EXIST, f"PARAM_SET: no parameter {printable(name)}")
            return
        try:
            self.params.set(name, decode(msg.param_value, msg.param_type))
        except ValueError as exc:
            self._refuse(msg, ep, self.index[name], OUT_OF_RANGE, f"PARAM_SET refused: {exc}")
        except OSError as exc:  # applied, but the disk refused: say so, the flight goes on
            ep.send(statustext(SEV_WARNING, f"{name} set but not saved: {exc.strerror or exc}"))
        self.router.broadcast(self.value_msg(name))

    def _refuse(self, msg, ep, index: int, error: int, reason: str) -> None:
        ep.send(mavlink.MAVLink_param_error_message(
            msg.get_srcSystem(), msg.get_srcComponent(), printable(msg.param_id).encode(), index, error))
        ep.send(statustext(SEV_WARNING, reason))
