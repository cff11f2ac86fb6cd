"""MAVLink 2 signing: nobody unsigned flies the vehicle (fcc/links/signing.py).

The link-level rules on a real endpoint (a UDP socket on a free port): a
signed frame accepted, the same frame replayed refused, unsigned and
MAVLink 1 frames refused, a forged far-future timestamp that does not lock
out the genuine stream, the one-minute window for a new stream, the radio's
RADIO_STATUS let through, HEARTBEAT as MAV_SIGN_HB says; the key stored
atomically, surviving a restart, never in the tlog. Then with real clients:
pymavlink against ``python -m fcc --signing`` (unsigned ARM refused and
counted in SYS_STATUS.errors_comm, signed ARM accepted, a replayed ARM
refused, signing still on after a restart), and MAVProxy's signing module
provisioning the key over a trusted link and arming signed.
"""
from __future__ import annotations

import hashlib
import os
import stat
import time

import pytest

from conftest import inst, mavlink_client
from mavproxy_driver import STARTUP_S, MavProxy
from fcc.links.gcs import GcsEndpoint
from fcc.links.signing import Signing
from fcc.services.signing import SigningService
from vocab import ports
from vocab.signing import key_from_passphrase, read_keyfile, timestamp_now
from vocab.tlog import TlogWriter

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as M  # noqa: E402

KEY = key_from_passphrase("correct-horse")
ADDR = ("127.0.0.1", 40001)
ARM = M.MAV_CMD_COMPONENT_ARM_DISARM


def _client(key=KEY, sysid=255, timestamp=None, link_id=0):
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=190)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.link_id = key, True, link_id
        mav.signing.timestamp = timestamp_now() if timestamp is None else timestamp
    return mav


def _arm_frame(mav, arm=1) -> bytes:
    return mav.command_long_encode(1, 1, ARM, 0, arm, 0, 0, 0, 0, 0, 0).pack(mav)


@pytest.fixture
def vehicle(tmp_path):
    """A signing state with KEY and one endpoint on it; the STATUSTEXTs it would send in ``texts``."""
    signing = Signing(str(tmp_path / "state" / "signing.key"))
    signing.set_key(KEY)
    texts = []
    signing.emit = lambda severity, text: texts.append(text)
    mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.signing = signing.state                      # as the FCC shares it (fcc/app.py)
    ep = GcsEndpoint("gcs", 0, 9, mav, lambda: 0, signing=signing)
    yield signing, ep, texts
    ep.close()


def test_signed_accepted_replay_unsigned_and_mavlink1_refused_and_announced_once(vehicle):
    signing, ep, texts = vehicle
    client = _client()
    frame = _arm_frame(client)
    assert [m.get_type() for m in ep._decode(frame, ADDR)] == ["COMMAND_LONG"]
    assert ep.remote == ADDR
    assert ep._decode(frame, ADDR) == []                                   # the same timestamp again: a replay
    assert ep._decode(_arm_frame(_client(key=None)), ADDR) == []          # unsigned
    v1 = M.MAVLink(None, srcSystem=255, srcComponent=190)
    assert ep._decode(v1.command_long_encode(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0).pack(v1, force_mavlink1=True),
                      ADDR) == []                                          # MAVLink 1 cannot be signed
    assert ep._decode(_arm_frame(_client(key=key_from_passphrase("other"))), ADDR) == []
    assert ep.stats.signing_refused == 4 and ep.stats.bad_frames == 0
    assert texts == ["Signing: unsigned/bad-sig msg refused, gcs link"]
    assert len(ep._decode(_arm_frame(client), ADDR)) == 1                 # the genuine stream goes on


def test_forged_future_timestamp_does_not_lock_out_the_stream(vehicle):
    """pymavlink's own check records a frame's timestamp before comparing its signature."""
    signing, ep, _ = vehicle
    forger = _client(key=key_from_passphrase("guess"), timestamp=timestamp_now() + 10**12)
    assert ep._decode(_arm_frame(forger), ADDR) == []
    assert len(ep._decode(_arm_frame(_client()), ADDR)) == 1


def test_new_stream_may_start_at_most_a_minute_behind(vehicle):
    _, ep, _ = vehicle
    now = timestamp_now()
    assert ep._decode(_arm_frame(_client(sysid=200, timestamp=now - 2 * 6_000_000)), ADDR) == []
    assert len(ep._decode(_arm_frame(_client(sysid=201, timestamp=now - 3_000_000)), ADDR)) == 1


