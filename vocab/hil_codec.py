"""Fast MAVLink 2 framing for the HIL hot path (shared by sim_bridge and fcc).

Per simulated IMU sample the lockstep loop encodes and decodes one
HIL_SENSOR and one HIL_ACTUATOR_CONTROLS (and HIL_GPS at 10 Hz). pymavlink's
generic codec spends ~7-14 us per message on that (parser state machine,
message objects); these few types are framed here with one precompiled
``struct`` each and the CRC from ``fastcrc`` -- measured ~1-2 us. Formats,
field order and CRC_EXTRA are taken from pymavlink's own message classes,
so the wire bytes are identical (tests/test_hil_codec.py checks both ways).
Every other message, MAVLink 1, and signed frames fall back to pymavlink.
"""
from __future__ import annotations

import os
import struct

os.environ.setdefault("MAVLINK20", "1")
from fastcrc import crc16  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

_crc = crc16.mcrf4xx
STX_V2 = 0xFD
SIGNED = 0x01


class FastMsg:
    """Minimal message object: the fields as attributes, pymavlink's accessors."""

    __slots__ = ("_id", "_type", "_src")

    def get_msgId(self) -> int:
        return self._id

    def get_type(self) -> str:
        return self._type

    def get_srcSystem(self) -> int:
        return self._src[0]

    def get_srcComponent(self) -> int:
        return self._src[1]


class Codec:
    """Encoder/decoder of one message type, built from its pymavlink class."""

    def __init__(self, cls):
        self.msgid = cls.id
        self.name = cls.msgname
        self.crc_extra = bytes([cls.crc_extra])
        self.struct = struct.Struct(cls.unpacker.format)
        self.size = self.struct.size
        self.wire_lengths = cls.array_lengths            # pymavlink keeps these in wire order
        self.wire_names = cls.ordered_fieldnames
        self.definition_names = cls.fieldnames
        slots = tuple(cls.fieldnames)
        self.msg_class = type(f"Fast_{self.name}", (FastMsg,), {"__slots__": slots})
        self.decode = self._compile_decoder()
        self.encode = self._compile_encoder()

    def _compile_encoder(self):
        """encode(seq, sysid, compid, *fields in definition order) -> frame,
        generated so the fields go straight into one ``struct.pack``."""
        args = ", ".join(self.definition_names)
        flat = ", ".join(f"*{n}" if k else n for n, k in zip(self.wire_names, self.wire_lengths))
        src = (f"def encode(seq, sysid, compid, {args}):\n"
               f"    payload = pack({flat}).rstrip(b'\\0') or b'\\0'\n"
               f"    body = header(len(payload), 0, 0, seq & 0xFF, sysid, compid, lo, hi) + payload\n"
               f"    return b'\\xfd' + body + crc_pack(crc(extra, crc(body)))\n")
        scope = {"pack": self.struct.pack, "header": struct.Struct("<BBBBBBHB").pack, "lo": self.msgid & 0xFFFF,
                 "hi": self.msgid >> 16, "crc": _crc, "extra": self.crc_extra, "crc_pack": struct.Struct("<H").pack}
        exec(src, scope)
        return scope["encode"]

    def _compile_decoder(self):
        """decode(payload, src) -> message, generated like a dataclass __init__:
        one unpack, then plain attribute stores (no per-field loop)."""
        lines, k = [], 0
        for name, n in zip(self.wire_names, self.wire_lengths):
            lines.append(f"    m.{name} = list(f[{k}:{k + n}])" if n else f"    m.{name} = f[{k}]")
            k += n or 1
        src = ("def decode(payload, src):\n"
               "    if len(payload) < size:\n"
               "        payload = payload + bytes(size - len(payload))\n"
               "    f = unpack(payload)\n"
               "    m = cls()\n"
               "    m._id, m._type, m._src = msgid, name, src\n"
               + "\n".join(lines) + "\n    return m\n")
        scope = {"size": self.size, "unpack": self.struct.unpack, "cls": self.msg_class,
                 "msgid": self.msgid, "name": self.name}
        exec(src, scope)
        return scope["decode"]


HIL_SENSOR = Codec(mavlink.MAVLink_hil_sensor_message)
HIL_GPS = Codec(mavlink.MAVLink_hil_gps_message)
HIL_ACTUATOR_CONTROLS = Codec(mavlink.MAVLink_hil_actuator_controls_message)
FAST = {c.msgid: c for c in (HIL_SENSOR, HIL_GPS, HIL_ACTUATOR_CONTROLS)}
CRC_EXTRA = {mid: bytes([cls.crc_extra]) for mid, cls in mavlink.mavlink_map.items()}


class _Sink:
    def write(self, data):
        pass


class StreamParser:
    """Splits a byte stream into messages: fast types here, the rest via pymavlink.

    Frames with a bad CRC are dropped and counted (``bad_frames``); the
    parser resynchronises on the next start byte, so garbage never stops it.
    """

    def __init__(self):
        self.buf = b""
        self.bad_frames = 0
        self.fallback = mavlink.MAVLink(_Sink())
        self.fallback.robust_parsing = True

    def parse(self, data: bytes) -> list:
        buf = self.buf + data if self.buf else data
        out = []
        i, n = 0, len(buf)
        while i < n:
            if buf[i] != STX_V2:
                j = buf.find(b"\xfd", i)
                self._slow(buf[i:n if j < 0 else j], out)
                if j < 0:
                    i = n
                    break
                i = j
                continue
            if n - i < 12:
                break
            length, incompat = buf[i + 1], buf[i + 2]
            end = i + 12 + length + (13 if incompat & SIGNED else 0)
            if end > n:
                break
            mid = buf[i + 7] | buf[i + 8] << 8 | buf[i + 9] << 16
            extra = CRC_EXTRA.get(mid)
            crc_end = i + 12 + length
            if extra is None or _crc(extra, _crc(buf[i + 1:crc_end - 2])) != buf[crc_end - 2] | buf[crc_end - 1] << 8:
                self.bad_frames += 1      # not a frame after all (or a damaged one): resync on the next byte
                i += 1
                continue
            codec = FAST.get(mid)
            if codec is None or incompat & SIGNED:
                self._slow(buf[i:end], out)
            else:
                out.append(codec.decode(buf[i + 10:i + 10 + length], (buf[i + 5], buf[i + 6])))
            i = end
        self.buf = buf[i:]
        return out

    def _slow(self, chunk: bytes, out: list) -> None:
        try:
            msgs = self.fallback.parse_buffer(chunk) or ()
        except mavlink.MAVError:
            self.bad_frames += 1
            return
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                self.bad_frames += 1
            else:
                out.append(m)
