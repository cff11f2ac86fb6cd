"""A fleet on one machine, and the fleet's Zenoh bus across two endpoints.

Three vehicles fly three different missions at once (``sitl fly --count 3``).
One MAVSDK connection on the fleet's shared ground-station port sees them as
three systems, each flying its mission; ``gcs fleet`` sees the same three on
Zenoh, each with its own mission's length. Then one FCC and a ``gcs fleet``
meet only through an explicit TCP endpoint, with multicast scouting off, as
two machines would, and a fleet command is answered with each vehicle's
MAV_RESULT.
"""
from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys

from conftest import inst
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.telemetry.telemetry import FlightMode, Telemetry
from test_mavsdk import wait_until

from gcs_tools import cli as gcs_cli
from gcs_tools import missionfile
from vocab import ports

MISSIONS = ("missions/square.waypoints", "missions/survey.waypoints", "missions/jump.waypoints")


def zenoh_port(instance: int) -> int:
    """A TCP port for a test's Zenoh endpoint: above every SITL port (vocab/ports.py), below 32768."""
    return 21000 + instance


def _gcs_fleet(*args) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = gcs_cli.main(["fleet", *args])
    return rc, out.getvalue()


def test_three_vehicles_fly_three_missions_seen_by_mavsdk_and_gcs_fleet(tmp_path):
    base, shared, prefix = inst(1), ports.gcs(inst(4)), f"test{inst(1)}"
    listen = f"tcp/127.0.0.1:{zenoh_port(base)}"
    flights = subprocess.Popen(
        [sys.executable, "-m", "sitl.cli", "fly", "--count", "3", *MISSIONS, "--instance", str(base), "--json",
         "--gcs-shared-port", str(shared), "--run-dir", str(tmp_path), "--zenoh-prefix", prefix, "--zenoh-listen",
         listen], stdout=subprocess.PIPE, text=True)
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sdk.add_any_connection(f"udpin://0.0.0.0:{shared}")
    try:
        systems = wait_until(lambda: len(sdk.get_systems()) >= 3 and sdk.get_systems(), 60, "3 MAVSDK systems")
        modes = {s.get_system_id(): set() for s in systems}
        telemetry = [Telemetry(s) for s in systems]
        for s, t in zip(systems, telemetry):
            t.subscribe_flight_mode(lambda mode, *_, sysid=s.get_system_id(): modes[sysid].add(mode))
        connect = [a for k in range(3) for a in ("--zenoh-connect", f"tcp/127.0.0.1:{zenoh_port(base) + k}")]
        rc, text = _gcs_fleet("--zenoh-prefix", prefix, *connect, "--once", "--json", "--expect", "3", "--wait", "30")
        wait_until(lambda: all(FlightMode.MISSION in m for m in modes.values()), 60, "every system in MISSION")
    finally:
        out, _ = flights.communicate(timeout=300)
        for t in telemetry:
            t.destroy()
        for s in sdk.get_systems():
            s.destroy()
        sdk.destroy()
    assert sorted(modes) == [1, 2, 3], modes
    assert rc == 0, text
    seen = {v["sysid"]: v for v in json.loads(text)}
    assert sorted(seen) == [1, 2, 3]
    lengths = [len(missionfile.read(m).items) for m in MISSIONS]
    assert [seen[k]["mission"]["count"] for k in (1, 2, 3)] == lengths
    assert all(v["battery"]["voltage"] > 10 and v["health"]["links"]["api"]["heard"] for v in seen.values())
    summaries = json.loads(out)
    assert flights.returncode == 0, [s.get("error") for s in summaries]
    assert [s["reached_in_order"] for s in summaries] == [True] * 3
    assert all(s["land_error_m"] < 1.0 for s in summaries), [s["land_error_m"] for s in summaries]


def test_a_vehicle_and_gcs_fleet_meet_only_through_an_explicit_tcp_endpoint(sitl_factory):
    n = inst(5)
    endpoint, prefix = f"tcp/127.0.0.1:{zenoh_port(n)}", f"test{n}"
    from vocab.fleet import ZenohOptions
    sitl_factory(n, speed=1.0, zenoh=ZenohOptions(prefix, listen=[endpoint]))
    rc, text = _gcs_fleet("--zenoh-prefix", prefix, "--zenoh-connect", endpoint, "--once", "--json",
                          "--expect", "1", "--wait", "60")
    assert rc == 0, text
    (vehicle,) = json.loads(text)
    assert vehicle["sysid"] == 1 and vehicle["status"]["mode"] == "LOITER" and vehicle["battery"]["voltage"] > 10
    elsewhere = f"tcp/127.0.0.1:{zenoh_port(n) + 1}"            # the same prefix, another endpoint: nobody
    rc, text = _gcs_fleet("--zenoh-prefix", prefix, "--zenoh-listen", elsewhere, "--once", "--json", "--wait", "1")
    assert json.loads(text) == []
    rc, text = _gcs_fleet("--zenoh-prefix", prefix, "--zenoh-connect", endpoint, "--send", "hold", "--json",
                          "--expect", "1", "--wait", "30")
    assert rc == 0 and [(a["sysid"], a["result_name"]) for a in json.loads(text)] == [(1, "ACCEPTED")], text
    rc, text = _gcs_fleet("--zenoh-prefix", prefix, "--zenoh-connect", endpoint, "--send", "rtl", "--json",
                          "--wait", "5")
    (answer,) = json.loads(text)
    assert rc == 1 and answer["result_name"] == "DENIED" and "not armed" in answer["reason"], text
