"""Link-level answers: TIMESYNC and PING, so clients can measure the link.

TIMESYNC (devguide services/timesync): a request has tc1 = 0; the answer
carries our clock in tc1 and echoes ts1. Replies to our own GCS-lockstep
requests (tc1 != 0) are consumed by the barrier, never here. PING requests
(target 0) are echoed back to their sender.
"""
from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402


class LinkService:
    def __init__(self, clock):
        self.clock = clock

    def register(self, router) -> None:
        router.register("TIMESYNC", self._timesync)
        router.register("PING", self._ping)

    def _timesync(self, msg, ep) -> None:
        if msg.tc1 == 0:
            ep.send(mavlink.MAVLink_timesync_message(max(1, self.clock() * 1000), msg.ts1))

    def _ping(self, msg, ep) -> None:
        if msg.target_system == 0:
            ep.send(mavlink.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()))
