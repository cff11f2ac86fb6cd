"""Ground stations misbehaving on the mission and parameter protocols.

Through a relay that drops 30 % of the datagrams each way and also
duplicates and reorders others (seeded), two ground stations uploading at
once, and a client that vanishes mid-upload. After each, the stored
mission -- read back over a clean link -- is the old one or the complete
new one, never a mixture; a parameter changes only to the value its
client set, and no other parameter moves. Clients play the devguide's
client side (tests/test_mission_protocol.py's helpers, with its timeouts
and retries). Instances 8-10, 20.
"""
from __future__ import annotations

import threading
import time

from conftest import inst
from test_mission_protocol import LossyRelay, _grid, _relay_client, connect, download, same, stored, upload
from vocab import ports

from pymavlink import mavutil

C = mavutil.mavlink
LOSS, DUPLICATE, REORDER = 0.30, 0.15, 0.15


class ChaosRelay(LossyRelay):
    """LossyRelay that also sends some datagrams twice and holds others back until the next one
    in the same direction has gone (a swap of two)."""

    def __init__(self, instance: int, seed: int = 1):
        super().__init__(instance, LOSS, seed)
        self.duplicated = self.reordered = 0
        self._held = {}

    def _forward(self, sock) -> None:
        got = self._receive(sock)
        if got is None:
            return
        data, out, dest = got
        rng = self.rng[sock]
        draw = rng.random()
        if dest is None or draw < LOSS:
            self.dropped += 1
            return
        held = self._held.pop(sock, None)
        if draw < LOSS + REORDER and held is None:
            self._held[sock] = data          # goes out after the next one
            self.reordered += 1
            return
        out.sendto(data, dest)
        if held is not None:
            out.sendto(held, dest)
        if draw > 1.0 - DUPLICATE:
            out.sendto(data, dest)
            self.duplicated += 1
        self.passed += 1


def _upload_clean(instance: int, msgs) -> None:
    conn = connect(instance)
    assert upload(conn, msgs) == C.MAV_MISSION_ACCEPTED
    conn.close()


def _stored_now(instance: int) -> list:
    conn = connect(instance)
    try:
        return download(conn)
    finally:
        conn.close()


def test_mission_upload_and_download_through_loss_duplicates_and_reordering(sitl_factory):
    n = inst(8)
    sitl_factory(n)
    old, new = _grid(30, 10.0), _grid(60, 25.0)
    _upload_clean(n, old)
    with ChaosRelay(n, seed=3) as relay:
        conn = _relay_client(relay)
        result = upload(conn, new, timeout_s=0.05, give_up_s=5.0)
        assert result == C.MAV_MISSION_ACCEPTED
        got = download_retrying(conn)
        conn.close()
    assert relay.dropped and relay.duplicated and relay.reordered
    assert same(got, stored(new))
    assert same(_stored_now(n), stored(new))


def download_retrying(conn, attempts: int = 5) -> list:
    for _ in range(attempts):
        try:
            return download(conn)
        except AssertionError:         # five lost round trips in a row: start the download again
            continue
    raise AssertionError("no complete download in five attempts")


def test_parameters_through_loss_duplicates_and_reordering(sitl_factory):
    n = inst(9)
    sitl_factory(n)
    clean = connect(n, port=ports.gcs, sysid=246)        # the relay takes the API link's port
    before = _all_params(clean)
    with ChaosRelay(n, seed=5) as relay:
        conn = _relay_client(relay)
        listed = _all_params(conn)
        echoed = _set_param(conn, "FL_H_KP", 2.5)
        conn.close()
    assert listed == before                          # every value, by name, through the chaos
    assert echoed == 2.5
    after = _all_params(clean)
    assert after["FL_H_KP"] == 2.5
    assert {k: v for k, v in after.items() if k != "FL_H_KP"} == \
        {k: v for k, v in before.items() if k != "FL_H_KP"}
    clean.close()


