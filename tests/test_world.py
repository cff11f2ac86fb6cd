"""World objects (sim_bridge.world): moving platform and deck contact, camera, gripper, plumbing."""
import dataclasses
import math
import os
import random
import socket
import statistics
import threading

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from conftest import inst  # noqa: E402
from fcc.links.hil import SimLink  # noqa: E402
from fcc.topics import Bus, GripperCommand  # noqa: E402
from sim_bridge.__main__ import build_parser  # noqa: E402
from vocab.frames import G, quat_from_euler, quat_to_euler  # noqa: E402
from sim_bridge.scenario import load_scenario  # noqa: E402
from sim_bridge.server import SimServer  # noqa: E402
from sim_bridge.simulation import Simulation  # noqa: E402
from sim_bridge.truth_log import TruthLog  # noqa: E402
from sim_bridge.vehicle import VEHICLES_DIR, load_vehicle  # noqa: E402
from sim_bridge.world import Camera, CameraConfig, Platform, PlatformConfig, parse_world  # noqa: E402
from vocab import hil_codec, ports  # noqa: E402

RATE = 250
DECK_Z = -0.5
OFF16 = [0.0] * 16


def run(sim, seconds, controls=OFF16, each=None):
    for _ in range(round(seconds * RATE)):
        sim.step(controls)
        if each:
            each(sim)


def hover_cmd(vdef, mass):
    return math.sqrt(mass * G / (vdef.n_motors * vdef.max_thrust))


# -- platform kinematics ----------------------------------------------------------------------

def test_platform_straight_line_is_exact():
    p = Platform(PlatformConfig(speed=2.0, start_ned=(1.0, 2.0), heading_deg=30.0, start_s=1.0))
    h = math.radians(30.0)
    assert p.state(0.5) == (1.0, 2.0, 0.0, 0.0, 0.0, 0.0, h, 0.0, 0.0)        # parked before start_s
    st = p.state(4.0)
    assert st.n == pytest.approx(1.0 + 6.0 * math.cos(h), abs=1e-12)
    assert st.e == pytest.approx(2.0 + 6.0 * math.sin(h), abs=1e-12)
    assert (st.vn, st.ve) == pytest.approx((2.0 * math.cos(h), 2.0 * math.sin(h)), abs=1e-12)
    assert (st.an, st.ae, st.yaw_rate) == (0.0, 0.0, 0.0)
    assert p.marker(4.0) == (st.n, st.e, DECK_Z)


def test_platform_curve_is_a_circle_turning_right_for_positive_radius():
    right = Platform(PlatformConfig(path="curve", speed=2.0, radius_m=15.0))
    quarter = 0.5 * math.pi * 15.0 / 2.0                                   # s = pi R / 2 at 2 m/s
    st = right.state(quarter)
    assert (st.n, st.e) == pytest.approx((15.0, 15.0), abs=1e-9)           # centre (0, 15)
    assert (st.vn, st.ve) == pytest.approx((0.0, 2.0), abs=1e-9)
    assert (st.an, st.ae) == pytest.approx((-4.0 / 15.0, 0.0), abs=1e-9)   # v^2 / R towards the centre
    assert st.heading == pytest.approx(math.pi / 2) and st.yaw_rate == pytest.approx(2.0 / 15.0)
    left = Platform(PlatformConfig(path="curve", speed=2.0, radius_m=-15.0))
    for t in (1.0, 7.3, 40.0):
        a, b = right.state(t), left.state(t)
        assert math.hypot(a.n, a.e - 15.0) == pytest.approx(15.0, abs=1e-9)
        assert (b.n, b.e, b.vn, b.ve) == pytest.approx((a.n, -a.e, a.vn, -a.ve), abs=1e-9)   # mirror image


