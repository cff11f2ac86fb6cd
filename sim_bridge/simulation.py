"""Lockstep simulation: vehicle dynamics + wind + sensors behind one small API.

The network server drives it as::

    sim = Simulation("quad_x", env={...}, sensors={...}, seed=0)
    send(sim.sensor_sample()); g = sim.gps_sample(); g and send(g)       # t = 0
    on each HIL_ACTUATOR_CONTROLS:
        sim.step(controls)
        send(sim.sensor_sample()); g = sim.gps_sample(); g and send(g)
        send(sim.truth()) at its own rate

``sensor_sample`` and ``gps_sample`` are called exactly once per step, in that
order (``gps_sample`` also feeds the GPS delay line). Time starts at 0 and
advances by 1/rate_hz per step; ``time_usec = round(n * 1e6 / rate_hz)``. The
wind is evaluated once per step at the step's start time and held over it.
Seeds: the environment and the sensors draw from streams named after
``seed`` (see their modules), so one seed reproduces the whole run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from sim_bridge.dynamics import Multirotor
from sim_bridge.environment import Environment
from sim_bridge.sensors import DEFAULT_HOME, GpsSample, SensorSample, Sensors, ned_to_geodetic
from sim_bridge.vehicle import VehicleDef, load_vehicle

__all__ = ["Simulation", "SensorSample", "GpsSample", "TruthSample"]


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
                 home=DEFAULT_HOME):
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        self.vehicle = vehicle if isinstance(vehicle, VehicleDef) else load_vehicle(vehicle)
        self.body = Multirotor(self.vehicle)
        self.env = Environment(env, seed)
        self.sensors = Sensors(sensors, seed, home, rate_hz)
        self.rate_hz = float(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.steps = 0
        self.time_usec = 0
        self.wind = self.env.wind_ned(0.0, self.body.p)

    def step(self, controls) -> None:
        """Advance one IMU period with actuator controls (>= n_motors floats in 0..1; extra ignored)."""
        body = self.body
        if len(controls) < self.vehicle.n_motors:
            raise ValueError(f"{len(controls)} controls for {self.vehicle.n_motors} motors")
        body.step(self.dt, controls, self.wind)
        self.steps += 1
        self.time_usec = round(self.steps * 1e6 / self.rate_hz)
        self.wind = self.env.wind_ned(self.steps * self.dt, body.p, self.airspeed())

    def airspeed(self) -> float:
        """|v - wind|, m/s (wind of the current time)."""
        (vn, ve, vd), (wn, we, wd) = self.body.v, self.wind
        return math.sqrt((vn - wn) ** 2 + (ve - we) ** 2 + (vd - wd) ** 2)

    def sensor_sample(self) -> SensorSample:
        """The HIL_SENSOR for the current time (accel/gyro every call; mag/baro when due)."""
        body = self.body
        return self.sensors.hil_sensor(self.time_usec, body.specific_force_body(), body.omega, body.q,
                                       self.sensors.home[2] - body.p[2])

    def gps_sample(self) -> GpsSample | None:
        """A GPS sample if one is due at the current time, else None."""
        return self.sensors.hil_gps(self.time_usec, self.body.p, self.body.v)

    def truth(self) -> TruthSample:
        """Ground truth now (for evaluation only; the FCC never controls on it)."""
        body = self.body
        lat, lon, alt = ned_to_geodetic(self.sensors.home, *body.p)
        return TruthSample(self.time_usec, body.q, *body.omega, lat, lon, alt, body.p, body.v,
                           body.accel_ned, self.airspeed())
