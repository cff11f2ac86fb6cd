"""Ground-station endpoints: MAVLink over UDP, PX4 SITL port conventions.

Each endpoint binds a local UDP port and sends to a remote port on
localhost until a ground station is heard, then to whoever spoke last
(vocab/ports.py: the vehicle's own GCS port 15550 + instance, MAVSDK's API
port 14540 + instance). A vehicle of a fleet also sends its ground-station
link to the shared port (14550, ``also_to``), as every PX4 instance does, so
that one QGroundControl, MAVProxy or MAVSDK connection sees every vehicle.

Each endpoint carries the *clock of the ground station behind it*
(DESIGN.md, 'Time'): the wall clock for an external client, or the
simulated clock for a scripted ground station that runs on sim time. Stream
schedules and every timer that waits on a ground station read that clock,
so a real client at any speed-up sees its usual rates and timeouts.

Sim-clock ground stations can also hold the FCC in *GCS lockstep*: every
``sync_period_us`` of sim time the FCC sends TIMESYNC(tc1=0, ts1=now) and
processes that endpoint's messages until the matching reply
TIMESYNC(tc1!=0, ts1=now) arrives (the standard TIMESYNC answer). Whatever
the ground station sent in reaction to the telemetry of that instant is then
applied at exactly that instant, which makes scripted flights reproducible.

With a ``tlog`` (vocab/tlog.py's TlogWriter, shared by the endpoints) every frame an endpoint
sends, and every good frame it receives, is recorded: the ground-station link as MAVProxy
records it -- except SETUP_SIGNING, whose payload is the signing key.

With signing (fcc/links/signing.py, one state shared by the endpoints) each
endpoint signs what it sends with its own link ID and refuses what its
policy refuses; only frames that pass as signed -- or every good frame,
with signing off -- count as the ground station's: they move the address
the endpoint replies to and its HEARTBEATs time the link-loss failsafe.

Endpoints bind ``host`` (127.0.0.1 unless ``--bind``) and send to
``remote_host`` (127.0.0.1) until a ground station is heard.
"""
from __future__ import annotations

import os
import socket
import struct
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc.links.signing import REFUSED, Signing, SignedParser  # noqa: E402
from vocab import ports  # noqa: E402

SYNC_RESEND_S = 0.5
SYNC_GIVE_UP_S = 30.0


class _Sink:
    def write(self, data):
        pass


def _fresh_parser(signing: Signing | None) -> mavlink.MAVLink:
    parser = SignedParser(_Sink())
    parser.robust_parsing = True
    if signing is not None:
        parser.signing = signing.state
    return parser


class LinkStats:
    """Counters of what arrived on an endpoint, for telemetry."""

    __slots__ = ("rx_msgs", "tx_msgs", "bad_frames", "foreign_target", "signing_refused", "unpackable")

    def __init__(self):
        self.rx_msgs = self.tx_msgs = self.bad_frames = self.foreign_target = self.signing_refused = 0
        self.unpackable = 0          # messages with a value their field cannot hold (dropped, counted)


