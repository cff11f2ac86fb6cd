"""Rigid-body, motor, drag and ground-contact behaviour of sim_bridge.dynamics.multirotor.

Sign conventions checked here (FRD body, NED world): a positive roll rate p
rolls the right side down, positive pitch rate q raises the nose, positive yaw
rate r turns the nose right (north -> east). A rotor at r = (x, y, 0) with
thrust T along body -z gives torque r x (0, 0, -T) = (-y T, x T, 0): rotors on
the left (y < 0) roll the vehicle right, rotors in front (x > 0) pitch it up.
"""
import dataclasses
import math

import pytest

from vocab.frames import G, quat_from_euler
from sim_bridge.dynamics.multirotor import Multirotor
from sim_bridge.vehicle import VEHICLES_DIR, load_vehicle, parse_vehicle

DT = 1 / 250


def hover_cmd(vdef):
    return math.sqrt(1.0 / vdef.thrust_to_weight)


def airborne(name="quad_x", altitude=50.0, yaw=0.0, vdef=None):
    vdef = vdef or load_vehicle(name)
    body = Multirotor(vdef)
    u = hover_cmd(vdef)
    body.reset(position=(0.0, 0.0, -altitude), q=quat_from_euler(0, 0, yaw), rotor_speed=u)
    return body, [u] * vdef.n_motors


def run(body, cmds, seconds, wind=(0.0, 0.0, 0.0)):
    for _ in range(round(seconds / DT)):
        body.step(DT, cmds, wind)


@pytest.mark.parametrize("name", ["quad_x", "x8"])
def test_hover_holds_position_and_attitude(name):
    body, cmds = airborne(name)
    run(body, cmds, 5.0)
    assert body.p == pytest.approx((0.0, 0.0, -50.0), abs=1e-6)
    assert body.v == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)
    assert body.omega == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    assert body.specific_force_body() == pytest.approx((0.0, 0.0, -G), abs=1e-6)


def test_x8_hover_throttle_matches_thrust_to_weight_two():
    vdef = load_vehicle("x8")
    assert vdef.thrust_to_weight == pytest.approx(2.0, rel=0.01)
    assert hover_cmd(vdef) == pytest.approx(math.sqrt(0.5), rel=0.01)
    body, cmds = airborne("x8")
    run(body, [c * 0.98 for c in cmds], 1.0)      # 4% less thrust: sinks
    assert body.v[2] > 0.2


def test_free_fall_lands_on_the_ground_and_records_touchdown():
    body = Multirotor(load_vehicle("quad_x"))
    body.reset(position=(0.0, 0.0, -2.0))
    assert not body.on_ground
    assert body.specific_force_body() == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)  # free fall reads 0
    deepest = 0.0
    for _ in range(250):
        body.step(DT, [0.0] * 4, (0.0, 0.0, 0.0))
        deepest = max(deepest, body.p[2])
    assert deepest == 0.0 and body.on_ground and body.v == (0.0, 0.0, 0.0)
    assert len(body.touchdowns) == 1
    t, v_down = body.touchdowns[0]
    # sqrt(2 g h) = 6.26 m/s without drag; C_down = 0.1166 1/s takes ~2% off over 0.64 s
    assert 6.0 < v_down < 6.3 and 0.62 < t < 0.68


def test_resting_on_ground_reads_minus_g_and_stays():
    body = Multirotor(load_vehicle("quad_x"))
    run(body, [0.5] * 4, 2.0, wind=(8.0, 0.0, 0.0))   # half throttle, 8 m/s wind: static friction holds
    assert body.on_ground and body.p == (0.0, 0.0, 0.0) and not body.touchdowns
    assert body.specific_force_body() == pytest.approx((0.0, 0.0, -G), abs=1e-12)


def test_lift_off_when_thrust_exceeds_weight():
    vdef = load_vehicle("quad_x")
    body = Multirotor(vdef)
    run(body, [hover_cmd(vdef) * 0.99] * 4, 1.0)
    assert body.on_ground and body.p[2] == 0.0
    run(body, [hover_cmd(vdef) * 1.1] * 4, 1.0)
    assert not body.on_ground and body.p[2] < -0.5 and body.v[2] < 0
    assert not body.touchdowns


def test_ground_levels_a_tilted_landing():
    body = Multirotor(load_vehicle("quad_x"))
    body.reset(position=(0.0, 0.0, -0.05), q=quat_from_euler(0.2, -0.1, 1.0), velocity=(1.0, 0.0, 1.0))
    run(body, [0.0] * 4, 2.0)
    roll, pitch, yaw = body.euler()
    assert (roll, pitch) == (0.0, 0.0) and yaw == pytest.approx(1.0, abs=1e-9)
    assert body.v == (0.0, 0.0, 0.0) and 0.0 < body.p[0] < 0.3   # friction stopped the slide


@pytest.mark.parametrize("motors, axis, sign", [
    ((1, 2), 0, +1),    # motors 2, 3 (left side, y < 0): torque -y T > 0 -> positive roll (right side down)
    ((0, 3), 0, -1),    # motors 1, 4 (right side) -> negative roll
    ((0, 2), 1, +1),    # motors 1, 3 (front, x > 0): torque x T > 0 -> nose up
    ((0, 1), 2, +1),    # motors 1, 2 (CCW): reaction torque about +z -> nose right
    ((2, 3), 2, -1),    # motors 3, 4 (CW) -> nose left
])
def test_torque_signs(motors, axis, sign):
    body, cmds = airborne()
    for i in motors:
        cmds[i] += 0.05
    run(body, cmds, 0.2)
    rate, angle = body.omega[axis], body.euler()[axis]
    assert rate * sign > 0.1 and angle * sign > 0.005
    assert all(abs(body.omega[a]) < 1e-9 for a in range(3) if a != axis)