@pytest.mark.parametrize("path", ["straight", "curve"])
def test_platform_velocity_and_acceleration_are_the_derivatives(path):
    """Central differences of the exact position and velocity, through the ramp and after it."""
    p = Platform(PlatformConfig(path=path, speed=3.0, heading_deg=-40.0, start_s=0.5, ramp_s=4.0,
                                radius_m=12.0 if path == "curve" else math.inf))
    h = 1e-4
    for t in (0.7, 1.9, 3.2, 4.4, 6.0, 11.0):
        lo, mid, hi = p.state(t - h), p.state(t), p.state(t + h)
        assert ((hi.n - lo.n) / (2 * h), (hi.e - lo.e) / (2 * h)) == pytest.approx((mid.vn, mid.ve), abs=1e-6)
        assert ((hi.vn - lo.vn) / (2 * h), (hi.ve - lo.ve) / (2 * h)) == pytest.approx((mid.an, mid.ae), abs=1e-6)
    assert p.travel(4.5) == pytest.approx((6.0, 3.0, 0.0))                # end of ramp: s = v T / 2
    assert p.travel(2.5)[2] == pytest.approx(2 * 3.0 / 4.0)                 # peak acceleration 2 v / T


# -- deck contact -----------------------------------------------------------------------------

@pytest.mark.parametrize("path", ["straight", "curve"])
def test_vehicle_landed_on_the_deck_rides_it(path):
    """Dropped on the parked deck, it rides it through a 2 s ramp and 5 s at speed (curve: around it)."""
    cfg = {"path": path, "speed": 2.0, "start_ned": [3.0, -2.0], "heading_deg": 20.0, "start_s": 1.5,
           "ramp_s": 2.0, **({"radius_m": 15.0} if path == "curve" else {})}
    sim = Simulation("quad_x", world={"platform": cfg})
    body, deck = sim.body, sim.world.platform
    body.reset(position=(3.1, -2.05, -1.5))
    run(sim, 3.5)                                     # lands, deck sets off and reaches speed
    assert len(sim.world.deck_touchdowns) == 1 and body.on_ground

    def deck_frame(t):
        st = deck.state(t)
        dn, de = body.p[0] - st.n, body.p[1] - st.e
        c, s = math.cos(st.heading), math.sin(st.heading)
        return dn * c + de * s, de * c - dn * s, quat_to_euler(body.q)[2] - st.heading

    before = deck_frame(body.t)
    run(sim, 5.0)
    st, surface = deck.state(body.t), deck.under(body.t, body.p[0], body.p[1])
    assert body.on_ground and body.p[2] == DECK_Z and surface.z == DECK_Z
    assert math.hypot(body.v[0] - surface.vn, body.v[1] - surface.ve) < 1e-3
    if path == "straight":
        assert math.hypot(body.v[0] - st.vn, body.v[1] - st.ve) < 1e-3
    else:
        assert st.heading - math.radians(20.0) > 0.6                        # it has turned ~40 deg with it
        assert sim.sensor_sample().zgyro == pytest.approx(2.0 / 15.0, abs=0.02)   # the gyro feels the turn
    after = deck_frame(body.t)
    assert after[:2] == pytest.approx(before[:2], abs=1e-3)               # stays where it sat on the deck
    assert after[2] == pytest.approx(before[2], abs=1e-6)                  # and yaws with it
    assert abs(after[0]) < 0.75 and abs(after[1]) < 0.75                    # over the 1.5 m deck
    f = body.specific_force_body()                                         # accel_ned from the velocity change
    if path == "curve":
        assert math.hypot(f[0], f[1]) == pytest.approx(4.0 / 15.0, abs=0.01)


