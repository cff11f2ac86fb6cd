"""Link-level answers: TIMESYNC, PING, and a polite 'no' to MAVLink FTP.

TIMESYNC (devguide services/timesync): a request has tc1 = 0; the answer
carries our clock in tc1 and echoes ts1. Replies to our own GCS-lockstep
requests (tc1 != 0) are consumed by the barrier, never here. PING requests
(target 0) are echoed back to their sender.

FTP (devguide services/ftp) is not offered, but clients try it first:
MAVProxy waits ~11 s for an FTP parameter download before it falls back to
PARAM_REQUEST_LIST unless it gets an answer. Every request is answered NAK
(FileNotFound), so they fall back at once.
"""
from __future__ import annotations

import os
import struct

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

FTP_ACK, FTP_NAK, FTP_FILE_NOT_FOUND = 128, 129, 10


class LinkService:
    def __init__(self, clock):
        self.clock = clock

    def register(self, router) -> None:
        router.register("TIMESYNC", self._timesync)
        router.register("PING", self._ping)
        router.register("FILE_TRANSFER_PROTOCOL", self._ftp)

    def _timesync(self, msg, ep) -> None:
        if msg.tc1 == 0:
            ep.send(mavlink.MAVLink_timesync_message(max(1, self.clock() * 1000), msg.ts1))

    def _ping(self, msg, ep) -> None:
        if msg.target_system == 0:
            ep.send(mavlink.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()))

    def _ftp(self, msg, ep) -> None:
        req = bytes(msg.payload)
        if len(req) < 12 or req[3] in (FTP_ACK, FTP_NAK):
            return
        seq = (req[0] | req[1] << 8) + 1
        head = struct.pack("<HBBBBBBI", seq & 0xFFFF, req[2], FTP_NAK, 1, req[3], 0, 0, 0)
        payload = list(head + bytes([FTP_FILE_NOT_FOUND]))
        ep.send(mavlink.MAVLink_file_transfer_protocol_message(
            0, msg.get_srcSystem(), msg.get_srcComponent(), payload + [0] * (251 - len(payload))))
