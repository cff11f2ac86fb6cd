"""Battery model (sim_bridge.battery), its BATTERY_STATUS encoding and its place in the HIL stream."""
import math
import os

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from conftest import inst  # noqa: E402
from sim_bridge.battery import OCV_TABLE, Battery, BatterySample, cell_ocv, isa_density, pack_current  # noqa: E402
from vocab.frames import G  # noqa: E402
from sim_bridge.server import SimServer, battery_status_msg  # noqa: E402
from sim_bridge.simulation import Simulation  # noqa: E402
from sim_bridge.truth_log import TruthLog  # noqa: E402
from sim_bridge.vehicle import VEHICLES_DIR, BatteryDef, load_vehicle, override_battery  # noqa: E402
from vocab import hil_codec  # noqa: E402


def hover_thrusts(vdef):
    return [vdef.mass * G / vdef.n_motors] * vdef.n_motors


def pack(name="quad_x", **overrides):
    vdef = load_vehicle(name)
    return Battery(override_battery(vdef.battery, overrides), vdef, isa_density(488.0)), vdef


def test_ocv_table_endpoints_and_shape():
    assert cell_ocv(1.0) == 4.20 and cell_ocv(0.0) == 3.27 and cell_ocv(0.5) == pytest.approx(3.84)
    assert cell_ocv(1.5) == 4.20 and cell_ocv(-0.1) == 3.27                    # clipped
    assert cell_ocv(0.025) == pytest.approx((3.27 + 3.61) / 2)                # linear between entries
    assert list(OCV_TABLE) == sorted(OCV_TABLE)
    assert isa_density(0.0) == pytest.approx(1.225, abs=1e-3)


def test_pack_current_solves_constant_power_load():
    i = pack_current(12.0, 0.03, 180.0)
    assert (12.0 - 0.03 * i) * i == pytest.approx(180.0)                       # V I = P
    assert pack_current(12.0, 0.0, 180.0) == pytest.approx(15.0)
    assert pack_current(12.0, 0.03, 5000.0) == pytest.approx(12.0 / 0.06)      # beyond E^2/4R: collapse


@pytest.mark.parametrize("name, amps, volts", [("quad_x", (15, 20), (11.0, 12.6)), ("x8", (30, 45), (22.0, 25.2))])
def test_hover_current_and_voltage_are_plausible(name, amps, volts):
    bat, vdef = pack(name)
    bat.update(hover_thrusts(vdef), 1.0)
    print(f"{name}: hover {bat.power_w:.0f} W, {bat.current:.1f} A at {bat.voltage:.2f} V (full pack)")
    assert amps[0] < bat.current < amps[1]
    assert volts[0] < bat.voltage < volts[1]


def test_voltage_sags_under_load_and_recovers():
    bat, vdef = pack()
    resting = bat.voltage                                     # avionics only
    bat.update(hover_thrusts(vdef), 0.1)
    hover = bat.voltage
    bat.update([1.5 * t for t in hover_thrusts(vdef)], 0.1)
    assert bat.voltage < hover < resting
    assert resting - bat.voltage == pytest.approx(bat.current * bat.r_pack - 5.0 / resting * bat.r_pack, rel=0.02)
    bat.update([0.0] * 4, 0.1)
    assert bat.voltage == pytest.approx(3 * cell_ocv(bat.soc) - bat.current * bat.r_pack)


def test_soc_falls_nearly_linearly_and_endurance():
    bat, vdef = pack()
    soc, seconds = [], 0.0
    while bat.soc > 0.0:
        if seconds % 60 == 0:
            soc.append(bat.soc)
        bat.update(hover_thrusts(vdef), 0.5)
        seconds += 0.5
    drops = -np.diff(soc)
    print(f"quad_x hover endurance: empty after {seconds / 60:.1f} min, {bat.consumed_ah:.2f} Ah, "
          f"{bat.energy_j / 3600:.1f} Wh; SoC drop per minute {drops[0]:.4f} .. {drops[-1]:.4f}")
    assert 15 * 60 <= seconds <= 20 * 60
    assert max(drops) / min(drops) < 1.2            # constant power: the current grows as the voltage falls
    assert bat.consumed_ah == pytest.approx(5.1, abs=0.01)


def test_low_soc_voltage_falls_steeply_and_stops_at_empty():
    plateau = 3 * (cell_ocv(0.5) - cell_ocv(0.4))
    knee = 3 * (cell_ocv(0.1) - cell_ocv(0.0))
    assert knee > 5 * plateau
    bat, vdef = pack(initial_soc=0.01)
    for _ in range(100):
        bat.update(hover_thrusts(vdef), 1.0)
    assert bat.soc == 0.0
    assert bat.voltage == pytest.approx(3 * 3.27 - bat.current * bat.r_pack)


