"""What a fixed-wing airframe file tells the FCC (``[aircraft]`` of fcc/airframes/<name>.toml).

The controller's model of the aircraft -- mass, inertia, geometry, the stability-axis
coefficients of vocab/aero.py, the engine -- which controller flies it, and where its actuators
are: aileron, elevator and rudder as HIL_ACTUATOR_CONTROLS channels with their deflection limits
and the sign that turns a deflection (rad, trailing edge down) into PX4's command (+1 = a
positive torque), the throttle and the wheel brakes. It is the FCC's knowledge, which may differ
from the simulator's truth (sim_bridge/vehicles/<name>.toml), as a real aircraft's data sheet does.

    [aircraft]
    controller = "backstepping"   # seed 001's cascade (default), or "pid": seed 002's loops
    mass_kg = 2835.0
    inertia_kg_m2 = [ixx, iyy, izz, ixz]
    span_m = 10.3; chord_m = 1.67; area_m2 = 16.9
    max_thrust_n = 25400.0; thrust_tau_s = 1.0
    [aircraft.aero]      C_L0 = 0.2 ...   (vocab.aero.COEFFICIENTS; missing = 0)
    [aircraft.channels]  aileron = [channel, max_deg, sign]; elevator; rudder; throttle = ch; brake = ch

The brakes are optional (a vehicle without wheels). A tailless wing names two elevons instead of
the three surfaces (``elevon_left``, ``elevon_right``, each [channel, max_deg, sign]; no rudder). Its aileron,
elevator and rudder are then virtual: channel None, an elevon's limit, and the sign that makes
+1 a positive torque by the model's own C_lda and C_mde; fcc/fixedwing/mixer.py mixes them into
the elevons (delta_L = delta_e + delta_a, delta_R = delta_e - delta_a, trailing edge down: the
simulator's convention, sim_bridge/dynamics/fixedwing.py).

Thrust vectoring (seed 000's fighter): ``[aircraft.nozzles]`` ``pitch = [left, right]``, ``yaw = [left,
right]`` channels, ``max_deg`` and ``sign`` (+1 on a channel a positive torque for sign -1, as the
simulator's nozzles: a nozzle's angle p gives the force -T sin p at the exit, aft of the CG); a
throttle per engine is ``throttle = [left, right]``. Such an airframe pitches and yaws on its
nozzles; its elevons roll (fcc/fixedwing/mixer.py). Its controller ``gainsched`` (seed 000's gain
schedule, fcc/fixedwing/gain_scheduled.py) loads ``schedule`` (the paper's: the pitch held at the
nominal trim's) and ``schedule_trims`` (true trims), files of vocab/gain_schedule.py's format
beside the airframe file, written by ``gcs design gainsched``.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

from fcc.fixedwing.backstepping import Airframe as Model
from vocab import gain_schedule
from vocab.aero import COEFFICIENTS, Geometry

SURFACES = ("aileron", "elevator", "rudder")
ELEVONS = ("elevon_left", "elevon_right")
CONTROLLERS = ("backstepping", "pid", "gainsched")
CHANNELS = 16


@dataclass(frozen=True)
class Surface:
    channel: int | None          # None: a virtual surface (an elevon wing's aileron, elevator, rudder)
    max_rad: float
    sign: float

    def command(self, deflection: float) -> float:
        """The -1..1 output that sets ``deflection`` (rad)."""
        return max(-1.0, min(1.0, deflection / (self.sign * self.max_rad)))


@dataclass(frozen=True)
class Aircraft:
    model: Model
    surfaces: tuple[Surface, Surface, Surface]     # aileron, elevator, rudder
    throttle_channel: int
    brake_channel: int | None
    elevons: tuple[Surface, Surface] | None = None
    controller: str = "backstepping"
    nozzles: tuple | None = None        # ((pitch left, right), (yaw left, right)) Surfaces: thrust vectoring
    throttle_channels: tuple = ()       # one per engine; () the one throttle_channel
    schedules: tuple = ()               # (the paper's, true trims) GainSchedules, for "gainsched"

    @property
    def throttles(self) -> tuple[int, ...]:
        return self.throttle_channels or (self.throttle_channel,)

    @property
    def channels(self) -> list[int]:
        """Every output channel in use."""
        servos = [*(self.elevons or self.surfaces), *(s for pair in self.nozzles or () for s in pair)]
        return [c for c in (*self.throttles, self.brake_channel, *(s.channel for s in servos)) if c is not None]

    @property
    def n_outputs(self) -> int:
        return 1 + max(self.channels)


def _num(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def parse_aircraft(doc, fail, folder: str = ".") -> Aircraft:
    """An Aircraft from the ``[aircraft]`` table; ``fail(msg)`` raises the loader's error; ``folder``: where
    the airframe file is (its schedules are beside it)."""
    if not isinstance(doc, dict):
        fail("a fixed-wing airframe needs an [aircraft] table")

    def number(key, table=doc, where="aircraft", positive=True):
        value = table.get(key)
        if not _num(value) or (positive and not value > 0):
            fail(f"{where}.{key}: expected a {'positive ' if positive else ''}number, got {value!r}")
        return float(value)

    inertia = doc.get("inertia_kg_m2")
    if not (isinstance(inertia, list) and len(inertia) == 4 and all(map(_num, inertia))):
        fail(f"aircraft.inertia_kg_m2: expected [ixx, iyy, izz, ixz], got {inertia!r}")
    aero = doc.get("aero", {})
    unknown = sorted(set(aero) - set(COEFFICIENTS)) if isinstance(aero, dict) else ["(not a table)"]
    if unknown:
        fail(f"aircraft.aero: unknown coefficients {unknown}")
    coefficients = {k: number(k, aero, "aircraft.aero", positive=False) if k in aero else 0.0 for k in COEFFICIENTS}
    channels = doc.get("channels")
    if not isinstance(channels, dict):
        fail("aircraft.channels: expected a table of the actuator channels")
    controller = doc.get("controller", "backstepping")
    if controller not in CONTROLLERS:
        fail(f"aircraft.controller: expected one of {', '.join(CONTROLLERS)}, got {controller!r}")
    elevons = None
    if ELEVONS[0] in channels:
        elevons = tuple(_surface(channels, name, fail) for name in ELEVONS)
        surfaces = _virtual(elevons[0].max_rad, coefficients)
    else:
        surfaces = tuple(_surface(channels, name, fail) for name in SURFACES)
    throttles = channels.get("throttle")
    throttles = tuple(_channel(c, "aircraft.channels.throttle", fail)
                      for c in (throttles if isinstance(throttles, list) and len(throttles) == 2 else [throttles]))
    brake = None if "brake" not in channels else _channel(channels.get("brake"), "aircraft.channels.brake", fail)
    nozzles = _nozzles(doc["nozzles"], fail) if "nozzles" in doc else None
    extra = {"nozzles": nozzles, "throttle_channels": throttles if len(throttles) == 2 else (),
             "schedules": _schedules(doc, folder, fail) if controller == "gainsched" else ()}
    if controller == "gainsched" and nozzles is None:
        fail("aircraft.controller: 'gainsched' flies the pitch on the nozzles: the airframe needs [aircraft.nozzles]")
    aircraft = Aircraft(None, surfaces, throttles[0], brake, elevons, controller, **extra)
    used = aircraft.channels
    if len(set(used)) != len(used):
        fail(f"aircraft.channels: two actuators share a channel: {used}")
    model = Model(coefficients, Geometry(number("span_m"), number("chord_m"), number("area_m2")), number("mass_kg"),
                  tuple(float(v) for v in inertia), number("max_thrust_n"), number("thrust_tau_s"),
                  tuple(s.max_rad for s in surfaces))
    return Aircraft(model, surfaces, throttles[0], brake, elevons, controller, **extra)


def _nozzles(t, fail) -> tuple:
    """((pitch left, right), (yaw left, right)) Surfaces from [aircraft.nozzles]."""
    if not (isinstance(t, dict) and _num(t.get("max_deg")) and 0 < t["max_deg"] <= 60 and t.get("sign") in (1, -1)):
        fail("aircraft.nozzles: expected pitch = [l, r], yaw = [l, r], max_deg in (0, 60] and sign +1 or -1")
    limit, sign = math.radians(t["max_deg"]), float(t["sign"])

    def pair(key):
        chans = t.get(key)
        if not (isinstance(chans, list) and len(chans) == 2):
            fail(f"aircraft.nozzles.{key}: expected [left, right] channels, got {chans!r}")
        return tuple(Surface(_channel(c, f"aircraft.nozzles.{key}", fail), limit, sign) for c in chans)
    return pair("pitch"), pair("yaw")


def _schedules(doc, folder: str, fail) -> tuple:
    """The gain schedules the airframe names (``schedule``, ``schedule_trims``), loaded and checked."""
    out = []
    for key in ("schedule", "schedule_trims"):
        name = doc.get(key)
        if not isinstance(name, str):
            fail(f"aircraft.{key}: the gain-schedule file ('gcs design gainsched -o FILE') is needed, got {name!r}")
        try:
            out.append(gain_schedule.load(os.path.join(folder, name)))
        except ValueError as exc:
            fail(f"aircraft.{key}: {exc}")
    return tuple(out)


def _virtual(max_rad: float, c: dict) -> tuple[Surface, Surface, Surface]:
    """An elevon wing's aileron, elevator and rudder: +1 a positive torque by the model's C_lda, C_mde."""
    return (Surface(None, max_rad, 1.0 if c["C_lda"] >= 0.0 else -1.0),
            Surface(None, max_rad, 1.0 if c["C_mde"] >= 0.0 else -1.0), Surface(None, max_rad, 1.0))


def _channel(value, where, fail) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < CHANNELS:
        fail(f"{where}: expected a channel 0..{CHANNELS - 1}, got {value!r}")
    return value


def _surface(channels, name, fail) -> Surface:
    spec = channels.get(name)
    if not (isinstance(spec, list) and len(spec) == 3 and all(map(_num, spec))):
        fail(f"aircraft.channels.{name}: expected [channel, max_deg, sign], got {spec!r}")
    channel, max_deg, sign = spec
    if not 0 < max_deg <= 90 or sign not in (1, -1):
        fail(f"aircraft.channels.{name}: max_deg must be in (0, 90] and sign +1 or -1, got {spec!r}")
    return Surface(_channel(channel, f"aircraft.channels.{name}", fail), math.radians(max_deg), float(sign))
