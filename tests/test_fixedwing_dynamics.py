"""The fixed-wing aircraft of seed 001 (sim_bridge/dynamics/fixedwing.py, vehicles/a37.toml) and its air.

Trim here is the full nonlinear model's own equilibrium (``level_trim``:
scipy's root finder on the body's derivatives), not the FCC's small-angle
trim solver of seed 001 Sec. IV: it checks that the model holds level
flight where it should.
"""
from __future__ import annotations

import math

import pytest
from sim_bridge.dynamics.fixedwing import FixedWing, level_trim, load_fixedwing, parse_fixedwing
from sim_bridge.vehicle import VEHICLES_DIR, load_vehicle
from vocab.atmosphere import air, gravity

A37 = VEHICLES_DIR / "a37.toml"
DT = 0.004
CALM = (0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def a37():
    return load_fixedwing(A37)


def commands(vdef, de: float = 0.0, thrust: float = 0.0, roll=0.0, pitch=0.0, yaw=0.0):
    """HIL_ACTUATOR_CONTROLS holding the elevator at ``de`` (rad) and the thrust at ``thrust`` (N),
    plus normalised roll/pitch/yaw commands on top."""
    u = [0.0] * 16
    u[vdef.thrust_channel] = thrust / vdef.max_thrust
    u[vdef.elevator.channel] = vdef.elevator.command(de) + pitch
    u[vdef.aileron.channel] = roll
    u[vdef.rudder.channel] = yaw
    return u


def flying_at_trim(vdef, speed=100.0, alt=1000.0):
    body = FixedWing(vdef, alt0=0.0)
    body.start_level(speed, alt)
    alpha, de, thrust = level_trim(vdef, speed, alt)
    return body, commands(vdef, de, thrust), (alpha, de, thrust)


def fly(body, u, seconds, wind=CALM):
    for _ in range(round(seconds / DT)):
        body.step(DT, u, wind)


def test_the_seed_atmosphere_matches_the_standard_one():
    sea = air(0.0)
    assert sea.temperature_k == 288.15 and sea.pressure_pa == 101325.0
    assert sea.density == pytest.approx(1.2250, abs=1e-4)
    assert sea.speed_of_sound == pytest.approx(340.29, abs=0.01)
    high = air(5000.0)
    assert high.temperature_k == pytest.approx(255.65)
    assert high.density == pytest.approx(0.7364, rel=1e-3)       # ISA table; g(h) in the exponent: 0.02 %
    assert high.speed_of_sound == pytest.approx(320.53, abs=0.01)
    assert gravity(0.0) == 9.80665
    assert gravity(10000.0) == pytest.approx(9.80665 * (6356 / 6366) ** 2)
    with pytest.raises(ValueError, match="troposphere"):
        air(12000.0)


def test_table_one_is_read_as_printed(a37):
    assert a37.mass == 2835.0 and a37.inertia == (10833.0, 1515.0, 15185.0, 317.0)
    assert (a37.span, a37.chord, a37.area) == (10.302, 1.667, 16.908)
    assert a37.aero["C_mq"] == -14.9 and a37.aero["C_Lalpha"] == 5.15 and a37.aero["C_Yda"] == 0.0


def test_level_flight_at_trim_holds_for_a_minute(a37):
    """100 m/s at 1 km: the trim angle of attack is small (Fig. 7: about 0.5 deg near 100 m/s; the
    seed's small-angle trim lands there too), and flying it open loop keeps height and speed."""
    body, u, (alpha, de, thrust) = flying_at_trim(a37)
    assert 0.0 < math.degrees(alpha) < 2.0 and 0.0 < thrust < a37.max_thrust
    fly(body, u, 60.0)
    assert body.p[2] == pytest.approx(-1000.0, abs=1.0)
    assert math.hypot(*body.v) == pytest.approx(100.0, abs=0.2)
    assert max(abs(w) for w in body.omega) < 1e-3


def test_a_pitch_disturbance_dies_out(a37):
    """C_malpha < 0 and C_mq < 0: the short-period mode is stable -- a pitch-rate kick is gone in seconds."""
    body, u, (alpha, _, _) = flying_at_trim(a37)
    body.omega = (0.0, 0.2, 0.0)
    fly(body, u, 3.0)
    assert abs(body.omega[1]) < 0.02
    _, a, _ = body.air_data(CALM)
    assert a == pytest.approx(alpha, abs=math.radians(1.0))


@pytest.mark.parametrize("axis, index", [("roll", 0), ("pitch", 1), ("yaw", 2)])
def test_a_positive_command_gives_a_positive_rate(a37, axis, index):
    """PX4's convention on the HIL channels: +1 is a positive torque about the axis."""
    body, u, _ = flying_at_trim(a37)
    fly(body, commands(a37, body.surfaces[1], body.thrust, **{axis: 0.2}), 0.5)
    assert body.omega[index] > 0.01


def test_surfaces_move_at_their_rate_limit_and_stop_at_their_position_limit(a37):
    body = FixedWing(a37)          # on the ground: the actuators still move
    u = commands(a37, roll=1.0)
    fly(body, u, 0.1)
    assert body.surfaces[0] == pytest.approx(-math.radians(60.0) * 0.1, rel=1e-9)
    fly(body, u, 1.0)
    assert body.surfaces[0] == pytest.approx(-math.radians(20.0))
    u[a37.aileron.channel] = float("nan")       # a broken command is no command
    fly(body, u, 1.0)
    assert body.surfaces[0] == 0.0


def test_thrust_follows_the_throttle_through_its_lag(a37):
    body = FixedWing(a37)
    u = commands(a37, thrust=a37.max_thrust)
    fly(body, u, a37.thrust_tau)
    assert body.thrust == pytest.approx(a37.max_thrust * (1 - math.exp(-1)), rel=1e-6)
    u[a37.thrust_channel] = 7.0                 # clamped to full throttle
    fly(body, u, 20 * a37.thrust_tau)
    assert body.thrust == pytest.approx(a37.max_thrust)


def test_a_glide_without_thrust_ends_in_a_recorded_touchdown(a37):
    body, u, (_, de, _) = flying_at_trim(a37, alt=150.0)
    u = commands(a37, de, 0.0, pitch=-0.05)
    fly(body, u, 120.0)
    assert body.on_ground and len(body.touchdowns) == 1
    assert body.touchdowns[0].v_down > 0.0 and body.p[2] == 0.0


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["surfaces"]["rudder"].update(sign=2), "rudder] sign"),
    (lambda d: d["surfaces"]["rudder"].update(channel=3), "share a channel"),
    (lambda d: d["mass"].pop("iyy_kg_m2"), "iyy_kg_m2: missing"),
    (lambda d: d["mass"].update(ixz_kg_m2=20000.0), "positive definite"),
    (lambda d: d["aero"].update(C_mqq=1.0), "C_mqq"),
])
def test_a_bad_vehicle_file_is_refused_by_name(edit, message):
    import tomllib
    data = tomllib.loads(A37.read_text())
    edit(data)
    with pytest.raises(ValueError, match=message):
        parse_fixedwing(data, A37)


