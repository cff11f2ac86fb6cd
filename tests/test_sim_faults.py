"""Fault injection (sim_bridge.faults), run-time fault commands over UDP, and scenario files."""
import json
import math
import socket
import statistics
import threading
import time

import pytest

from conftest import inst
from sim_bridge import sensors as S
from sim_bridge.__main__ import build_parser
from sim_bridge.faults import Fault, FaultSchedule, parse_fault
from sim_bridge.scenario import bundled, load_scenario
from sim_bridge.server import SimServer
from sim_bridge.simulation import Simulation
from vocab import hil_codec, ports
from vocab.geodesy import EARTH_RADIUS

RATE = 250
STEP_US = 4000


def hovering(faults=(), **kw):
    """A quad at 20 m with rotors at hover speed; ``fly(n)`` steps it at hover command."""
    sim = Simulation("quad_x", faults=faults, **kw)
    hover = math.sqrt(1 / sim.vehicle.thrust_to_weight)
    sim.body.reset(position=(0.0, 0.0, -20.0), rotor_speed=hover)
    return sim, hover


def run(sim, hover, seconds):
    """Step with hover commands; the (sensor, gps) samples of every instant after a step."""
    out = []
    for _ in range(round(seconds * RATE)):
        sim.step([hover] * sim.vehicle.n_motors)
        out.append((sim.sensor_sample(), sim.gps_sample()))
    return out


def between(samples, t0, t1):
    return [(s, g) for s, g in samples if t0 * 1e6 <= s.time_usec < t1 * 1e6]


# -- parsing and the schedule ------------------------------------------------------------

@pytest.mark.parametrize("raw, message", [
    ({"kind": "meteor", "at_s": 1}, r"kind: 'meteor' is not one of sensor_stop"),
    ({"kind": "sensor_stop", "at_s": 1}, "target: missing"),
    ({"kind": "sensor_stop", "target": "lidar", "at_s": 1}, "target: 'lidar' is not one of gps, mag"),
    ({"kind": "gps_degrade", "at_s": 1}, "gps_degrade needs noise_m > 0 or fix_loss"),
    ({"kind": "battery_drain", "at_s": 1, "soc_drop": 0.5, "duration_s": 3}, "instantaneous"),
    ({"kind": "motor_failure", "at_s": 1, "motor": 5}, "motor: 5 but the vehicle has 4 motors"),
    ({"kind": "motor_failure", "at_s": 1, "motor": 1, "thrust_factor": 1.5}, "thrust_factor: 1.5 must be <= 1"),
    ({"kind": "wind", "at_s": 1, "speed": 3, "gust": 2}, "gust: unknown field"),
    ({"kind": "gcs_link", "at_s": -1}, "at_s: -1 must be >= 0"),
    ({"kind": "gcs_link"}, "at_s: missing"),
    ({"kind": "gcs_link", "at_s": 1, "duration_s": 0}, "duration_s: 0 must be > 0"),
])
def test_fault_errors_name_the_key(raw, message):
    with pytest.raises(ValueError, match=message):
        parse_fault(raw, "[[faults]] 1 ", "x.toml", n_motors=4)


def test_schedule_timing_start_duration_for_good():
    sched = FaultSchedule([{"kind": "gcs_link", "at_s": 2.0, "duration_s": 1.5},
                           {"kind": "sensor_stop", "target": "gps", "at_s": 1.0}])
    assert [f.kind for f in sched.faults] == ["sensor_stop", "gcs_link"]          # start order
    assert not sched.active_gcs_link_drop(1.999999)
    assert sched.active_gcs_link_drop(2.0) and sched.active_gcs_link_drop(3.4999)
    assert not sched.active_gcs_link_drop(3.5)
    assert sched.next_event_us(-1) == 1_000_000 and sched.next_event_us(2_000_000) == 3_500_000
    assert sched.next_event_us(3_500_000) == math.inf                               # the GPS stop is for good
    assert [f.kind for f in sched.start(2_000_000)] == ["sensor_stop", "gcs_link"]
    assert sched.start(9_000_000) == []                                             # each start reported once
    assert sched.effects(9_000_000).stopped == {"gps"}
    late = sched.add({"kind": "wind", "speed": 4.0}, now_us=10_000_000)              # at_s defaults to now
    assert late.at_s == 10.0 and sched.start(10_000_000) == [late]
    assert Fault("gcs_link", 1.0, 2.0).as_dict() == {"kind": "gcs_link", "at_s": 1.0, "duration_s": 2.0}


