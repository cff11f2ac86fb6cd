"""Wall-clock cost of one lockstep tick: Simulation.step + sensor_sample + gps_sample.

Usage: python benchmarks/sim_step_speed.py [vehicle] [seconds]

Flies the vehicle at hover throttle with a small sine on each motor, default
noise on, in calm air and again with wind, gust and turbulence; prints
microseconds per tick and the real-time factor at 250 Hz. Target: < 60 us
(> 66x real time for the simulator alone, leaving room for the FCC and links).
"""
from __future__ import annotations

import math
import sys
import time

from sim_bridge.simulation import Simulation

WINDY = {"wind_speed": 5.0, "wind_dir_deg": 270.0, "turbulence": {"w20": 7.7},
         "gust": {"amplitude": [3.0, 0.0, 0.0], "length_m": 10.0, "start_s": 1.0}}


def ticks_per_second(vehicle: str, seconds: float, env: dict | None) -> float:
    sim = Simulation(vehicle, env=env, seed=1)
    n = sim.vehicle.n_motors
    hover = math.sqrt(1.0 / sim.vehicle.thrust_to_weight)
    sim.body.reset(position=(0.0, 0.0, -20.0), rotor_speed=hover)   # time the flight path
    sim.sensor_sample()
    sim.gps_sample()
    steps = round(seconds * sim.rate_hz)
    controls = [[hover + 0.02 * math.sin(0.05 * k + i) for i in range(n)] for k in range(steps)]
    t0 = time.perf_counter()
    for c in controls:
        sim.step(c)
        sim.sensor_sample()
        sim.gps_sample()
    elapsed = time.perf_counter() - t0
    assert not sim.body.on_ground
    return elapsed / steps


def main():
    vehicle = sys.argv[1] if len(sys.argv) > 1 else "quad_x"
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 20.0
    for label, env in (("calm", None), ("wind+gust+turbulence", WINDY)):
        per_tick = ticks_per_second(vehicle, seconds, env)
        print(f"{vehicle:7s} {label:22s} {per_tick * 1e6:6.1f} us/tick  "
              f"{1.0 / (250.0 * per_tick):6.1f}x real time at 250 Hz")


if __name__ == "__main__":
    main()
