"""Flight logs that survive a crash: a ``kill -9`` of the FCC, or of the simulator, 5 s into a
flight leaves a ULog (the FCC's, in its state folder's log/) and a truth ULog that pyulog opens,
each holding the flight up to at most a second before the kill. Two processes (TCP), so that
one can die alone; the ground station is pymavlink on the wall clock, as a user's would be."""
from __future__ import annotations

import math
import os
import signal
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M
from pyulog import ULog

from conftest import inst
from gcs_tools.link import Link, default_url

LOSS_MAX_S = 1.0


def _arm(link: Link) -> None:
    """Arm, asking again until the estimator lets us (within a minute)."""
    deadline = time.monotonic() + 60.0
    while True:
        link.send(link.command_msg(M.MAV_CMD_COMPONENT_ARM_DISARM, 1))
        ack = link.recv("COMMAND_ACK", 1.0, lambda a: a.command == M.MAV_CMD_COMPONENT_ARM_DISARM)
        if ack is not None and ack.result == M.MAV_RESULT_ACCEPTED:
            return
        assert time.monotonic() < deadline, "could not arm"


def _take_off_then_wait(link: Link, flight_s: float) -> int:
    """Arm, take off to 10 m, fly ``flight_s`` above 3 m: the FCC's boot time (ms) then, as the
    vehicle reported it."""
    _arm(link)
    link.send(link.command_msg(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 10.0))
    up = link.recv("LOCAL_POSITION_NED", 60.0, lambda m: m.z < -3.0)
    assert up is not None, "no take-off"
    now = link.recv("LOCAL_POSITION_NED", 60.0, lambda m: m.time_boot_ms >= up.time_boot_ms + flight_s * 1e3)
    assert now is not None
    return now.time_boot_ms


def _crash(sitl_factory, n: int, victim: str):
    procs = sitl_factory(n, processes=2)
    link = Link.connect(default_url(n), 30.0)
    try:
        seen_ms = _take_off_then_wait(link, 5.0)
        getattr(procs, victim).send_signal(signal.SIGKILL)
        getattr(procs, victim).wait(10)
    finally:
        link.close()
        procs.stop()
    return procs, seen_ms


def _last_position(path: str):
    log = ULog(path)
    pos = log.get_dataset("vehicle_local_position").data
    return pos["timestamp"][-1] * 1e-6, pos


def test_kill_9_of_the_fcc_leaves_its_ulog_up_to_a_second_before(sitl_factory):
    procs, seen_ms = _crash(sitl_factory, inst(54), "fcc")
    log_dir = os.path.join(procs.cfg.run_dir, "state", "log")
    ulogs = sorted(os.listdir(log_dir))
    assert ulogs == ["0001.ulg"]
    last_s, pos = _last_position(os.path.join(log_dir, ulogs[0]))
    truth = ULog(os.path.join(procs.cfg.run_dir, "truth.ulg")).get_dataset("truth").data
    # lockstep: the simulator stopped where the FCC did (its last 50 Hz sample); the FCC was at least
    # where the ground station last saw it
    killed_s = max(truth["timestamp"][-1] * 1e-6, seen_ms * 1e-3)
    assert truth["timestamp"][-1] * 1e-6 >= seen_ms * 1e-3 - 0.02
    assert killed_s - last_s <= LOSS_MAX_S
    assert np.min(pos["z"]) < -3.0                                # the flight is in it
    assert not os.path.exists(procs.fcc_log)                      # the columns only come with a clean exit


def test_kill_9_of_the_simulator_leaves_the_truth_ulog_up_to_a_second_before(sitl_factory):
    procs, seen_ms = _crash(sitl_factory, inst(55), "sim")
    truth_log = ULog(os.path.join(procs.cfg.run_dir, "truth.ulg"))
    truth = truth_log.get_dataset("truth").data
    fcc_last_s, _ = _last_position(os.path.join(procs.cfg.run_dir, "state", "log", "0001.ulg"))
    assert fcc_last_s >= seen_ms * 1e-3 - 0.1         # the FCC saw the link go and closed its log
    assert fcc_last_s - truth["timestamp"][-1] * 1e-6 <= LOSS_MAX_S
    assert np.min(truth["d"]) < -3.0
    assert truth_log.msg_info_dict["sim_vehicle"] == "quad_x"
    assert not os.path.exists(procs.truth_path)


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """The bundled square, flown by ``sitl fly``: its ULog and truth ULog."""
    from sitl.flight import MissionPlan, fly_mission, run_flight
    from sitl.processes import SitlConfig
    from gcs_tools import missionfile
    run = tmp_path_factory.mktemp("square") / "run"
    items = missionfile.read(os.path.join(os.path.dirname(__file__), "..", "missions", "square.waypoints")).items
    summary = run_flight(SitlConfig(instance=inst(56), run_dir=str(run), seed=3), MissionPlan("square", items),
                         script=fly_mission)
    assert summary.get("ok"), summary.get("error")
    return run


