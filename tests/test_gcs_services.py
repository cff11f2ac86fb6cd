"""Identity, telemetry and command services, checked with pymavlink.

Against a free-running SITL, from a wall-clock client on the API port:
AUTOPILOT_VERSION capabilities, SYS_STATUS health and PREARM_CHECK,
HOME_POSITION before arming, REQUEST_MESSAGE / SET_MESSAGE_INTERVAL /
GET_MESSAGE_INTERVAL, COMMAND_ACK for every command (UNSUPPORTED for
unknown ones, DENIED with a STATUSTEXT saying why), COMMAND_INT, and a
reboot that brings the FCC back with its links.
"""
from __future__ import annotations

import os
import time

import pytest

from conftest import inst, mavlink_client

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

M = mavlink


class Link:
    """A pymavlink client that remembers what it saw: ``recv_match`` alone
    would drop a reply that arrives while it waits for another one."""

    def __init__(self, conn):
        self.conn = conn
        self.mav = conn.mav
        self.backlog = []

    def recv(self, kind, cond=lambda m: True, timeout_s=15.0):
        for i, m in enumerate(self.backlog):
            if m.get_type() == kind and cond(m):
                del self.backlog[: i + 1]
                return m
        self.backlog.clear()
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = self.conn.recv_match(blocking=True, timeout=0.5)
            if m is None:
                continue
            if m.get_type() == kind and cond(m):
                return m
            self.backlog.append(m)
        raise AssertionError(f"no matching {kind} within {timeout_s} s")

    def command(self, cmd, *params):
        """COMMAND_LONG, retried like MAVSDK (0.5 s, 3 retries); returns the ACK."""
        p = list(params) + [0.0] * (7 - len(params))
        for _ in range(4):
            self.mav.command_long_send(1, 1, cmd, 0, *p)
            try:
                return self.recv("COMMAND_ACK", lambda a: a.command == cmd, timeout_s=0.5)
            except AssertionError:
                continue
        raise AssertionError(f"no COMMAND_ACK for {cmd}")

    def wait_armable(self):
        self.recv("SYS_STATUS", lambda s: s.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK)


@pytest.fixture
def conn(sitl_factory):
    sitl_factory(inst(26))
    c = mavlink_client(inst(26))
    c.wait_heartbeat(timeout=20)
    return Link(c)


def test_identity_health_and_home_before_arming(conn):
    hb = conn.recv("HEARTBEAT")
    assert hb.autopilot == M.MAV_AUTOPILOT_GENERIC and hb.type == M.MAV_TYPE_QUADROTOR
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert (hb.custom_mode >> 16) & 0xFF == 4 and (hb.custom_mode >> 24) & 0xFF == 3    # AUTO.LOITER
    ack = conn.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    version = conn.recv("AUTOPILOT_VERSION")
    for cap in (M.MAV_PROTOCOL_CAPABILITY_MISSION_INT, M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                M.MAV_PROTOCOL_CAPABILITY_MAVLINK2, M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT):
        assert version.capabilities & cap
    status = conn.recv("SYS_STATUS", lambda s: s.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK)
    for bit in (M.MAV_SYS_STATUS_SENSOR_GPS, M.MAV_SYS_STATUS_SENSOR_3D_GYRO, M.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
                M.MAV_SYS_STATUS_SENSOR_3D_MAG, M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE):
        assert status.onboard_control_sensors_present & bit and status.onboard_control_sensors_health & bit
    home = conn.recv("HOME_POSITION")
    assert abs(home.latitude * 1e-7 - 47.397742) < 1e-4
    gps = conn.recv("GPS_RAW_INT")
    assert gps.fix_type == 3 and gps.satellites_visible >= 10
    assert conn.recv("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_ON_GROUND


def test_message_intervals_per_spec(conn):
    attitude = M.MAVLINK_MSG_ID_ATTITUDE
    assert conn.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, attitude, 200_000).result == M.MAV_RESULT_ACCEPTED
    assert conn.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, attitude).result == M.MAV_RESULT_ACCEPTED
    assert conn.recv("MESSAGE_INTERVAL", lambda m: m.message_id == attitude).interval_us == 200_000
    assert conn.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, attitude, -1).result == M.MAV_RESULT_ACCEPTED
    conn.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, attitude)
    assert conn.recv("MESSAGE_INTERVAL", lambda m: m.message_id == attitude).interval_us == -1
    assert conn.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, attitude, 0).result == M.MAV_RESULT_ACCEPTED
    assert conn.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION).result == M.MAV_RESULT_ACCEPTED
    denied = conn.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SCALED_IMU, 100_000)
    assert denied.result == M.MAV_RESULT_DENIED


