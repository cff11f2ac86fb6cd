"""The mission protocol as ground stations see it (fcc/mission/).

SITL tests: a wall-clock pymavlink client against a free-running SITL
(conftest ``sitl_factory``), playing the devguide's client side
(``services/mission.md``) with its timeouts and retries; MAVProxy driven
through its stdin. In-process tests, with a fake endpoint, cover the store's
corrupt-file path, the stray counter, the upload timer's clock and 5000
hostile messages. Instances 40-44.
"""
from __future__ import annotations

import math
import os
import random
import re
import select
import socket
import threading
import time
from types import SimpleNamespace

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from conftest import inst, mavlink_client  # noqa: E402
from mavproxy_driver import STARTUP_S, MavProxy  # noqa: E402
from fcc.links.gcs import LinkStats  # noqa: E402
from fcc.mission.protocol import ITEM_TIMEOUT_US, MAX_RETRIES, MissionService  # noqa: E402
from fcc.mission.store import MissionStore  # noqa: E402
from fcc.services.router import Router  # noqa: E402
from fcc.topics import Bus, Mission  # noqa: E402
from vocab import ports  # noqa: E402
from vocab.mission_items import MissionItem  # noqa: E402

C = mavutil.mavlink
TIMEOUT_S = 0.25           # devguide: mission item timeout
RETRIES = 5                # devguide: max retries
REL, GLOBAL, MISSION_FRAME, LOCAL = (C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, C.MAV_FRAME_GLOBAL_INT,
                                     C.MAV_FRAME_MISSION, C.MAV_FRAME_LOCAL_NED)
LAT0, LON0 = 473977420, 85455940   # degE7, the simulator's home
NAN = math.nan


# -- building items (target 1/1; the FCC is system 1, component 1) --

def item(seq, command=C.MAV_CMD_NAV_WAYPOINT, frame=REL, p=(0.0, 2.0, 0.0, NAN), x=None, y=None, z=10.0,
         mission_type=0):
    x = LAT0 + 1000 * seq if x is None else x
    y = LON0 if y is None else y
    return C.MAVLink_mission_item_int_message(1, 1, seq, frame, command, 0, 1, *p, x, y, z, mission_type)


def do(seq, command, p):
    return item(seq, command, MISSION_FRAME, p, x=0, y=0, z=0.0)


def stored(msgs) -> list:
    return [MissionItem.from_msg(m) for m in msgs]


def same(a, b) -> bool:
    """Item lists equal, NaN included (repr shows NaN as nan on both sides)."""
    return repr(list(a)) == repr(list(b))


GOOD = [item(0, C.MAV_CMD_NAV_TAKEOFF, p=(0.0, 0.0, 0.0, NAN), x=0, y=0, z=10.0),
        item(1), item(2, C.MAV_CMD_NAV_LOITER_TIME, p=(3.0, 0.0, 0.0, NAN)),
        item(3, C.MAV_CMD_NAV_RETURN_TO_LAUNCH, MISSION_FRAME, (NAN, NAN, NAN, NAN), x=0, y=0, z=0.0)]


# -- client side of the protocol --

def connect(instance: int, port=ports.api, sysid: int = 245):
    conn = mavlink_client(instance, port, sysid)
    assert conn.recv_match(type="HEARTBEAT", blocking=True, timeout=30), "no heartbeat from the FCC"
    return conn


def expect(conn, types, cond=lambda m: True, timeout_s: float = 2.0):
    """The first message of ``types`` satisfying ``cond`` within the timeout, else None."""
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        m = conn.recv_match(type=types, blocking=True, timeout=left)
        if m is not None and cond(m):
            return m
    return None


def drain(conn) -> None:
    while conn.recv_match(blocking=False) is not None:
        pass


def upload(conn, msgs, mission_type: int = 0, timeout_s: float = TIMEOUT_S,
           give_up_s: float = TIMEOUT_S * (RETRIES + 1)):
    """Client side of an upload: MISSION_COUNT, then each requested item.
    On a timeout it re-sends what it sent last -- the COUNT while no request
    has come, else the last item (whose answer may have been lost) -- and
    gives up after ``give_up_s`` without progress. Returns the MISSION_ACK
    result, or None."""
    drain(conn)
    last = C.MAVLink_mission_count_message(1, 1, len(msgs), mission_type)
    conn.mav.send(last)
    progress = time.monotonic()
    while time.monotonic() - progress < give_up_s:
        m = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True,
                            timeout=timeout_s)
        if m is None:
            conn.mav.send(last)
        elif m.mission_type != mission_type:
            continue
        elif m.get_type() == "MISSION_ACK":
            return m.type
        elif m.seq < len(msgs):
            if last is not msgs[m.seq]:
                last, progress = msgs[m.seq], time.monotonic()
            conn.mav.send(last)
    return None