def test_drain_lowers_soc_without_current():
    bat, _ = pack()
    bat.drain(0.7)
    assert bat.soc == pytest.approx(0.3) and bat.consumed_ah == 0.0
    assert bat.voltage == pytest.approx(3 * cell_ocv(0.3) - bat.current * bat.r_pack)
    bat.drain(2.0)
    assert bat.soc == 0.0


def test_motor_load_scales_as_thrust_to_the_three_halves():
    bat, _ = pack(avionics_w=0.0)
    assert bat.load_w([4.0]) / bat.load_w([1.0]) == pytest.approx(8.0)


def test_simulation_battery_overrides_and_errors(tmp_path):
    sim = Simulation("quad_x", battery={"initial_soc": 0.3, "capacity_ah": 0.5})
    assert sim.battery.soc == 0.3 and sim.battery.capacity_ah == 0.5
    assert Simulation("x8").battery.cells == 6
    with pytest.raises(ValueError, match=r"battery: \[battery\] capacity_ah: -1 must be > 0"):
        Simulation("quad_x", battery={"capacity_ah": -1})
    with pytest.raises(ValueError, match=r"\[battery\] cels: unknown field"):
        Simulation("quad_x", battery={"cels": 4})
    path = tmp_path / "v.toml"
    path.write_text((VEHICLES_DIR / "quad_x.toml").read_text().replace("initial_soc = 1.0", "initial_soc = 1.5"))
    with pytest.raises(ValueError, match=r"v\.toml: \[battery\] initial_soc: 1\.5 must be <= 1\.0"):
        load_vehicle(path)
    bare = "\n".join(line for line in (VEHICLES_DIR / "quad_x.toml").read_text().splitlines()
                     if not line.startswith(("[battery]", "[propulsion]", "cells", "capacity_ah", "r_cell",
                                             "initial_soc", "avionics", "prop_", "figure_of", "drive_eff")))
    path.write_text(bare)
    assert load_vehicle(path).battery == BatteryDef()          # both tables optional, defaults documented


def test_battery_updates_in_flight_and_reports_at_10_hz():
    sim = Simulation("quad_x", sensors={"noise": False})
    hover = math.sqrt(1 / sim.vehicle.thrust_to_weight)
    sim.body.reset(position=(0.0, 0.0, -20.0), rotor_speed=hover)
    samples = []
    for _ in range(250):
        b = sim.battery_sample()
        if b is not None:
            samples.append(b)
        sim.step([hover] * 4)
    assert [b.time_usec for b in samples] == [k * 100_000 for k in range(10)]
    assert 15 < samples[-1].current_a < 20 and samples[-1].soc < 1.0
    assert samples[-1].time_remaining_s == pytest.approx(3600 * 5.1 * samples[-1].soc / samples[-1].current_a)


def decode(data: bytes):
    return hil_codec.StreamParser().parse(data)


def test_battery_status_encoding():
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=51)
    sample = BatterySample(0, 11.1, 16.234, 0.456, 1.2346, 50_000.0, 3, 600.4)
    msg, = decode(battery_status_msg(mav, sample).pack(mav))
    assert msg.get_msgId() == 147
    assert msg.voltages == [3700] * 3 + [65535] * 7 and list(msg.voltages_ext) == [0] * 4
    assert (msg.current_battery, msg.current_consumed, msg.energy_consumed) == (1623, 1235, 500)
    assert (msg.battery_remaining, msg.time_remaining, msg.temperature) == (46, 600, 32767)
    assert (msg.battery_function, msg.type) == (mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO)
    big, = decode(battery_status_msg(mav, BatterySample(0, 48.0, 1.0, 1.0, 0.0, 0.0, 12, math.inf)).pack(mav))
    assert big.voltages == [4000] * 10 and list(big.voltages_ext) == [4000, 4000, 0, 0] and big.time_remaining == 0


def test_battery_status_goes_before_hil_sensor():
    server = SimServer(Simulation("quad_x", seed=1), instance=inst(89))
    first = [m.get_msgId() for m in decode(server._outgoing())]
    assert first == [mavlink.MAVLINK_MSG_ID_HIL_GPS, 147, mavlink.MAVLINK_MSG_ID_HIL_SENSOR]
    server.sim.step([0.0] * 4)
    assert [m.get_msgId() for m in decode(server._outgoing())] == [mavlink.MAVLINK_MSG_ID_HIL_SENSOR]


def test_truth_log_records_battery(tmp_path):
    sim = Simulation("quad_x", battery={"initial_soc": 0.8})
    log = TruthLog(str(tmp_path / "truth.npz"), sim, rate_hz=50.0)
    for _ in range(50):
        sim.step([0.8] * 4)
        log.record()
    log.write()
    data = np.load(tmp_path / "truth.npz")
    assert len(data["battery_v"]) == len(data["t"]) == 10 and data["pos"].shape == (10, 3)
    assert data["battery_soc"][-1] < 0.8 and data["battery_a"][-1] > 15
    assert len(data["fault_t"]) == 0
