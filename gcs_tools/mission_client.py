"""The ground-station side of the MAVLink mission protocol (devguide ``services/mission.md``).

On a :class:`gcs_tools.link.Link`:

- ``upload(items)``: MISSION_COUNT, then each MISSION_REQUEST_INT (or legacy
  MISSION_REQUEST, answered with MISSION_ITEM_INT as the devguide asks) gets
  its item, until the vehicle's MISSION_ACK. Items go out as
  MISSION_ITEM_INT numbered from 0, the first real item (no home row).
- ``download()``: MISSION_REQUEST_LIST -> MISSION_COUNT, MISSION_REQUEST_INT
  per item, then our MISSION_ACK.
- ``clear()``: MISSION_CLEAR_ALL -> MISSION_ACK.
- ``set_current(seq)``: MAV_CMD_DO_SET_MISSION_CURRENT -> COMMAND_ACK.

Timeouts and retries (devguide: 1500 ms for an answer to a command-like
message, 250 ms per item, 5 retries): whatever we sent last -- the COUNT,
an item, a request -- is sent again when no answer comes in time, at most
``retries`` times in a row; each answer resets the count. A NACK raises
:class:`MissionError` with the MAV_MISSION_RESULT's name.
"""
from __future__ import annotations

from dataclasses import replace

from gcs_tools.errors import GcsError
from gcs_tools.link import enum_name
from vocab.mission_items import MissionItem, mavlink as C

MISSION_MESSAGES = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_COUNT",
                    "MISSION_ITEM_INT", "MISSION_ITEM")
ACCEPTED = C.MAV_MISSION_ACCEPTED


class MissionError(GcsError):
    """The vehicle refused a mission operation or stopped answering."""


def command_name(command: int) -> str:
    return enum_name("MAV_CMD", command).removeprefix("MAV_CMD_")


class MissionClient:
    def __init__(self, link, timeout_s: float = 1.5, item_timeout_s: float = 0.25, retries: int = 5):
        self.link = link
        self.timeout_s = timeout_s
        self.item_timeout_s = item_timeout_s
        self.retries = retries

    # -- operations --

    def upload(self, items, mission_type: int = C.MAV_MISSION_TYPE_MISSION) -> None:
        """Make ``items`` the vehicle's mission."""
        items = list(items)
        self.link.flush(MISSION_MESSAGES)
        sent, item = C.MAVLink_mission_count_message(*self._target, len(items), mission_type), None
        timeout, what = self.timeout_s, f"upload of {len(items)} items: MISSION_COUNT"
        while True:
            reply = self._exchange(sent, ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), mission_type,
                                   timeout, what, failed_item=item)
            if reply.get_type() == "MISSION_ACK":
                return
            if not 0 <= reply.seq < len(items):
                raise MissionError(f"upload: vehicle asked for item {reply.seq} of a {len(items)}-item mission")
            item = replace(items[reply.seq], seq=reply.seq, mission_type=mission_type)
            sent = item.to_msg(*self._target)
            timeout, what = self.item_timeout_s, f"upload: item {reply.seq}"

    def download(self, mission_type: int = C.MAV_MISSION_TYPE_MISSION) -> list:
        """The vehicle's mission as MissionItems (seq 0 = first item)."""
        self.link.flush(MISSION_MESSAGES)
        count = self._exchange(C.MAVLink_mission_request_list_message(*self._target, mission_type),
                               ("MISSION_COUNT",), mission_type, self.timeout_s, "download: MISSION_REQUEST_LIST").count
        items = [self._download_item(seq, mission_type) for seq in range(count)]
        self.link.send(C.MAVLink_mission_ack_message(*self._target, ACCEPTED, mission_type))
        return items

    def clear(self, mission_type: int = C.MAV_MISSION_TYPE_MISSION) -> None:
        self.link.flush(MISSION_MESSAGES)
        self._exchange(C.MAVLink_mission_clear_all_message(*self._target, mission_type), ("MISSION_ACK",),
                       mission_type, self.timeout_s, "clear: MISSION_CLEAR_ALL")

    def set_current(self, seq: int) -> None:
        """Make item ``seq`` the one the vehicle flies next."""
        cmd = C.MAV_CMD_DO_SET_MISSION_CURRENT
        msg = self.link.command_msg(cmd, seq)
        for _ in range(self.retries + 1):
            self.link.send(msg)
            ack = self.link.recv("COMMAND_ACK", self.timeout_s, lambda m: m.command == cmd)
            if ack is not None:
                if ack.result != C.MAV_RESULT_ACCEPTED:
                    raise MissionError(f"set current item {seq}: {enum_name('MAV_RESULT', ack.result)}")
                return
        raise MissionError(f"set current item {seq}: no COMMAND_ACK after {self.retries} retries")

    # -- the exchange every step is made of --

    @property
    def _target(self) -> tuple[int, int]:
        return self.link.target_system, self.link.target_component

    def _download_item(self, seq: int, mission_type: int) -> MissionItem:
        request = C.MAVLink_mission_request_int_message(*self._target, seq, mission_type)
        msg = self._exchange(request, ("MISSION_ITEM_INT", "MISSION_ITEM"), mission_type, self.item_timeout_s,
                             f"download: item {seq}", lambda m: m.seq == seq)
        return MissionItem.from_msg(msg)

    def _exchange(self, msg, types, mission_type: int, timeout_s: float, what: str, cond=None, failed_item=None):
        """Send ``msg`` until an answer of ``types`` (of our mission_type, for
        us, satisfying ``cond``) comes: resent on each timeout, at most
        ``retries`` times. A MISSION_ACK with an error raises MissionError
        naming ``failed_item`` (the item the vehicle refused) if there is one."""
        wanted = set(types) | {"MISSION_ACK"}

        def ours(m):
            return (m.mission_type == mission_type and self.link.addressed_to_us(m)
                    and (m.get_type() == "MISSION_ACK" or cond is None or cond(m)))

        for _ in range(self.retries + 1):
            self.link.send(msg)
            reply = self.link.recv(wanted, timeout_s, ours)
            if reply is None:
                continue
            if reply.get_type() == "MISSION_ACK" and reply.type != ACCEPTED:
                raise MissionError(_refusal(what, reply.type, failed_item))
            if reply.get_type() in types:
                return reply
        raise MissionError(f"{what}: no answer after {self.retries} retries")


def _refusal(what: str, result: int, item) -> str:
    name = enum_name("MAV_MISSION_RESULT", result)
    if item is None:
        return f"{what}: refused, {name}"
    return f"upload: item {item.seq} ({command_name(item.command)}) refused, {name}"