def ask(conn, msg, reply: str, cond=lambda m: True):
    """Send ``msg`` until ``reply`` comes (devguide timeout and retries)."""
    for _ in range(RETRIES + 1):
        conn.mav.send(msg)
        m = expect(conn, reply, cond, TIMEOUT_S)
        if m is not None:
            return m
    raise AssertionError(f"no {reply} in answer to {msg.get_type()}")


def download(conn, mission_type: int = 0, legacy: bool = False) -> list:
    """Client side of a download: REQUEST_LIST, each item, closing ACK."""
    drain(conn)
    count = ask(conn, C.MAVLink_mission_request_list_message(1, 1, mission_type), "MISSION_COUNT",
                lambda m: m.mission_type == mission_type).count
    request = C.MAVLink_mission_request_message if legacy else C.MAVLink_mission_request_int_message
    items = [MissionItem.from_msg(ask(conn, request(1, 1, seq, mission_type), "MISSION_ITEM_INT",
                                      lambda m, seq=seq: m.seq == seq)) for seq in range(count)]
    conn.mav.send(C.MAVLink_mission_ack_message(1, 1, C.MAV_MISSION_ACCEPTED, mission_type))
    return items


# -- 1. every NACK keeps the old mission --

NACKS = [
    ("unsupported command", do(1, C.MAV_CMD_DO_SET_SERVO, (1, 1500, 0, 0)), C.MAV_MISSION_UNSUPPORTED),
    ("terrain frame", item(1, frame=C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT), C.MAV_MISSION_UNSUPPORTED_FRAME),
    ("DO_ item in LOCAL_NED", item(1, C.MAV_CMD_DO_JUMP, LOCAL, (0, 1, 0, 0)), C.MAV_MISSION_UNSUPPORTED_FRAME),
    ("latitude > 90", item(1, x=910000000), C.MAV_MISSION_INVALID_PARAM5_X),
    ("unset position 0/0", item(1, x=0, y=0), C.MAV_MISSION_INVALID_PARAM5_X),
    ("longitude > 180", item(1, y=1810000000), C.MAV_MISSION_INVALID_PARAM6_Y),
    ("altitude NaN", item(1, z=NAN), C.MAV_MISSION_INVALID_PARAM7),
    ("altitude 20 km", item(1, z=20000.0), C.MAV_MISSION_INVALID_PARAM7),
    ("negative hold time", item(1, p=(-1.0, 2.0, 0.0, NAN)), C.MAV_MISSION_INVALID_PARAM1),
    ("negative acceptance radius", item(1, p=(0.0, -2.0, 0.0, NAN)), C.MAV_MISSION_INVALID_PARAM2),
    ("NaN pass radius", item(1, p=(0.0, 2.0, NAN, NAN)), C.MAV_MISSION_INVALID_PARAM3),
    ("yaw 720 deg", item(1, p=(0.0, 2.0, 0.0, 720.0)), C.MAV_MISSION_INVALID_PARAM4),
    ("jump past the end", do(1, C.MAV_CMD_DO_JUMP, (5, 1, 0, 0)), C.MAV_MISSION_INVALID_PARAM1),
    ("jump repeat -2", do(1, C.MAV_CMD_DO_JUMP, (0, -2, 0, 0)), C.MAV_MISSION_INVALID_PARAM2),
    ("speed 0", do(1, C.MAV_CMD_DO_CHANGE_SPEED, (1, 0, -1, 0)), C.MAV_MISSION_INVALID_PARAM2),
    ("gripper hold", do(1, C.MAV_CMD_DO_GRIPPER, (1, 2, 0, 0)), C.MAV_MISSION_INVALID_PARAM2),
    ("yaw direction 2", do(1, C.MAV_CMD_CONDITION_YAW, (90, 10, 2, 0)), C.MAV_MISSION_INVALID_PARAM3),
    ("yaw relative NaN", do(1, C.MAV_CMD_CONDITION_YAW, (90, 10, 1, NAN)), C.MAV_MISSION_INVALID_PARAM4),
    ("legacy MISSION_ITEM NaN latitude",
     C.MAVLink_mission_item_message(1, 1, 1, REL, C.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 2, 0, NAN, NAN, 8.5, 10, 0),
     C.MAV_MISSION_INVALID_PARAM5_X),
]