def test_radio_status_passes_unsigned_heartbeat_only_with_mav_sign_hb(vehicle):
    signing, ep, _ = vehicle
    radio = _client(key=None, sysid=51, link_id=0)
    other = ("127.0.0.1", 40002)
    assert [m.get_type() for m in ep._decode(radio.radio_status_encode(200, 190, 255, 10, 5, 0, 0).pack(radio),
                                             other)] == ["RADIO_STATUS"]
    heartbeat = radio.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(radio)
    assert ep._decode(heartbeat, other) == []
    signing.unsigned_heartbeat = True
    assert [m.get_type() for m in ep._decode(heartbeat, other)] == ["HEARTBEAT"]
    assert ep.remote != other and ep.gcs_heartbeat_us is None         # delivered, but not the GCS's presence


def test_outgoing_frames_are_signed_with_the_link_id(vehicle):
    signing, ep, _ = vehicle
    rx = M.MAVLink(None)
    rx.signing.secret_key = KEY
    frame = M.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3).pack(ep.mav)
    msg = rx.decode(bytearray(frame))
    assert msg.get_signed() and frame[-13] == ep.link_id == 0


def test_key_stored_atomically_survives_a_restart_and_is_removed_by_a_zero_key(tmp_path):
    path = tmp_path / "state" / "signing.key"
    signing = Signing(str(path))
    signing.set_key(KEY, initial_timestamp=timestamp_now() + 10**9)          # a GCS clock ahead of ours
    assert path.read_bytes()[:32] == KEY and len(path.read_bytes()) == 40
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert [p.name for p in path.parent.iterdir()] == ["signing.key"]       # no temporary file left
    again = Signing(str(path))
    assert again.enabled and again.state.secret_key == KEY
    assert again.state.timestamp >= signing.state.timestamp - 1             # never back in time
    again.set_key(bytes(32))
    assert not again.enabled and not path.exists()
    assert not Signing(str(path)).enabled


def test_setup_signing_only_on_a_trusted_link_and_only_signed_once_a_key_is_set(tmp_path):
    signing = Signing(str(tmp_path / "signing.key"))
    texts = []
    bus = type("Bus", (), {"emit": lambda self, severity, text: texts.append(text)})()
    service = SigningService(signing, bus)
    ep = GcsEndpoint("gcs", 0, 9, M.MAVLink(None, srcSystem=1, srcComponent=1), lambda: 0, signing=signing)
    try:
        gcs = _client(key=None)
        setup = gcs.setup_signing_encode(1, 1, list(KEY), timestamp_now()).pack(gcs)
        service._setup(ep._decode(setup, ADDR)[0], ep)
        assert not signing.enabled and "not trusted" in texts[-1]
        signing.trusted = 1
        service._setup(ep._decode(setup, ADDR)[0], ep)
        assert signing.enabled and signing.state.secret_key == KEY
        assert ep._decode(gcs.setup_signing_encode(1, 1, [0] * 32, 0).pack(gcs), ADDR) == []   # unsigned: refused
        signed = _client()
        service._setup(ep._decode(signed.setup_signing_encode(1, 1, [0] * 32, 0).pack(signed), ADDR)[0], ep)
        assert not signing.enabled and texts[-1].startswith("Signing off")
        assert all(KEY.hex() not in t for t in texts)
    finally:
        ep.close()


def test_the_tlog_never_records_the_key(vehicle, tmp_path):
    signing, ep, _ = vehicle
    ep.tlog = TlogWriter(str(tmp_path / "link.tlog"))
    signing.trusted = 1
    client = _client()
    ep._decode(client.setup_signing_encode(1, 1, list(KEY), 0).pack(client), ADDR)
    ep._decode(_arm_frame(client), ADDR)
    ep.tlog.close()
    data = (tmp_path / "link.tlog").read_bytes()
    assert ep.tlog.frames == 1 and KEY not in data


def test_keyfile_is_a_passphrase_hashed_as_mavproxy_does(tmp_path):
    path = tmp_path / "key.txt"
    path.write_text("correct-horse\n")
    assert read_keyfile(str(path)) == hashlib.sha256(b"correct-horse").digest() == KEY
    for bad in ("", "two words\n"):
        path.write_text(bad)
        with pytest.raises(ValueError, match="passphrase"):
            read_keyfile(str(path))
    with pytest.raises(ValueError, match="No such file"):
        read_keyfile(str(tmp_path / "missing"))


# -- real clients --------------------------------------------------------------------------------


def _acks(conn, frame_of, timeout_s, texts=None):
    """Send a fresh frame (``frame_of()``) every 0.3 s; the first ARM COMMAND_ACK, or None.
    The STATUSTEXTs that arrive meanwhile go to ``texts``."""
    deadline, next_send = time.monotonic() + timeout_s, 0.0
    while time.monotonic() < deadline:
        if time.monotonic() >= next_send:
            conn.write(frame_of())
            next_send = time.monotonic() + 0.3
        m = conn.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.1)
        if m is not None and m.get_type() == "STATUSTEXT" and texts is not None:
            texts.append(m.text)
        elif m is not None and m.get_type() == "COMMAND_ACK" and m.command == ARM:
            return m
    return None


