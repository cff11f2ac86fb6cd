"""World objects for seed 004's experiments: a moving landing platform (sec. 4.2), the
vision computer that sees its marker, and objects for a magnetic gripper (sec. 4.3).

Configuration: one dict (``python -m sim_bridge --world JSON``, a scenario's
``[world]`` table); every part and key is optional unless noted::

    {"platform": {...}, "camera": {...}, "objects": [{...}, ...]}

    platform        a ground vehicle carrying a landing deck; the marker is the deck's centre
      path = "straight"          "straight" or "curve"
      speed = 2.0                m/s (>= 0), once up to speed
      start_ned = [0, 0]         north, east of the deck centre at the start, m
      heading_deg = 0            direction of travel at the start (0 north, 90 east)
      radius_m = 15              curve only: turn radius, m; > 0 turns right, < 0 left
      start_s = 0                sim time it sets off (parked at start_ned before)
      ramp_s = 0                 time it takes to reach speed (0: at speed at once)
      deck_height_m = 0.5        deck top above the ground
      deck_size_m = [1.5, 1.5]   deck length (along the heading) and width
    camera          the vision computer (camera, marker detection, geolocation); needs a
                    platform, and a platform always has one (these defaults)
      rate_hz = 20               frames per second of sim time
      sigma_m = 0.02             noise sigma per NED axis at zero range, m ...
      sigma_per_m = 0.01         ... plus this much per metre of range
      fov_half_deg = 35          detection cone half-angle about the body down axis
      max_range_m = 20           no detection farther than this
      dropout = 0.1              probability that a frame has no detection
    objects         things resting on the ground that the gripper can carry (the vehicle
                    needs a [gripper] table, sim_bridge/vehicle.py)
      name                       required, unique
      position_ned = [x, y]      required: north, east of its base centre, m
      mass_kg                    required, > 0
      height_m = 0.05            its top is this far above its base

Platform: an exact function of sim time. The distance travelled along the
path is 0 until start_s; then, over ramp_s, the acceleration is
(speed / ramp_s) (1 - cos(2 pi tau / ramp_s)) -- our choice: it starts and
ends at 0, so there is no jerk spike -- and the speed is constant after. A
straight path keeps heading_deg; a curve is a circle of radius_m through
start_ned, tangent to heading_deg, run forever, with yaw rate speed / radius.
The deck is a rectangle along the heading and turns with it. As a contact
surface (sim_bridge/dynamics/contact.py) it is the highest surface under the CG
point inside its footprint: z = -deck_height_m, velocity and acceleration
the deck's rigid-body ones at that point (the centre's, plus yaw rate x
offset and their derivatives); the ground elsewhere. A vehicle that lands on it rides it, and falls off when
its CG leaves the footprint. Every dynamics touchdown that ends on the deck
(z < 0: only a deck is above the ground) is kept in ``deck_touchdowns`` as
(time_s, v_down, rel_pos_n, rel_pos_e, rel_vel_n, rel_vel_e): the vehicle's
horizontal position and velocity minus the marker's, at contact.

Camera: a frame is due every 1 / rate_hz of sim time and taken at the
first step at or after that (so frames jitter by up to one physics step).
The camera sits at the CG (our choice). It sees r = p_marker - p_vehicle
(NED, m) when |r| <= max_range_m and r is within fov_half_deg of the body
down axis (so attitude matters; image bounds and marker size are not
modelled), unless the frame drops out. A vehicle resting on the deck has
its camera at deck level and sees nothing. A detection carries r plus white
Gaussian noise of sigma = sigma_m + sigma_per_m |r| on each NED axis (no
bias: our choice). One uniform draw per frame (dropout) and three normal
ones per detection come from a stream seeded with "<seed>/camera", so a run
is reproducible.

Gripper and objects: the magnet is at CG + R(q) (0, 0, offset_m) and is on
while its actuator channel is > 0.5 (NaN: off). With the magnet on and
nothing held, the first object (in config order) whose top is within
reach_horizontal_m (horizontally) and reach_vertical_m (vertically) of the
magnet attaches: it snaps under the magnet, top at the magnet point,
hanging straight down, and the vehicle's mass grows by its mass (inertia
and CG position are kept: our simplification). When the magnet goes off,
the object falls ballistically from there with the vehicle's CG velocity,
no drag, to the ground (z = 0; decks are not considered) and rests there:
no bounce, no slide. The magnet face is the vehicle's lowest point (on the
X8 it is at the gear's feet: the vehicle's contact clearance,
sim_bridge/dynamics/multirotor.py, is offset_m), and a held object's base is while it
is held (clearance offset_m + height_m): a vehicle that sinks with its
payload stands on it instead of pushing it into the ground (the clearance
is taken vertical: tilt is not considered). Otherwise
objects are not obstacles (nothing collides with them). An object released
below the ground rests at once where it is.
"""
from __future__ import annotations