def test_every_nack_has_its_exact_code_and_keeps_the_old_mission(sitl_factory):
    n = inst(40)
    procs = sitl_factory(n)
    conn = connect(n)
    assert upload(conn, GOOD) == C.MAV_MISSION_ACCEPTED, procs.log_tail("fcc.log")
    results = {name: upload(conn, [GOOD[0], msg]) for name, msg, _ in NACKS}
    assert results == {name: code for name, _, code in NACKS}
    conn.mav.send(C.MAVLink_mission_count_message(1, 1, 10001, 0))
    assert expect(conn, "MISSION_ACK").type == C.MAV_MISSION_NO_SPACE
    conn.mav.send(C.MAVLink_mission_write_partial_list_message(1, 1, 0, 1, 0))
    assert expect(conn, "MISSION_ACK").type == C.MAV_MISSION_UNSUPPORTED
    _denied_while_another_client_uploads(conn, n)
    _timeout_cancels(conn)
    _stray_messages_change_nothing(conn)
    assert same(download(conn), stored(GOOD))
    _wrong_seq_is_re_requested_and_count_restarts(conn)


def _request(conn, seq=None):
    m = expect(conn, "MISSION_REQUEST_INT", timeout_s=1.0)
    assert m is not None and (seq is None or m.seq == seq), m
    return m


def _denied_while_another_client_uploads(conn, instance):
    other = connect(instance, ports.gcs, sysid=246)
    drain(conn)
    conn.mav.send(C.MAVLink_mission_count_message(1, 1, 2, 0))
    _request(conn, 0)
    other.mav.send(C.MAVLink_mission_count_message(1, 1, 1, 0))
    assert expect(other, "MISSION_ACK").type == C.MAV_MISSION_DENIED
    other.close()
    conn.mav.send(C.MAVLink_mission_ack_message(1, 1, C.MAV_MISSION_OPERATION_CANCELLED, 0))  # client cancels


def _timeout_cancels(conn):
    """An upload the client abandons: 250 ms re-requests, 5 of them, then CANCELLED."""
    drain(conn)
    start = time.monotonic()
    conn.mav.send(C.MAVLink_mission_count_message(1, 1, 2, 0))
    requests = 0
    while (m := expect(conn, ["MISSION_REQUEST_INT", "MISSION_ACK"], timeout_s=1.0)).get_type() != "MISSION_ACK":
        assert m.seq == 0
        requests += 1
    elapsed = time.monotonic() - start
    assert m.type == C.MAV_MISSION_OPERATION_CANCELLED
    assert requests == 1 + MAX_RETRIES
    assert 6 * TIMEOUT_S - 0.05 < elapsed < 6 * TIMEOUT_S + 1.5   # slack above: a loaded CI machine's scheduling


def _stray_messages_change_nothing(conn):
    conn.mav.send(GOOD[1])                                                     # item, no upload
    conn.mav.send(C.MAVLink_mission_ack_message(1, 1, C.MAV_MISSION_ACCEPTED, 0))  # ACK out of nowhere
    conn.mav.send(item(0, mission_type=7))                                     # unknown mission type
    conn.mav.send(C.MAVLink_mission_request_int_message(1, 1, 99, 0))            # no such item
    assert expect(conn, "MISSION_ACK").type == C.MAV_MISSION_INVALID_SEQUENCE
    conn.write(b"\xfd\x09garbage-that-is-no-frame" * 4)


def _wrong_seq_is_re_requested_and_count_restarts(conn):
    new = [item(0), item(1), item(2)]
    drain(conn)
    conn.mav.send(C.MAVLink_mission_count_message(1, 1, 3, 0))
    _request(conn, 0)
    conn.mav.send(new[1])                       # out of sequence: dropped, 0 re-requested
    _request(conn, 0)
    conn.mav.send(new[0])
    _request(conn, 1)
    conn.mav.send(C.MAVLink_mission_count_message(1, 1, 3, 0))   # ArduPilot MissionRetransfer
    _request(conn, 0)
    assert upload(conn, new) == C.MAV_MISSION_ACCEPTED
    assert same(download(conn), stored(new))


