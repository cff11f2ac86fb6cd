"""Six-degree-of-freedom fixed-wing aircraft from stability-axis coefficients (seed 001, Sec. II-III).

Frames and state as the multirotor's (sim_bridge/dynamics/multirotor.py): NED
world, FRD body, ``q`` body -> NED, ``omega = (p, q, r)``. The air-relative
velocity in body axes, ``(u, v, w) = R^T (v_ned - wind)``, gives

    V = |(u, v, w)|,   alpha = atan2(w, u),   beta = asin(v / V)

and the forces and moments of vocab/aero.py (seed 001's stability-axis
coefficient model, shared with the FCC's model-based control); the thrust
F_T acts along body x. Then m dv/dt = R(q) f_b + m g(h) e_down and
I domega/dt = Gamma - omega x I omega with the full inertia matrix, Ixz
included (seed 001 Eq. 1-3).
rho(h) and g(h) are the seed's (vocab/atmosphere.py), at the altitude
``alt0 - p_down`` (``alt0``: the ground's altitude AMSL) at the start of
each step.

Actuators, on the HIL_ACTUATOR_CONTROLS channels the vehicle file names:
- thrust: F_T = F_max u_thr (u_thr clamped to 0..1) through a first-order
  lag tau, integrated exactly over the step (the command is held);
- servos: the command -1..1 times ``sign`` and the position limit (a
  deflection, rad, trailing edge down positive), reached at no more than the
  rate limit -- so a deflection moves linearly within a step, and the RK4
  stages use it at t, t + dt/2 and t + dt. The servos are an aileron, an
  elevator and a rudder (PX4's +1 a positive roll/pitch/yaw torque with the
  signs the file gives), or two elevons (``[surfaces.elevon_left]``,
  ``[surfaces.elevon_right]``: a tailless wing), which act as an elevator
  of their mean deflection and an aileron of half their difference,
  delta_e = (delta_L + delta_R) / 2 and delta_a = (delta_L - delta_R) / 2
  (left trailing edge down and right up rolls right), no rudder. The
  aerodynamics see (delta_a, delta_e, delta_r) either way;
- thrust vectoring (``[nozzles]``, seed 000's fighter): two engines at
  (x_m, +-y_m, 0) FRD, each with half the thrust, their nozzles turned by a
  pitch angle p and a yaw angle y (channels per engine, position and rate
  limited as the servos): the engine's force (T/2) (cos p cos y, cos p sin y,
  -sin p) at its nozzle, and its moment r x F. The engines share the
  throttle channel (``[thrust] channel``), or each has its own
  (``[thrust] channels = [left, right]``: thrust magnitude per engine, as
  seed 000's Eq. 12 has it), each with half of ``max_n`` and the same lag;
  a motor_failure fault then names one engine.

Integration: one RK4 step of (v, q, omega) per call, position as in the
multirotor (p += h v0 + h^2/6 (k1 + k2 + k3)), quaternion renormalised.

Ground: with a ``[gear]`` table the aircraft stands, rolls, takes off and
lands on its wheels (sim_bridge/dynamics/gear.py: spring-damper struts,
rolling, braking and cornering friction, nose-wheel steering on the rudder
channel, wheel brakes on their own channel); it starts at rest on them, or
in the air (``start_level``: wings level at the model's own trim for a
speed and altitude, found by :func:`level_trim`). ``on_ground`` while a
wheel touches; each first contact after flight records a ``Touchdown``
with the CG's sink rate. A ``[belly]`` table instead (a wing without
wheels) makes the airframe's underside the contact: skid points sliding on
grass (gear.parse_belly). The CG itself reaching the ground (p_down >= 0:
a vehicle without either touching down) stops the aircraft there.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from scipy.optimize import fsolve

from sim_bridge.dynamics.contact import Touchdown
from sim_bridge.launch import HandLaunch
from sim_bridge.dynamics.gear import GearDef, gear_forces, parse_belly, parse_gear, rest_height
from sim_bridge.table import Table
from sim_bridge.vehicle import BatteryDef, override_battery
from vocab.aero import COEFFICIENTS, Geometry, air_angles, forces_and_moments
from vocab.atmosphere import air, gravity
from vocab.frames import ned_to_body, quat_from_euler, quat_to_euler

SURFACES = ("aileron", "elevator", "rudder")
ELEVONS = ("elevon_left", "elevon_right")
HIL_CONTROLS = 16


@dataclass(frozen=True)
class ControlSurface:
    channel: int
    max_rad: float
    rate_rad_s: float
    sign: float

    def command(self, deflection: float) -> float:
        """The HIL_ACTUATOR_CONTROLS value (-1..1) that sets this deflection (rad)."""
        return deflection / (self.sign * self.max_rad)


@dataclass(frozen=True)
class Nozzles:
    """Two vectoring nozzles: pitch and yaw servos per engine (left, right), their exits' body position."""
    pitch: tuple[ControlSurface, ControlSurface]
    yaw: tuple[ControlSurface, ControlSurface]
    x: float
    y: float

    @property
    def servos(self) -> tuple[ControlSurface, ...]:
        return (*self.pitch, *self.yaw)