def _armed(conn) -> bool:
    hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
    while hb is not None and hb.get_srcSystem() != 1:
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
    return bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)


def _errors_comm(conn) -> int:
    return conn.recv_match(type="SYS_STATUS", blocking=True, timeout=5).errors_comm


def test_pymavlink_unsigned_arm_refused_signed_accepted_replay_refused(sitl_factory, tmp_path):
    keyfile = tmp_path / "key.txt"
    keyfile.write_text("correct-horse\n")
    run_dir = tmp_path / "signed"
    procs = sitl_factory(inst(6), run_dir=run_dir, fcc_args=["--signing", str(keyfile)])
    plain = mavlink_client(procs.cfg.instance, sysid=244)
    assert plain.wait_heartbeat(timeout=20) is not None        # the vehicle's signed frames are readable
    texts = []
    assert _acks(plain, lambda: _arm_frame(plain.mav), 3.0, texts) is None
    assert not _armed(plain) and _errors_comm(plain) > 0
    assert texts.count("Signing: unsigned/bad-sig msg refused, api link") == 1, texts
    plain.close()

    conn = mavlink_client(procs.cfg.instance)
    conn.setup_signing(read_keyfile(str(keyfile)), sign_outgoing=True, initial_timestamp=timestamp_now())
    frames = []
    ack = _acks(conn, lambda: frames.append(_arm_frame(conn.mav)) or frames[-1], 30.0)
    while ack is not None and ack.result != M.MAV_RESULT_ACCEPTED:      # until the estimator is ready
        ack = _acks(conn, lambda: frames.append(_arm_frame(conn.mav)) or frames[-1], 30.0)
    assert ack is not None and _armed(conn)
    accepted = frames[-1]
    assert _acks(conn, lambda: _arm_frame(conn.mav, arm=0), 10.0).result == M.MAV_RESULT_ACCEPTED
    assert not _armed(conn)
    before = _errors_comm(conn)
    assert _acks(conn, lambda: accepted, 2.0) is None                   # the accepted ARM, replayed
    assert not _armed(conn) and _errors_comm(conn) > before
    conn.close()

    procs.stop()                                                        # restarted without --signing
    procs = sitl_factory(inst(6), run_dir=run_dir)
    plain = mavlink_client(procs.cfg.instance, sysid=244)
    assert plain.wait_heartbeat(timeout=20) is not None
    assert _acks(plain, lambda: _arm_frame(plain.mav), 3.0) is None and not _armed(plain)


def test_mavproxy_signing_setup_on_a_trusted_link_then_arms_signed(sitl_factory, tmp_path):
    procs = sitl_factory(inst(7), fcc_args=["--param", "MAV_SIGN_TRUST=1"])
    mp = MavProxy(ports.gcs(procs.cfg.instance), tmp_path)
    try:
        mp.expect(r"online system 1", timeout_s=STARTUP_S)
        since = mp.send("signing setup correct-horse")          # the signing module is one of MAVProxy's defaults
        mp.expect(r"Signing on: key set on the gcs link", since, timeout_s=10)
        since = mp.send("arm throttle")
        mp.expect(r"ARMED", since, timeout_s=30, repeat="arm throttle")
    finally:
        mp.close()
    key_file = procs.cfg.run_dir + "/state/signing.key"
    with open(key_file, "rb") as f:
        assert f.read()[:32] == KEY
    plain = mavlink_client(procs.cfg.instance, sysid=244)
    assert plain.wait_heartbeat(timeout=20) is not None
    assert _acks(plain, lambda: _arm_frame(plain.mav, arm=0), 3.0) is None     # an unsigned DISARM: refused
    assert _armed(plain)


def test_bind_beyond_localhost_without_signing_warns(tmp_path, capsys):
    from fcc import __main__ as fcc_main
    args = fcc_main.build_parser().parse_args(["--instance", str(inst(21)), "--bind", "0.0.0.0",
                                               "--state-dir", str(tmp_path)])
    fcc = fcc_main.build(args)
    try:
        assert all(ep.sock.getsockname()[0] == "0.0.0.0" for ep in fcc.endpoints)
        assert "without signing" in capsys.readouterr().err
    finally:
        fcc.shutdown()
    assert fcc_main._loopback("127.0.0.1") and fcc_main._loopback("localhost") and not fcc_main._loopback("10.0.0.2")
