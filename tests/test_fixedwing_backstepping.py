"""Seed 001's back-stepping cascade (fcc/fixedwing/backstepping.py) flying the simulator's A-37.

Closed loop in one process, the controller fed the simulator's true state (the estimator and
the MAVLink path come with the FCC's fixed-wing class): a smooth speed, climb and heading
profile in the seed's style, with the seed's gains (k_v = 0.5, k1 = k2 = k3 = 1), for each
law; then the seed's gust.
"""
from __future__ import annotations

import math

import pytest

from fcc.fixedwing.backstepping import FILTERED, THEOREM_1, THEOREM_2, Airframe, AircraftState, \
    BacksteppingController
from sim_bridge.dynamics.fixedwing import FixedWing, load_fixedwing
from sim_bridge.environment import Environment
from sim_bridge.vehicle import VEHICLES_DIR
from vocab.aero import Geometry

DT = 0.004


@pytest.fixture(scope="module")
def a37():
    return load_fixedwing(VEHICLES_DIR / "a37.toml")


def airframe(v) -> Airframe:
    return Airframe(v.aero, Geometry(v.span, v.chord, v.area), v.mass, v.inertia, v.max_thrust, v.thrust_tau,
                    (v.aileron.max_rad, v.elevator.max_rad, v.rudder.max_rad))


def ramp(t, t0, length):
    return 0.0 if t < t0 else 1.0 if t > t0 + length else 0.5 * (1 - math.cos(math.pi * (t - t0) / length))


def profile(t):
    """V 100 -> 110 m/s, gamma 0 -> 3 deg, chi 0 -> 30 deg, one after the other (cosine ramps)."""
    return 100.0 + 10.0 * ramp(t, 5, 5), math.radians(3.0) * ramp(t, 10, 5), math.radians(30.0) * ramp(t, 20, 10)


def fly(v, params, seconds, env=None, wind_known=True):
    body = FixedWing(v, alt0=0.0)
    body.start_level(100.0, 1000.0)
    ctl = BacksteppingController(airframe(v), params)
    u, worst = [0.0] * 16, {"beta": 0.0}
    for k in range(round(seconds / DT)):
        t = k * DT
        wind = env.wind_ned(t, body.p, body.air_data((0.0, 0.0, 0.0))[0]) if env else (0.0, 0.0, 0.0)
        state = AircraftState(body.v, body.q, body.omega, -body.p[2], wind if wind_known else (0.0, 0.0, 0.0))
        out = ctl.update(DT, state, *profile(t))
        u[v.thrust_channel] = out.thrust / v.max_thrust
        for s, d in zip((v.aileron, v.elevator, v.rudder), out.surfaces):
            u[s.channel] = d / (s.sign * s.max_rad)
        body.step(DT, u, wind)
        worst["beta"] = max(worst["beta"], abs(out.desired["beta"]))
    return body, out.desired, worst


@pytest.mark.parametrize("law", [THEOREM_1, THEOREM_2, FILTERED])
def test_every_law_tracks_speed_climb_and_heading(a37, law):
    _, d, worst = fly(a37, {"BS_LAW": law}, 45.0)
    v_d, gamma_d, chi_d = profile(45.0)
    assert d["speed"] == pytest.approx(v_d, abs=0.1)
    assert math.degrees(d["gamma"]) == pytest.approx(math.degrees(gamma_d), abs=0.05)
    assert math.degrees(d["chi"]) == pytest.approx(math.degrees(chi_d), abs=0.1)
    assert math.degrees(worst["beta"]) < 0.5          # the turn is coordinated


def test_without_the_inner_derivatives_the_seeds_gains_do_not_hold_the_turn(a37):
    """Why BS_INNER_D defaults to 1 (see the module docstring)."""
    _, d, _ = fly(a37, {"BS_INNER_D": 0}, 45.0)
    assert abs(math.degrees(d["chi"]) - 30.0) > 2.0 or abs(math.degrees(d["gamma"]) - 3.0) > 1.0


def seeds_gust(v):
    """[5, 5, 5] m/s over 10 spans at t = 40 s, flown into at the airspeed."""
    return Environment({"gust": {"amplitude": [5.0, 5.0, 5.0], "length_m": 10 * v.span, "start_s": 40.0,
                                 "convected_by": "airspeed"}})


@pytest.mark.parametrize("law", [THEOREM_1, THEOREM_2, FILTERED])
def test_the_seeds_gust_is_ridden_out_when_the_wind_is_known(a37, law):
    """10 s after the gust the flight path is back on the profile (within 1 deg of heading: the
    filtered law, slowest here, is 0.9 deg off), and the sideslip stayed small."""
    _, d, worst = fly(a37, {"BS_LAW": law}, 50.0, seeds_gust(a37))
    assert d["speed"] == pytest.approx(110.0, abs=0.3)
    assert math.degrees(d["gamma"]) == pytest.approx(3.0, abs=0.2)
    assert math.degrees(d["chi"]) == pytest.approx(30.0, abs=1.0)
    assert math.degrees(worst["beta"]) < 5.0


def test_with_the_wind_unknown_the_gust_throws_the_aircraft_off(a37):
    """Why the gust runs with the wind given (see the module docstring): without it the
    cascade's alpha is 2.6 deg off in the downdraft and the loops pitch up far past the profile."""
    _, d, _ = fly(a37, {"BS_LAW": THEOREM_2}, 42.5, seeds_gust(a37), wind_known=False)
    assert math.degrees(d["gamma"]) > 20.0
