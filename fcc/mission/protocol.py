"""The MAVLink mission protocol, vehicle side (devguide ``services/mission.md``).

Operations (mission_type 0):

- *Upload*: MISSION_COUNT -> MISSION_REQUEST_INT(seq) for each item ->
  MISSION_ITEM_INT (or legacy MISSION_ITEM) -> MISSION_ACK. Items are checked
  as they arrive (``validate.py``); the first bad one is answered with its
  exact MAV_MISSION_RESULT and ends the upload. The new mission replaces the
  old one -- stored on disk first, then published on the bus with a new
  version -- only once the last item has arrived and passed, then ACCEPTED
  is sent (devguide: 'A new mission should be fully uploaded and accepted
  before the old mission is replaced'). Nothing is awaited after the last
  item (MAVProxy sends no MISSION_ACK at any point of a transfer). COUNT = 0
  clears, as the devguide says.
- *Download*: MISSION_REQUEST_LIST -> MISSION_COUNT; every MISSION_REQUEST_INT
  (or legacy MISSION_REQUEST, answered with MISSION_ITEM_INT as the devguide
  asks) is answered from the stored mission, so a client's re-requests just
  work; the client's closing MISSION_ACK ends it.
- *Clear*: MISSION_CLEAR_ALL -> MISSION_ACK.
- *Set current*: MISSION_SET_CURRENT or MAV_CMD_DO_SET_MISSION_CURRENT ->
  MissionSetCurrent on the bus for the navigator and a broadcast
  MISSION_CURRENT; an out-of-range item -> STATUSTEXT (and COMMAND_ACK
  FAILED for the command, as MAV_CMD_DO_SET_MISSION_CURRENT specifies).
- *Progress*: MISSION_CURRENT streamed at 1 Hz and broadcast whenever the
  navigator's MissionStatus.current changes; MISSION_ITEM_REACHED once per
  increase of MissionStatus.reached_count.

Upload exceptions ('Operation Exceptions'):

- Timeouts and retries: an item not received within ``ITEM_TIMEOUT_US``
  (devguide: 250 ms for items) is requested again, at most ``MAX_RETRIES``
  (5) times in a row; then the upload is cancelled with
  MAV_MISSION_OPERATION_CANCELLED and the old mission stays. The timer runs
  on the clock of the endpoint the client talks through (``ep.now_us()``,
  DESIGN.md 'Time'): a wall-clock client at 10x speed-up gets its 250 ms.
- Out of sequence: an item with another seq is dropped and the expected one
  re-requested at once ('Mission items must be received in order').
- MISSION_COUNT from the uploading client mid-upload restarts the transfer
  (ArduPilot's MissionRetransfer); from another client it is refused with
  MAV_MISSION_DENIED while the first upload runs.
- A client that repeats the last item (its ACK was lost) gets the ACK again.
- A MISSION_ACK with an error from the uploading client cancels the upload
  ('Canceling Operations').
- More than MIS_MAX_ITEMS items -> MAV_MISSION_NO_SPACE (answer to the COUNT).
- MISSION_WRITE_PARTIAL_LIST / MISSION_REQUEST_PARTIAL_LIST ->
  MAV_MISSION_UNSUPPORTED: partial transfers are no part of the standard
  protocol (devguide, ArduPilot section) and would break atomic replacement.

Fence (1) and rally (2): this vehicle stores neither, so their plans are
always empty -- download gives COUNT 0, CLEAR_ALL and an upload of 0 items
are ACCEPTED, an upload of 1 or more items is refused at the COUNT with
MAV_MISSION_UNSUPPORTED (what ArduPilot answers for a plan type it has no
handler for). Any other mission_type is answered MAV_MISSION_UNSUPPORTED;
CLEAR_ALL with MAV_MISSION_TYPE_ALL clears the mission.

Messages that fit no operation -- items or ACKs with no transfer behind
them, requests for items that do not exist, an unknown mission_type --
change nothing and are counted in ``stats.stray``.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc.commander import SEV_WARNING  # noqa: E402
from fcc.mission.validate import ACCEPTED, from_wire  # noqa: E402
from fcc.services.telemetry import Stream  # noqa: E402
from fcc.topics import Mission, MissionSetCurrent, MissionStatus, VehicleStatus  # noqa: E402
from vocab.params import Param  # noqa: E402
from vocab import modes  # noqa: E402

C = mavlink
MIS_MAX_ITEMS = Param("MIS_MAX_ITEMS", 10000, 1, 65535,
                      "Most items a mission may have; a larger upload is refused with MAV_MISSION_NO_SPACE "
                      "(PX4 SITL's CONFIG_NUM_MISSION_ITMES_SUPPORTED, 10000)",
                      integer=True)
PARAMS = (MIS_MAX_ITEMS,)

ITEM_TIMEOUT_US = 250_000   # devguide 'Timeouts and Retries': mission items
MAX_RETRIES = 5             # devguide: retries (max)
TYPE_MISSION, TYPE_ALL = C.MAV_MISSION_TYPE_MISSION, C.MAV_MISSION_TYPE_ALL
EMPTY_TYPES = (C.MAV_MISSION_TYPE_FENCE, C.MAV_MISSION_TYPE_RALLY)
NO_MISSION_TOTAL = 0xFFFF   # MISSION_CURRENT.total when there is no mission
MODE_UNKNOWN, MODE_IN_MISSION, MODE_SUSPENDED = 0, 1, 2   # MISSION_CURRENT.mission_mode


@dataclass(frozen=True)
class Client:
    """One ground station: the endpoint it talks through and its MAVLink address."""

    ep: object
    sysid: int
    compid: int

    @classmethod
    def of(cls, msg, ep) -> "Client":
        return cls(ep, msg.get_srcSystem(), msg.get_srcComponent())

    def ack(self, result: int, mission_type: int = TYPE_MISSION) -> None:
        self.ep.send(C.MAVLink_mission_ack_message(self.sysid, self.compid, result, mission_type))


@dataclass
class Upload:
    """An upload in progress: the items so far (``len(items)`` is the seq to
    request next), when the last request went out (in the client's clock)
    and how many re-requests have gone unanswered since the last progress."""

    client: Client
    count: int
    items: list = field(default_factory=list)
    sent_us: int = 0
    retries: int = 0


class MissionStats:
    """Counters for the FCC report: finished operations and ignored messages."""

    __slots__ = ("uploads", "rejected", "cancelled", "downloads", "stray")

    def __init__(self):
        self.uploads = self.rejected = self.cancelled = self.downloads = self.stray = 0


class MissionService:
    """The mission (type 0) and the protocol around it: ``items`` and
    ``version`` are the accepted mission as published on the bus, ``current``
    the item MISSION_CURRENT reports, ``stats`` the counters."""

    def __init__(self, bus, router, commands, store, params, clock):
        self.bus = bus
        self.router = router
        self.store = store
        self.params = params
        self.clock = clock
        self.items, self.version = store.load()
        self.current = 0
        self.stats = MissionStats()
        self._upload: Upload | None = None
        self._last_ack = None           # (client, seq, result) of the last finished upload
        self._downloads = set()         # (client, mission_type) owing us a closing MISSION_ACK
        self._serial = 0
        self._seen_current = None
        self._seen_reached = 0
        self._register(router, commands)
        self._publish()

    def _register(self, router, commands) -> None:
        for msg_type, handler in (
                ("MISSION_COUNT", self._on_count), ("MISSION_ITEM_INT", self._on_item),
                ("MISSION_ITEM", self._on_item), ("MISSION_REQUEST_LIST", self._on_request_list),
                ("MISSION_REQUEST_INT", self._on_request), ("MISSION_REQUEST", self._on_request),
                ("MISSION_ACK", self._on_ack), ("MISSION_CLEAR_ALL", self._on_clear),
                ("MISSION_SET_CURRENT", self._on_set_current),
                ("MISSION_WRITE_PARTIAL_LIST", self._on_partial), ("MISSION_REQUEST_PARTIAL_LIST", self._on_partial)):
            router.register(msg_type, handler)
        commands.add(C.MAV_CMD_DO_SET_MISSION_CURRENT, self._cmd_set_current)
        router.add_ticker(self._tick)
        router.add_streams([Stream("MISSION_CURRENT", 1.0, self.mission_current)])

    # -- upload --

    def _on_count(self, msg, ep) -> None:
        client = Client.of(msg, ep)
        if msg.mission_type != TYPE_MISSION:
            empty_ok = msg.mission_type in EMPTY_TYPES and msg.count == 0
            client.ack(ACCEPTED if empty_ok else C.MAV_MISSION_UNSUPPORTED, msg.mission_type)
        elif self._upload is not None and self._upload.client != client:
            client.ack(C.MAV_MISSION_DENIED)
        elif msg.count > self.params.get(MIS_MAX_ITEMS.name, MIS_MAX_ITEMS.default):
            self._upload = None
            client.ack(C.MAV_MISSION_NO_SPACE)
        elif msg.count == 0:
            self._upload = None
            client.ack(self._replace(()))
        else:
            self._upload = Upload(client, msg.count)
            self._last_ack = None
            self._request(self._upload)

    def _on_item(self, msg, ep) -> None:
        client, up = Client.of(msg, ep), self._upload
        if up is None or up.client != client or msg.mission_type != TYPE_MISSION:
            self._repeat_ack_or_stray(client, msg.seq)
        elif msg.seq != len(up.items):
            self._request(up)
        else:
            self._accept_item(up, msg)

    def _accept_item(self, up: Upload, msg) -> None:
        item, result = from_wire(msg, up.count)
        if result != ACCEPTED:
            self.stats.rejected += 1
            self._finish(up, msg.seq, result)
            return
        up.items.append(item)
        up.retries = 0
        if len(up.items) < up.count:
            self._request(up)
            return
        result = self._replace(tuple(up.items))
        if result == ACCEPTED:
            self.stats.uploads += 1
        self._finish(up, msg.seq, result)

    def _request(self, up: Upload) -> None:
        c = up.client
        c.ep.send(C.MAVLink_mission_request_int_message(c.sysid, c.compid, len(up.items), TYPE_MISSION))
        up.sent_us = c.ep.now_us()

    def _finish(self, up: Upload, seq: int, result: int) -> None:
        up.client.ack(result)
        self._upload = None
        self._last_ack = (up.client, seq, result)

    def _repeat_ack_or_stray(self, client: Client, seq: int) -> None:
        """An item outside an upload: the client's repeat of the item we ended
        on (our ACK got lost, so it timed out and resent) gets the same ACK
        again; anything else is stray."""
        if self._last_ack is not None and self._last_ack[:2] == (client, seq):
            client.ack(self._last_ack[2])
        else:
            self.stats.stray += 1

    def _check_timeout(self) -> None:
        up = self._upload
        if up is None or up.client.ep.now_us() - up.sent_us < ITEM_TIMEOUT_US:
            return
        if up.retries >= MAX_RETRIES:
            self._upload = None
            self.stats.cancelled += 1
            up.client.ack(C.MAV_MISSION_OPERATION_CANCELLED)
            return
        up.retries += 1
        self._request(up)

    def _replace(self, items: tuple) -> int:
        """Make ``items`` the mission: on disk first, then on the bus."""
        try:
            self.store.save(items, self.version + 1)
        except OSError as exc:
            self.bus.emit(SEV_WARNING, f"Mission not stored: {exc}")
            return C.MAV_MISSION_ERROR
        self.items, self.version, self.current = items, self.version + 1, 0
        self._publish()
        self.router.broadcast(self.mission_current())
        return ACCEPTED

    def _publish(self) -> None:
        self.bus.publish(Mission(t_us=self.clock(), items=self.items, version=self.version))

    # -- download, clear, cancel, partial --

    def _on_request_list(self, msg, ep) -> None:
        client = Client.of(msg, ep)
        if msg.mission_type == TYPE_MISSION:
            count = len(self.items)
        elif msg.mission_type in EMPTY_TYPES:
            count = 0
        else:
            self.stats.stray += 1
            client.ack(C.MAV_MISSION_UNSUPPORTED, msg.mission_type)
            return
        ep.send(C.MAVLink_mission_count_message(client.sysid, client.compid, count, msg.mission_type))
        self._downloads.add((client, msg.mission_type))

    def _on_request(self, msg, ep) -> None:
        client = Client.of(msg, ep)
        if msg.mission_type == TYPE_MISSION and 0 <= msg.seq < len(self.items):
            ep.send(self.items[msg.seq].to_msg(client.sysid, client.compid, int(msg.seq == self.current)))
        else:
            self.stats.stray += 1
            client.ack(C.MAV_MISSION_INVALID_SEQUENCE, msg.mission_type)

    def _on_ack(self, msg, ep) -> None:
        client, up = Client.of(msg, ep), self._upload
        key = (client, msg.mission_type)
        if up is not None and up.client == client and msg.mission_type == TYPE_MISSION and msg.type != ACCEPTED:
            self._upload = None
            self.stats.cancelled += 1
        elif key in self._downloads:
            self._downloads.discard(key)
            self.stats.downloads += 1
        else:
            self.stats.stray += 1

    def _on_clear(self, msg, ep) -> None:
        """Clears the stored mission; an upload in progress carries on and
        replaces it when complete, as it would have replaced the old one."""
        client = Client.of(msg, ep)
        if msg.mission_type in (TYPE_MISSION, TYPE_ALL):
            client.ack(self._replace(()), msg.mission_type)
        elif msg.mission_type in EMPTY_TYPES:
            client.ack(ACCEPTED, msg.mission_type)
        else:
            self.stats.stray += 1
            client.ack(C.MAV_MISSION_UNSUPPORTED, msg.mission_type)

    def _on_partial(self, msg, ep) -> None:
        Client.of(msg, ep).ack(C.MAV_MISSION_UNSUPPORTED, msg.mission_type)

    # -- set current, progress --

    def _on_set_current(self, msg, ep) -> None:
        ok, reason = self._set_current(msg.seq)
        if not ok:
            self.router.broadcast_text(SEV_WARNING, reason)

    def _cmd_set_current(self, c, ep):
        """MAV_CMD_DO_SET_MISSION_CURRENT: param1 item (-1 = the current one),
        param2 reset (0/1). The navigator has no jump-counter reset, so a
        reset re-sends the item as a set-current (the navigator restarts it)."""
        if c.param2 not in (0, 1):
            return C.MAV_RESULT_DENIED, "param2 (reset) must be 0 or 1"
        if not (math.isfinite(c.param1) and c.param1 == int(c.param1)):
            return C.MAV_RESULT_DENIED, "param1 must be an item number"
        ok, reason = self._set_current(self.current if c.param1 == -1 else int(c.param1))
        return (True, "") if ok else (C.MAV_RESULT_FAILED, reason)

    def _set_current(self, seq: int):
        if not 0 <= seq < len(self.items):
            return False, f"Mission has no item {seq} ({len(self.items)} items)"
        self.current = seq
        self._serial += 1
        self.bus.publish(MissionSetCurrent(t_us=self.clock(), seq=seq, serial=self._serial))
        self.router.broadcast(self.mission_current())
        return True, ""

    def _tick(self, now_us: int) -> None:
        self._check_timeout()
        self._watch_progress()

    def _watch_progress(self) -> None:
        """MISSION_ITEM_REACHED per reach and MISSION_CURRENT per change of
        the navigator's current item (devguide 'Monitor Mission Progress').
        A falling reached_count (the navigator started a new run) re-bases."""
        st = self.bus.get(MissionStatus)
        if st is None:
            return
        new = st.reached_count - self._seen_reached
        if new > 0:      # several items can complete in one navigator step (DO_ items)
            for seq in st.reached_log[-min(new, len(st.reached_log)):]:
                self.router.broadcast(C.MAVLink_mission_item_reached_message(int(seq)))
        self._seen_reached = st.reached_count
        if st.version == self.version and st.current != self._seen_current:
            self._seen_current = st.current
            self.current = int(st.current)
            self.router.broadcast(self.mission_current())

    def mission_current(self):
        """MISSION_CURRENT: seq, total (UINT16_MAX = no mission), mission_state, mission_mode."""
        total = len(self.items) or NO_MISSION_TOTAL
        return C.MAVLink_mission_current_message(self.current, total, self._state(), self._mode())

    def _state(self) -> int:
        if not self.items:
            return C.MISSION_STATE_NO_MISSION
        st = self.bus.get(MissionStatus)
        ours = st is not None and st.version == self.version
        if ours and st.finished:
            return C.MISSION_STATE_COMPLETE
        vs = self.bus.get(VehicleStatus)
        if vs is not None and vs.armed and self._mode() == MODE_IN_MISSION:
            return C.MISSION_STATE_ACTIVE
        if ours and (st.reached_count > 0 or st.current > 0):
            return C.MISSION_STATE_PAUSED
        return C.MISSION_STATE_NOT_STARTED

    def _mode(self) -> int:
        """MISSION_CURRENT.mission_mode: 0 unknown, 1 in mission mode, 2 suspended."""
        vs = self.bus.get(VehicleStatus)
        if vs is None:
            return MODE_UNKNOWN
        return MODE_IN_MISSION if (vs.main_mode, vs.sub_mode) == modes.MISSION else MODE_SUSPENDED