def test_motor_lag_is_first_order_with_up_and_down_constants():
    vdef = load_vehicle("quad_x")
    body, _ = airborne()
    body.reset(position=(0, 0, -50), rotor_speed=0.0)
    run(body, [1.0] * 4, 0.02)
    assert body.w[0] == pytest.approx(1 - math.exp(-0.02 / vdef.tau_up), rel=1e-12)
    w0 = body.w[0]
    run(body, [0.0] * 4, 0.02)
    assert body.w[0] == pytest.approx(w0 * math.exp(-0.02 / vdef.tau_down), rel=1e-12)
    body.reset(position=(0, 0, -50), rotor_speed=0.5)
    run(body, [float("nan"), -3.0, 2.0, 0.5], 0.02)
    assert body.w[0] == body.w[1] == pytest.approx(0.5 * math.exp(-0.02 / vdef.tau_down))  # NaN, -3 -> 0
    assert body.w[2] == pytest.approx(1 - 0.5 * math.exp(-0.02 / vdef.tau_up))            # 2 -> 1
    assert body.w[3] == 0.5


def aggressive(vdef, substeps, seconds=3.0):
    """Motor steps and sines around hover; commands change every 1/250 s, held over the substeps."""
    body, _ = airborne(vdef=vdef, altitude=200.0)
    hover = hover_cmd(vdef)
    for k in range(round(seconds / DT)):
        t = k * DT
        cmds = [hover + 0.25 * math.sin(2 * math.pi * (1.5 + 0.7 * i) * t + i)
                + (0.2 if (int(4 * t) + i) % 3 == 0 else -0.1) for i in range(vdef.n_motors)]
        for _ in range(substeps):
            body.step(DT / substeps, cmds, (3.0, -2.0, 0.5))
    return body


@pytest.mark.parametrize("name", ["quad_x", "x8"])
def test_rk4_at_imu_rate_matches_dt_over_8(name):
    """One RK4 step per 1/250 s vs 8 per 1/250 s over 3 s of a manoeuvre reaching ~45 deg and ~1.5 rad/s.

    Measured: 3.6e-6 m / 1.1e-5 deg (quad_x), 7e-7 m / 1.2e-5 deg (x8). Bound 1e-4 m and
    1e-3 deg: three orders below the GPS noise (0.05 m) and the attitude the FCC resolves.
    """
    vdef = load_vehicle(name)
    coarse, fine = aggressive(vdef, 1), aggressive(vdef, 8)
    assert max(abs(a) for a in fine.euler()[:2]) > 0.5                    # it really manoeuvred
    assert math.dist(coarse.p, fine.p) < 1e-4
    dot = min(1.0, abs(sum(a * b for a, b in zip(coarse.q, fine.q))))
    assert math.degrees(2 * math.acos(dot)) < 1e-3


def test_steady_wind_drags_vehicle_downwind_with_c_lon():
    body, cmds = airborne()
    wind = (-5.0, 0.0, 0.0)                      # 5 m/s from the north
    run(body, cmds, 4.0, wind)
    c = load_vehicle("quad_x").drag[0]
    # level, hover thrust: dv/dt = -C (v - w)  ->  v = w (1 - exp(-C t))
    assert body.v[0] == pytest.approx(-5.0 * (1 - math.exp(-c * 4.0)), rel=1e-4)
    assert body.v[2] == pytest.approx(0.0, abs=1e-9) and body.p[2] == pytest.approx(-50.0, abs=1e-6)


def test_drag_acts_in_the_lon_lat_frame():
    vdef = dataclasses.replace(load_vehicle("quad_x"), drag=(0.4, 0.1, 0.1166))
    body, cmds = airborne(vdef=vdef, yaw=math.pi / 2)    # facing east: north wind is on its left
    run(body, cmds, 2.0, (-5.0, 0.0, 0.0))
    assert body.v[0] == pytest.approx(-5.0 * (1 - math.exp(-0.1 * 2.0)), rel=1e-4)   # C_lat
    body, cmds = airborne(vdef=vdef)
    run(body, cmds, 2.0, (-5.0, 0.0, 0.0))
    assert body.v[0] == pytest.approx(-5.0 * (1 - math.exp(-0.4 * 2.0)), rel=1e-4)   # C_lon


def test_set_mass_changes_hover_balance():
    body, cmds = airborne()
    body.set_mass(1.5 * 1.2)
    body.step(DT, cmds, (0.0, 0.0, 0.0))
    # a = g (1 - 1/1.2) = g/6 downwards, less C_down v_down (v_down = g/6 * DT after one step)
    assert body.accel_ned[2] == pytest.approx(G / 6, rel=1e-3)
    with pytest.raises(ValueError):
        body.set_mass(0.0)


def test_vehicle_file_errors_name_the_field(tmp_path):
    path = tmp_path / "v.toml"
    text = (VEHICLES_DIR / "quad_x.toml").read_text()
    path.write_text(text.replace("tau_up_s = 0.0125", "tau_up_s = -1"))
    with pytest.raises(ValueError, match=r"v\.toml: \[motor\] tau_up_s: -1 must be > 0"):
        load_vehicle(path)
    path.write_text(text.replace('spin = "cw"', 'spin = "sideways"', 1))
    with pytest.raises(ValueError, match=r"\[\[rotor\]\] 3 spin"):
        load_vehicle(path)
    with pytest.raises(ValueError, match="mass_kg: missing"):
        parse_vehicle({"name": "x", "mav_type": 2, "motor": {}, "drag": {}, "ground": {},
                       "rotor": [{}]}, tmp_path / "x.toml")
    with pytest.raises(ValueError, match="no such vehicle file"):
        load_vehicle("no_such_vehicle")
