"""Message rates on request: SET/GET_MESSAGE_INTERVAL and REQUEST_MESSAGE.

Per the MAVLink devguide (services/message_interval): intervals are per
link, in microseconds of the requester's clock (0 = default, -1 = off);
REQUEST_MESSAGE sends one instance now, on the link that asked. Both are
acknowledged; messages this FCC cannot produce, and intervals shorter than
the 250 Hz loop's 4 ms, are refused (DENIED) with a STATUSTEXT, so a client
knows rather than waits.
"""
from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

REQUEST_AUTOPILOT_CAPABILITIES = 520
MIN_INTERVAL_US = 4000       # streams are sent by the 250 Hz loop


class IntervalService:
    def __init__(self, streams, one_shot: dict):
        """``streams``: the Stream list; ``one_shot``: msg_id -> build() for
        messages sent only on request (AUTOPILOT_VERSION, ...)."""
        self.streams = {s.msg_id: s for s in streams}
        self.one_shot = one_shot

    def register(self, commands) -> None:
        commands.add(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, self._set_interval)
        commands.add(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, self._get_interval)
        commands.add(mavlink.MAV_CMD_REQUEST_MESSAGE, self._request)
        commands.add(REQUEST_AUTOPILOT_CAPABILITIES, self._capabilities)

    def _set_interval(self, c, ep):
        stream = self.streams.get(int(c.param1))
        if stream is None:
            return False, f"message {int(c.param1)} is not streamed"
        if 0 < c.param2 < MIN_INTERVAL_US:
            return False, f"interval {c.param2:g} us < {MIN_INTERVAL_US} us (250 Hz)"
        stream.set_interval(ep, int(c.param2))
        return True, ""

    def _get_interval(self, c, ep):
        msg_id = int(c.param1)
        stream = self.streams.get(msg_id)
        interval = stream.interval_us(ep) if stream else 0
        ep.send(mavlink.MAVLink_message_interval_message(msg_id, interval if interval > 0 else -1))
        return True, ""

    def _request(self, c, ep):
        msg_id = int(c.param1)
        build = self.one_shot.get(msg_id) or (self.streams[msg_id].build if msg_id in self.streams else None)
        if build is None:
            return False, f"message {msg_id} not available"
        msg = build()
        if msg is None:
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, f"message {msg_id} has no data yet"
        ep.send(msg)
        return True, ""

    def _capabilities(self, c, ep):
        if int(c.param1) != 1:
            return True, ""
        ep.send(self.one_shot[mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION]())
        return True, ""