# -- 2. round trip, set current, clear, fence and rally --

ALL_COMMANDS = [
    item(0, C.MAV_CMD_NAV_TAKEOFF, p=(0.0, 0.0, 0.0, 90.0), x=0, y=0, z=12.5),
    item(1, p=(1.5, 0.5, 0.0, NAN)),
    do(2, C.MAV_CMD_DO_CHANGE_SPEED, (1.0, 3.5, -1.0, 0.0)),
    item(3, C.MAV_CMD_NAV_LOITER_TIME, GLOBAL, (2.0, 0.0, 0.0, NAN), z=500.0),
    do(4, C.MAV_CMD_CONDITION_YAW, (90.0, 20.0, 1.0, 0.0)),
    do(5, C.MAV_CMD_CONDITION_DELAY, (1.0, 0.0, 0.0, 0.0)),
    do(6, C.MAV_CMD_DO_GRIPPER, (1.0, 1.0, 0.0, 0.0)),
    item(7, frame=LOCAL, x=50000, y=-20000, z=-8.0),
    do(8, C.MAV_CMD_DO_JUMP, (1.0, 2.0, 0.0, 0.0)),
    do(9, C.MAV_CMD_DO_SET_HOME, (1.0, 0.0, 0.0, 0.0)),
    item(10, C.MAV_CMD_NAV_LOITER_UNLIM, p=(0.0, 0.0, 0.0, NAN)),
    item(11, C.MAV_CMD_NAV_RETURN_TO_LAUNCH, MISSION_FRAME, (NAN,) * 4, x=0, y=0, z=NAN),
    item(12, C.MAV_CMD_NAV_LAND, p=(0.0, 0.0, 0.0, NAN), x=0, y=0, z=0.0),
]


def test_round_trip_set_current_clear_and_empty_fence_rally(sitl_factory):
    procs = sitl_factory(inst(41))
    conn = connect(inst(41))
    assert upload(conn, ALL_COMMANDS) == C.MAV_MISSION_ACCEPTED, procs.log_tail("fcc.log")
    assert same(download(conn), stored(ALL_COMMANDS))
    assert same(download(conn, legacy=True), stored(ALL_COMMANDS))   # MISSION_REQUEST -> MISSION_ITEM_INT

    conn.mav.send(C.MAVLink_mission_set_current_message(1, 1, 5))
    assert expect(conn, "MISSION_CURRENT", lambda m: m.seq == 5 and m.total == len(ALL_COMMANDS))
    conn.mav.command_long_send(1, 1, C.MAV_CMD_DO_SET_MISSION_CURRENT, 0, 2, 0, 0, 0, 0, 0, 0)
    assert expect(conn, "COMMAND_ACK").result == C.MAV_RESULT_ACCEPTED
    assert expect(conn, "MISSION_CURRENT", lambda m: m.seq == 2)
    conn.mav.command_long_send(1, 1, C.MAV_CMD_DO_SET_MISSION_CURRENT, 0, 99, 0, 0, 0, 0, 0, 0)
    assert expect(conn, "COMMAND_ACK").result == C.MAV_RESULT_FAILED

    for mission_type in (C.MAV_MISSION_TYPE_FENCE, C.MAV_MISSION_TYPE_RALLY):
        assert download(conn, mission_type) == []
        assert upload(conn, [item(0, mission_type=mission_type)], mission_type) == C.MAV_MISSION_UNSUPPORTED
        assert upload(conn, [], mission_type) == C.MAV_MISSION_ACCEPTED
    assert same(download(conn), stored(ALL_COMMANDS))     # fence/rally operations left the mission alone

    conn.mav.send(C.MAVLink_mission_clear_all_message(1, 1, 0))
    assert expect(conn, "MISSION_ACK").type == C.MAV_MISSION_ACCEPTED
    assert download(conn) == []
    no_mission = lambda m: m.total == 0xFFFF and m.mission_state == C.MISSION_STATE_NO_MISSION  # noqa: E731
    assert expect(conn, "MISSION_CURRENT", no_mission)


# -- 3. persistence --

def test_mission_survives_an_fcc_restart(sitl_factory):
    procs = sitl_factory(inst(42))
    conn = connect(inst(42))
    assert upload(conn, GOOD) == C.MAV_MISSION_ACCEPTED, procs.log_tail("fcc.log")
    conn.close()
    procs.stop()
    sitl_factory(inst(42), run_dir=procs.cfg.run_dir)
    conn = connect(inst(42))
    assert same(download(conn), stored(GOOD))


