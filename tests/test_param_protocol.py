"""The MAVLink parameter protocol and parameter persistence.

In-process tests drive ParamService through the real Router with fake
endpoints (pacing, encodings, bad input) and check ParamStore loading
robustness. SITL tests talk to a free-running two-process SITL with
wall-clock clients, as QGC, MAVSDK and MAVProxy do: list download (twice,
ArduPilot autotest 'Parameters'), set/read back/refusals, persistence across
an FCC restart, and MAVProxy driven through its stdin.
"""
from __future__ import annotations

import json
import math
import os
import struct
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from conftest import inst, mavlink_client  # noqa: E402
from mavproxy_driver import STARTUP_S, MavProxy  # noqa: E402
from fcc.app import PARAM_GROUPS, FlightControlComputer  # noqa: E402
from fcc.links.gcs import LinkStats  # noqa: E402
from fcc.params import ParamStore  # noqa: E402
from fcc.services import params as service  # noqa: E402
from fcc.services.router import Router  # noqa: E402
from fcc.topics import Bus  # noqa: E402
from vocab.params import collect  # noqa: E402
from vocab import ports  # noqa: E402

TABLE = collect(PARAM_GROUPS)
NAMES = sorted(TABLE)
REAL32, INT32 = mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_INT32

_gcs = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
_parser = mavlink.MAVLink(None)


def wire(msg):
    """``msg`` as the FCC receives it: packed by a GCS (sysid 245) and parsed back."""
    return _parser.parse_buffer(msg.pack(_gcs))[0]


def int_bits(value: int) -> float:
    """An int32 encoded byte-wise into PARAM_VALUE's float."""
    return struct.unpack("<f", struct.pack("<i", value))[0]


# -- in-process: the service through the real router -------------------------------------------

class FakeEndpoint:
    """What the router needs of a GcsEndpoint: an inbox, an outbox and a settable clock."""

    def __init__(self):
        self.inbox, self.sent, self.clock_us = [], [], 0
        self.stats = LinkStats()

    def now_us(self) -> int:
        return self.clock_us

    def poll(self) -> list:
        msgs, self.inbox = self.inbox, []
        return msgs

    def send(self, msg) -> None:
        self.sent.append(msg)

    def of_type(self, name: str) -> list:
        return [m for m in self.sent if m.get_type() == name]


@pytest.fixture
def svc(tmp_path):
    """A ParamService on a real store and router with two endpoints; returns (store, a, b, run)."""
    store = ParamStore(TABLE, path=str(tmp_path / "params.json"))
    a, b = FakeEndpoint(), FakeEndpoint()
    router = Router([a, b], Bus())
    service.ParamService(store, router).register()

    def run(*msgs, ticks=1, step_us=1000):
        a.inbox.extend(wire(m) for m in msgs)
        for _ in range(ticks):
            router.update(a.clock_us)
            a.clock_us += step_us
            b.clock_us += step_us
    return store, a, b, run


def test_list_is_paced_on_the_endpoint_clock_and_goes_to_the_requester(svc):
    store, a, b, run = svc
    per_tick = []
    run(mavlink.MAVLink_param_request_list_message(1, 0), ticks=0)
    for _ in range(200):
        before = len(a.sent)
        run(step_us=5000)    # 5 ms of the endpoint's clock per GCS task run
        per_tick.append(len(a.sent) - before)
    values = a.of_type("PARAM_VALUE")
    assert [v.param_index for v in values] == list(range(len(NAMES)))
    assert [v.param_id for v in values] == NAMES
    assert {v.param_count for v in values} == {len(NAMES)}
    assert max(per_tick) <= 5 * service.LIST_MSGS_PER_MS + 1 and per_tick[0] >= 1
    assert b.sent == []


def test_integer_parameter_goes_out_bytewise_and_is_set_either_way(svc):
    store, a, b, run = svc
    run(mavlink.MAVLink_param_set_message(1, 1, b"ACC_CTRL", int_bits(1), INT32))
    assert store["ACC_CTRL"] == 1
    echo = a.of_type("PARAM_VALUE")[-1]
    assert (echo.param_type, echo.param_value) == (INT32, int_bits(1))
    run(mavlink.MAVLink_param_set_message(1, 1, b"ACC_CTRL", 0.0, REAL32))
    assert store["ACC_CTRL"] == 0
    assert b.of_type("PARAM_VALUE")[-1].param_value == 0.0   # PARAM_SET echoes are broadcast