import math
import random
from collections import namedtuple
from dataclasses import dataclass

from sim_bridge.dynamics.contact import GROUND, Surface
from vocab.frames import G, ned_to_body
from sim_bridge.table import Table
from sim_bridge.vehicle import GripperDef, VehicleDef

PATHS = ("straight", "curve")
CURVE_RADIUS_M = 15.0        # radius_m of a curve when not given
OBJECT_HEIGHT_M = 0.05       # an object's height_m when not given
PlatformState = namedtuple("PlatformState", "n e vn ve an ae heading yaw_rate yaw_accel")
DeckTouchdown = namedtuple("DeckTouchdown", "time_s v_down rel_pos_n rel_pos_e rel_vel_n rel_vel_e")
LandingTarget = namedtuple("LandingTarget", "time_usec x y z distance")   # measured r, NED m; |r| m
WorldSample = namedtuple("WorldSample", "platform_pos platform_vel gripper object_pos object_attached")


@dataclass(frozen=True)
class PlatformConfig:
    path: str = "straight"
    speed: float = 2.0
    start_ned: tuple = (0.0, 0.0)
    heading_deg: float = 0.0
    radius_m: float = math.inf
    start_s: float = 0.0
    ramp_s: float = 0.0
    deck_height_m: float = 0.5
    deck_size_m: tuple = (1.5, 1.5)


@dataclass(frozen=True)
class CameraConfig:
    rate_hz: float = 20.0
    sigma_m: float = 0.02
    sigma_per_m: float = 0.01
    fov_half_deg: float = 35.0
    max_range_m: float = 20.0
    dropout: float = 0.1


@dataclass(frozen=True)
class ObjectConfig:
    name: str
    position_ned: tuple
    mass_kg: float
    height_m: float = OBJECT_HEIGHT_M


@dataclass(frozen=True)
class WorldConfig:
    platform: PlatformConfig | None = None
    camera: CameraConfig | None = None
    objects: tuple = ()


# -- configuration ----------------------------------------------------------------------------

def parse_world(raw, source="world", prefix: str = "", vehicle: VehicleDef | None = None) -> WorldConfig:
    """A WorldConfig from a dict; ValueError names source and key. ``prefix`` ("world.") names the
    tables as a scenario file has them; ``vehicle`` (if given) must have a gripper for objects."""
    where = f"[{prefix[:-1]}] " if prefix else ""
    if not isinstance(raw, dict):
        raise ValueError(f"{source}: {where}expected a table, got {raw!r}")
    top = Table(raw, where, source)
    platform = _platform(_subtable(top, "platform", prefix)) if top.has("platform") else None
    if top.has("camera") and platform is None:
        top.fail("camera", "needs a platform (its marker is what the camera sees)")
    camera = None if platform is None else (
        _camera(_subtable(top, "camera", prefix)) if top.has("camera") else CameraConfig())
    objects = _objects(top, prefix)
    if objects and vehicle is not None and vehicle.gripper is None:
        top.fail("objects", f"vehicle {vehicle.name!r} has no [gripper] to pick them up")
    top.done()
    return WorldConfig(platform, camera, objects)


def _subtable(top: Table, key: str, prefix: str) -> Table:
    value = top.get(key)
    if not isinstance(value, dict):
        top.fail(key, "expected a table")
    return Table(value, f"[{prefix}{key}] ", top.source)


def _pair(t: Table, key: str, default: tuple, positive: bool = False) -> tuple:
    return t.vector(key, 2, positive) if t.has(key) else default