def _nozzles(t: Table) -> Nozzles:
    """A [nozzles] table: pitch_channels, yaw_channels ([left, right]), max_deg, rate_deg_s, x_m, y_m."""
    limit, rate = math.radians(t.number("max_deg", maximum=60.0)), math.radians(t.number("rate_deg_s"))

    def pair(key):
        chans = t.get(key)
        if not (isinstance(chans, list) and len(chans) == 2 and all(isinstance(c, int) and 0 <= c < HIL_CONTROLS
                                                                    for c in chans)):
            t.fail(key, f"expected [left, right] channels 0..{HIL_CONTROLS - 1}, got {chans!r}")
        return tuple(ControlSurface(c, limit, rate, -1.0) for c in chans)   # +1: a positive torque (exits aft)
    n = Nozzles(pair("pitch_channels"), pair("yaw_channels"), t.number("x_m", signed=True), t.number("y_m"))
    t.done()
    return n


@dataclass(frozen=True)
class FixedWingDef:
    name: str
    mav_type: int
    mass: float
    inertia: tuple[float, float, float, float]     # Ixx, Iyy, Izz, Ixz (kg m^2)
    span: float
    chord: float
    area: float
    aero: dict
    max_thrust: float
    thrust_tau: float
    thrust_channel: int                       # the (first) engine's
    aileron: ControlSurface | None            # None on an elevon wing
    elevator: ControlSurface | None
    rudder: ControlSurface | None
    battery: BatteryDef = BatteryDef()        # the avionics' battery (the engines draw nothing from it)
    gear: GearDef | None = None
    elevons: tuple[ControlSurface, ControlSurface] | None = None
    start: dict | None = None                 # the start a simulation takes unless told otherwise ([start])
    nozzles: Nozzles | None = None            # thrust vectoring ([nozzles])
    engine_channels: tuple[int, ...] = ()     # one throttle per engine ([thrust] channels); () one for all
    gripper = None                            # no payload gripper on this class

    @property
    def servos(self) -> tuple[ControlSurface, ...]:
        """The surfaces the channels move: (left, right) elevons, or aileron, elevator, rudder."""
        return self.elevons or (self.aileron, self.elevator, self.rudder)

    def effective(self, deflections) -> tuple[float, float, float]:
        """(aileron, elevator, rudder) deflections (rad) the aerodynamics see for the servos' ones."""
        if self.elevons is None:
            return tuple(deflections)
        left, right = deflections
        return 0.5 * (left - right), 0.5 * (left + right), 0.0

    def servo_deflections(self, surfaces) -> tuple[float, ...]:
        """The servos' deflections that give the (aileron, elevator, rudder) ones (the inverse)."""
        if self.elevons is None:
            return tuple(surfaces)
        da, de, _ = surfaces
        return de + da, de - da

    @property
    def elevator_limit(self) -> float:
        """The largest elevator deflection (rad): the elevator's, or an elevon's."""
        return (self.elevons[0] if self.elevons else self.elevator).max_rad

    @property
    def throttles(self) -> tuple[int, ...]:
        """The throttle channels, one per separately throttled engine."""
        return self.engine_channels or (self.thrust_channel,)

    @property
    def n_motors(self) -> int:
        """Engines, as a motor_failure fault counts them: one per throttle channel."""
        return len(self.throttles)

    def rotor_power_coefficient(self, air_density: float) -> float:
        return 0.0


