"""The .tlog a ground-station link is recorded in: MAVProxy's and QGroundControl's format.

Each MAVLink frame as it went over the link, after a big-endian ``uint64`` of wall-clock
microseconds since 1970; pymavlink (``mavutil.mavlink_connection(path)``, mavlogdump.py,
MAVExplorer) reads it. As MAVProxy does (modules/mavproxy_link.py), the two low bits of the time
stamp say where the frame came from: the link number (0, the one link) for a frame from the
vehicle, 3 for a frame the ground station sent to it (the rest of the time stamp is in steps of
4 us).

Streamed like the flight logs (vocab/stream_file.py): frames are buffered and written at least
every ``flush_s`` seconds of wall time, so a ``kill -9`` loses at most that much, and a file
cut anywhere reads up to its last whole frame.
"""
from __future__ import annotations

import struct
import time

from vocab.stream_file import StreamFile

TO_VEHICLE = 3
_STAMP = struct.Struct(">Q")


class TlogWriter:
    def __init__(self, path: str, flush_s: float = 0.5, clock=time.time):
        self.path = path
        self.flush_s, self.clock = flush_s, clock
        self._file = StreamFile(path)
        self._buf = self._file.buf
        self._last_flush = clock()
        self.frames = 0

    def write(self, frame: bytes, to_vehicle: bool) -> None:
        """One frame, sent by the vehicle (``to_vehicle`` False) or by a ground station."""
        now = self.clock()
        self._buf += _STAMP.pack((int(now * 1e6) & ~3) | (TO_VEHICLE if to_vehicle else 0))
        self._buf += frame
        self.frames += 1
        if now - self._last_flush >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        self._last_flush = self.clock()
        self._file.flush()

    def close(self) -> None:
        self._file.close()