def _all_params(conn, deadline_s: float = 30.0) -> dict:
    """PARAM_REQUEST_LIST, then PARAM_REQUEST_READ by index for whatever is missing (QGC's way)."""
    conn.mav.param_request_list_send(1, 1)
    values, count, end = {}, None, time.monotonic() + deadline_s
    quiet = time.monotonic()
    while time.monotonic() < end:
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.1)
        if m is not None:
            count, quiet = m.param_count, time.monotonic()
            values[m.param_index] = (m.param_id, m.param_value)
        if count is not None and len(values) >= count:
            return {name: value for name, value in values.values()}
        if time.monotonic() - quiet > 0.3:
            for index in ([i for i in range(count) if i not in values][:20] if count else []):
                conn.mav.param_request_read_send(1, 1, b"", index)
            if count is None:
                conn.mav.param_request_list_send(1, 1)
            quiet = time.monotonic()
    raise AssertionError(f"{len(values)} of {count} parameters in {deadline_s} s")


def _set_param(conn, name: str, value: float) -> float:
    for _ in range(20):
        conn.mav.param_set_send(1, 1, name.encode(), value, C.MAV_PARAM_TYPE_REAL32)
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2,
                            condition=f"PARAM_VALUE.param_id == '{name}'")
        if m is not None and m.param_value == value:
            return m.param_value
    raise AssertionError(f"no PARAM_VALUE echo for {name}")


def test_two_ground_stations_uploading_at_once(sitl_factory):
    """QGroundControl on the ground-station link and a MAVSDK-style client on the API link start
    uploads together: the FCC runs one at a time (the other is DENIED), or both one after the
    other. What is stored is exactly the last accepted one."""
    n = inst(10)
    sitl_factory(n)
    old = _grid(20, 10.0)
    _upload_clean(n, old)
    plans = {"gcs": _grid(80, 30.0), "api": _grid(50, 40.0)}
    results, done_at = {}, {}
    conns = {"gcs": connect(n, port=ports.gcs, sysid=246), "api": connect(n, sysid=245)}
    start = threading.Barrier(2)

    def run(link):
        start.wait()
        results[link] = upload(conns[link], plans[link])
        done_at[link] = time.monotonic()
    threads = [threading.Thread(target=run, args=(link,)) for link in plans]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    for c in conns.values():
        c.close()
    accepted = [link for link in plans if results.get(link) == C.MAV_MISSION_ACCEPTED]
    assert accepted, results
    assert set(results.values()) <= {C.MAV_MISSION_ACCEPTED, C.MAV_MISSION_DENIED}, results
    last = max(accepted, key=lambda link: done_at[link])
    assert same(_stored_now(n), stored(plans[last])), (results, last)


def test_a_client_vanishing_mid_upload_leaves_the_old_mission_and_the_fcc_free(sitl_factory):
    n = inst(20)
    sitl_factory(n)
    old, new = _grid(20, 10.0), _grid(100, 30.0)
    _upload_clean(n, old)
    conn = connect(n)
    conn.mav.send(C.MAVLink_mission_count_message(1, 1, len(new), 0))
    sent = 0
    while sent < 40:                                  # answer 40 requests, then vanish
        m = conn.recv_match(type="MISSION_REQUEST_INT", blocking=True, timeout=2)
        assert m is not None
        conn.mav.send(new[m.seq])
        sent += 1
    conn.close()
    assert same(_stored_now(n), stored(old))          # an unfinished upload stores nothing
    other, result = _grid(10, 50.0), None
    client = connect(n, port=ports.gcs, sysid=246)
    deadline = time.monotonic() + 10.0                # DENIED while the FCC still waits for the vanished client
    while result != C.MAV_MISSION_ACCEPTED and time.monotonic() < deadline:
        result = upload(client, other)
    client.close()
    assert result == C.MAV_MISSION_ACCEPTED           # it gave the dead upload up (5 x 250 ms) and is free
    assert same(_stored_now(n), stored(other))