def _platform(t: Table) -> PlatformConfig:
    d = PlatformConfig()
    path = t.string("path", default=d.path, choices=PATHS)
    if path == "straight" and t.has("radius_m"):
        t.fail("radius_m", "only for path = 'curve'")
    radius = t.number("radius_m", signed=True, default=CURVE_RADIUS_M) if path == "curve" else math.inf
    if radius == 0:
        t.fail("radius_m", "must not be 0 (its sign gives the turn direction)")
    cfg = PlatformConfig(
        path=path, speed=t.number("speed", positive=False, default=d.speed),
        start_ned=_pair(t, "start_ned", d.start_ned),
        heading_deg=t.number("heading_deg", signed=True, default=d.heading_deg), radius_m=radius,
        start_s=t.number("start_s", positive=False, default=d.start_s),
        ramp_s=t.number("ramp_s", positive=False, default=d.ramp_s),
        deck_height_m=t.number("deck_height_m", default=d.deck_height_m),
        deck_size_m=_pair(t, "deck_size_m", d.deck_size_m, positive=True))
    t.done()
    return cfg


def _camera(t: Table) -> CameraConfig:
    d = CameraConfig()
    cfg = CameraConfig(
        rate_hz=t.number("rate_hz", default=d.rate_hz),
        sigma_m=t.number("sigma_m", positive=False, default=d.sigma_m),
        sigma_per_m=t.number("sigma_per_m", positive=False, default=d.sigma_per_m),
        fov_half_deg=t.number("fov_half_deg", default=d.fov_half_deg, maximum=90.0),
        max_range_m=t.number("max_range_m", default=d.max_range_m),
        dropout=t.number("dropout", positive=False, default=d.dropout, maximum=1.0))
    t.done()
    return cfg


def _objects(top: Table, prefix: str) -> tuple:
    raw = top.get("objects", [])
    if not isinstance(raw, list):
        top.fail("objects", "expected a list of tables")
    objects = []
    for i, item in enumerate(raw):
        where = f"[[{prefix}objects]] {i + 1} "
        if not isinstance(item, dict):
            raise ValueError(f"{top.source}: {where}expected a table, got {item!r}")
        t = Table(item, where, top.source)
        obj = ObjectConfig(name=t.string("name"), position_ned=t.vector("position_ned", 2),
                           mass_kg=t.number("mass_kg"),
                           height_m=t.number("height_m", positive=False, default=OBJECT_HEIGHT_M))
        t.done()
        if any(o.name == obj.name for o in objects):
            t.fail("name", f"{obj.name!r} used twice")
        objects.append(obj)
    return tuple(objects)


# -- models -----------------------------------------------------------------------------------

class Platform:
    """The moving deck: kinematics as an exact function of time, and a contact surface."""

    def __init__(self, cfg: PlatformConfig):
        self.cfg = cfg
        self.top_z = -cfg.deck_height_m            # the resting CG's z on the deck (terrain interface)
        self._h0 = math.radians(cfg.heading_deg)
        self._k = 0.0 if cfg.path == "straight" else 1.0 / cfg.radius_m     # curvature, 1/m; > 0 right
        n0, e0 = cfg.start_ned
        r = cfg.radius_m
        self._origin = (n0, e0) if self._k == 0.0 else (n0 - r * math.sin(self._h0), e0 + r * math.cos(self._h0))
        self._half = (0.5 * cfg.deck_size_m[0], 0.5 * cfg.deck_size_m[1])

    def travel(self, t: float) -> tuple[float, float, float]:
        """(distance along the path m, speed m/s, tangential acceleration m/s^2) at sim time t."""
        tau, v, ramp = t - self.cfg.start_s, self.cfg.speed, self.cfg.ramp_s
        if tau <= 0.0:
            return 0.0, 0.0, 0.0
        if tau >= ramp:
            return v * (tau - 0.5 * ramp), v, 0.0
        x = 2.0 * math.pi * tau / ramp
        return (v * (tau * tau / (2.0 * ramp) - ramp * (1.0 - math.cos(x)) / (4.0 * math.pi ** 2)),
                v * (tau / ramp - math.sin(x) / (2.0 * math.pi)), v / ramp * (1.0 - math.cos(x)))

    def state(self, t: float) -> PlatformState:
        """Deck centre position, velocity, acceleration (NE), heading, yaw rate and its derivative at time t."""
        s, v, a = self.travel(t)
        k = self._k
        heading = self._h0 + k * s
        c, sn = math.cos(heading), math.sin(heading)
        if k:   # on the circle about _origin (its centre)
            n, e = self._origin[0] + sn / k, self._origin[1] - c / k
        else:
            n, e = self._origin[0] + s * c, self._origin[1] + s * sn
        centripetal = v * v * k
        return PlatformState(n, e, v * c, v * sn, a * c - centripetal * sn, a * sn + centripetal * c,
                             heading, v * k, a * k)

    def marker(self, t: float) -> tuple[float, float, float]:
        st = self.state(t)
        return st.n, st.e, self.top_z

    def under(self, t: float, n: float, e: float) -> Surface:
        """The highest surface under the point (n, e) at time t: the deck inside its footprint, else the ground."""
        st = self.state(t)
        dn, de = n - st.n, e - st.e
        c, s = math.cos(st.heading), math.sin(st.heading)
        if abs(dn * c + de * s) > self._half[0] or abs(de * c - dn * s) > self._half[1]:
            return GROUND
        r, alpha = st.yaw_rate, st.yaw_accel
        return Surface(self.top_z, st.vn - r * de, st.ve + r * dn,
                       st.an - alpha * de - r * r * dn, st.ae + alpha * dn - r * r * de, r)