def test_the_ulog_of_a_flight_holds_its_topics_parameters_events_and_info(flown):
    log = ULog(str(flown / "state" / "log" / "0001.ulg"))
    names = {d.name for d in log.data_list}
    assert {"vehicle_local_position", "vehicle_attitude", "vehicle_status", "actuator_controls",
            "sensor_battery", "trajectory_setpoint"} <= names
    info = log.msg_info_dict
    assert (info["sys_name"], info["ver_hw"], info["sys_airframe"], info["sim_seed"]) == ("pysitl", "SITL", "quad_x", 3)
    assert log.initial_parameters["LOG_RATE_HZ"] == 25.0 and log.initial_parameters["SDLOG_MODE"] == 0
    texts = [m.message for m in log.logged_messages]
    assert texts[0] == "Armed" and texts[-1] == "Disarmed" and "Landing detected" in texts
    status = log.get_dataset("vehicle_status").data
    assert status["armed"][0] == 1.0 and status["armed"][-1] == 0.0       # SDLOG_MODE 0: arming to disarming
    pos = log.get_dataset("vehicle_local_position").data
    assert np.all(np.diff(pos["timestamp"].astype(np.int64)) == 40_000)   # LOG_RATE_HZ 25
    columns = np.load(flown / "fcc_log.npz")
    t = columns["VehicleLocalPosition.t_us"]
    k = np.searchsorted(t, pos["timestamp"][100])
    assert columns["VehicleLocalPosition.x"][k] == pos["x"][100]           # the same samples, bit for bit


def test_pyulogs_own_tools_list_every_topic_and_message(flown):
    import subprocess
    import sys
    path = str(flown / "state" / "log" / "0001.ulg")
    tool = lambda name: os.path.join(os.path.dirname(sys.executable), name)    # noqa: E731 -- pyulog's scripts
    info = subprocess.run([tool("ulog_info"), path], capture_output=True, text=True, timeout=60)
    assert info.returncode == 0, info.stderr
    for topic in ("vehicle_local_position", "vehicle_attitude", "vehicle_status", "health_status"):
        assert topic in info.stdout
    messages = subprocess.run([tool("ulog_messages"), path], capture_output=True, text=True, timeout=60)
    assert messages.returncode == 0 and "INFO: Armed" in messages.stdout and "Disarmed" in messages.stdout


def test_mavproxy_lists_and_downloads_a_flights_ulog_byte_for_byte_at_speed_1(sitl_factory, tmp_path):
    """MAVProxy's `log list` and `log download` (the MAVLink log protocol) against the FCC at speed 1:
    a flight of a few seconds on the ground (armed to disarmed: one ULog), then the file as on disk."""
    from mavproxy_driver import STARTUP_S, MavProxy
    from vocab import ports
    n = inst(57)
    procs = sitl_factory(n, speed=1.0)
    mp = MavProxy(ports.gcs(n), tmp_path)
    try:
        mp.expect(r"Detected vehicle 1:1", timeout_s=STARTUP_S)
        since = mp.send("arm throttle")
        mp.expect(r"ARMED", since, timeout_s=30, repeat="arm throttle")
        time.sleep(2.0)                                      # speed 1: two seconds of log
        since = mp.send("disarm")
        mp.expect(r"DISARMED", since, timeout_s=10)
        path = os.path.join(procs.cfg.run_dir, "state", "log", "0001.ulg")
        size = os.path.getsize(path)
        since = mp.send("log list")
        mp.expect(rf"Log 1\s+numLogs 1 lastLog 1 size {size}", since, timeout_s=10)
        t0 = time.monotonic()
        since = mp.send("log download 1 flight.ulg")
        mp.expect(rf"Finished downloading flight.ulg \({size} bytes", since, timeout_s=30)
        took_s = time.monotonic() - t0
    finally:
        mp.close()
    assert (tmp_path / "flight.ulg").read_bytes() == open(path, "rb").read()
    assert ULog(str(tmp_path / "flight.ulg")).get_dataset("vehicle_status").data["armed"][0] == 1.0
    print(f"MAVProxy downloaded {size} bytes in {took_s:.2f} s")