def _surface(surfaces: Table, name: str) -> ControlSurface:
    t = surfaces.table(name)
    sign = t.number("sign", signed=True)
    if sign not in (-1, 1):
        t.fail("sign", f"expected 1 or -1, got {sign!r}")
    s = ControlSurface(channel=t.integer("channel", minimum=0, maximum=HIL_CONTROLS - 1),
                       max_rad=math.radians(t.number("max_deg", maximum=90.0)),
                       rate_rad_s=math.radians(t.number("rate_deg_s")), sign=float(sign))
    t.done()
    return s


def parse_fixedwing(data: dict, path) -> FixedWingDef:
    """A FixedWingDef from a parsed vehicle file; ValueError names ``path`` and the bad field."""
    top = Table(data, "", path)
    if top.get("class") != "fixedwing":
        top.fail("class", f"expected 'fixedwing', got {data.get('class')!r}")
    mass, geometry, aero, thrust = (top.table(k) for k in ("mass", "geometry", "aero", "thrust"))
    inertia = tuple(mass.number(k) for k in ("ixx_kg_m2", "iyy_kg_m2", "izz_kg_m2")) + (
        mass.number("ixz_kg_m2", signed=True, default=0.0),)
    if inertia[0] * inertia[2] <= inertia[3] ** 2:
        mass.fail("ixz_kg_m2", "the inertia matrix is not positive definite (Ixx Izz <= Ixz^2)")
    surface_table = top.table("surfaces")
    if surface_table.has(ELEVONS[0]):
        surfaces = {name: None for name in SURFACES} | {"elevons": tuple(_surface(surface_table, n) for n in ELEVONS)}
    else:
        surfaces = {name: _surface(surface_table, name) for name in SURFACES}
    if "gear" in data and "belly" in data:
        top.fail("belly", "a vehicle has [gear] (wheels) or [belly] (skids), not both")
    contact = parse_gear(top.table("gear"), HIL_CONTROLS) if "gear" in data else (
        parse_belly(top.table("belly")) if "belly" in data else None)
    vdef = FixedWingDef(
        name=top.string("name"), mav_type=top.integer("mav_type", minimum=0),
        mass=mass.number("mass_kg"), inertia=inertia,
        span=geometry.number("span_m"), chord=geometry.number("chord_m"), area=geometry.number("area_m2"),
        aero={k: aero.number(k, signed=True, default=0.0) for k in COEFFICIENTS},
        max_thrust=thrust.number("max_n"), thrust_tau=thrust.number("tau_s"),
        **_throttles(thrust, "nozzles" in data),
        battery=override_battery(BatteryDef(), top.get("battery", {}), path),
        gear=contact, start=_start(top), nozzles=_nozzles(top.table("nozzles")) if "nozzles" in data else None,
        **surfaces)
    for t in (top, mass, geometry, aero, thrust, surface_table):
        t.done()
    channels = list(vdef.throttles) + [s.channel for s in vdef.servos] + (
        [s.channel for s in vdef.nozzles.servos] if vdef.nozzles else []) + (
        [vdef.gear.brake_channel] if vdef.gear and vdef.gear.brake_channel is not None else [])
    if len(set(channels)) != len(channels):
        top.fail("surfaces", f"two actuators share a channel: {channels}")
    return vdef


def _throttles(thrust: Table, vectoring: bool) -> dict:
    """``channel`` (one throttle) or, on a vehicle with [nozzles] (its two engines' positions),
    ``channels`` = [left, right]."""
    if not thrust.has("channels"):
        return {"thrust_channel": thrust.integer("channel", minimum=0, maximum=HIL_CONTROLS - 1)}
    chans = thrust.get("channels")
    if not vectoring or thrust.has("channel"):
        thrust.fail("channels", "one throttle per engine needs [nozzles] (the engines) and no 'channel'")
    if not (isinstance(chans, list) and len(chans) == 2 and all(
            isinstance(c, int) and not isinstance(c, bool) and 0 <= c < HIL_CONTROLS for c in chans)):
        thrust.fail("channels", f"expected [left, right] channels 0..{HIL_CONTROLS - 1}, got {chans!r}")
    return {"thrust_channel": chans[0], "engine_channels": tuple(chans)}


