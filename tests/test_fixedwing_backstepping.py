"""Seed 001's back-stepping cascade (fcc/fixedwing/backstepping.py) flying the simulator's A-37.

Closed loop in one process (sitl/experiments/backstepping.py), the controller fed the simulator's
true state (the estimator and the MAVLink path come with the FCC's fixed-wing class): a smooth
speed, climb and heading step profile with the seed's gains (k_v = 0.5, k1 = k2 = k3 = 1), for
each law; then the seed's gust, with the wind known and unknown.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from fcc.fixedwing.backstepping import FILTERED, THEOREM_1, THEOREM_2
from sim_bridge.environment import Environment
from sim_bridge.vehicle import load_vehicle
from sitl.experiments import backstepping as bs


@pytest.fixture(scope="module")
def a37():
    return load_vehicle("a37")


def steps(t, state=None, position=None):
    """V 100 -> 110 m/s, gamma 0 -> 3 deg, chi 0 -> 30 deg, one after the other (cosine ramps)."""
    return 100.0 + 10.0 * bs.ramp(t, 5, 5), math.radians(3.0) * bs.ramp(t, 10, 5), math.radians(30.0) * bs.ramp(t, 20, 10)


def fly(vdef, params, seconds, env=None, wind_known=True):
    run = bs.fly(vdef, params.pop("BS_LAW", THEOREM_1), seconds, env, wind_known, params, steps, (100.0, 1000.0))
    v, gamma, chi = run.actual[-1]
    return v, math.degrees(gamma), math.degrees(chi), math.degrees(np.max(np.abs(run.beta)))


@pytest.mark.parametrize("law", [THEOREM_1, THEOREM_2, FILTERED])
def test_every_law_tracks_speed_climb_and_heading(a37, law):
    v, gamma, chi, beta = fly(a37, {"BS_LAW": law}, 45.0)
    assert (v, gamma, chi) == (pytest.approx(110.0, abs=0.1), pytest.approx(3.0, abs=0.05), pytest.approx(30.0, abs=0.1))
    assert beta < 0.5          # the turn is coordinated


def test_without_the_inner_derivatives_the_seeds_gains_do_not_hold_the_turn(a37):
    """Why BS_INNER_D defaults to 1 (see fcc/fixedwing/backstepping.py)."""
    _, gamma, chi, _ = fly(a37, {"BS_INNER_D": 0}, 45.0)
    assert abs(chi - 30.0) > 2.0 or abs(gamma - 3.0) > 1.0


def seeds_gust(vdef):
    """[5, 5, 5] m/s over 10 spans at t = 40 s, flown into at the airspeed."""
    return Environment({"gust": {"amplitude": [5.0, 5.0, 5.0], "length_m": 10 * vdef.span, "start_s": 40.0,
                                 "convected_by": "airspeed"}})


@pytest.mark.parametrize("law", [THEOREM_1, THEOREM_2, FILTERED])
def test_the_seeds_gust_is_ridden_out_when_the_wind_is_known(a37, law):
    """10 s after the gust the flight path is back on the profile (within 1 deg of heading: the
    filtered law, slowest here, is 0.9 deg off), and the sideslip stayed small."""
    v, gamma, chi, beta = fly(a37, {"BS_LAW": law}, 50.0, seeds_gust(a37))
    assert (v, gamma, chi) == (pytest.approx(110.0, abs=0.3), pytest.approx(3.0, abs=0.2), pytest.approx(30.0, abs=1.0))
    assert beta < 5.0


def test_with_the_wind_unknown_the_gust_throws_the_aircraft_off(a37):
    """Why the gust runs with the wind given (fcc/fixedwing/backstepping.py): without it the
    cascade's alpha is 2.6 deg off in the downdraft and the loops pitch up far past the profile."""
    _, gamma, _, _ = fly(a37, {"BS_LAW": THEOREM_2}, 42.5, seeds_gust(a37), wind_known=False)
    assert gamma > 20.0


def test_the_seed_001_experiment_reports_every_figure(a37):
    """benchmarks/fixedwing_quality.py's metrics on a short disturbed run: all present and finite."""
    run = bs.fly(a37, THEOREM_2, 105.0, bs.disturbed(a37))
    m = bs.metrics(run, a37, bs.GUST_S)
    assert set(m) >= {"V_rms", "gamma_max", "chi_rms", "alpha_peak_dev_deg", "recovery_s", "thrust_saturated_s"}
    assert m["alpha_peak_dev_deg"] > 0.5 and m["gamma_rms"] < 1.0
