"""The flying wing's parts, each alone: the simulator's elevons, belly and hand launch; the FCC's elevon
mixer, airframe file and launch detector."""
from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from fcc.airframes import AirframeError, load_airframe
from sim_bridge.dynamics.fixedwing import FixedWing, parse_fixedwing
from sim_bridge.simulation import Simulation
from sim_bridge.vehicle import load_vehicle, vehicle_path

DT = 0.004
MAX = math.radians(20.0)


def _wing_data():
    return tomllib.loads(vehicle_path("flying_wing").read_text())


def test_the_elevons_act_as_elevator_in_step_and_as_aileron_against_each_other():
    vdef = load_vehicle("flying_wing")
    body = FixedWing(vdef)
    body.reset(position=(0.0, 0.0, -100.0), velocity=(10.0, 0.0, 0.0))
    u = [0.0] * 16
    u[0] = u[1] = 0.5                           # both trailing edges up half way: nose-up elevator
    body.step(0.2, u, (0.0, 0.0, 0.0))
    assert body.servos == pytest.approx((-0.5 * MAX, -0.5 * MAX))
    assert body.surfaces == pytest.approx((0.0, -0.5 * MAX, 0.0))
    u[0], u[1] = -0.5, 0.5                      # left down, right up: roll right
    body.step(0.2, u, (0.0, 0.0, 0.0))
    assert body.surfaces == pytest.approx((0.5 * MAX, 0.0, 0.0))


def test_a_wing_has_wheels_or_a_belly_not_both_and_a_belly_needs_three_points():
    data = _wing_data()
    data["gear"] = {"wheels": [[1, 0, 1], [0, 1, 1], [0, -1, 1]]}
    with pytest.raises(ValueError, match="not both"):
        parse_fixedwing(data, "wing.toml")
    data = _wing_data()
    data["belly"]["points"] = [[0.0, 0.0, 0.05]]
    with pytest.raises(ValueError, match="at least three"):
        parse_fixedwing(data, "wing.toml")


def _thrown(armed_after_s: float = 0.0, seconds: float = 12.0):
    """The wing thrown from the hand, motor off and elevons neutral: (sim, samples of (t, p, v, f_body))."""
    sim = Simulation("flying_wing")
    samples = []
    u = [0.0] * 16
    for k in range(round(seconds / DT)):
        sim.armed = k * DT >= armed_after_s
        sim.step(u)
        b = sim.body
        samples.append((sim.time_usec * 1e-6, b.p, b.v, b.specific_force_body(), b.on_ground))
    return sim, samples


def test_the_hand_holds_the_wing_until_the_autopilot_has_been_armed_two_seconds_then_throws_it():
    sim, s = _thrown(armed_after_s=1.0)
    t = np.array([x[0] for x in s])
    p, v, f = (np.array([x[i] for x in s]) for i in (1, 2, 3))
    speed = np.linalg.norm(v, axis=1)
    held = t < 2.99
    assert speed[held].max() == 0.0 and p[held, 2] == pytest.approx(-1.8)
    assert np.linalg.norm(f[held], axis=1) == pytest.approx(9.8, abs=0.05)   # the hand's 1 g, no more
    throw = (t > 3.01) & (t < 3.24)
    assert f[throw, 0].min() > 38.0                                          # 40 m/s^2 along the nose
    released = int(np.argmax(t >= 3.25))
    assert speed[released] == pytest.approx(10.0, abs=0.1)
    assert math.degrees(math.atan2(-v[released, 2], v[released, 0])) == pytest.approx(10.0, abs=0.5)
    assert sim.launch.phase == "free"


def test_an_unpowered_throw_glides_down_and_slides_to_a_stop_on_its_belly():
    sim, s = _thrown(seconds=15.0)
    body = sim.body
    assert len(body.touchdowns) >= 1 and not body.crashed
    td = body.touchdowns[0].time_s
    t = np.array([x[0] for x in s])
    v = np.array([x[2] for x in s])
    i = int(np.searchsorted(t, td))
    sliding = (t > td + 0.3) & (np.hypot(v[:, 0], v[:, 1]) > 1.0)
    decel = -np.diff(np.hypot(v[sliding, 0], v[sliding, 1])) / DT
    assert np.median(decel) == pytest.approx(0.4 * 9.81, rel=0.15)          # sliding friction mu 0.4 on grass
    assert np.linalg.norm(body.v) < 0.05 and body.on_ground
    assert -body.p[2] > 0.0 and s[i][1][0] > 10.0                            # CG above the grass, 10+ m out


# -- FCC --