def _start(top: Table) -> dict | None:
    """The vehicle's own start (``[start]``: a hand launch or a held air start, sim_bridge/launch.py), checked."""
    if not top.has("start"):
        return None
    start = top.table("start")
    if start.string("launch", choices=("hand", "air")) == "hand":
        HandLaunch(start)
    else:
        for key in ("speed", "altitude"):
            start.number(key)
        start.number("heading_deg", signed=True, default=0.0)
        start.number("delay_s", positive=False, default=2.0)
    start.done()
    return dict(start.data)


def load_fixedwing(path: str | Path) -> FixedWingDef:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    return parse_fixedwing(data, path)


def level_trim(vdef: FixedWingDef, speed: float, alt: float, on_nozzles: bool | None = None):
    """(alpha rad, pitch control rad, thrust N) at which the full model flies wings level, straight and
    level at ``speed`` m/s and ``alt`` m AMSL in calm air: its own equilibrium, by scipy's root finder
    (the FCC has the seed's small-angle trim, fcc/fixedwing/trim.py). The pitch control is the
    elevator, or ``on_nozzles`` (default: on a vehicle with [nozzles]) both nozzles' pitch angle with
    the surfaces neutral -- seed 000's longitudinal inputs. ValueError where there is none."""
    body = FixedWing(vdef, alt0=alt)
    nozzles = vdef.nozzles is not None if on_nozzles is None else on_nozzles
    limit = vdef.nozzles.pitch[0].max_rad if nozzles else vdef.elevator_limit

    def residual(x):
        alpha, de, thrust = x
        q = quat_from_euler(0.0, alpha, 0.0)
        d = body._accel_and_rates((speed, 0.0, 0.0, *q, 0.0, 0.0, 0.0), (thrust,), (0.0, 0.0 if nozzles else de, 0.0),
                                  (0.0, 0.0, 0.0), body._air(), -math.inf, (de, de, 0.0, 0.0) if nozzles else None)
        return d[0], d[2], d[8]

    x, _, ok, msg = fsolve(residual, (0.02, -0.02 if not nozzles else 0.0, 0.2 * vdef.max_thrust), full_output=True)
    alpha, de, thrust = (float(v) for v in x)
    if ok != 1 or not 0.0 <= thrust <= vdef.max_thrust or abs(de) > limit:
        raise ValueError(f"{vdef.name}: no level trim at {speed:g} m/s, {alt:g} m ({msg.strip()})")
    return alpha, de, thrust


def _clamp(u: float, lo: float, hi: float) -> float:
    return lo if not u > lo else (hi if u > hi else u)     # NaN -> lo


def vectored(n: Nozzles, thrusts, angles):
    """(fx, fy, fz, l, m, n) body force and moment of the two engines' ``thrusts`` (left, right; N) through
    nozzles turned by ``angles`` = (pitch left, pitch right, yaw left, yaw right) rad, at (x, -y, 0) and
    (x, y, 0)."""
    out = [0.0] * 6
    for side, t, p, y in ((-1.0, thrusts[0], angles[0], angles[2]), (1.0, thrusts[1], angles[1], angles[3])):
        cp = math.cos(p)
        fx, fy, fz = t * cp * math.cos(y), t * cp * math.sin(y), -t * math.sin(p)
        rx, ry = n.x, side * n.y
        out[0] += fx
        out[1] += fy
        out[2] += fz
        out[3] += ry * fz
        out[4] += -rx * fz
        out[5] += rx * fy - ry * fx
    return out


def _move(servos, deflections, dt: float, controls):
    """The servos' deflections at the end of the step: towards the commanded ones at most at the rate limit."""
    out = []
    for s, now in zip(servos, deflections):
        cmd = controls[s.channel]
        goal = 0.0 if math.isnan(cmd) else s.sign * s.max_rad * _clamp(cmd, -1.0, 1.0)   # NaN: centred
        step = s.rate_rad_s * dt
        out.append(goal if abs(goal - now) <= step else now + math.copysign(step, goal - now))
    return tuple(out)