@pytest.mark.parametrize("param_id, target, value, error", [
    (b"\xff\xfe\x80garbage", 1, 1.0, service.DOES_NOT_EXIST),     # not UTF-8
    (b"FL_H_KP", 1, math.nan, service.OUT_OF_RANGE),
    (b"FL_H_KP", 1, math.inf, service.OUT_OF_RANGE),
    (b"FL_H_KP", 2, 5.0, None),                                    # another system: dropped
])
def test_bad_param_set_changes_nothing(svc, param_id, target, value, error):
    store, a, b, run = svc
    before = dict(store)
    run(mavlink.MAVLink_param_set_message(target, 1, param_id, value, REAL32))
    assert dict(store) == before
    assert [e.error for e in a.of_type("PARAM_ERROR")] == ([error] if error else [])
    assert a.stats.foreign_target == (error is None)


def test_read_flood_is_answered_one_for_one(svc):
    store, a, b, run = svc
    reads = [mavlink.MAVLink_param_request_read_message(1, 1, b"", i) for i in range(-3, 2000)]
    run(*reads)
    assert len(a.of_type("PARAM_VALUE")) == len(NAMES)
    assert len(a.of_type("PARAM_ERROR")) == len(reads) - len(NAMES)


def test_param_set_reaches_the_controllers(tmp_path):
    fcc = FlightControlComputer("quad_x", instance=inst(38), state_dir=str(tmp_path))
    ep = FakeEndpoint()
    try:
        for name, value, ptype in (("FL_H_KP", 2.5, REAL32), ("ACC_CTRL", int_bits(1), INT32)):
            fcc.router.dispatch(wire(mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, ptype)), ep)
        assert fcc.accel.fl._pi[0].kp == 2.5 and fcc.accel.fl._pi[1].kp == 2.5
        assert fcc.accel.ctrl is fcc.accel.ffpid
    finally:
        fcc.shutdown()


# -- in-process: ParamStore persistence --------------------------------------------------------

@pytest.mark.parametrize("content", [b'{"FL_H_KP": 2.', b"\x00\xff\xfe garbage", b"[1, 2]", b"[" * 100000])
def test_unreadable_file_keeps_defaults_and_says_so(tmp_path, capsys, content):
    path = tmp_path / "params.json"
    path.write_bytes(content)
    store = ParamStore(TABLE, path=str(path))
    assert dict(store) == {n: p.default for n, p in TABLE.items()}
    assert str(path) in capsys.readouterr().err
    assert (tmp_path / "params.json.bad").read_bytes() == content   # set aside, not overwritten later


def test_bad_entries_are_skipped_with_a_warning_each(tmp_path, capsys):
    path = tmp_path / "params.json"
    bad = {"NO_SUCH_PARAM": 1, "FL_H_FF": 99, "FL_V_KP": math.nan, "FL_V_KI": "0.3", "ACC_CTRL": True}
    path.write_text(json.dumps({"FL_H_KP": 2.5, **bad}))
    store = ParamStore(TABLE, path=str(path))
    assert store["FL_H_KP"] == 2.5
    assert all(store[n] == TABLE[n].default for n in bad if n in TABLE)
    err = capsys.readouterr().err
    assert all(f"{path}: entry {name!r}" in err for name in bad)


def test_only_stored_values_are_written(tmp_path):
    path = str(tmp_path / "params.json")
    store = ParamStore(TABLE, {"FL_H_KI": 0.5}, path=path)   # airframe value
    store.set("FL_V_KP", 5.0, persist=False)                  # a --param override
    store.set("FL_H_KP", 2.5)
    assert json.load(open(path)) == {"FL_H_KP": 2.5}
    assert ParamStore(TABLE, path=path)["FL_H_KP"] == 2.5
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]