# -- tlogs: the ground-station link, as MAVProxy records it --

def _tlog_frames(path):
    """(direction bits, message name) of every frame of a .tlog, read by pymavlink's own parser."""
    import struct
    from pymavlink.dialects.v20 import common as mavlink
    parser = mavlink.MAVLink(None)
    data, out, k = open(path, "rb").read(), [], 0
    while k + 8 < len(data):
        stamp, = struct.unpack(">Q", data[k:k + 8])
        stx, length, flags = data[k + 8], data[k + 9], data[k + 10]
        size = 12 + length + (13 if flags & 1 else 0) if stx == 0xFD else 8 + length     # MAVLink 2 / 1
        msg = parser.parse_char(data[k + 8:k + 8 + size])
        out.append((stamp & 3, msg.get_type()))
        k += 8 + size
    return out


def _mavlogdump(path, types):
    import subprocess
    import sys
    tool = os.path.join(os.path.dirname(sys.executable), "mavlogdump.py")
    run = subprocess.run([sys.executable, tool, "--types", types, str(path)], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    return run.stdout.splitlines()


def test_sitl_records_the_ground_station_link_as_a_tlog_both_ways(flown):
    tlog = flown / "gcs.tlog"
    frames = _tlog_frames(tlog)
    to_vehicle = {name for bits, name in frames if bits == 3}          # MAVProxy's mark of a sent frame
    from_vehicle = {name for bits, name in frames if bits == 0}
    assert {"MISSION_COUNT", "COMMAND_LONG", "TIMESYNC"} <= to_vehicle
    assert {"HEARTBEAT", "MISSION_ACK", "COMMAND_ACK", "LOCAL_POSITION_NED"} <= from_vehicle
    acks = _mavlogdump(tlog, "COMMAND_ACK")
    assert any("command : 400, result : 0" in line for line in acks)       # the arming, accepted
    from pymavlink import mavutil                                         # what MAVExplorer loads a tlog with
    log = mavutil.mavlink_connection(str(tlog))
    count = sum(1 for _ in iter(lambda: log.recv_match(type="MISSION_ITEM_INT"), None))
    assert count == 8                                                     # the square's items, as uploaded


def test_gcs_commands_record_their_link_with_tlog(sitl_factory, tmp_path, capsys):
    from gcs_tools.cli import main
    n = inst(58)
    sitl_factory(n)
    square = os.path.join(os.path.dirname(__file__), "..", "missions", "square.waypoints")
    assert main(["--instance", str(n), "--tlog", str(tmp_path / "upload.tlog"), "upload", square]) == 0
    frames = _tlog_frames(tmp_path / "upload.tlog")
    assert [name for bits, name in frames if bits == 3 and name.startswith("MISSION_")][:2] == [
        "MISSION_COUNT", "MISSION_ITEM_INT"]
    assert {"MISSION_REQUEST_INT", "MISSION_ACK"} <= {name for bits, name in frames if bits == 0}
    assert len(_mavlogdump(tmp_path / "upload.tlog", "MISSION_ITEM_INT")) == 8


# -- the tools on the new logs --

def test_the_tools_read_the_ulog_as_the_columns_and_export_it(flown, tmp_path):
    from gcs_tools import flight_log
    from gcs_tools.cli import main
    log = flight_log.fcc_log(flown)                           # the run folder: its newest ULog
    columns = flight_log.fcc_log(flown / "fcc_log.npz")
    t = log["VehicleLocalPosition.t_us"]
    k = np.searchsorted(columns["VehicleLocalPosition.t_us"], t[0])
    for key in ("VehicleLocalPosition.x", "VehicleAttitude.qz", "ActuatorControls.thrust", "VehicleStatus.armed"):
        assert np.array_equal(log[key], columns[key][k:k + len(t)]), key       # the same samples
    assert log["param.ATT_R_KP"] == pytest.approx(float(columns["param.ATT_R_KP"]), rel=1e-7)   # float32 in a ULog
    truth_ulog, truth_npz = flight_log.truth(flown / "truth.ulg"), flight_log.truth(flown / "truth.npz")
    for key in ("t", "pos", "vel", "quat", "euler", "on_ground", "battery_v"):
        assert np.allclose(truth_ulog[key], truth_npz[key], rtol=0, atol=1e-12), key
    assert np.allclose(truth_ulog["touchdowns"], truth_npz["touchdowns"], rtol=0, atol=1e-6)   # stamped in us
    for fmt in ("csv", "parquet", "npz"):
        out = tmp_path / f"export_{fmt}"
        assert main(["log", "export", str(flown), "--format", fmt, "-o", str(out)]) == 0
    import csv
    with open(tmp_path / "export_csv" / "VehicleLocalPosition.csv") as f:
        rows = list(csv.reader(f))
    x = rows[0].index("x")
    assert [float(r[x]) for r in rows[1:]] == list(log["VehicleLocalPosition.x"])   # exact round trip
    import pyarrow.parquet
    table = pyarrow.parquet.read_table(tmp_path / "export_parquet" / "VehicleAttitude.parquet")
    assert np.array_equal(table.column("yaw").to_numpy(), log["VehicleAttitude.yaw"])
    assert np.array_equal(np.load(tmp_path / "export_npz.npz")["VehicleAttitude.roll"], log["VehicleAttitude.roll"])


def test_a_run_cut_short_is_read_from_its_ulogs_and_a_bad_log_is_one_line(tmp_path, capsys):
    from gcs_tools import flight_log
    from gcs_tools.cli import main
    (tmp_path / "state" / "log").mkdir(parents=True)
    (tmp_path / "state" / "log" / "0001.ulg").write_bytes(b"not a ulog at all")
    assert main(["log", "summary", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("gcs: cannot read") and "0001.ulg" in err and err.count("\n") == 1
    with pytest.raises(flight_log.LogError, match="no truth log"):
        flight_log.truth(tmp_path)


def test_gcs_log_lists_downloads_and_erases_the_vehicles_logs(sitl_factory, tmp_path, capsys):
    """Our own client of the log protocol (gcs_tools/log_client.py) at speed 1: two flights on the
    ground (two ULogs), the list, a download byte for byte, erase."""
    from gcs_tools.cli import main
    n = inst(59)
    procs = sitl_factory(n, speed=1.0)
    link = Link.connect(default_url(n), 30.0)
    try:
        for _ in range(2):
            _arm(link)
            link.recv("HEARTBEAT", 3.0, lambda h: False)                 # a second or so of flight log
            link.send(link.command_msg(M.MAV_CMD_COMPONENT_ARM_DISARM, 0))
            assert link.recv("COMMAND_ACK", 3.0, lambda a: a.command == M.MAV_CMD_COMPONENT_ARM_DISARM).result == 0
            time.sleep(0.2)                                          # the logger closes the file at its next run
    finally:
        link.close()
    log_dir = os.path.join(procs.cfg.run_dir, "state", "log")
    assert sorted(os.listdir(log_dir)) == ["0001.ulg", "0002.ulg"]
    args = ["--instance", str(n)]
    assert main(["log", "list", *args]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[:2] for line in lines] == [["1", str(os.path.getsize(os.path.join(log_dir, "0001.ulg")))],
                                                    ["2", str(os.path.getsize(os.path.join(log_dir, "0002.ulg")))]]
    out = tmp_path / "two.ulg"
    assert main(["log", "download", "2", str(out), *args]) == 0
    assert out.read_bytes() == open(os.path.join(log_dir, "0002.ulg"), "rb").read()
    assert main(["log", "download", "9", str(tmp_path / "nine.ulg"), *args]) == 1
    assert "no log 9" in capsys.readouterr().err
    assert main(["log", "erase", *args]) == 0
    assert main(["log", "list", *args]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "no logs"