def test_corrupt_mission_file_warns_and_starts_empty(tmp_path, capsys):
    path = tmp_path / "mission.json"
    store = MissionStore(str(path))
    store.save(stored(GOOD), 3)
    assert same(store.load()[0], stored(GOOD)) and store.load()[1] == 3
    path.write_text('{"version": 4, "items": [{"seq": 0, "frame": 6')
    assert store.load() == ((), 0)
    assert "warning: ignoring stored mission" in capsys.readouterr().err


# -- 4. 500 items through a lossy link --

class LossyRelay:
    """UDP relay between a client and the FCC's API link that drops each
    datagram with probability ``loss``, each direction with its own seeded
    random stream. It takes the port the FCC sends to (ports.api(instance));
    the client talks to ``port``."""

    def __init__(self, instance: int, loss: float, seed: int = 1):
        self.fcc_addr = ("127.0.0.1", ports.local_api(instance))
        self.fcc_side = self._socket(ports.api(instance))
        self.client_side = self._socket(0)
        self.port = self.client_side.getsockname()[1]
        self.client_addr = None
        self.loss = loss
        self.rng = {self.fcc_side: random.Random(seed), self.client_side: random.Random(seed + 1)}
        self.dropped = self.passed = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    @staticmethod
    def _socket(port: int) -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", port))
        return s

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.fcc_side.close()
        self.client_side.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.fcc_side, self.client_side], [], [], 0.05)
            for sock in ready:
                self._forward(sock)

    def _receive(self, sock):
        """(datagram, the socket to send it on, where to) -- None if nothing could be read."""
        try:
            data, addr = sock.recvfrom(65536)
        except OSError:
            return None
        if sock is self.client_side:
            self.client_addr = addr
            return data, self.fcc_side, self.fcc_addr
        return data, self.client_side, self.client_addr

    def _forward(self, sock) -> None:
        got = self._receive(sock)
        if got is None:
            return
        data, out, dest = got
        if dest is None or self.rng[sock].random() < self.loss:
            self.dropped += 1
            return
        self.passed += 1
        out.sendto(data, dest)


def _relay_client(relay: LossyRelay):
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{relay.port}", source_system=245, source_component=190)
    for _ in range(50):        # the relay learns the client's address from its first datagram
        conn.mav.heartbeat_send(C.MAV_TYPE_GCS, C.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        if conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2):
            return conn
    raise AssertionError("no heartbeat through the relay")