def test_a_value_a_module_rejects_is_rolled_back(tmp_path):
    store = ParamStore(TABLE, path=str(tmp_path / "params.json"))
    configured = []

    def configure(p, name):
        configured.append(p["FL_H_KP"])
        if p["FL_H_KP"] == 7.0:
            raise ValueError("inconsistent")
    store.on_change(configure)
    with pytest.raises(ValueError):
        store.set("FL_H_KP", 7.0)
    assert store["FL_H_KP"] == TABLE["FL_H_KP"].default and configured[-1] == store["FL_H_KP"]
    assert not os.path.exists(tmp_path / "params.json")


# -- SITL: wall-clock clients against a free-running SITL ----------------------------------------

def connect(procs):
    """A client on the API port once the FCC is heard (20 s: imports are slow on a loaded machine)."""
    conn = mavlink_client(procs.cfg.instance)
    if conn.wait_heartbeat(timeout=20) is None:
        raise AssertionError(f"no heartbeat from the FCC; fcc.log ends:\n{procs.log_tail('fcc.log')}")
    return conn


def collect_answers(conn, request, done, timeout_s=10.0, resend_s=0.5) -> list:
    """Send ``request`` (again every ``resend_s``, as a GCS retries) and gather
    PARAM_VALUE / PARAM_ERROR / STATUSTEXT until ``done(answers)``."""
    answers, deadline, next_send = [], time.monotonic() + timeout_s, 0.0
    while not done(answers):
        now = time.monotonic()
        assert now < deadline, f"timed out; got {answers}"
        if now >= next_send:
            request()
            next_send = now + resend_s
        msg = conn.recv_match(type=["PARAM_VALUE", "PARAM_ERROR", "STATUSTEXT"], blocking=True, timeout=0.05)
        if msg is not None:
            answers.append(msg)
    return answers


def first(answers, kind: str, name: str):
    hits = [m for m in answers if m.get_type() == kind and getattr(m, "param_id", "") == name]
    return hits[0] if hits else None


def seen(*wanted):
    """``done`` for collect_answers: every (type, param_id) in ``wanted`` arrived.
    It looks at each answer once: a flood brings thousands, and rescanning them
    all per message made the test, not the FCC, the slow part."""
    missing, looked = set(wanted), [0]

    def done(got):
        for msg in got[looked[0]:]:
            missing.discard((msg.get_type(), getattr(msg, "param_id", "")))
        looked[0] = len(got)
        return not missing
    return done


def read_request(conn, name: str):
    return lambda: conn.mav.param_request_read_send(1, 1, name.encode(), -1)


def read(conn, name: str):
    return first(collect_answers(conn, read_request(conn, name), seen(("PARAM_VALUE", name))), "PARAM_VALUE", name)


def set_param(conn, name: str, value: float, ptype: int = REAL32, done=None, timeout_s=10.0) -> list:
    """PARAM_SET until the echo arrives (or ``done``); returns everything answered."""
    return collect_answers(conn, lambda: conn.mav.param_set_send(1, 1, name.encode(), value, ptype),
                           done or seen(("PARAM_VALUE", name)), timeout_s)


def download(conn, timeout_s=15.0) -> tuple[dict, list]:
    """PARAM_REQUEST_LIST, then re-request missing indices as QGC does.
    Returns ({index: (name, value, type, count)}, indices the list sent twice)."""
    conn.mav.param_request_list_send(1, 0)
    got, twice, count, deadline = {}, [], None, time.monotonic() + timeout_s
    while count is None or len(got) < count:
        assert time.monotonic() < deadline, f"download incomplete: {len(got)}/{count}"
        msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.3)
        if msg is None:   # quiet: ask again, for what is missing, by index
            if count is None:
                conn.mav.param_request_list_send(1, 0)
            for index in sorted(set(range(count or 0)) - set(got)):
                conn.mav.param_request_read_send(1, 1, b"", index)
            continue
        count = msg.param_count
        if msg.param_index in got:
            twice.append(msg.param_index)
        got[msg.param_index] = (msg.param_id, msg.param_value, msg.param_type, msg.param_count)
    return got, twice


def test_list_download_is_complete_and_repeatable(sitl_factory):
    procs = sitl_factory(inst(30))
    conn = connect(procs)
    first_dl, twice = download(conn)
    assert twice == []
    assert sorted(first_dl) == list(range(len(NAMES)))
    assert [first_dl[i][0] for i in range(len(NAMES))] == NAMES   # sorted names, unique
    assert {entry[3] for entry in first_dl.values()} == {len(NAMES)}
    assert download(conn)[0] == first_dl


