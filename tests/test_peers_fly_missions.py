"""The bundled missions uploaded and flown by real ground stations.

MAVProxy (wp load, arm throttle, mode) and MAVSDK (MissionRaw from the
file's items) each fly a bundled mission on a free-running SITL, from the
wall clock, to the landing.
"""
from __future__ import annotations

import time
from pathlib import Path

import pytest

from conftest import inst, mavlink_client
from gcs_tools import missionfile
from mavproxy_driver import STARTUP_S, MavProxy
from test_mavsdk import Client, wait_until
from vocab import ports

MISSION_MODE = (4 << 16) | (4 << 24)          # PX4 custom_mode AUTO.MISSION, as `mode N` takes it
MISSIONS = Path(__file__).resolve().parent.parent / "missions"


def _landed_and_disarmed(conn, timeout_s=120.0) -> None:
    """Watch the HEARTBEATs: armed at some point, then disarmed (after the landing)."""
    deadline = time.monotonic() + timeout_s
    armed_seen = False
    while time.monotonic() < deadline:
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
        if hb is None or hb.get_srcComponent() != 1:
            continue
        armed = bool(hb.base_mode & 128)
        armed_seen |= armed
        if armed_seen and not armed:
            return
    raise AssertionError("vehicle did not land and disarm")


def mavproxy_flies(n: int, mission: Path, cwd, timeout_s: float = 120.0) -> None:
    """MAVProxy loads ``mission``, arms and switches to AUTO.MISSION on the SITL of instance ``n``;
    returns once the vehicle has landed and disarmed (watched on the API port)."""
    watch = mavlink_client(n)                  # API port: watches the flight while MAVProxy flies it
    mp = MavProxy(ports.gcs(n), cwd)
    try:
        mp.expect(r"Detected vehicle 1:1", timeout_s=STARTUP_S)
        since = mp.send(f"wp load {mission}")
        mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", since)
        since = mp.send("arm throttle")
        mp.expect(r"ARMED", since, timeout_s=30, repeat="arm throttle")
        since = mp.send(f"mode {MISSION_MODE}")
        mp.expect(rf"Mode\({MISSION_MODE}\)", since, timeout_s=10)
        _landed_and_disarmed(watch, timeout_s)
    finally:
        mp.close()


def test_mavproxy_loads_arms_and_flies_the_square(sitl_factory, tmp_path):
    n = inst(27)
    sitl_factory(n)
    mavproxy_flies(n, MISSIONS / "square.waypoints", tmp_path)


@pytest.mark.parametrize("name", ["survey"])
def test_mavsdk_flies_a_bundled_mission_file(sitl_factory, name):
    from mavsdk.plugins.mission_raw.mission_raw import MissionItem, MissionRaw
    sitl_factory(inst(28))
    c = Client(inst(28))
    try:
        wait_until(c.healthy, 20, "health all OK")
        items = missionfile.read(MISSIONS / f"{name}.waypoints").items
        mission = c.plugin(MissionRaw)
        mission.upload_mission([MissionItem(i.seq, i.frame, i.command, int(i.seq == 0), i.autocontinue,
                                            i.param1, i.param2, i.param3, i.param4, i.x, i.y, i.z, 0)
                                for i in items])                 # MAVSDK wants item 0 marked current
        c.action.arm()
        mission.start_mission()
        wait_until(mission.is_mission_finished, 240, "mission finished")
        c.wait_landed_and_disarmed(120)
    finally:
        c.close()