def test_effects_combine():
    faults = [parse_fault(f) for f in (
        {"kind": "motor_failure", "at_s": 0, "motor": 2, "thrust_factor": 0.5},
        {"kind": "motor_failure", "at_s": 0, "motor": 2, "thrust_factor": 0.5},
        {"kind": "gps_degrade", "at_s": 0, "noise_m": 3.0},
        {"kind": "gps_degrade", "at_s": 0, "noise_m": 4.0},
        {"kind": "wind", "at_s": 1, "speed": 2.0},
        {"kind": "wind", "at_s": 0, "speed": 9.0, "dir_deg": 90})]
    effects = FaultSchedule(faults).effects(2_000_000)
    assert effects.thrust_factors == {1: 0.25} and effects.gps_noise_m == pytest.approx(5.0)
    assert effects.wind == (2.0, 0.0)                                               # the latest started wins


# -- effects on the simulation's outputs ---------------------------------------------------

def test_imu_stop_clears_imu_bits_but_hil_sensor_goes_on():
    sim, hover = hovering([{"kind": "sensor_stop", "target": "imu", "at_s": 0.2, "duration_s": 0.2}])
    out = run(sim, hover, 0.6)
    assert len(out) == 150                                                          # one HIL_SENSOR per step
    assert all(s.fields_updated & S.FLAGS_IMU == S.FLAGS_IMU for s, _ in between(out, 0, 0.2))
    stopped = between(out, 0.2, 0.4)
    assert len(stopped) == 50 and all(s.fields_updated & S.FLAGS_IMU == 0 for s, _ in stopped)
    assert any(s.fields_updated & S.FLAGS_MAG for s, _ in stopped)                  # the others go on
    assert all(s.fields_updated & S.FLAGS_IMU == S.FLAGS_IMU for s, _ in between(out, 0.4, 1))
    assert [t for t, _ in sim.fault_events] == [0.2, 0.4]


@pytest.mark.parametrize("target", ["mag", "baro"])
def test_mag_and_baro_stop_clear_their_bits(target):
    flags = {"mag": S.FLAGS_MAG, "baro": S.FLAGS_BARO}[target]
    sim, hover = hovering([{"kind": "sensor_stop", "target": target, "at_s": 0.1}])
    out = run(sim, hover, 0.3)
    assert any(s.fields_updated & flags for s, _ in between(out, 0, 0.1))
    assert not any(s.fields_updated & flags for s, _ in between(out, 0.1, 1))
    assert all(s.fields_updated & S.FLAGS_IMU == S.FLAGS_IMU for s, _ in out)


def test_gps_stop_and_resume():
    sim, hover = hovering([{"kind": "sensor_stop", "target": "gps", "at_s": 0.5, "duration_s": 1.0}])
    out = run(sim, hover, 2.0)
    count = lambda t0, t1: sum(g is not None for _, g in between(out, t0, t1))     # noqa: E731
    assert (count(0, 0.5), count(0.5, 1.5), count(1.5, 2.0)) == (5, 0, 5)


@pytest.mark.parametrize("target, fields", [("imu", ("xacc", "zgyro")), ("mag", ("xmag",)),
                                            ("baro", ("pressure_alt",))])
def test_sensor_freeze_repeats_values(target, fields):
    sim, hover = hovering([{"kind": "sensor_freeze", "target": target, "at_s": 0.2, "duration_s": 0.4}])
    out = run(sim, hover, 1.0)
    frozen = [tuple(getattr(s, f) for f in fields) for s, _ in between(out, 0.2, 0.6)]
    after = [tuple(getattr(s, f) for f in fields) for s, _ in between(out, 0.6, 1.0)]
    assert len(set(frozen)) == 1 and len(set(after)) > 1
    flags = [s.fields_updated for s, _ in between(out, 0.2, 0.6)]
    assert flags == [s.fields_updated for s, _ in between(run(hovering()[0], hover, 1.0), 0.2, 0.6)]