def test_deck_touchdown_record_matches_truth():
    """No drag, motors off: ballistic flight onto a deck at 2 m/s; the record is vehicle minus marker."""
    vdef = dataclasses.replace(load_vehicle("quad_x"), drag=(0.0, 0.0, 0.0))
    sim = Simulation(vdef, world={"platform": {"speed": 2.0, "start_ned": [0.0, 0.0]}})
    p0, v0 = (0.5, 0.2, -3.0), (1.5, 0.1, -1.0)
    sim.body.reset(position=p0, velocity=v0)
    run(sim, 1.5)
    (t, v_down, rel_n, rel_e, rvel_n, rvel_e), = sim.world.deck_touchdowns
    k = math.ceil(1e-9 + (-v0[2] + math.sqrt(v0[2] ** 2 + 2 * G * (DECK_Z - p0[2]))) / G * RATE)
    tk = k / RATE                                        # the first step that ends at or below the deck
    assert t == pytest.approx(tk, abs=1e-9) and v_down == pytest.approx(v0[2] + G * tk, abs=1e-9)
    assert (rel_n, rel_e) == pytest.approx((p0[0] + v0[0] * tk - 2.0 * tk, p0[1] + v0[1] * tk), abs=1e-9)
    assert (rvel_n, rvel_e) == pytest.approx((v0[0] - 2.0, v0[1]), abs=1e-9)
    assert sim.body.touchdowns[0] == (t, v_down)


def test_vehicle_slides_off_the_deck_edge_and_lands_on_the_ground():
    """A deck that brakes to a stop under a vehicle lets it slide: past the edge it falls to z = 0."""
    sim = Simulation("quad_x", world={"platform": {"speed": 0.0, "deck_size_m": [1.5, 1.5]}})
    sim.body.reset(position=(0.6, 0.0, -0.5), velocity=(3.0, 0.0, 0.0))   # on the deck, moving off it
    run(sim, 1.0)
    assert sim.body.on_ground and sim.body.p[2] == 0.0 and sim.body.p[0] > 0.75
    assert len(sim.body.touchdowns) == 1 and not sim.world.deck_touchdowns


def test_ground_behaves_as_without_a_world():
    """Rest (levelling a tilt), lift-off, flight, landing, rest: bit for bit as with world=None when the
    deck and the object are elsewhere, sensors included."""
    world = {"platform": {"start_ned": [40.0, 0.0], "heading_deg": 90}, "camera": {"dropout": 0.0},
             "objects": [{"name": "box", "position_ned": [-30.0, 5.0], "mass_kg": 0.3}]}
    runs = []
    for w in (None, world):
        sim = Simulation("x8", seed=2, world=w, env={"wind_speed": 3.0, "turbulence": {"w20": 4.0}})
        hover = hover_cmd(sim.vehicle, sim.vehicle.mass)
        sim.body.reset(q=quat_from_euler(0.05, -0.03, 0.3))
        out = []
        for k in range(RATE * 10):
            t = k / RATE
            u = 0.0 if t < 1 else (1.05 * hover if t < 4 else (0.9 * hover if t < 7 else 0.0))
            sim.step([u + 0.005 * math.sin(i + 0.02 * k) * (1 <= t < 7) for i in range(8)] + [1.0] * 8)
            b = sim.body
            out.append((b.p, b.v, b.q, b.omega, b.accel_ned, b.on_ground, sim.sensor_sample(), sim.gps_sample()))
        runs.append((out, b.touchdowns, b.mass))
    assert runs[0] == runs[1]
    assert len(runs[0][1]) == 1 and runs[0][2] == 6.2


# -- camera -----------------------------------------------------------------------------------

def parked_marker():
    return Platform(PlatformConfig(speed=0.0))                           # marker at (0, 0, -0.5)


def frames(camera, p, q, n, platform):
    """n camera frames (one every 50 ms); the detections."""
    out = (camera.frame(k * 50_000, p, q, platform) for k in range(n))
    return [d for d in out if d is not None]


def test_camera_noise_and_dropout_statistics():
    cam, marker = Camera(CameraConfig(), seed=5), parked_marker()
    p, q = (3.0, 4.0, -10.5), (1.0, 0.0, 0.0, 0.0)                        # r = (-3, -4, 10): 26.6 deg off nadir
    r, n = (-3.0, -4.0, 10.0), 4000
    hits = frames(cam, p, q, n, marker)
    sigma = 0.02 + 0.01 * math.sqrt(sum(c * c for c in r))
    for axis in range(3):
        errors = [(d.x, d.y, d.z)[axis] - r[axis] for d in hits]
        assert statistics.pstdev(errors) == pytest.approx(sigma, rel=0.2)
        assert abs(statistics.fmean(errors)) < 4 * sigma / math.sqrt(len(errors))
    assert 1 - len(hits) / n == pytest.approx(0.1, abs=0.02)
    assert hits == frames(Camera(CameraConfig(), seed=5), p, q, n, marker)                 # reproducible
    assert hits != frames(Camera(CameraConfig(), seed=6), p, q, n, marker)


