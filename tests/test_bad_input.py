"""Malformed and hostile input never crashes the FCC or changes its state.

10,000 frames go to the ground-station port of a flying vehicle: random
bytes, valid frames with a corrupted byte (bad CRC), truncated frames, and
well-formed frames of random types addressed to another system. The
vehicle must still be flying, armed, in the same mode, at the same
altitude; the bad frames must be counted in SYS_STATUS.errors_comm.
"""
from __future__ import annotations

import os
import random
import socket
import time

from conftest import inst, mavlink_client
from vocab import ports

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

INSTANCE = inst(25)
FCC_GCS_PORT = ports.local_gcs(INSTANCE)


def _wait(conn, kind, cond, timeout_s=20.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = conn.recv_match(type=kind, blocking=True, timeout=0.5)
        if m is not None and cond(m):
            return m
    raise AssertionError(f"no {kind} satisfying the condition within {timeout_s} s")


def _command(conn, cmd, *params):
    p = list(params) + [0.0] * (7 - len(params))
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        conn.mav.command_long_send(1, 1, cmd, 0, *p)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
        if ack is not None and ack.command == cmd and ack.result == mavlink.MAV_RESULT_ACCEPTED:
            return
        time.sleep(0.2)
    raise AssertionError(f"command {cmd} not accepted")


class _Sink:
    def write(self, data):
        pass


def _frames(n: int, rng: random.Random):
    mav = mavlink.MAVLink(_Sink(), srcSystem=200, srcComponent=1)
    valid = [
        mav.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0),
        mav.command_long_encode(1, 1, mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0),
        mav.param_set_encode(1, 1, b"FL_H_KP", 0.0, mavlink.MAV_PARAM_TYPE_REAL32),
        mav.mission_count_encode(1, 1, 3, 0),
        mav.mission_clear_all_encode(1, 1, 0),
        mav.set_mode_encode(1, 1, 0),
    ]
    packed = [m.pack(mav) for m in valid]
    for _ in range(n):
        kind = rng.random()
        frame = bytearray(rng.choice(packed))
        if kind < 0.3:
            yield bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
        elif kind < 0.7:
            frame[rng.randrange(1, len(frame))] ^= 1 << rng.randrange(8)     # bad CRC (or bad header)
            yield bytes(frame)
        elif kind < 0.85:
            yield bytes(frame[: rng.randrange(1, len(frame))])                # truncated
        else:
            msg = rng.choice(valid)
            msg.target_system = 99                                           # someone else's
            yield msg.pack(mav)


def test_ten_thousand_bad_frames_leave_the_fcc_flying(sitl_factory):
    sitl_factory(INSTANCE)
    conn = mavlink_client(INSTANCE)
    conn.wait_heartbeat(timeout=20)
    _command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    _command(conn, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, 6.0)
    _wait(conn, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 5700)
    before = _wait(conn, "HEARTBEAT", lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    fuzz = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rng = random.Random(1234)
    for i, frame in enumerate(_frames(10_000, rng)):
        fuzz.sendto(frame, ("127.0.0.1", FCC_GCS_PORT))
        if i % 200 == 0:
            time.sleep(0.002)          # let the FCC drain its socket; UDP drops beyond the buffer anyway
    fuzz.close()

    after = _wait(conn, "HEARTBEAT", lambda m: True)
    assert after.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert after.custom_mode == before.custom_mode
    alt = _wait(conn, "GLOBAL_POSITION_INT", lambda m: True)
    assert abs(alt.relative_alt - 6000) < 500
    status = _wait(conn, "SYS_STATUS", lambda m: m.errors_comm > 0)
    assert status.errors_comm > 1000