def test_the_simulation_flies_the_a37_from_an_in_air_start_and_its_pitot_reads_the_airspeed():
    """Through the simulator's own path (load_vehicle, Simulation, HIL_SENSOR): level at trim for 30 s,
    and the diff-pressure field (its fields_updated bit set at the baro's rate) is 0.5 rho V^2."""
    from sim_bridge.sensors import FLAGS_DIFF
    from sim_bridge.simulation import Simulation
    from sim_bridge.vehicle import load_vehicle
    assert load_vehicle("a37").name == "a37"
    sim = Simulation("a37", start={"speed": 100.0, "altitude": 1000.0, "heading_deg": 90.0}, seed=3)
    elevator, throttle = sim.start_commands
    u = [0.0] * 16
    u[sim.vehicle.elevator.channel], u[sim.vehicle.thrust_channel] = elevator, throttle
    pitot = []
    for _ in range(round(30.0 / DT)):
        sim.step(u)
        s = sim.sensor_sample()
        if s.fields_updated & FLAGS_DIFF:
            pitot.append(s.diff_pressure * 100.0)
    assert sim.body.p[2] == pytest.approx(-1000.0, abs=1.0) and sim.body.v[1] == pytest.approx(100.0, abs=0.2)
    assert len(pitot) == pytest.approx(30 * 50, abs=2)
    q = 0.5 * air(sim.sensors.home[2] + 1000.0).density * 100.0 ** 2
    assert sum(pitot) / len(pitot) == pytest.approx(q, rel=1e-3)
    with pytest.raises(ValueError, match="in-air start is for fixed-wing"):
        Simulation("quad_x", start={"speed": 10.0, "altitude": 10.0})