def test_set_read_back_and_refusals(sitl_factory):
    procs = sitl_factory(inst(31))
    conn = connect(procs)
    echo = first(set_param(conn, "FL_H_KP", 2.5), "PARAM_VALUE", "FL_H_KP")
    assert (echo.param_value, echo.param_type, echo.param_index, echo.param_count) == \
        (2.5, REAL32, NAMES.index("FL_H_KP"), len(NAMES))
    assert read(conn, "FL_H_KP").param_value == 2.5
    echo = first(set_param(conn, "ACC_CTRL", int_bits(1), INT32), "PARAM_VALUE", "ACC_CTRL")
    assert (echo.param_value, echo.param_type) == (int_bits(1), INT32)

    refused = set_param(conn, "FL_H_KP", 99.0, done=seen(("PARAM_ERROR", "FL_H_KP"), ("PARAM_VALUE", "FL_H_KP")))
    assert first(refused, "PARAM_ERROR", "FL_H_KP").error == mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    assert first(refused, "PARAM_VALUE", "FL_H_KP").param_value == 2.5
    assert read(conn, "FL_H_KP").param_value == 2.5

    unknown = set_param(conn, "NO_SUCH_PARAM", 1.0, done=seen(("PARAM_ERROR", "NO_SUCH_PARAM")))
    # the link keeps order: an echo of the unknown name would arrive before this read's answer
    unknown += collect_answers(conn, read_request(conn, "FL_H_KP"), seen(("PARAM_VALUE", "FL_H_KP")))
    assert first(unknown, "PARAM_ERROR", "NO_SUCH_PARAM").error == mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST
    assert first(unknown, "PARAM_VALUE", "NO_SUCH_PARAM") is None
    assert any("NO_SUCH_PARAM" in m.text for m in unknown if m.get_type() == "STATUSTEXT")


def test_garbage_and_floods_over_udp_leave_the_fcc_running(sitl_factory):
    procs = sitl_factory(inst(33))
    conn = connect(procs)
    conn.mav.param_set_send(1, 1, b"\xff\xfe\x80\x00", 1.0, REAL32)
    conn.mav.param_set_send(7, 1, b"FL_H_KP", 5.0, REAL32)         # another system: dropped
    for i in range(2000):
        conn.mav.param_request_read_send(1, 1, b"FL_H_KP", -1 if i % 2 else i)
    conn.write(os.urandom(4000))
    # its echo comes after the FCC answered all of the above: 2000 replies to read first
    set_param(conn, "FL_H_FF", 0.25, timeout_s=20.0)
    assert read(conn, "FL_H_KP").param_value == TABLE["FL_H_KP"].default
    assert procs.alive()


def test_value_survives_an_fcc_restart(sitl_factory, tmp_path):
    run_dir = tmp_path / "keep"
    procs = sitl_factory(inst(32), run_dir=run_dir)
    conn = connect(procs)
    set_param(conn, "FL_H_KP", 2.5)
    conn.close()
    procs.stop()
    conn = connect(sitl_factory(inst(32), run_dir=run_dir))
    assert read(conn, "FL_H_KP").param_value == 2.5


def test_mavproxy_fetches_and_sets_a_parameter(sitl_factory, tmp_path):
    procs = sitl_factory(inst(39))
    mp = MavProxy(ports.gcs(procs.cfg.instance), tmp_path)
    try:
        mp.expect(r"online system 1", timeout_s=STARTUP_S)
        since = mp.send("param fetch")
        mp.expect(rf"Received {len(NAMES)} parameters", since)
        since = mp.send("param set FL_H_KP 2.5")
        mp.expect(r"FL_H_KP\s+2\.5$", since, repeat="param show FL_H_KP")
        since = mp.send("param set FL_H_KP 99")
        mp.expect(r"PARAM_SET refused: FL_H_KP=99 outside", since)
    finally:
        mp.close()
    assert read(connect(procs), "FL_H_KP").param_value == 2.5