def test_camera_sees_only_inside_its_cone_and_range():
    cfg = CameraConfig(dropout=0.0, max_range_m=20.0)
    marker, rng = parked_marker(), random.Random(1)
    inside = 0
    for _ in range(3000):
        p = (rng.uniform(-15, 15), rng.uniform(-15, 15), rng.uniform(-20, 0))
        q = quat_from_euler(rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-3, 3))
        r = (-p[0], -p[1], DECK_Z - p[2])
        rng_m = math.sqrt(sum(c * c for c in r))
        down = (2 * (q[1] * q[3] + q[0] * q[2]), 2 * (q[2] * q[3] - q[0] * q[1]), 1 - 2 * (q[1] ** 2 + q[2] ** 2))
        angle = math.degrees(math.acos(max(-1.0, min(1.0, sum(a * b for a, b in zip(r, down)) / rng_m))))
        seen = Camera(cfg, seed=0).frame(0, p, q, marker) is not None
        assert seen == (angle <= 35.0 and rng_m <= 20.0)
        inside += seen
    assert 300 < inside < 2700
    level, rolled = (1.0, 0.0, 0.0, 0.0), quat_from_euler(math.radians(-20), 0.0, 0.0)
    beside = (0.0, -8.39, -10.5)                                          # 40 deg off nadir, to the west
    assert Camera(cfg, 0).frame(0, beside, level, marker) is None
    assert Camera(cfg, 0).frame(0, beside, rolled, marker) is not None   # rolled left: the camera looks east


def test_camera_rate_and_time_in_the_simulation():
    sim = Simulation("quad_x", seed=1, world={"platform": {"speed": 0.0}, "camera": {"dropout": 0.0}})
    sim.body.reset(position=(0.0, 0.0, -10.0))
    hits = [sim.landing_target()]
    run(sim, 1.0, each=lambda s: hits.append(s.landing_target()))
    hits = [h for h in hits if h is not None]
    assert len(hits) == 21                                                # 20 Hz of sim time, t = 0 included
    assert all(0 <= h.time_usec - k * 50_000 < 4000 for k, h in enumerate(hits))
    assert hits[0].z == pytest.approx(9.5, abs=0.3) and hits[-1].z < 5.0   # falling towards the marker
    assert Simulation("quad_x").landing_target() is None


# -- gripper ----------------------------------------------------------------------------------

def gripper_sim():
    sim = Simulation("x8", world={"objects": [{"name": "box", "position_ned": [2.0, 1.0], "mass_kg": 0.3},
                                              {"name": "nut", "position_ned": [9.0, 9.0], "mass_kg": 0.1,
                                               "height_m": 0.02}]})
    return sim, sim.world.gripper.objects[0], hover_cmd(sim.vehicle, 6.2)


def try_grab(sim, at, magnet: bool, hover):
    """Put the vehicle's CG at ``at`` at hover and step once with the magnet on or off."""
    sim.body.reset(position=at, rotor_speed=hover)
    sim.step([hover] * 8 + [1.0 if magnet else 0.0] + [0.0] * 7)


def test_gripper_attaches_only_within_reach_with_the_magnet_on():
    sim, box, hover = gripper_sim()
    top = -0.05                                         # box top; the magnet is 0.20 m below the CG
    try_grab(sim, (2.08, 1.0, top - 0.20), True, hover)     # 8 cm off: out of horizontal reach
    try_grab(sim, (2.0, 1.0, top - 0.28), True, hover)      # 8 cm above: out of vertical reach
    try_grab(sim, (2.03, 1.02, top - 0.21), False, hover)   # within reach, magnet off
    assert not box.attached and sim.body.mass == 6.2 and box.position(sim.body.t) == (2.0, 1.0, 0.0)
    try_grab(sim, (2.03, 1.02, top - 0.21), True, hover)
    assert box.attached and sim.world.gripper.held is box and sim.body.mass == pytest.approx(6.5)
    magnet = sim.world.gripper.magnet(sim.body)
    assert box.position(sim.body.t) == pytest.approx((magnet[0], magnet[1], magnet[2] + 0.05))
    assert not sim.world.gripper.objects[1].attached