def test_every_command_is_acknowledged(conn):
    conn.wait_armable()
    assert conn.command(31999).result == M.MAV_RESULT_UNSUPPORTED              # unknown command
    ack = conn.command(M.MAV_CMD_NAV_LAND)                                     # not armed
    assert ack.result == M.MAV_RESULT_DENIED
    assert "not armed" in conn.recv("STATUSTEXT").text
    assert conn.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 4).result == M.MAV_RESULT_DENIED   # no mission yet
    assert conn.command(M.MAV_CMD_COMPONENT_ARM_DISARM, float("nan")).result != M.MAV_RESULT_ACCEPTED
    conn.mav.command_int_send(1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0,
                              1, 0, 0, 0, 0, 0, 0)
    assert conn.recv("COMMAND_ACK", lambda a: a.command == M.MAV_CMD_COMPONENT_ARM_DISARM).result == \
        M.MAV_RESULT_ACCEPTED
    assert conn.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1).result == M.MAV_RESULT_DENIED   # armed
    assert conn.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == M.MAV_RESULT_ACCEPTED


def test_numbers_out_of_range_are_refused_at_the_link(conn):
    """An inf or out-of-range number from a ground station is refused where it
    arrives: passed on, the control chain would refuse it as a task fault and
    land the vehicle (fcc/task_faults.py)."""
    conn.wait_armable()
    inf = float("inf")
    for params in ((-1, 0, 0, 0, inf, 8.5, 500), (-1, 0, 0, 0, 47.4, 8.5, 1e9), (-1, 0, 0, inf, 47.4, 8.5, 500)):
        assert conn.command(M.MAV_CMD_DO_REPOSITION, *params).result == M.MAV_RESULT_DENIED
        assert conn.recv("STATUSTEXT", lambda t: "denied" in t.text).text.endswith("out of range")
    offboard = (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
    position_only = 0b110111111000
    conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, position_only,
                                                inf, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0)
    assert conn.command(M.MAV_CMD_DO_SET_MODE, *offboard).result == M.MAV_RESULT_DENIED   # setpoint dropped
    conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, position_only,
                                                0, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0)
    assert conn.command(M.MAV_CMD_DO_SET_MODE, *offboard).result == M.MAV_RESULT_ACCEPTED


def test_reboot_restarts_the_fcc_state_and_keeps_the_links(conn):
    conn.wait_armable()
    # the estimator refines its reference altitude for EKF_REF_T = 10 s (sim) after the first fix
    conn.recv("ATTITUDE", lambda a: a.time_boot_ms > 12_000)
    assert conn.command(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 47.3980, 8.5460, 500.0).result == M.MAV_RESULT_ACCEPTED
    assert abs(conn.recv("HOME_POSITION", lambda h: abs(h.latitude - 473980000) < 100).altitude - 500000) < 100
    assert conn.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1).result == M.MAV_RESULT_ACCEPTED
    # after the reboot home is where the vehicle stands again, and it can be armed once converged
    conn.recv("HOME_POSITION", lambda h: abs(h.latitude * 1e-7 - 47.397742) < 1e-4, timeout_s=20)
    deadline = time.monotonic() + 20
    while conn.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result != M.MAV_RESULT_ACCEPTED:
        assert time.monotonic() < deadline, "could not arm after the reboot"
        time.sleep(0.2)