def _grid(n: int, alt: float) -> list:
    return [item(i, x=LAT0 + 100 * (i % 20), y=LON0 + 100 * (i // 20), z=alt) for i in range(n)]


def _timed_upload(instance, msgs, loss, seed=1, timeout_s=TIMEOUT_S):
    with LossyRelay(instance, loss, seed) as relay:
        conn = _relay_client(relay)
        start = time.monotonic()
        result = upload(conn, msgs, timeout_s=timeout_s, give_up_s=TIMEOUT_S * (RETRIES + 1))
        elapsed = time.monotonic() - start
        conn.close()
    return result, elapsed, relay.dropped


@pytest.mark.parametrize("speed, number", [(0.0, 43), (1.0, 46)])
def test_500_items_through_a_link_losing_20_percent_each_way(sitl_factory, capsys, speed, number):
    """The client re-sends after 20 ms instead of the devguide's 250 ms (its
    give-up time stays 1.5 s): at 20 % loss a third of the round trips fail,
    and 250 ms per failure would make 500 items take a minute. The FCC keeps
    its own 250 ms re-request timer. Free-running and at speed 1, where the
    link is served as messages arrive."""
    n = inst(number)
    procs = sitl_factory(n, speed=speed)
    clean = _grid(500, 10.0)
    lossy = _grid(500, 20.0)
    result, t_clean, _ = _timed_upload(n, clean, loss=0.0)
    assert result == C.MAV_MISSION_ACCEPTED, procs.log_tail("fcc.log")
    result, t_lossy, dropped = _timed_upload(n, lossy, loss=0.2, timeout_s=0.02)
    assert result == C.MAV_MISSION_ACCEPTED, procs.log_tail("fcc.log")
    with capsys.disabled():
        print(f"\n500-item upload, speed {speed:g}: {t_clean:.2f} s without loss, {t_lossy:.2f} s at 20 % loss each way "
              f"({dropped} datagrams dropped)")
    conn = connect(n)
    assert same(download(conn), stored(lossy))


# -- 5. MAVProxy --

WPL_ROWS = [  # index current frame command p1 p2 p3 p4 lat lon alt autocontinue; row 0 = home
    (0, 1, 0, 16, 0, 0, 0, 0, 47.397742, 8.545594, 488.0, 1),
    (1, 0, 3, 22, 0, 0, 0, 0, 0.0, 0.0, 10.0, 1),
    (2, 0, 3, 16, 0, 2, 0, 0, 47.3981, 8.5459, 15.0, 1),
    (3, 0, 3, 178, 1, 3, -1, 0, 0.0, 0.0, 0.0, 1),
    (4, 0, 3, 16, 0, 2, 0, 0, 47.3983, 8.5453, 15.0, 1),
    (5, 0, 3, 20, 0, 0, 0, 0, 0.0, 0.0, 0.0, 1),
]
LISTED = re.compile(r"(\d+) (\d+) (-?[\d.]+) (-?[\d.]+) (-?[\d.]+) p1=(-?[\d.]+) p2=(-?[\d.]+) "
                    r"p3=(-?[\d.]+) p4=(-?[\d.]+) cur=\d+ auto=(\d+)")


def _wpl_file(path) -> None:
    body = "\n".join("\t".join(str(v) for v in row) for row in WPL_ROWS)
    path.write_text("QGC WPL 110\n" + body + "\n")


def _close(a, b, tol) -> bool:
    return abs(a - b) <= tol


def test_mavproxy_wp_load_and_list(sitl_factory, tmp_path):
    """MAVProxy sends every row of the file, home row included, as seq 0..N-1
    (it assumes ArduPilot, where seq 0 is home), as MISSION_ITEM_INT with
    lat/lon truncated (int(deg * 1e7), not rounded), and never sends the
    closing MISSION_ACK. The FCC stores exactly what was sent: row 0 becomes
    item 0, a waypoint at home in frame 0."""
    n = inst(44)
    sitl_factory(n)
    wpl = tmp_path / "mission.waypoints"
    _wpl_file(wpl)
    mp = MavProxy(ports.gcs(n), tmp_path)
    try:
        mp.wait_for(r"Detected vehicle 1:1", timeout_s=STARTUP_S)
        since = mp.send(f"wp load {wpl}")
        mp.wait_for(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", since)
        since = mp.send("wp list")
        listed = [LISTED.search(line) for line in mp.wait_for(LISTED.pattern, since, count=len(WPL_ROWS))]
    finally:
        mp.close()
    listed = [m.groups() for m in listed if m]
    assert len(listed) == len(WPL_ROWS)
    for row, got in zip(WPL_ROWS, listed):
        assert (int(got[0]), int(got[1])) == (row[3], row[2])                  # command, frame
        assert all(_close(float(g), r, 1.5e-7) for g, r in zip(got[2:4], row[8:10]))   # lat, lon
        assert all(_close(float(g), r, 1e-4) for g, r in zip(got[4:9], (row[10], *row[4:8])))
    conn = connect(n)
    items = download(conn)
    assert [(i.command, i.frame) for i in items] == [(r[3], r[2]) for r in WPL_ROWS]
    assert (items[0].x, items[0].y, items[0].z) == (LAT0, LON0, 488.0)       # the home row, as a waypoint


# -- in-process: counters and timers on the endpoint's clock --

class FakeEndpoint:
    """Stands in for a GcsEndpoint: collects what is sent, keeps its own clock."""

    def __init__(self):
        self.sent = []
        self.t_us = 0
        self.stats = LinkStats()
        self.mav = mavutil.mavlink.MAVLink(None, srcSystem=1, srcComponent=1)

    def now_us(self) -> int:
        return self.t_us

    def send(self, msg) -> None:
        msg.pack(self.mav)          # as GcsEndpoint.send does: a field out of range would raise here
        self.sent.append(msg)

    def poll(self) -> list:
        return []


def _wire(msg, sysid=245, compid=190):
    """``msg`` as the router receives it: packed by a client, parsed back."""
    sender = mavutil.mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    return mavutil.mavlink.MAVLink(None).parse_buffer(msg.pack(sender))[0]


def _service(tmp_path):
    ep, bus = FakeEndpoint(), Bus()
    router = Router([ep], bus)
    service = MissionService(bus, router, SimpleNamespace(add=lambda cmd, fn: None),
                             MissionStore(str(tmp_path / "mission.json")), {}, clock=lambda: 0)
    return service, router, ep, bus


def test_stray_messages_are_counted_and_change_nothing(tmp_path):
    service, router, ep, bus = _service(tmp_path)
    for msg in (GOOD[1], C.MAVLink_mission_ack_message(1, 1, 0, 0), C.MAVLink_mission_request_int_message(1, 1, 3, 0),
                C.MAVLink_mission_request_list_message(1, 1, 9), C.MAVLink_mission_clear_all_message(1, 1, 9)):
        router.dispatch(_wire(msg), ep)
    assert service.stats.stray == 5
    assert bus.get(Mission).version == 0 and service.items == ()


def test_upload_timer_runs_on_the_clients_clock_not_the_sim_clock(tmp_path):
    """Sim time racing ahead (a 10x SITL) must not time out a wall-clock client."""
    service, router, ep, bus = _service(tmp_path)
    router.dispatch(_wire(C.MAVLink_mission_count_message(1, 1, 2, 0)), ep)
    requests = lambda: [m for m in ep.sent if m.get_type() == "MISSION_REQUEST_INT"]  # noqa: E731
    ep.t_us = ITEM_TIMEOUT_US - 1
    router.update(now_us=60_000_000)           # a minute of sim time, 249 ms of the client's
    assert len(requests()) == 1
    for retry in range(MAX_RETRIES):
        ep.t_us += ITEM_TIMEOUT_US
        router.update(now_us=0)
        assert len(requests()) == 2 + retry
    ep.t_us += ITEM_TIMEOUT_US
    router.update(now_us=0)
    acks = [m for m in ep.sent if m.get_type() == "MISSION_ACK"]
    assert [a.type for a in acks] == [C.MAV_MISSION_OPERATION_CANCELLED]
    assert service.stats.cancelled == 1 and bus.get(Mission).version == 0


def _random_mission_message(rng: random.Random):
    """A well-formed mission-protocol message with hostile field values."""
    values = [0.0, 1.0, -1.0, 2.0, 361.0, NAN, math.inf, -math.inf, 1e30]
    value = lambda: rng.choice(values) if rng.random() < 0.8 else rng.uniform(-1e3, 1e3)  # noqa: E731
    seq, kind, mtype = rng.randrange(4), rng.randrange(9), rng.choice([0, 0, 0, 1, 2, 7, 255])
    command = rng.choice([*range(16, 23), 112, 115, 177, 178, 179, 211, 224, 999])
    if kind == 0:
        return C.MAVLink_mission_count_message(1, 1, rng.choice([0, 1, 3, 1000, 65535]), mtype)
    if kind == 1:
        return C.MAVLink_mission_item_int_message(1, 1, seq, rng.randrange(20), command, 0, rng.randrange(3),
                                                  *(value() for _ in range(4)), rng.randrange(-2**31, 2**31),
                                                  rng.randrange(-2**31, 2**31), value(), mtype)
    if kind == 2:
        return C.MAVLink_mission_item_message(1, 1, seq, rng.randrange(20), command, 0, 1,
                                              *(value() for _ in range(7)), mtype)
    if kind == 3:
        return C.MAVLink_mission_request_int_message(1, 1, rng.randrange(65536), mtype)
    if kind == 4:
        return C.MAVLink_mission_ack_message(1, 1, rng.randrange(16), mtype)
    if kind == 5:
        return C.MAVLink_mission_clear_all_message(1, 1, mtype)
    if kind == 6:
        return C.MAVLink_mission_set_current_message(1, 1, rng.randrange(65536))
    if kind == 7:
        return C.MAVLink_mission_request_list_message(1, 1, mtype)
    return C.MAVLink_mission_write_partial_list_message(1, 1, seq, seq + 1, mtype)


def test_hostile_mission_traffic_never_raises_nor_stores_an_invalid_mission(tmp_path):
    service, router, ep, bus = _service(tmp_path)
    rng = random.Random(7)
    for i in range(5000):
        router.dispatch(_wire(_random_mission_message(rng), sysid=rng.choice([245, 246])), ep)
        ep.t_us += rng.randrange(100_000)
        router.update(now_us=i)
    assert service.stats.stray > 0 and service.stats.rejected > 0
    assert same(MissionStore(str(tmp_path / "mission.json")).load()[0], service.items)   # stored = validated
