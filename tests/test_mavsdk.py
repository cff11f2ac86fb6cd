"""MAVSDK (the real C++ core, via the `mavsdk` package) against a running SITL.

The FCC identifies as MAV_AUTOPILOT_GENERIC with PX4 mode encoding, so MAVSDK
drives it as it drives PX4: health, arming, take-off, landing, RTL,
MissionRaw (started by DO_SET_MODE), parameters and offboard. The clients
live on the wall clock while the simulation runs free (--speed max) or at
10x: no timeout or failsafe may fire because of the speed-up.
"""
from __future__ import annotations

import math
import time

import pytest

from conftest import inst
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action.action import Action  # noqa: E402
from mavsdk.plugins.mission_raw.mission_raw import MissionItem, MissionRaw  # noqa: E402
from mavsdk.plugins.offboard.offboard import AccelerationNed, Offboard, VelocityNedYaw  # noqa: E402
from mavsdk.plugins.param.param import Param  # noqa: E402
from mavsdk.plugins.telemetry.telemetry import FlightMode, LandedState, Telemetry  # noqa: E402
from vocab import ports  # noqa: E402

WAYPOINT, TAKEOFF, LAND = 16, 22, 21
REL_ALT_INT = 6


def wait_until(condition, timeout_s: float, what: str, poll_s: float = 0.05):
    """Poll ``condition`` on the wall clock until true (the client's own time)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(poll_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


class Client:
    """One MAVSDK instance connected to the SITL's API port."""

    def __init__(self, instance: int):
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        self.mavsdk.add_any_connection(f"udpin://0.0.0.0:{ports.api(instance)}")
        self.system = self.mavsdk.first_autopilot(60.0)      # the FCC may take 20 s to boot on a busy machine
        assert self.system is not None, "MAVSDK found no autopilot"
        self.telemetry = Telemetry(self.system)
        self.action = Action(self.system)
        self.plugins = [self.telemetry, self.action]
        self.modes = []
        self.telemetry.subscribe_flight_mode(lambda mode, *_: self.modes.append(mode))

    def plugin(self, cls):
        plugin = cls(self.system)
        self.plugins.append(plugin)
        return plugin

    def close(self) -> None:
        """Plugins, then the system, then MAVSDK: the core aborts on any other order."""
        for plugin in reversed(self.plugins):
            plugin.destroy()
        self.system.destroy()
        self.mavsdk.destroy()

    def healthy(self) -> bool:
        h = self.telemetry.health()
        return h.is_global_position_ok and h.is_home_position_ok and h.is_armable and h.is_local_position_ok

    def altitude(self) -> float:
        return self.telemetry.position().relative_altitude_m

    def takeoff(self, altitude: float) -> None:
        wait_until(self.healthy, 20, "health all OK")
        self.action.arm()
        wait_until(self.telemetry.armed, 10, "armed")
        self.action.set_takeoff_altitude(altitude)
        self.action.takeoff()
        wait_until(lambda: self.altitude() > altitude - 0.3, 30, "take-off altitude")

    def fly_mission_raw(self, items, airborne: str, landed_timeout_s: float) -> None:
        """Upload ``items`` (gcs_tools.missionfile items) with MissionRaw, arm, start, wait airborne, then
        landed and disarmed."""
        from mavsdk.plugins.mission_raw.mission_raw import MissionItem, MissionRaw
        wait_until(self.healthy, 30, "health all OK")
        mission = self.plugin(MissionRaw)
        mission.upload_mission([MissionItem(i.seq, i.frame, i.command, int(i.seq == 0), i.autocontinue,
                                            i.param1, i.param2, i.param3, i.param4, i.x, i.y, i.z, 0)
                                for i in items])
        self.action.arm()
        mission.start_mission()
        wait_until(lambda: self.telemetry.in_air(), 60, airborne)
        self.wait_landed_and_disarmed(landed_timeout_s)

    def wait_landed_and_disarmed(self, timeout_s: float = 60.0) -> None:
        wait_until(lambda: not self.telemetry.armed(), timeout_s, "disarm after landing")
        # EXTENDED_SYS_STATE streams at 1 Hz of wall time; at --speed max the 1 s (sim) between
        # landing and disarm can fall between two of them, so MAVSDK may learn it a little later
        wait_until(lambda: self.telemetry.landed_state() == LandedState.ON_GROUND, 3.0, "landed state on ground")


@pytest.fixture
def sitl(sitl_factory):
    clients = []

    def start(instance, speed=0.0):
        instance = inst(instance)
        sitl_factory(instance, speed=speed)
        clients.append(Client(instance))
        return clients[-1]
    yield start
    for client in clients:
        client.close()