class GcsEndpoint:
    """One UDP endpoint towards one kind of ground station."""

    def __init__(self, name: str, local_port: int, remote_port: int, mav: mavlink.MAVLink,
                 clock, host: str = "127.0.0.1", also_to: int = 0, signing: Signing | None = None,
                 link_id: int = 0, remote_host: str = "127.0.0.1"):
        self.name = name
        self.also = (remote_host, also_to) if also_to else None
        self.mav = mav
        self.clock = clock
        self.remote = (remote_host, remote_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, local_port))
        self.sock.setblocking(False)
        self.signing = signing
        self.link_id = link_id
        self.parser = _fresh_parser(signing)
        self.stats = LinkStats()
        self.heard = False
        self.gcs_heartbeat_us = None      # last GCS HEARTBEAT, in this endpoint's clock (link-loss timing)
        self.sync_period_us = 0
        self._next_sync_us = 0
        self.on_wall_clock = clock is wall_clock_us    # served as messages arrive (Router.serve)
        self.tlog = None                                 # a TlogWriter recording this link, or None
        self.next_stream_us = 0                         # when a stream is next due here (Router.send_streams)

    def now_us(self) -> int:
        return self.clock()

    def gcs_silence_us(self):
        """How long since a ground station's HEARTBEAT, in the ground station's
        clock; None before the first one (link loss counts only after that)."""
        return None if self.gcs_heartbeat_us is None else self.clock() - self.gcs_heartbeat_us

    def send(self, msg) -> None:
        if self.signing is not None and self.signing.enabled:
            self.signing.refresh()
            self.signing.state.link_id = self.link_id
        try:
            frame = msg.pack(self.mav)
        except (struct.error, OverflowError):   # a field out of its type's range: that message is lost, not the task
            self.stats.unpackable += 1
            return
        if self.tlog is not None:
            self.tlog.write(frame, to_vehicle=False)
        try:
            self.sock.sendto(frame, self.remote)
            if self.also is not None and self.also != self.remote:
                self.sock.sendto(frame, self.also)
            self.stats.tx_msgs += 1
        except OSError:
            pass  # nobody listening yet: UDP drops it, as on a radio link

    def poll(self) -> list:
        """Every complete message waiting on the socket (non-blocking)."""
        msgs = []
        if self.signing is not None and self.signing.enabled:
            self.signing.refresh()
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return msgs
            except OSError:
                return msgs  # e.g. ICMP port unreachable surfaced on Linux
            msgs.extend(self._decode(data, addr))

    def _decode(self, data: bytes, addr) -> list:
        try:
            msgs = self.parser.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 -- MAVError, or struct/index errors on mangled payloads
            self.stats.bad_frames += 1
            self.parser = _fresh_parser(self.signing)
            return []
        good = []
        genuine = False
        signed_only = self.signing is not None and self.signing.enabled
        for msg in msgs:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                self._bad(msg)
                continue
            if signed_only and not msg._signed:
                good.append(msg)          # a radio's RADIO_STATUS, or a HEARTBEAT with MAV_SIGN_HB 1
                continue
            genuine = True
            if kind == "HEARTBEAT" and msg.type == mavlink.MAV_TYPE_GCS:
                self.gcs_heartbeat_us = self.clock()
            if self.tlog is not None and kind != "SETUP_SIGNING":
                self.tlog.write(msg.get_msgbuf(), to_vehicle=True)
            good.append(msg)
        if genuine:
            self.remote = addr
            self.heard = True
        self.stats.rx_msgs += len(good)
        return good

    def _bad(self, msg) -> None:
        if msg.reason == REFUSED:
            self.stats.signing_refused += 1
            self.signing.refused(self.name)
        else:
            self.stats.bad_frames += 1

    def sync_due(self, sim_now_us: int) -> bool:
        return self.sync_period_us > 0 and sim_now_us >= self._next_sync_us

    def sync(self, sim_now_us: int, handle) -> None:
        """GCS lockstep barrier (see module docstring); ``handle(msg, ep)``
        processes every message that arrives before the reply."""
        self._next_sync_us = sim_now_us + self.sync_period_us
        ts = sim_now_us * 1000
        request = mavlink.MAVLink_timesync_message(0, ts)
        start = last_sent = time.monotonic()
        self.send(request)
        self.sock.setblocking(True)
        self.sock.settimeout(SYNC_RESEND_S)
        try:
            while True:
                for msg in self._blocking_poll():
                    if msg.get_msgId() == mavlink.MAVLINK_MSG_ID_TIMESYNC and msg.tc1 != 0 and msg.ts1 == ts:
                        return
                    handle(msg, self)
                now = time.monotonic()
                if now - start > SYNC_GIVE_UP_S:
                    self.sync_period_us = 0  # the scripted GCS is gone: run on without it
                    return
                if now - last_sent >= SYNC_RESEND_S:
                    self.send(request)
                    last_sent = now
        finally:
            self.sock.setblocking(False)

    def _blocking_poll(self) -> list:
        try:
            data, addr = self.sock.recvfrom(65536)
        except (socket.timeout, OSError):
            return []
        return self._decode(data, addr)

    def close(self) -> None:
        self.sock.close()


def wall_clock_us() -> int:
    return int(time.monotonic() * 1e6)


def default_endpoints(instance: int, mav: mavlink.MAVLink, sim_clock, gcs_on_sim_clock: bool,
                      gcs_shared_port: int = 0, signing: Signing | None = None, bind: str = "127.0.0.1"):
    """The two PX4-style links: ground stations and API clients (vocab/ports.py).

    With ``gcs_on_sim_clock`` (``sitl fly``, tests) the API link faces a
    scripted ground station on the simulated clock; otherwise both face the
    wall clock of real clients. ``gcs_shared_port``: the fleet's ground-station
    port the GCS link also sends to (0: none). ``signing``: the vehicle's
    signing state (link IDs 0 and 1); ``bind``: the address both listen on.
    """
    api_clock = sim_clock if gcs_on_sim_clock else wall_clock_us
    return [
        GcsEndpoint("gcs", ports.local_gcs(instance), ports.gcs(instance), mav, wall_clock_us,
                    host=bind, also_to=gcs_shared_port, signing=signing, link_id=0),
        GcsEndpoint("api", ports.local_api(instance), ports.api(instance), mav, api_clock,
                    host=bind, signing=signing, link_id=1),
    ]