def test_the_a37_flies_in_lockstep_through_the_px4_simulator_api(tmp_path):
    """The server's PX4-API path, as an autopilot sees it: HIL_ACTUATOR_CONTROLS in (PX4's fixed-wing
    channels), HIL_SENSOR out with the pitot's diff_pressure (hPa, its bit set), truth log written."""
    import numpy as np
    from pymavlink.dialects.v20 import common as mavlink

    from conftest import inst
    from sim_bridge.sensors import FLAGS_DIFF
    from sim_bridge.server import SimServer
    from sim_bridge.simulation import Simulation
    from vocab import hil_codec
    sim = Simulation("a37", start={"speed": 120.0, "altitude": 500.0}, seed=1)
    server = SimServer(sim, instance=inst(45), truth_log=str(tmp_path / "truth.npz"))
    elevator, throttle = sim.start_commands
    controls = [0.0] * 16
    controls[sim.vehicle.elevator.channel], controls[sim.vehicle.thrust_channel] = elevator, throttle
    frame = hil_codec.HIL_ACTUATOR_CONTROLS.encode(1, 1, 1, 0, controls, 129, 1)
    parser = hil_codec.StreamParser()
    out, diff = server.begin(), []
    for _ in range(round(10.0 / DT)):
        for m in parser.parse(out):
            if m.get_msgId() == mavlink.MAVLINK_MSG_ID_HIL_SENSOR and m.fields_updated & FLAGS_DIFF:
                diff.append(m.diff_pressure)
        out = server.advance(server.actuators(frame))
    server.finish()
    truth = np.load(tmp_path / "truth.npz")
    assert truth["pos"][-1][2] == pytest.approx(-500.0, abs=1.0)
    assert np.mean(diff) * 100.0 == pytest.approx(0.5 * air(488.0 + 500.0).density * 120.0 ** 2, rel=2e-3)
    assert np.linalg.norm(truth["vel"][-1]) == pytest.approx(120.0, abs=0.3)


# -- the wheels (sim_bridge/dynamics/gear.py) --

def _on_runway(seconds: float, controls, body=None, until=None):
    body = body or FixedWing(load_vehicle("a37"))
    for _ in range(round(seconds / 0.004)):
        body.step(0.004, controls, (0.0, 0.0, 0.0))
        if until is not None and until(body):
            break
    return body


def test_the_a37_stands_on_its_wheels_at_rest():
    body = _on_runway(5.0, [0.0] * 16)
    assert body.on_ground and not body.crashed
    assert 1.08 < -body.p[2] < 1.2                       # the CG over the compressed struts
    assert math.hypot(*body.v[:2]) < 0.01 and abs(body.v[2]) < 1e-3
    assert abs(math.degrees(body.euler()[1]) - 1.2) < 0.5   # the nose strut carries less: 1.2 deg nose up


def test_full_thrust_rolls_the_a37_to_lift_off_when_the_elevator_rotates_it():
    controls = [0.0] * 16
    controls[3] = 1.0
    body = _on_runway(30.0, controls, until=lambda b: math.hypot(*b.v[:2]) > 50.0)
    assert body.on_ground and 100.0 < body.p[0] < 250.0   # 50 m/s after a light jet's run
    controls[1] = 0.6                                    # pull: positive pitch torque
    body = _on_runway(10.0, controls, body, until=lambda b: not b.on_ground)
    assert not body.on_ground and not body.crashed
    assert abs(body.p[1]) < 0.1                          # straight: nothing pushed it sideways