def test_health_arm_takeoff_land_and_rtl(sitl):
    c = sitl(50)
    c.takeoff(5.0)
    wait_until(lambda: c.telemetry.flight_mode() == FlightMode.HOLD, 10, "hold after take-off")
    c.action.land()
    c.wait_landed_and_disarmed()
    home = c.telemetry.home()
    c.takeoff(6.0)
    north = home.latitude_deg + 15.0 / 111_320.0
    c.action.goto_location(north, home.longitude_deg, home.absolute_altitude_m + 8.0, float("nan"))
    wait_until(lambda: abs(c.telemetry.position().latitude_deg - north) * 111_320.0 < 0.7, 30, "reposition")
    c.action.return_to_launch()
    wait_until(lambda: c.telemetry.flight_mode() == FlightMode.RETURN_TO_LAUNCH, 10, "RTL mode")
    c.wait_landed_and_disarmed(90)
    p = c.telemetry.position()
    d = math.hypot((p.latitude_deg - home.latitude_deg) * 111_320.0,
                   (p.longitude_deg - home.longitude_deg) * 111_320.0 * math.cos(math.radians(home.latitude_deg)))
    assert d < 1.0, f"RTL landed {d:.2f} m from home"


def _mission(home, legs_m=((0, 0), (20, 0), (20, 20), (0, 20))):
    """Take off to 10 m, fly a square (relative altitude frame), land."""
    items = [MissionItem(0, REL_ALT_INT, TAKEOFF, 1, 1, 0, 0, 0, float("nan"), 0, 0, 10.0, 0)]
    for n, e in legs_m:
        lat = home.latitude_deg + n / 111_320.0
        lon = home.longitude_deg + e / (111_320.0 * math.cos(math.radians(home.latitude_deg)))
        items.append(MissionItem(len(items), REL_ALT_INT, WAYPOINT, 0, 1, 0, 1.0, 0, float("nan"),
                                 int(lat * 1e7), int(lon * 1e7), 10.0, 0))
    items.append(MissionItem(len(items), REL_ALT_INT, LAND, 0, 1, 0, 0, 0, float("nan"), 0, 0, 0.0, 0))
    return items


@pytest.mark.parametrize("speed, instance", [(0.0, 51), (10.0, 52)])
def test_mission_raw_upload_start_progress_to_the_end(sitl, speed, instance):
    c = sitl(instance, speed)
    wait_until(c.healthy, 20, "health all OK")
    mission = c.plugin(MissionRaw)
    items = _mission(c.telemetry.home())
    mission.upload_mission(items)
    downloaded = mission.download_mission()
    assert [(i.command, i.x, i.y) for i in downloaded] == [(i.command, i.x, i.y) for i in items]
    progress = []
    mission.subscribe_mission_progress(lambda p, *_: progress.append((p.current, p.total)))
    c.action.arm()
    mission.start_mission()                                  # MAVSDK: DO_SET_MODE to AUTO.MISSION
    wait_until(lambda: c.telemetry.flight_mode() == FlightMode.MISSION, 10, "mission mode")
    wait_until(mission.is_mission_finished, 240 if speed else 120, "mission finished")
    c.wait_landed_and_disarmed(60)
    currents = [cur for cur, _ in progress]
    assert currents == sorted(currents) and max(currents) >= len(items) - 1
    assert FlightMode.RETURN_TO_LAUNCH not in c.modes and FlightMode.LAND not in c.modes, c.modes


def test_param_set_and_get(sitl):
    c = sitl(53)
    param = c.plugin(Param)
    param.set_param_float("FL_H_KP", 2.75)
    assert param.get_param_float("FL_H_KP") == pytest.approx(2.75)
    param.set_param_int("MIS_END_ACTION", 1)
    assert param.get_param_int("MIS_END_ACTION") == 1


def test_offboard_velocity_and_acceleration(sitl):
    c = sitl(54)
    c.takeoff(5.0)
    offboard = c.plugin(Offboard)
    offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
    offboard.start()
    wait_until(lambda: c.telemetry.flight_mode() == FlightMode.OFFBOARD, 10, "offboard mode")
    offboard.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 0.0))
    wait_until(lambda: abs(c.telemetry.position_velocity_ned().velocity.north_m_s - 2.0) < 0.15, 20,
               "2 m/s north")
    offboard.set_acceleration_ned(AccelerationNed(-1.0, 0.0, 0.0))   # straight to the FL controller
    wait_until(lambda: c.telemetry.position_velocity_ned().velocity.north_m_s < 0.0, 20,
               "velocity reversed by the acceleration command")
    offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
    wait_until(lambda: abs(c.telemetry.position_velocity_ned().velocity.north_m_s) < 0.2, 20, "stopped")
    offboard.stop()
    c.action.land()
    c.wait_landed_and_disarmed()