def test_held_object_needs_more_thrust_and_moves_with_the_vehicle():
    sim, box, hover = gripper_sim()
    try_grab(sim, (2.0, 1.0, -0.25), True, hover)
    loaded = hover_cmd(sim.vehicle, 6.5)
    sim.body.reset(position=(2.0, 1.0, -5.0), rotor_speed=hover)
    sim.step([hover] * 8 + [1.0] + [0.0] * 7)                             # the bare hover command sinks
    assert sim.body.accel_ned[2] == pytest.approx(G * 0.3 / 6.5, rel=1e-3)
    sim.body.reset(position=(2.0, 1.0, -5.0), velocity=(1.0, 0.0, 0.0), rotor_speed=loaded)
    run(sim, 1.0, [loaded] * 8 + [1.0] + [0.0] * 7)
    assert abs(sim.body.accel_ned[2]) < 0.02 and box.attached
    assert box.position(sim.body.t)[0] == pytest.approx(sim.body.p[0], abs=1e-9) and sim.body.p[0] > 2.8


def test_release_drops_the_object_ballistically_to_the_ground():
    sim, box, hover = gripper_sim()
    try_grab(sim, (2.0, 1.0, -0.25), True, hover)
    loaded = hover_cmd(sim.vehicle, 6.5)
    sim.body.reset(position=(2.0, 1.0, -5.0), velocity=(1.0, 0.5, 0.0), rotor_speed=loaded)
    sim.step([loaded] * 8 + [1.0] + [0.0] * 7)
    sim.step([loaded] * 8 + [0.0] * 8)                                    # magnet off: released now
    t0, magnet, v = sim.body.t, sim.world.gripper.magnet(sim.body), sim.body.v
    assert not box.attached and sim.body.mass == 6.2
    d0 = magnet[2] + 0.05                                                 # base of the box at release
    tau = (-v[2] + math.sqrt(v[2] ** 2 - 2 * G * d0)) / G
    landing = (magnet[0] + v[0] * tau, magnet[1] + v[1] * tau, 0.0)
    half = box.position(t0 + tau / 2)
    assert half[2] == pytest.approx(d0 + v[2] * tau / 2 + G * tau ** 2 / 8)
    run(sim, 2.0, [loaded] * 8 + [0.0] * 8)
    assert box.position(sim.body.t) == pytest.approx(landing, abs=1e-12)
    assert landing[0] - magnet[0] == pytest.approx(1.0 * math.sqrt(2 * 4.75 / G), rel=0.02)   # carried along


def test_a_vehicle_carrying_an_object_stands_on_it_and_drops_when_released():
    """The magnet face (the X8's feet, 0.20 m below the CG) is the vehicle's lowest point, and
    the held box's base while held: sinking with it, the vehicle rests on the box (CG 0.25 m
    up), not with the box in the ground; released, the box stays and the vehicle drops onto
    its feet."""
    sim, box, hover = gripper_sim()
    assert sim.body.on_ground and sim.body.p[2] == pytest.approx(-0.20)         # at rest from the start
    try_grab(sim, (2.0, 1.0, -0.30), True, hover)
    weak = [0.5 * hover] * 8
    run(sim, 1.0, weak + [1.0] + [0.0] * 7)
    assert box.attached and sim.body.on_ground
    assert sim.body.p[2] == pytest.approx(-0.25) and box.position(sim.body.t)[2] == pytest.approx(0.0)
    run(sim, 1.0, weak + [0.0] * 8)
    assert not box.attached and sim.body.on_ground and sim.body.p[2] == pytest.approx(-0.20)
    assert box.position(sim.body.t) == pytest.approx((2.0, 1.0, 0.0), abs=1e-6)


