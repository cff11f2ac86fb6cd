"""Lockstep simulation: vehicle dynamics + wind + sensors behind one small API.

The network server drives it as::

    sim = Simulation("quad_x", env={...}, sensors={...}, seed=0, battery={...}, faults=[...], world={...})
    send(sim.sensor_sample()); g = sim.gps_sample(); g and send(g)       # t = 0
    on each HIL_ACTUATOR_CONTROLS:
        sim.step(controls)
        send(sim.sensor_sample()); g = sim.gps_sample(); g and send(g)
        v = sim.landing_target(); v and send_to_vision_port(v)
        b = sim.battery_sample(); b and send(b)
        send(sim.truth()) at its own rate

``sensor_sample`` and ``gps_sample`` are called exactly once per step, in that
order (``gps_sample`` also feeds the GPS delay line). Time starts at 0 and
advances by 1/rate_hz per step; ``time_usec = round(n * 1e6 / rate_hz)``. The
wind is evaluated once per step at the step's start time and held over it.
Seeds: the environment and the sensors draw from streams named after
``seed`` (see their modules), so one seed reproduces the whole run.

Battery (sim_bridge/battery.py): the vehicle's ``[battery]`` table, with the
``battery`` dict's fields overriding it (e.g. ``{"initial_soc": 0.3}``); air
density ISA at the home altitude. It is updated every round(rate_hz /
BATTERY_UPDATE_HZ) steps (10 at 250 Hz) with the rotor thrusts of that
instant, and ``battery_sample`` returns a sample every round(rate_hz /
BATTERY_REPORT_HZ) steps (t = 0 included), else None.

Faults (sim_bridge/faults.py): ``faults`` is a list of fault tables (or
Faults); ``inject_fault`` adds one at run time. ``step`` compares the new
time with the next event time only; at an event the active faults' combined
effects are set on the sensors, rotors, wind and battery, and the event is
appended to ``fault_events`` as (time s, text). With no fault active,
``sensor_sample`` and ``gps_sample`` cost one attribute test more.

World (sim_bridge/world.py): ``world`` is a world dict (platform, camera,
objects) or None. A platform is the dynamics' terrain (its deck is a contact
surface); after each physics step the world records deck touchdowns and
steps the gripper, which reads its channel of ``controls``.
``landing_target`` is called once per step, after ``gps_sample``, and
returns the camera's detection when a frame is due and sees the marker.
With no world, ``step`` costs one attribute test more.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from sim_bridge.battery import Battery, BatterySample, isa_density
from sim_bridge.dynamics import make_body
from sim_bridge.dynamics.fixedwing import FixedWingDef
from sim_bridge.launch import AirHold, HandLaunch
from sim_bridge.environment import Environment
from sim_bridge.faults import Fault, FaultSchedule, SensorFaults
from sim_bridge.sensors import GpsSample, SensorSample, Sensors
from sim_bridge.table import Table
from sim_bridge.vehicle import VehicleDef, load_vehicle, override_battery
from sim_bridge.world import LandingTarget, World, parse_world
from vocab.geodesy import DEFAULT_HOME, ned_to_geodetic

__all__ = ["Simulation", "SensorSample", "GpsSample", "TruthSample", "BatterySample"]

BATTERY_UPDATE_HZ = 25.0    # chosen: 2.5x the report rate; an update costs ~5 us, ~0.5 us per step
BATTERY_REPORT_HZ = 10.0    # BATTERY_STATUS rate, as a power module's


@dataclass(slots=True)
class TruthSample:
    """One HIL_STATE_QUATERNION worth of ground truth, SI units (the server converts)."""

    time_usec: int
    q: tuple
    p: float
    q_rate: float
    r: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    pos_ned: tuple
    vel_ned: tuple
    accel_ned: tuple
    airspeed: float


class Simulation:
    """One vehicle in one environment with its sensors, stepped in lockstep at ``rate_hz``."""

    def __init__(self, vehicle: str | VehicleDef = "quad_x", env: dict | None = None,
                 sensors: dict | None = None, seed: int = 0, rate_hz: float = 250.0,
                 home=DEFAULT_HOME, battery: dict | None = None, faults=(), world: dict | None = None,
                 start: dict | None = None):
        """``start``: a fixed-wing's in-air start, {"speed": m/s, "altitude": m above home,
        "heading_deg": deg} -- flying level at its trim (sim_bridge/dynamics/fixedwing.py); with
        "launch": "air", held there until the autopilot has been armed "delay_s" (sim_bridge/launch.py) --,
        or its hand launch, {"launch": "hand", "speed": m/s, ...}."""
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        self.vehicle = vehicle if isinstance(vehicle, (VehicleDef, FixedWingDef)) else load_vehicle(vehicle)
        self.world = World(parse_world(world, vehicle=self.vehicle), self.vehicle, seed) if world else None
        self.body = make_body(self.vehicle, self.world and self.world.platform, home[2])
        self.start_commands = None      # (elevator, throttle) commands holding an in-air start's trim
        self.launch = None              # a hand launch (sim_bridge/launch.py) until the aircraft flies free
        self.armed = False              # the autopilot's armed flag (its HIL_ACTUATOR_CONTROLS mode)
        start = start or getattr(self.vehicle, "start", None)
        if start:
            self._start_in_air(start, home[2])
        self.seed = seed
        self.env = Environment(env, seed)
        self.sensors = Sensors(sensors, seed, home, rate_hz)
        self.rate_hz = float(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.steps = 0
        self.time_usec = 0
        self.battery = Battery(override_battery(self.vehicle.battery, battery), self.vehicle,
                               isa_density(self.sensors.home[2]))
        self._battery_every = max(1, round(self.rate_hz / BATTERY_UPDATE_HZ))
        self._report_every = max(1, round(self.rate_hz / BATTERY_REPORT_HZ))
        self._next_battery_step = self._battery_every
        self._next_report_step = 0
        self.faults = FaultSchedule(faults, self.vehicle.n_motors)
        self.fault_events: list[tuple[float, str]] = []
        self._sensor_faults = SensorFaults(seed, self.sensors.home)
        self._faulted_sensors = False
        self._calm_wind = (self.env.wind_speed, self.env.wind_dir_deg)
        self._next_fault_us = self.faults.next_event_us(-1)
        if self._next_fault_us <= 0:
            self._apply_faults()
        self.wind = self.env.wind_ned(0.0, self.body.p)

    def _start_in_air(self, start: dict, ground_alt: float) -> None:
        if not isinstance(self.vehicle, FixedWingDef):
            raise ValueError(f"start: an in-air start is for fixed-wing vehicles, not {self.vehicle.name!r}")
        t = Table(start, "start ", "start")
        launch = t.string("launch", default="", choices=("", "hand", "air"))
        if launch == "hand":
            self.launch = HandLaunch(t)
            t.done()
            self.launch.place(self.body)
            return
        speed, height = t.number("speed"), t.number("altitude")
        heading = math.radians(t.number("heading_deg", signed=True, default=0.0))
        delay = t.number("delay_s", positive=False, default=2.0) if launch == "air" else None
        t.done()
        self.start_commands = self.body.start_level(speed, ground_alt + height, heading)
        if launch == "air":
            self.launch = AirHold(self.body, delay)

    def step(self, controls) -> None:
        """Advance one IMU period with actuator controls (>= n_motors floats in 0..1; of the rest only
        a world's gripper channel is read)."""
        body = self.body
        if len(controls) < self.vehicle.n_motors:
            raise ValueError(f"{len(controls)} controls for {self.vehicle.n_motors} motors")
        body.step(self.dt, controls, self.wind)
        if self.launch is not None:
            self.launch.constrain(body, self.armed)
        self.steps += 1
        self.time_usec = round(self.steps * 1e6 / self.rate_hz)
        if self.world is not None:
            self.world.step(body.t, body, controls)
        if self.steps >= self._next_battery_step:
            self._next_battery_step += self._battery_every
            self.battery.update(body.rotor_thrusts(), self._battery_every * self.dt)
        if self.time_usec >= self._next_fault_us:
            self._apply_faults()
        self.wind = self.env.wind_ned(self.steps * self.dt, body.p, self.airspeed())

    def inject_fault(self, fault: dict | Fault) -> Fault:
        """Schedule a fault now (at_s omitted: this instant, applied to this instant's samples)."""
        fault = self.faults.add(fault, self.time_usec, source="inject_fault")
        if fault.start_us <= self.time_usec:
            self._apply_faults()
            self.wind = self.env.wind_ned(self.steps * self.dt, self.body.p, self.airspeed())
        else:
            self._next_fault_us = min(self._next_fault_us, fault.start_us)
        return fault

    def _apply_faults(self) -> None:
        """An event is due: instant effects of new faults, then the combined effects of the active ones."""
        now = self.time_usec
        for f in self.faults.start(now):
            if f.kind == "battery_drain":
                self.battery.drain(f.soc_drop)
        effects = self.faults.effects(now)
        self._faulted_sensors = self._sensor_faults.set(effects)
        factors = [1.0] * self.vehicle.n_motors
        for i, k in effects.thrust_factors.items():
            factors[i] = k
        self.body.set_thrust_factors(factors)
        self.env.set_mean_wind(*(effects.wind or self._calm_wind))
        self._next_fault_us = self.faults.next_event_us(now)
        self.fault_events.append((now / 1e6, "active: " + (", ".join(
            _describe(f) for f in self.faults.active(now)) or "none")))

    def airspeed(self) -> float:
        """|v - wind|, m/s (wind of the current time)."""
        (vn, ve, vd), (wn, we, wd) = self.body.v, self.wind
        return math.sqrt((vn - wn) ** 2 + (ve - we) ** 2 + (vd - wd) ** 2)

    def sensor_sample(self) -> SensorSample:
        """The HIL_SENSOR for the current time (accel/gyro every call; mag/baro when due)."""
        body = self.body
        s = self.sensors.hil_sensor(self.time_usec, body.specific_force_body(), body.omega, body.q,
                                    self.sensors.home[2] - body.p[2], self._pitot())
        return self._sensor_faults.hil_sensor(s) if self._faulted_sensors else s

    def _pitot(self) -> float | None:
        """A fixed-wing's pitot reading: the airspeed along the body x axis (m/s); None without one."""
        if not isinstance(self.vehicle, FixedWingDef):
            return None
        speed, alpha, beta = self.body.air_data(self.wind)
        return speed * math.cos(alpha) * math.cos(beta)

    def gps_sample(self) -> GpsSample | None:
        """A GPS sample if one is due at the current time, else None."""
        g = self.sensors.hil_gps(self.time_usec, self.body.p, self.body.v)
        return self._sensor_faults.hil_gps(g) if self._faulted_sensors else g

    def landing_target(self) -> LandingTarget | None:
        """The vision computer's marker detection if a camera frame is due now and sees it, else None."""
        return None if self.world is None else self.world.landing_target(self.time_usec, self.body)

    def battery_sample(self) -> BatterySample | None:
        """A battery sample if one is due at the current time (BATTERY_REPORT_HZ), else None."""
        if self.steps < self._next_report_step:
            return None
        self._next_report_step = self.steps + self._report_every
        return self.battery.sample(self.time_usec)

    def truth(self) -> TruthSample:
        """Ground truth now (for evaluation only; the FCC never controls on it)."""
        body = self.body
        lat, lon, alt = ned_to_geodetic(self.sensors.home, *body.p)
        return TruthSample(self.time_usec, body.q, *body.omega, lat, lon, alt, body.p, body.v,
                           body.accel_ned, self.airspeed())


def _describe(f: Fault) -> str:
    return " ".join(f"{k}={v}" for k, v in f.as_dict().items() if k != "at_s")