class Camera:
    """The vision computer's marker detections (see the module docstring)."""

    def __init__(self, cfg: CameraConfig, seed: int):
        self.cfg = cfg
        self._period_us = 1e6 / cfg.rate_hz
        self._next_us = 0.0
        self._cos_fov = math.cos(math.radians(cfg.fov_half_deg))
        self._rng = random.Random(f"{seed}/camera")

    def frame(self, time_usec: int, p, q, platform: Platform) -> LandingTarget | None:
        """The detection of the frame due now; None if no frame is due or the marker is not detected."""
        if time_usec < self._next_us:
            return None
        self._next_us += self._period_us
        cfg = self.cfg
        mn, me, md = platform.marker(time_usec / 1e6)
        rn, re, rd = mn - p[0], me - p[1], md - p[2]
        rng = math.sqrt(rn * rn + re * re + rd * rd)
        dropped = self._rng.random() < cfg.dropout
        # in the open cone: cos(angle to body down) > cos(fov), written without dividing by the range
        if dropped or rng > cfg.max_range_m or ned_to_body(q, rn, re, rd)[2] <= self._cos_fov * rng:
            return None
        sigma = cfg.sigma_m + cfg.sigma_per_m * rng
        gauss = self._rng.gauss
        x, y, z = rn + sigma * gauss(), re + sigma * gauss(), rd + sigma * gauss()
        return LandingTarget(time_usec, x, y, z, math.sqrt(x * x + y * y + z * z))


class Payload:
    """One magnetic object: resting on the ground, held by the magnet, or falling."""

    def __init__(self, cfg: ObjectConfig):
        self.cfg = cfg
        self.attached = False
        self._pos = (*cfg.position_ned, 0.0)    # base centre now (held or resting) or where it will land
        self._fall = None                       # (t0, p0, v0, t_land) while falling

    def position(self, t: float) -> tuple[float, float, float]:
        """Base centre (NED, m) at sim time t."""
        fall = self._fall
        if fall is None or t >= fall[3]:
            return self._pos
        tau = t - fall[0]
        (n, e, d), (vn, ve, vd) = fall[1], fall[2]
        return n + vn * tau, e + ve * tau, d + vd * tau + 0.5 * G * tau * tau

    def in_reach(self, t: float, magnet, gripper: GripperDef) -> bool:
        n, e, d = self.position(t)
        return (math.hypot(magnet[0] - n, magnet[1] - e) <= gripper.reach_horizontal_m
                and abs(magnet[2] - (d - self.cfg.height_m)) <= gripper.reach_vertical_m)

    def hold(self, magnet) -> None:
        """Hang under the magnet: top at the magnet point."""
        self._pos = (magnet[0], magnet[1], magnet[2] + self.cfg.height_m)
        self._fall = None

    def drop(self, t: float, v) -> None:
        """Fall from the held position with velocity v: d0 + vd tau + g tau^2 / 2 = 0 gives the landing."""
        n, e, d = self._pos
        d = min(d, 0.0)
        vn, ve, vd = v
        tau = (-vd + math.sqrt(vd * vd - 2.0 * G * d)) / G
        self._fall = (t, (n, e, d), (vn, ve, vd), t + tau)
        self._pos = (n + vn * tau, e + ve * tau, 0.0)