class FixedWing:
    """A fixed-wing aircraft of a :class:`FixedWingDef`; call :meth:`step` once per physics tick."""

    def __init__(self, vdef: FixedWingDef, alt0: float = 0.0, atmosphere=None):
        """``atmosphere``: (density kg/m^3, gravity m/s^2) held whatever the height -- seed 000's model's
        assumption, for its experiment (sitl/experiments/gain_scheduled.py); None: the seed's rho(h), g(h)."""
        self.vehicle = vdef
        self.alt0 = float(alt0)
        self._atmosphere = atmosphere
        ixx, iyy, izz, ixz = vdef.inertia
        self._det = ixx * izz - ixz * ixz
        self._m_inv = 1.0 / vdef.mass
        self._geometry = Geometry(vdef.span, vdef.chord, vdef.area)
        self.touchdowns: list[Touchdown] = []
        self.t = 0.0
        self._factors = (1.0,) * vdef.n_motors      # motor_failure faults' thrust factors, per engine
        self._wheels = (0.0, 0.0)     # (steering rad, brake 0..1), held over a step
        self.crashed = False
        gear = vdef.gear
        self._gear_reach = max(math.sqrt(w.x * w.x + w.y * w.y + w.z * w.z) for w in gear.wheels) if gear else 0.0
        self.reset()

    def rest_position(self):
        """Where the aircraft stands at rest (NED): on its wheels, or on the ground without gear."""
        gear = self.vehicle.gear
        return (0.0, 0.0, -rest_height(gear, self.vehicle.mass, gravity(self.alt0)) if gear else 0.0)

    def reset(self, position=None, velocity=(0.0, 0.0, 0.0), q=(1.0, 0.0, 0.0, 0.0),
              omega=(0.0, 0.0, 0.0), thrust: float = 0.0, surfaces=(0.0, 0.0, 0.0), nozzle=(0.0,) * 4) -> None:
        """Set the state: ``thrust`` in N, ``surfaces`` (aileron, elevator, rudder) deflections in rad,
        ``nozzle`` the nozzles' (pitch left, right, yaw left, right) angles in rad."""
        n = math.sqrt(sum(c * c for c in q))
        self.q = tuple(c / n for c in q)
        position = self.rest_position() if position is None else position
        self.p, self.v = tuple(map(float, position)), tuple(map(float, velocity))
        self.omega = tuple(map(float, omega))
        self.thrust = thrust
        self.surfaces = tuple(map(float, surfaces))
        self.servos = self.vehicle.servo_deflections(self.surfaces)
        self.nozzle = tuple(map(float, nozzle))
        self.on_ground = self.p[2] >= 0.0 or self._gear(self.p[2], self._state())[1]
        self.accel_ned = self._accel_and_rates(self._state(), self.engines, self.surfaces, (0.0, 0.0, 0.0),
                                               self._air(), self.p[2], self.nozzle)[:3]

    def start_level(self, speed: float, alt: float, heading: float = 0.0) -> tuple[float, float]:
        """Put the aircraft at ``alt`` m AMSL (over ground at ``alt0``), flying level at ``speed`` m/s on
        ``heading`` rad at its trim (:func:`level_trim`), thrust spooled and the pitch control set (the
        elevator, or a thrust-vectoring vehicle's nozzles); returns the (pitch command -1..1, throttle 0..1)
        that holds it there."""
        alpha, de, thrust = level_trim(self.vehicle, speed, alt)
        veh = self.vehicle
        nozzles = veh.nozzles is not None
        self.reset(position=(0.0, 0.0, self.alt0 - alt), velocity=(speed * math.cos(heading), speed * math.sin(heading),
                                                                   0.0),
                   q=quat_from_euler(0.0, alpha, heading), thrust=thrust, surfaces=(0.0, 0.0 if nozzles else de, 0.0),
                   nozzle=(de, de, 0.0, 0.0) if nozzles else (0.0,) * 4)
        servo = veh.nozzles.pitch[0] if nozzles else veh.elevons[0] if veh.elevons else veh.elevator
        return servo.command(de), thrust / veh.max_thrust

    # -- public per-tick interface -------------------------------------------------

    def step(self, dt: float, controls, wind_ned) -> None:
        """Advance by ``dt`` with the actuator channels ``controls`` held, in the given wind."""
        veh = self.vehicle
        thr_mid, thr_end = self._spool(dt, controls)
        sv1 = _move(veh.servos, self.servos, dt, controls)
        nz0 = self.nozzle
        nz1 = _move(veh.nozzles.servos, nz0, dt, controls) if veh.nozzles else nz0
        self._nozzle_stages = (nz0, tuple(0.5 * (a + b) for a, b in zip(nz0, nz1)), nz1)
        sf0, sf1 = self.surfaces, veh.effective(sv1)
        sf_mid = tuple(0.5 * (a + b) for a, b in zip(sf0, sf1))
        self.t += dt
        gear = veh.gear
        if gear is not None:
            steer = controls[veh.rudder.channel] if veh.rudder is not None and gear.steer_max else 0.0
            brake = controls[gear.brake_channel] if gear.brake_channel is not None else 0.0
            self._wheels = (gear.steer_max * _clamp(steer, -1.0, 1.0) if steer == steer else 0.0,
                            _clamp(brake, 0.0, 1.0))
        if not self.crashed:
            self._fly(dt, (self.engines, thr_mid, thr_end), (sf0, sf_mid, sf1), wind_ned)
        self.engines, self.servos, self.surfaces, self.nozzle = thr_end, sv1, sf1, nz1

    @property
    def thrust(self) -> float:
        """The engines' total thrust (N)."""
        return sum(self.engines)

    @thrust.setter
    def thrust(self, total: float) -> None:
        """Set every engine to its share of ``total`` N."""
        n = self.vehicle.n_motors
        self.engines = (float(total) / n,) * n

    def set_thrust_factors(self, factors) -> None:
        """Scale each engine's thrust (motor_failure faults: 0 a flame-out, 0.5 half thrust)."""
        self._factors = tuple(float(f) for f in factors)

    def rotor_thrusts(self):
        return ()

    def specific_force_body(self):
        """What an ideal accelerometer reads: R^T (a - g), m/s^2 FRD."""
        an, ae, ad = self.accel_ned
        return ned_to_body(self.q, an, ae, ad - self._air()[1])

    def euler(self):
        return quat_to_euler(self.q)

    def air_data(self, wind_ned):
        """(V m/s, alpha rad, beta rad) of the air-relative velocity now."""
        return air_angles(*ned_to_body(self.q, self.v[0] - wind_ned[0], self.v[1] - wind_ned[1],
                                       self.v[2] - wind_ned[2]))

    # -- actuators -------------------------------------------------------------------

    def _spool(self, dt: float, controls):
        """Each engine's thrust at dt/2 and dt: the exact first-order lag towards its share of F_max u_thr (held)."""
        veh = self.vehicle
        share = veh.max_thrust / veh.n_motors
        half, full = math.exp(-0.5 * dt / veh.thrust_tau), math.exp(-dt / veh.thrust_tau)
        mid, end = [], []
        for now, factor, ch in zip(self.engines, self._factors, veh.throttles):
            target = factor * share * _clamp(controls[ch], 0.0, 1.0)
            mid.append(target + (now - target) * half)
            end.append(target + (now - target) * full)
        return tuple(mid), tuple(end)

    # -- model -----------------------------------------------------------------------

    def _state(self):
        return (*self.v, *self.q, *self.omega)

    def _air(self):
        if self._atmosphere is not None:
            return self._atmosphere
        h = self.alt0 - self.p[2]
        return air(h).density, gravity(h)

    def _gear(self, p_down, s):
        """The wheels' body force and moment at stage state ``s`` and height ``p_down``, and their contact."""
        if self.vehicle.gear is None:
            return (0.0,) * 6, False
        return gear_forces(self.vehicle.gear, p_down, s[:3], s[3:7], s[7:], *self._wheels)

    def _accel_and_rates(self, s, engines, surfaces, wind, atmosphere, p_down, nozzle=None):
        """Time derivative of the 10-state (v, q, omega), seed 001 Eq. 1-3 with the forces above (and the
        wheels', the CG ``p_down`` m below the runway); ``engines``: their thrusts (N); ``nozzle``: the
        vectoring angles (None: along x)."""
        vn, ve, vd, qw, qx, qy, qz, p, q, r = s
        rho, g = atmosphere
        fx, fy, fz, mx, my, mz = forces_and_moments(
            self.vehicle.aero, self._geometry, ned_to_body((qw, qx, qy, qz), vn - wind[0], ve - wind[1], vd - wind[2]),
            (p, q, r), surfaces, rho)
        if self.vehicle.gear is not None and p_down > -self._gear_reach:
            wheels = self._gear(p_down, s)[0]
            fx, fy, fz, mx, my, mz = (a + b for a, b in zip((fx, fy, fz, mx, my, mz), wheels))
        if self.vehicle.nozzles is None or nozzle is None:
            fx += sum(engines)
        else:
            pair = engines if len(engines) == 2 else (0.5 * engines[0],) * 2      # one throttle: half each
            fx, fy, fz, mx, my, mz = (a + b for a, b in zip((fx, fy, fz, mx, my, mz),
                                                            vectored(self.vehicle.nozzles, pair, nozzle)))
        m_inv = self._m_inv
        # R(q) f_b / m + g e_down
        an = ((1 - 2 * (qy * qy + qz * qz)) * fx + 2 * (qx * qy - qw * qz) * fy + 2 * (qx * qz + qw * qy) * fz) * m_inv
        ae = (2 * (qx * qy + qw * qz) * fx + (1 - 2 * (qx * qx + qz * qz)) * fy + 2 * (qy * qz - qw * qx) * fz) * m_inv
        ad = (2 * (qx * qz - qw * qy) * fx + 2 * (qy * qz + qw * qx) * fy + (1 - 2 * (qx * qx + qy * qy)) * fz) * m_inv + g
        ixx, iyy, izz, ixz = self.vehicle.inertia
        hx, hy, hz = ixx * p - ixz * r, iyy * q, izz * r - ixz * p          # I omega
        rx, ry, rz = mx - (q * hz - r * hy), my - (r * hx - p * hz), mz - (p * hy - q * hx)
        return (an, ae, ad,
                -0.5 * (qx * p + qy * q + qz * r), 0.5 * (qw * p + qy * r - qz * q),
                0.5 * (qw * q + qz * p - qx * r), 0.5 * (qw * r + qx * q - qy * p),
                (izz * rx + ixz * rz) / self._det, ry / iyy, (ixz * rx + ixx * rz) / self._det)

    def _fly(self, h, thrusts, surfaces, wind):
        """One RK4 step; the inputs at t, t + h/2 (both middle stages) and t + h. The stages' heights
        (for the wheels) are RK4's own for dp/dt = v: p0 + c h v(previous stage)."""
        atmosphere = self._air()
        s = self._state()
        nz = self._nozzle_stages if self.vehicle.nozzles else (None, None, None)

        def deriv(state, stage, p_down):
            return self._accel_and_rates(state, thrusts[stage], surfaces[stage], wind, atmosphere, p_down, nz[stage])
        pd0 = self.p[2]
        k1 = deriv(s, 0, pd0)
        s2 = [a + 0.5 * h * b for a, b in zip(s, k1)]
        k2 = deriv(s2, 1, pd0 + 0.5 * h * s[2])
        s3 = [a + 0.5 * h * b for a, b in zip(s, k2)]
        k3 = deriv(s3, 1, pd0 + 0.5 * h * s2[2])
        k4 = deriv([a + h * b for a, b in zip(s, k3)], 2, pd0 + h * s3[2])
        h6 = h / 6.0
        vn, ve, vd, qw, qx, qy, qz, p, q, r = [a + h6 * (b + 2.0 * (c + d) + e)
                                               for a, b, c, d, e in zip(s, k1, k2, k3, k4)]
        pn, pe, pd = (x0 + h * v0 + h * h6 * (a + b + c)
                      for x0, v0, a, b, c in zip(self.p, self.v, k1[:3], k2[:3], k3[:3]))
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        self.q = (qw * n, qx * n, qy * n, qz * n)
        self.omega = (p, q, r)
        self.v = (vn, ve, vd)
        self.accel_ned = deriv(self._state(), 2, pd)[:3]
        if pd >= 0.0:
            if not self.on_ground:
                self.touchdowns.append(Touchdown(self.t, vd))
            self.on_ground = self.crashed = True
            pd, self.v, self.omega, self.accel_ned = 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        elif self.vehicle.gear is not None:
            touching = self._gear(pd, self._state())[1]
            if touching and not self.on_ground:
                self.touchdowns.append(Touchdown(self.t, vd))
            self.on_ground = touching
        self.p = (pn, pe, pd)