def test_the_brakes_stop_a_landing_roll_and_the_nose_wheel_steers():
    vdef = load_vehicle("a37")
    free, braked = FixedWing(vdef), FixedWing(vdef)
    for body in (free, braked):
        body.reset(position=body.rest_position(), velocity=(30.0, 0.0, 0.0))
    controls = [0.0] * 16
    _on_runway(20.0, controls, free)
    controls[vdef.gear.brake_channel] = 1.0
    controls[vdef.rudder.channel] = 0.5                  # nose wheel 7.5 deg right
    _on_runway(20.0, controls, braked)
    assert math.hypot(*braked.v[:2]) < 0.5 < math.hypot(*free.v[:2])
    assert braked.p[1] > 5.0 and math.degrees(braked.euler()[2]) > 10.0   # turned right on the ground
    assert 30.0 < braked.p[0] < 120.0                    # mu_brake 0.5 on the mains from 30 m/s


def test_the_fighters_nozzles_move_at_their_rate_and_plus_one_pitches_the_nose_up():
    """Seed 000's thrust vectoring: +1 on both pitch channels is a positive pitching torque (PX4's sense),
    the angle moving at 60 deg/s to its 20 deg; the yaw channels yaw, the engines' thrust unchanged."""
    from sim_bridge.vehicle import load_vehicle
    v = load_vehicle("fx_tipn")
    body = FixedWing(v, alt0=0.0)
    body.start_level(150.0, 3000.0)
    trim = body.nozzle[0]                                                    # trimmed on the nozzles
    assert body.nozzle == (trim, trim, 0.0, 0.0) and 0.0 < trim < math.radians(1.0) and body.surfaces[1] == 0.0
    q0 = body.omega[1]
    u = [0.0] * 16
    u[3] = u[8] = body.thrust / v.max_thrust
    u[4] = u[5] = 1.0
    body.step(0.1, u, (0.0, 0.0, 0.0))
    assert body.nozzle[:2] == pytest.approx((trim - math.radians(6.0),) * 2)  # 60 deg/s for 0.1 s, sign -1
    body.step(0.1, u, (0.0, 0.0, 0.0))
    assert body.omega[1] > q0 + 0.01                                         # nose up
    u[4] = u[5] = 0.0
    u[6] = u[7] = 1.0
    r0 = body.omega[2]
    for _ in range(3):
        body.step(0.1, u, (0.0, 0.0, 0.0))
    assert body.omega[2] > r0                                                # yaw right


def test_the_fighters_engines_have_a_throttle_each_and_an_engine_out_yaws_it():
    """Seed 000's thrust per engine ([thrust] channels): each engine spools to its half of max_n on its own
    channel; more thrust on the left engine yaws the nose right; a motor_failure fault names one engine."""
    from sim_bridge.vehicle import load_vehicle
    v = load_vehicle("fx_tipn")
    assert v.throttles == (3, 8) and v.n_motors == 2
    body = FixedWing(v, alt0=0.0)
    body.start_level(150.0, 3000.0)
    u = [0.0] * 16
    u[3], u[8] = 0.5, 0.1
    for _ in range(600):
        body.step(0.02, u, (0.0, 0.0, 0.0))
    assert body.engines == pytest.approx((0.5 * 120000.0, 0.1 * 120000.0), rel=1e-3)
    assert body.thrust == pytest.approx(72000.0, rel=1e-3)
    body = FixedWing(v, alt0=0.0)
    body.start_level(150.0, 3000.0)
    u[3] = u[8] = body.thrust / v.max_thrust
    body.set_thrust_factors((1.0, 0.0))                                      # the right engine out
    for _ in range(25):
        body.step(0.02, u, (0.0, 0.0, 0.0))
    assert body.engines[1] < 0.7 * body.engines[0] and body.omega[2] > 0.002     # yawing right