class Gripper:
    """The vehicle's magnet and the objects it can carry."""

    def __init__(self, gdef: GripperDef, objects, vehicle_mass: float):
        self.gdef = gdef
        self.objects = [Payload(o) for o in objects]
        self.held: Payload | None = None
        self.value = 0.0                        # the channel's last command
        self._vehicle_mass = vehicle_mass

    def _clearance(self) -> float:
        """The vehicle's lowest point below its CG: the magnet face, or the held object's base."""
        hang = self.gdef.offset_m + (self.held.cfg.height_m if self.held is not None else 0.0)
        return max(hang, 0.0)

    def magnet(self, body) -> tuple[float, float, float]:
        """The magnet point: CG + R(q) (0, 0, offset)."""
        (pn, pe, pd), (qw, qx, qy, qz), h = body.p, body.q, self.gdef.offset_m
        return (pn + 2 * (qx * qz + qw * qy) * h, pe + 2 * (qy * qz - qw * qx) * h,
                pd + (1 - 2 * (qx * qx + qy * qy)) * h)

    def step(self, t: float, body, controls) -> None:
        ch = self.gdef.channel
        self.value = float(controls[ch]) if ch < len(controls) else 0.0
        on = self.value > 0.5
        magnet = self.magnet(body)
        held = self.held
        if held is not None:
            held.hold(magnet)
            if not on:
                held.drop(t, body.v)
                held.attached, self.held = False, None
                body.set_mass(self._vehicle_mass)
                body.set_clearance(self._clearance())
        elif on:
            held = next((o for o in self.objects if o.in_reach(t, magnet, self.gdef)), None)
            if held is not None:
                held.hold(magnet)
                held.attached, self.held = True, held
                body.set_mass(self._vehicle_mass + held.cfg.mass_kg)
                body.set_clearance(self._clearance())


class World:
    """The configured world objects, stepped by the Simulation after each physics step."""

    def __init__(self, cfg: WorldConfig, vehicle: VehicleDef, seed: int):
        self.platform = Platform(cfg.platform) if cfg.platform else None      # the dynamics' terrain
        self.camera = Camera(cfg.camera, seed) if cfg.camera else None
        self.gripper = Gripper(vehicle.gripper, cfg.objects, vehicle.mass) if cfg.objects else None
        self.deck_touchdowns: list[DeckTouchdown] = []
        self._touchdowns_seen = 0

    def step(self, t: float, body, controls) -> None:
        if self.platform is not None and len(body.touchdowns) > self._touchdowns_seen:
            self._touchdown(body)
        if self.gripper is not None:
            self.gripper.step(t, body, controls)

    def _touchdown(self, body) -> None:
        """A touchdown happened this step; keep it if it ended on the deck (contact point above z = 0)."""
        self._touchdowns_seen = len(body.touchdowns)
        if not (body.on_ground and body.p[2] + body.clearance < 0.0):
            return
        td = body.touchdowns[-1]
        st = self.platform.state(td.time_s)
        self.deck_touchdowns.append(DeckTouchdown(td.time_s, td.v_down, body.p[0] - st.n, body.p[1] - st.e,
                                                  body.v[0] - st.vn, body.v[1] - st.ve))

    def landing_target(self, time_usec: int, body) -> LandingTarget | None:
        """The camera's detection if a frame is due now and sees the marker, else None."""
        return None if self.camera is None else self.camera.frame(time_usec, body.p, body.q, self.platform)

    def sample(self, t: float) -> WorldSample:
        """State for the truth log at sim time t (None for parts not configured)."""
        sample = WorldSample(None, None, None, None, None)
        if self.platform is not None:
            st = self.platform.state(t)
            sample = sample._replace(platform_pos=(st.n, st.e, self.platform.top_z), platform_vel=(st.vn, st.ve, 0.0))
        if self.gripper is not None:
            objects = self.gripper.objects
            sample = sample._replace(gripper=self.gripper.value, object_pos=tuple(o.position(t) for o in objects),
                                     object_attached=tuple(o.attached for o in objects))
        return sample
