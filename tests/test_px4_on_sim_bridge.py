"""PX4 SITL flies on our simulator (runs when PX4_BUILD is set, else skips).

PX4 in external-simulator mode (MODE=none, airframe 10016 none_iris,
../shared/tools/px4-peer/start_px4.sh) connects to ``python -m sim_bridge``
over the PX4 simulator MAVLink API. MAVSDK, on PX4's offboard port, uploads a
MissionRaw mission (take-off, two waypoints, land), arms and starts it; the
simulator's ground truth says where the vehicle touched down. Before the
first actuator message the simulator free-runs and its first frames are
stamped one period after 0 -- without that PX4 rejected the t=0 IMU sample,
never answered, and the lockstep stalled at 0 steps.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from sitl import px4_peer
from vocab import ports


BUILD = os.environ.get("PX4_BUILD")
pytestmark = pytest.mark.skipif(not BUILD, reason="PX4_BUILD not set (see ../shared/tools/px4-peer)")
N_TO_M = 111_320.0


def _wait(condition, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


class _Px4OnSim:
    """sim_bridge (speed 1, truth log) and PX4 MODE=none on one instance."""

    def __init__(self, tmp_path, n: int):
        self.n, self.truth = n, tmp_path / "truth.npz"
        self.px4_log = tmp_path / "px4" / "px4.log"
        self.sim = subprocess.Popen([sys.executable, "-m", "sim_bridge", "--vehicle", "quad_x", "--speed", "1",
                                     "--instance", str(n), "--truth-log", str(self.truth)],
                                    stdout=open(tmp_path / "sim_bridge.log", "w"), stderr=subprocess.STDOUT)
        self.pid = px4_peer.start(BUILD, "none", n, workdir=str(tmp_path / "px4"))

    def stop(self) -> None:
        """PX4 first; the simulator then writes its truth log and exits."""
        if self.pid is not None:
            px4_peer.stop(self.pid)
            self.pid = None
        try:
            self.sim.wait(30)
        except subprocess.TimeoutExpired:
            self.sim.kill()


@pytest.fixture
def px4_on_sim(tmp_path):
    pair = _Px4OnSim(tmp_path, px4_peer.TEST_INSTANCE)
    yield pair
    pair.stop()


def test_px4_flies_a_mavsdk_mission_on_sim_bridge_and_lands_where_told(px4_on_sim):
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action.action import Action
    from mavsdk.plugins.mission_raw.mission_raw import MissionItem, MissionRaw
    from mavsdk.plugins.telemetry.telemetry import Telemetry
    pair = px4_on_sim
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sdk.add_any_connection(f"udpin://0.0.0.0:{ports.api(pair.n)}")
    system = sdk.first_autopilot(60.0)
    assert system is not None, "MAVSDK found no PX4"
    telemetry, action, mission = Telemetry(system), Action(system), MissionRaw(system)
    try:
        _wait(lambda: telemetry.health().is_armable and telemetry.health().is_global_position_ok, 90, "armable")
        home = telemetry.home()
        lat0, lon0 = home.latitude_deg, home.longitude_deg
        north, east = 20.0 / N_TO_M, 20.0 / (N_TO_M * math.cos(math.radians(lat0)))
        wps = [(22, lat0, lon0), (16, lat0 + north, lon0), (16, lat0 + north, lon0 + east),
               (21, lat0 + north, lon0 + east)]
        items = [MissionItem(i, 6, cmd, int(i == 0), 1, 0.0, 0.0, 0.0, float("nan"),
                             int(round(la * 1e7)), int(round(lo * 1e7)), 0.0 if cmd == 21 else 10.0, 0)
                 for i, (cmd, la, lo) in enumerate(wps)]
        mission.upload_mission(items)
        action.arm()
        mission.start_mission()
        _wait(lambda: telemetry.position().relative_altitude_m > 8.0, 60, "take-off")
        _wait(lambda: not telemetry.armed(), 240, "mission flown, landed and disarmed")
    finally:
        for plugin in (mission, action, telemetry):
            plugin.destroy()
        system.destroy()
        sdk.destroy()
    pair.stop()
    log = pair.px4_log.read_text()
    assert "poll timeout" not in log and "timestamp error" not in log
    truth = np.load(pair.truth)
    landed = truth["pos"][-1]                       # NED from the simulator's origin (= PX4's home)
    assert truth["on_ground"][-1] and np.max(-truth["pos"][:, 2]) > 8.0
    touchdown_m = float(np.hypot(landed[0] - 20.0, landed[1] - 20.0))
    print(f"PX4 on sim_bridge: touchdown {touchdown_m:.2f} m from the land waypoint")
    assert touchdown_m < 1.0