def test_gps_freeze_repeats_everything_but_time():
    sim, hover = hovering([{"kind": "sensor_freeze", "target": "gps", "at_s": 0.3}])
    sim.body.reset(position=(0.0, 0.0, -20.0), velocity=(2.0, 0.0, 0.0),
                   rotor_speed=math.sqrt(1 / sim.vehicle.thrust_to_weight))
    fixes = [g for _, g in between(run(sim, hover, 1.0), 0.3, 1.0) if g is not None]
    assert len(fixes) == 7 and len({(g.lat, g.lon, g.vn) for g in fixes}) == 1
    assert [g.time_usec for g in fixes] == [k * 100_000 for k in range(3, 10)]


def test_gps_fix_loss_and_noise():
    sim, hover = hovering([{"kind": "gps_degrade", "fix_loss": True, "at_s": 0.5, "duration_s": 0.5},
                           {"kind": "gps_degrade", "noise_m": 5.0, "at_s": 1.0, "duration_s": 20.0}],
                          sensors={"noise": False})
    out = run(sim, hover, 21.0)
    good = [g for _, g in between(out, 0, 0.5) if g]
    lost = [g for _, g in between(out, 0.5, 1.0) if g]
    noisy = [g for _, g in between(out, 1.0, 21.0) if g]
    assert all(g.fix_type == 3 and g.satellites_visible == 12 for g in good)
    assert len(lost) == 5 and all((g.fix_type, g.satellites_visible, g.lat, g.eph) == (1, 0, 0, 65535) for g in lost)
    north = [(g.lat - good[0].lat) * 1e-7 * math.pi / 180 * EARTH_RADIUS for g in noisy]
    assert statistics.pstdev(north) == pytest.approx(5.0, rel=0.2)
    assert noisy[0].fix_type == 3 and noisy[0].eph == 500


def test_motor_failure_changes_thrust_and_torque():
    sim, hover = hovering([{"kind": "motor_failure", "motor": 1, "thrust_factor": 0.0, "at_s": 0.1},
                           {"kind": "motor_failure", "motor": 3, "thrust_factor": 0.5, "at_s": 0.1}])
    run(sim, hover, 0.1)
    thrusts = sim.body.rotor_thrusts()
    assert thrusts[0] == 0.0 and thrusts[2] == pytest.approx(thrusts[1] / 2)
    total, roll, pitch, yaw = sim.body._wrench(sim.body.w)
    assert total == pytest.approx(2.5 * thrusts[1])
    assert roll > 0 and pitch < 0 and yaw < 0      # front-right CCW lost: rolls right, pitches down, yaws left
    run(sim, hover, 0.5)
    roll_rate, pitch_rate, _ = sim.body.omega
    assert roll_rate > 0.5 or pitch_rate < -0.5


def test_wind_step_and_back():
    sim, hover = hovering([{"kind": "wind", "speed": 8.0, "dir_deg": 90.0, "at_s": 0.1, "duration_s": 0.2}],
                          env={"wind_speed": 2.0})
    winds = []
    for _ in range(100):
        sim.step([hover] * 4)
        winds.append(sim.wind)
    assert winds[23] == pytest.approx((-2.0, 0.0, 0.0))            # t = 0.096 s: from the north, 2 m/s
    assert winds[24] == pytest.approx((0.0, -8.0, 0.0), abs=1e-12)  # t = 0.1: from the east, 8 m/s
    assert winds[74] == pytest.approx((-2.0, 0.0, 0.0))            # t = 0.3: back


def test_battery_drain_and_gcs_link_in_the_simulation():
    sim, hover = hovering([{"kind": "battery_drain", "soc_drop": 0.6, "at_s": 0.2},
                           {"kind": "gcs_link", "at_s": 0.0, "duration_s": 5.0}])
    run(sim, hover, 0.196)
    assert sim.battery.soc > 0.99
    run(sim, hover, 0.008)
    assert sim.battery.soc == pytest.approx(0.4, abs=0.01)
    run(sim, hover, 1.0)
    assert sim.battery.soc > 0.38                                   # drained once, not every event
    assert sim.faults.active_gcs_link_drop(1.0)                     # kept for the launcher; the sim ignores it
    assert "gcs_link" in sim.fault_events[0][1]