def _mixer():
    from fcc.fixedwing.mixer import FixedWingMixer
    from fcc.topics import ActuatorControls, ActuatorOutputs, Bus, VehicleStatus
    bus = Bus()
    mixer = FixedWingMixer(bus, load_airframe("flying_wing").aircraft)

    def run(roll, pitch, thrust=0.5, armed=True):
        bus.publish(VehicleStatus(t_us=0, armed=armed))
        bus.publish(ActuatorControls(t_us=0, roll=roll, pitch=pitch, yaw=0.3, thrust=thrust, brake=0.0))
        mixer.update(0)
        return bus.get(ActuatorOutputs).motors
    return run


def test_the_fcc_mixes_pitch_and_roll_onto_pxs_flying_wing_outputs():
    run = _mixer()
    assert run(0.0, 0.4) == pytest.approx([0.4, 0.4, 0.0, 0.5])          # both up: nose up
    assert run(0.3, 0.0) == pytest.approx([-0.3, 0.3, 0.0, 0.5])         # right up, left down: roll right
    assert run(0.5, 0.8) == pytest.approx([0.3, 1.0, 0.0, 0.5])          # the right elevon saturates
    assert run(0.5, 0.8, armed=False) == [0.0, 0.0, 0.0, 0.0]            # disarmed: centred, motor off


def test_the_flying_wing_airframe_has_virtual_surfaces_and_the_pid_controller():
    a = load_airframe("flying_wing").aircraft
    assert a.controller == "pid" and a.brake_channel is None and a.n_outputs == 4
    assert [s.channel for s in a.elevons] == [0, 1]
    assert all(s.channel is None for s in a.surfaces)
    assert a.surfaces[1].sign == -1.0           # C_mde < 0: trailing edge up pitches the nose up


def test_an_airframe_with_an_unknown_controller_is_refused(tmp_path, monkeypatch):
    import fcc.airframes as airframes
    bad = tmp_path / "bad_wing.toml"
    bad.write_text(open(airframes._path("flying_wing")).read().replace('controller = "pid"', 'controller = "lqr"'))
    monkeypatch.setattr(airframes, "FOLDER", str(tmp_path))
    with pytest.raises(AirframeError, match="aircraft.controller"):
        load_airframe("bad_wing")


def test_the_launch_detector_wants_the_acceleration_for_its_whole_time():
    from fcc.fixedwing.launch import PARAMS, LaunchDetector
    from fcc.topics import SensorImu
    p = {q.name: q.default for q in PARAMS}
    d = LaunchDetector(p)
    for k, ax in enumerate([2.0, 35.0, 35.0, 35.0, 5.0, 35.0, 35.0, 35.0, 35.0]):   # 20 ms apart, 50 ms needed
        d.update(k * 20_000, SensorImu(t_us=k * 20_000, ax=ax))
        if k < 8:
            assert d.launched_us is None, k
    assert d.launched_us == 8 * 20_000
    d.reset()
    assert d.launched_us is None


def _pid_step(tas: float, chi_d: float = 2.0):
    """One step of the PID module flying level at ``tas`` m/s, course 0, asked for course ``chi_d``."""
    from fcc.fixedwing.phases import FLY
    from fcc.fixedwing.pid_control import PidControlModule
    from fcc.app import param_groups
    from fcc.params import ParamStore
    from vocab.params import collect
    from fcc.topics import (AirData, AttitudeSetpoint, Bus, FlightPathSetpoint, VehicleAttitude,
                            VehicleLocalPosition, VehicleStatus)
    bus = Bus()
    airframe = load_airframe("flying_wing")
    module = PidControlModule(bus, ParamStore(collect(param_groups("fixedwing")), airframe.params),
                              airframe.aircraft)
    bus.publish(FlightPathSetpoint(t_us=0, speed=10.0, gamma=0.0, chi=chi_d, phase=FLY, line_n=math.nan,
                                   line_e=math.nan, line_chi=math.nan, down=-30.0))
    bus.publish(VehicleAttitude(t_us=0, qw=1.0))
    bus.publish(VehicleLocalPosition(t_us=0, vx=tas, z=-20.0))
    bus.publish(AirData(t_us=0, tas=tas, valid=True, flying=True))
    bus.publish(VehicleStatus(t_us=0, armed=True, home_valid=True))
    module.update(4000)
    return bus.get(AttitudeSetpoint)


def test_below_the_stall_speed_the_pid_loops_level_the_nose_and_limit_the_bank():
    fast, slow = _pid_step(10.0), _pid_step(5.0)                # FW_AIRSPD_STALL 7 m/s
    assert fast.pitch > 0.0 and math.degrees(fast.roll) == pytest.approx(35.0)   # climb 10 m, turn hard
    assert slow.pitch <= 0.0
    assert math.degrees(slow.roll) == pytest.approx(35.0 * (5.0 / 7.0) ** 2, rel=1e-6)
