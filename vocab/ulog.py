"""A ULog writer that streams: PX4's flight-log format, written as the flight goes.

The format is PX4's (docs.px4.io, "ULog File Format", version 1): a 16-byte header (magic,
version, start time in microseconds), then the *definitions* -- a flag-bits message first,
info ('I'), message formats ('F') and the initial parameters ('P') -- then the *data*:
subscriptions ('A'), data ('D'), logged strings ('L'), changed parameters ('P') and sync
markers ('S'). Every message is ``uint16 size, uint8 type`` and its payload, little-endian.
pyulog (PX4's reader) does not take formats after the definitions, so every topic that may be
logged is declared up front and subscribed when it first appears.

Streaming (vocab/stream_file.py): messages go into a buffer that is written to the file when
``flush_every_us`` of log time have passed since the last write, or the buffer holds
``max_buffer`` bytes; each write ends with a sync marker, so a reader that meets a torn
message can find the next one. The file is opened unbuffered, so after a ``kill -9`` of the
writer the file holds everything up to the last write: at most ``flush_every_us`` of log
time is lost (the operating system keeps what was written; a power cut is another matter:
no fsync). A file cut anywhere reads, with pyulog, up to the last whole message.

No ULog writer is on PyPI as a streaming library (pyulog writes a whole log it has read back),
so this one is ours and small; tests/test_ulog.py reads it back with pyulog field by field.
"""
from __future__ import annotations

import struct

from vocab.stream_file import StreamFile

MAGIC = b"ULog\x01\x12\x35"
VERSION = 1
SYNC = bytes((0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12))
TYPES = {"int8_t": "b", "uint8_t": "B", "int16_t": "h", "uint16_t": "H", "int32_t": "i", "uint32_t": "I",
         "int64_t": "q", "uint64_t": "Q", "float": "f", "double": "d", "bool": "?", "char": "c"}
DATA = ord("D")


def _message(kind: str, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), ord(kind)) + payload


def _key_value(key_type: str, key: str, value) -> bytes:
    """The payload of an info or parameter message: key length, "type name", the value."""
    if key_type.startswith("char["):
        raw = value.encode()
        key_type = f"char[{len(raw)}]"
    else:
        raw = struct.pack("<" + TYPES[key_type], value)
    name = f"{key_type} {key}".encode()
    return struct.pack("<B", len(name)) + name + raw


def info_type(value) -> str:
    if isinstance(value, str):
        return "char[]"
    return "int32_t" if isinstance(value, (bool, int)) else "double"


def param_type(value) -> str:
    """ULog parameters are int32_t or float (what PX4 and pyulog know)."""
    return "int32_t" if isinstance(value, int) and not isinstance(value, bool) else "float"


class ULogWriter:
    """``topics``: {name: [(type, field), ...]} without the leading ``uint64_t timestamp`` (added);
    ``info``: {key: str | int | float}; ``params``: {name: int | float}."""

    def __init__(self, path: str, start_us: int, topics: dict, info: dict | None = None,
                 params: dict | None = None, flush_every_us: int = 500_000, max_buffer: int = 1 << 16):
        self.path = path
        self.flush_every_us, self.max_buffer = flush_every_us, max_buffer
        self._formats = {}
        self._ids = {}
        self._live = {}              # topic name -> (pack, payload size, msg_id) once subscribed
        self._file = StreamFile(path)
        self._buf = self._file.buf
        self._last_flush_us = start_us
        out = self._buf
        out += MAGIC + bytes((VERSION,)) + struct.pack("<Q", start_us)
        out += _message("B", bytes(16) + bytes(24))             # no compat/incompat flags, no appended data
        for key, value in (info or {}).items():
            out += _message("I", _key_value(info_type(value), key, value))
        for name, fields in topics.items():
            self._formats[name] = struct.Struct("<HBHQ" + "".join(_code(t) for t, _ in fields))
            body = "".join(f"{t} {f};" for t, f in fields)
            out += _message("F", f"{name}:uint64_t timestamp;{body}".encode())
        for name, value in (params or {}).items():
            out += _message("P", _key_value(param_type(value), name, value))
        self._file.flush()

    def subscribe(self, name: str) -> int:
        """The msg_id of topic ``name`` (declared at construction), subscribing it the first time."""
        msg_id = self._ids.get(name)
        if msg_id is None:
            msg_id = self._ids[name] = len(self._ids)
            self._buf += _message("A", struct.pack("<BH", 0, msg_id) + name.encode())
        return msg_id

    def data(self, name: str, timestamp_us: int, values) -> None:
        """One sample of a topic: its fields' values in the declared order."""
        live = self._live.get(name)
        if live is None:
            fmt = self._formats[name]
            live = self._live[name] = (fmt.pack, fmt.size - 3, self.subscribe(name))
        pack, size, msg_id = live
        self._buf += pack(size, DATA, msg_id, timestamp_us, *values)

    def text(self, level: int, timestamp_us: int, text: str) -> None:
        """A logged string; ``level`` as MAV_SEVERITY and syslog have it (0 emergency .. 7 debug)."""
        self._buf += _message("L", struct.pack("<BQ", ord("0") + max(0, min(7, level)), timestamp_us) + text.encode())

    def param(self, name: str, value) -> None:
        """A parameter changed in flight."""
        self._buf += _message("P", _key_value(param_type(value), name, value))

    def tick(self, now_us: int) -> None:
        """Write the buffer out when it is due (module docstring)."""
        if now_us - self._last_flush_us >= self.flush_every_us or len(self._buf) >= self.max_buffer:
            self._last_flush_us = now_us
            self._buf += _message("S", SYNC)
            self._file.flush()

    @property
    def bytes_written(self) -> int:
        return self._file.bytes_written

    def close(self) -> None:
        self._file.close()


def _code(type_name: str) -> str:
    """struct code of a ULog field type, arrays as ``float[4]``."""
    if type_name.endswith("]"):
        base, count = type_name[:-1].split("[")
        return count + TYPES[base]
    return TYPES[type_name]