def test_inject_fault_applies_now():
    sim, hover = hovering()
    run(sim, hover, 0.1)
    fault = sim.inject_fault({"kind": "sensor_stop", "target": "imu", "duration_s": 0.1})
    assert fault.at_s == 0.1 and sim.sensor_sample().fields_updated & S.FLAGS_IMU == 0
    out = run(sim, hover, 0.2)
    assert out[-1][0].fields_updated & S.FLAGS_IMU == S.FLAGS_IMU
    later = sim.inject_fault({"kind": "sensor_stop", "target": "baro", "at_s": 0.5})
    assert later.start_us == 500_000 and sim._next_fault_us == 500_000


def test_no_fault_step_costs_the_same():
    """Prints the per-tick cost with no faults and with one scheduled far ahead (no assertion on time)."""
    def per_tick(faults):
        sim, hover = hovering(faults)
        t0 = time.perf_counter()
        run(sim, hover, 4.0)
        return (time.perf_counter() - t0) / (4 * RATE) * 1e6
    none = min(per_tick(()) for _ in range(3))
    ahead = min(per_tick([{"kind": "gcs_link", "at_s": 100}]) for _ in range(3))
    print(f"step+sensor_sample+gps_sample: {none:.1f} us/tick without faults, {ahead:.1f} with one pending")


# -- run-time commands over UDP -------------------------------------------------------------

def udp_request(port, payload, sock=None):
    sock = sock or socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(2.0)
    sock.sendto(payload if isinstance(payload, bytes) else json.dumps(payload).encode(), ("127.0.0.1", port))
    return sock


def test_udp_fault_commands():
    server = SimServer(Simulation("quad_x"), instance=inst(80))
    srv = server.listen()
    try:
        assert server.control_port == ports.sim_control(inst(80))
        client = udp_request(server.control_port, {"fault": {"kind": "sensor_stop", "target": "mag"}})
        udp_request(server.control_port, b"{not json", client)
        udp_request(server.control_port, {"fault": {"kind": "gcs_link"}}, client)
        udp_request(server.control_port, {"fault": {"kind": "motor_failure", "motor": 9}}, client)
        time.sleep(0.05)
        server.poll_control()
        replies = [json.loads(client.recvfrom(4096)[0]) for _ in range(4)]
        assert replies[0] == {"ok": True, "t_s": 0.0, "fault": {"kind": "sensor_stop", "at_s": 0.0,
                                                                 "target": "mag"}}
        assert [r["ok"] for r in replies[1:]] == [False] * 3
        assert "Expecting property name" in replies[1]["error"]
        assert "launcher" in replies[2]["error"] and "4 motors" in replies[3]["error"]
        assert server.sim.sensor_sample().fields_updated & S.FLAGS_MAG == 0
        server.poll_control()                                        # nothing waiting: returns at once
    finally:
        srv.close()
        server.control.close()
        client.close()


def test_server_applies_runtime_fault_in_lockstep():
    """A fake autopilot answers every HIL_SENSOR; a UDP imu stop clears the bits and lockstep goes on."""
    server = SimServer(Simulation("quad_x"), instance=inst(81), max_sim_s=2.0)
    srv = server.listen()
    thread = threading.Thread(target=server.serve, args=(srv,), daemon=True)
    thread.start()
    conn = socket.create_connection(("127.0.0.1", server.port), timeout=5.0)
    parser, flags, sent = hil_codec.StreamParser(), [], False
    try:
        while True:
            try:
                data = conn.recv(65536)
            except ConnectionResetError:      # the server closed at max_sim_s while we answered
                break
            if not data:
                break
            for msg in parser.parse(data):
                if msg.get_msgId() != 107:
                    continue
                flags.append((msg.time_usec, msg.fields_updated))
                if msg.time_usec >= 1_000_000 and not sent:
                    reply = udp_request(server.control_port, {"fault": {"kind": "sensor_stop", "target": "imu"}})
                    sent = True
                conn.sendall(hil_codec.HIL_ACTUATOR_CONTROLS.encode(0, 1, 1, msg.time_usec, [0.0] * 16, 0, 1))
    finally:
        conn.close()
        thread.join(5.0)
    assert json.loads(reply.recvfrom(4096)[0])["ok"]
    assert flags[0][0] == 4000 and flags[-1][0] == 2_000_000 and len(flags) == 500   # every step: one period .. end
    stop_us = next(t for t, f in flags if f & S.FLAGS_IMU == 0)
    assert 1_000_000 < stop_us <= 1_100_000                           # polled within CONTROL_POLL_S
    assert all(f & S.FLAGS_IMU == 0 for t, f in flags if t >= stop_us)