# -- truth log, configuration, FCC side, server -----------------------------------------------

def test_truth_log_has_the_world(tmp_path):
    world = {"platform": {"speed": 1.0}, "objects": [{"name": "box", "position_ned": [0.0, 0.0], "mass_kg": 0.3}]}
    sim = Simulation("x8", world=world)
    sim.body.reset(position=(0.0, 0.0, -1.5))
    log = TruthLog(str(tmp_path / "truth.npz"), sim, rate_hz=50.0)
    for _ in range(RATE * 2):
        sim.step(OFF16)
        log.record()
    log.write()
    with np.load(tmp_path / "truth.npz") as t:
        n = len(t["t"])
        assert t["platform_pos"].shape == (n, 3) and t["platform_vel"].shape == (n, 3) and n == 100
        assert t["platform_pos"][-1] == pytest.approx([2.0, 0.0, DECK_Z]) and t["platform_vel"][-1][0] == 1.0
        assert t["deck_touchdowns"].shape == (1, 6) and list(t["object_names"]) == ["box"]
        assert t["object_pos"].shape == (n, 1, 3) and t["object_attached"].shape == (n, 1)
        assert t["gripper"].shape == (n,) and t["object_final_pos"].tolist() == [[0.0, 0.0, 0.0]]
    sim = Simulation("quad_x")
    log = TruthLog(str(tmp_path / "plain.npz"), sim)
    log.record()
    log.write()
    with np.load(tmp_path / "plain.npz") as t:
        assert not {"platform_pos", "object_pos", "gripper", "deck_touchdowns"} & set(t.files)


@pytest.mark.parametrize("raw, message", [
    ({"platform": {"path": "zigzag"}}, r"\[platform\] path: 'zigzag' is not one of straight, curve"),
    ({"platform": {"radius_m": 5}}, r"\[platform\] radius_m: only for path = 'curve'"),
    ({"platform": {"path": "curve", "radius_m": 0}}, r"radius_m: must not be 0"),
    ({"platform": {"speed": -1}}, r"\[platform\] speed: -1 must be >= 0"),
    ({"platform": {"start_ned": [1]}}, r"start_ned: expected 2 numbers"),
    ({"platform": {"colour": "red"}}, r"\[platform\] colour: unknown field"),
    ({"platform": {}, "camera": {"dropout": 1.5}}, r"\[camera\] dropout: 1.5 must be <= 1.0"),
    ({"camera": {}}, r"camera: needs a platform"),
    ({"objects": [{"name": "a", "position_ned": [0, 0]}]}, r"\[\[objects\]\] 1 mass_kg: missing"),
    ({"objects": [{"name": "a", "position_ned": [0, 0], "mass_kg": 1}] * 2}, r"\[\[objects\]\] 2 name: 'a' used twice"),
    ({"objects": {"name": "a"}}, r"objects: expected a list of tables"),
    ({"boats": []}, r"world: boats: unknown field"),
])
def test_world_errors_name_the_key(raw, message):
    with pytest.raises(ValueError, match=message):
        Simulation("x8", world=raw)


def test_objects_need_a_gripper_and_the_gripper_a_free_channel(tmp_path):
    with pytest.raises(ValueError, match="vehicle 'quad_x' has no \\[gripper\\]"):
        Simulation("quad_x", world={"objects": [{"name": "a", "position_ned": [0, 0], "mass_kg": 1}]})
    path = tmp_path / "v.toml"
    path.write_text((VEHICLES_DIR / "x8.toml").read_text().replace("channel = 8", "channel = 7"))
    with pytest.raises(ValueError, match=r"v\.toml: \[gripper\] channel: 7 must be >= 8"):
        load_vehicle(path)
    assert load_vehicle("x8").gripper.channel == 8 and load_vehicle("quad_x").gripper is None