def test_cli_takes_faults_and_battery():
    args = build_parser().parse_args(["--faults-json", '[{"kind": "gcs_link", "at_s": 3}]',
                                      "--battery", '{"initial_soc": 0.5}'])
    assert args.faults_json == [{"kind": "gcs_link", "at_s": 3}] and args.battery == {"initial_soc": 0.5}
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--faults-json", '{"kind": "gcs_link"}'])


# -- scenarios ------------------------------------------------------------------------------

def test_bundled_scenarios_load_and_set_up_the_simulator():
    names = {p.stem for p in bundled()}
    assert {"low_battery", "link_loss", "link_blip", "critical_battery", "gps_loss", "geofence",
            "imu_loss"} <= names
    for path in bundled():
        sc = load_scenario(path)
        assert sc.experiment.get("kind") or (sc.mission.is_file() and sc.expect["outcome"])
        args = build_parser().parse_args(sc.sim_args())
        sim = Simulation(args.vehicle, env=args.env, sensors=args.sensors, seed=args.seed,
                         battery=args.battery, faults=args.faults_json, world=args.world)
        assert sim.faults.faults == list(sc.faults)
    low = load_scenario("low_battery")
    assert low.param_args() == ["--param", "BAT_LOW_CELL=3.6", "--param", "BAT_CRIT_CELL=3.5"]
    assert FaultSchedule(load_scenario("link_loss").faults).active_gcs_link_drop(100.0)


GOOD = """
vehicle = "quad_x"
mission = "missions/square.waypoints"
[battery]
initial_soc = 0.5
[params]
FS_GCS_TIMEOUT = 5
[[faults]]
kind = "gcs_link"
at_s = 1
[expect]
outcome = "rtl"
"""


@pytest.mark.parametrize("change, message", [
    (("<", "colour = 'red'\n"), "s.toml: colour: unknown field"),
    (('vehicle = "quad_x"', 'vehicle = "hexa"'), "vehicle: .*no such vehicle file"),
    (("square.waypoints", "nowhere.waypoints"), "mission: 'missions/nowhere.waypoints' not found"),
    (("initial_soc = 0.5", "initial_soc = 2"), r"\[battery\] initial_soc: 2 must be <= 1.0"),
    (("FS_GCS_TIMEOUT = 5", "fs_gcs = 5"), r"\[params\] fs_gcs: not a parameter id"),
    (("FS_GCS_TIMEOUT = 5", "FS_GCS_TIMEOUT = 'five'"), r"\[params\] FS_GCS_TIMEOUT: expected a number"),
    (('kind = "gcs_link"', 'kind = "sensor_stop"'), r"\[\[faults\]\] 1 target: missing"),
    (('outcome = "rtl"', 'outcome = "crash"'), r"\[expect\] outcome: 'crash' is not one of"),
    ((">", "[env]\nwind_speed = -3\n"), r"\[env\] environment: wind_speed must be >= 0"),
    ((">", "[sensors]\ngps_rate = 5\n"), r"\[sensors\] sensors: unknown keys"),
    (("at_s = 1", "at_s = 1\nat_s = 2"), "not valid TOML"),
])
def test_scenario_errors_name_file_and_key(tmp_path, change, message):
    old, new = change
    text = {"<": new + GOOD, ">": GOOD + new}.get(old) or GOOD.replace(old, new)   # prepend, append, replace
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_scenario(path)


def test_scenario_mission_relative_to_the_file(tmp_path):
    (tmp_path / "m.waypoints").write_text((bundled()[0].parent / "far_loop.waypoints").read_text())
    path = tmp_path / "s.toml"
    path.write_text(GOOD.replace("missions/square.waypoints", "m.waypoints"))
    sc = load_scenario(path)
    assert sc.mission == tmp_path / "m.waypoints" and sc.name == "s" and sc.battery == {"initial_soc": 0.5}
    with pytest.raises(ValueError, match="no such scenario file"):
        load_scenario("no_such_scenario")