SCENARIO = """
vehicle = "x8"
mission = "missions/square.waypoints"
[world.platform]
path = "curve"
radius_m = -20
[[world.objects]]
name = "box"
position_ned = [4, 0]
mass_kg = 0.3
"""


def test_scenario_world_table(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    sc = load_scenario(path)
    args = build_parser().parse_args(sc.sim_args())
    assert args.world == sc.world and sc.world["platform"]["radius_m"] == -20
    sim = Simulation(args.vehicle, seed=args.seed, world=args.world)
    assert sim.world.platform.cfg.radius_m == -20 and sim.world.camera is not None
    path.write_text(SCENARIO.replace("radius_m = -20", "radius_m = 'big'"))
    with pytest.raises(ValueError, match=r"s\.toml: \[world\.platform\] radius_m: expected a finite number"):
        load_scenario(path)
    path.write_text(SCENARIO.replace('vehicle = "x8"', 'vehicle = "quad_x"'))
    with pytest.raises(ValueError, match=r"s\.toml: \[world\] objects: vehicle 'quad_x' has no"):
        load_scenario(path)
    assert "--world" not in load_scenario("low_battery").sim_args()
    assert parse_world({}).platform is None


class _Capture:
    def __init__(self):
        self.sent = []

    def sendall(self, data):
        self.sent.append(data)


def test_fcc_puts_the_gripper_on_the_channel_after_the_motors():
    bus = Bus()
    link = SimLink(bus)
    link.sock = _Capture()
    parser = hil_codec.StreamParser()

    def channel(n_motors):
        link._send_actuators([0.5] * n_motors, True)
        return parser.parse(link.sock.sent[-1])[0].controls[n_motors]

    assert channel(8) == 0.0                                               # no command yet
    bus.publish(GripperCommand(t_us=1, instance=1, action=1.0, serial=1))
    assert channel(8) == 1.0 and channel(4) == 1.0
    bus.publish(GripperCommand(t_us=2, instance=1, action=0.0, serial=2))
    assert channel(8) == 0.0


def test_server_sends_landing_target_over_udp():
    """A fake autopilot answers 0.5 s of HIL_SENSOR; LANDING_TARGET arrives on UDP ports.sim_vision(90)."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", ports.sim_vision(inst(90))))
    rx.settimeout(5.0)
    sim = Simulation("quad_x", world={"platform": {"speed": 0.0}, "camera": {"dropout": 0.0}})
    sim.body.reset(position=(0.0, 0.0, -10.0))
    server = SimServer(sim, instance=inst(90), max_sim_s=0.5)
    srv = server.listen()
    thread = threading.Thread(target=server.serve, args=(srv,), daemon=True)
    thread.start()
    conn = socket.create_connection(("127.0.0.1", server.port), timeout=5.0)
    parser = hil_codec.StreamParser()
    try:
        while data := conn.recv(65536):
            for msg in parser.parse(data):
                if msg.get_msgId() == mavlink.MAVLINK_MSG_ID_HIL_SENSOR:
                    conn.sendall(hil_codec.HIL_ACTUATOR_CONTROLS.encode(0, 1, 1, msg.time_usec, OFF16, 0, 1))
    except ConnectionResetError:
        pass
    finally:
        conn.close()
        thread.join(5.0)
    rx_parser, targets = hil_codec.StreamParser(), []
    rx.settimeout(0.2)
    try:
        while True:
            targets += rx_parser.parse(rx.recv(4096))
    except socket.timeout:
        pass
    finally:
        rx.close()
    assert len(targets) == 11                                             # t = 0.004 .. 0.5 s at 20 Hz (the first frames one period in)
    m = targets[0]
    assert m.get_type() == "LANDING_TARGET" and m.get_srcComponent() == 191 and m.time_usec == 4000
    assert (m.frame, m.type, m.position_valid) == (mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
                                                   mavlink.LANDING_TARGET_TYPE_VISION_FIDUCIAL, 1)
    assert (m.x, m.y, m.z) == pytest.approx((0.0, 0.0, 9.5), abs=0.5) and m.distance == pytest.approx(9.5, abs=0.5)
