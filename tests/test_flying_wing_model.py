"""Seed 002's flying wing as the simulator models it (sim_bridge/vehicles/flying_wing.toml),
checked against what the thesis kept: the glide test's C_L / C_D = 6.15, longitudinal stability,
stable roll and spiral modes, and an unstable Dutch roll of about 1.5 s (Sec. 6.2-6.3). The
A-37's modes, for comparison, are all stable."""
from __future__ import annotations

import math

import pytest

from sim_bridge.dynamics.fixedwing import FixedWing, load_fixedwing
from sim_bridge.dynamics.linear import modes, period
from sim_bridge.vehicle import load_vehicle

CRUISE = 10.0


@pytest.fixture(scope="module")
def wing():
    vdef = load_vehicle("flying_wing")
    return vdef, modes(vdef, CRUISE, 100.0)


def test_the_cruise_trims_and_glides_at_the_glide_tests_ratio(wing):
    vdef, m = wing
    alpha, de, thrust = m.trim
    c = vdef.aero
    cl = c["C_L0"] + c["C_Lalpha"] * alpha + c["C_Lde"] * de
    cd = c["C_D0"] + c["C_Dalpha"] * alpha
    assert cl / cd == pytest.approx(20.0 / 3.25, rel=0.1)            # d / h of the glide test
    assert 0.0 < thrust < 0.5 * vdef.max_thrust and abs(de) < vdef.elevator_limit / 4
    assert math.degrees(alpha) == pytest.approx(6.8, abs=1.0)


def test_longitudinally_stable_with_a_short_period_and_a_phugoid(wing):
    _, m = wing
    n = m.named()
    assert all(z.real < 0 for z in m.longitudinal)
    assert n["short_period"].imag > 5 * n["phugoid"].imag


def test_the_dutch_roll_is_unstable_with_a_period_of_about_one_and_a_half_seconds(wing):
    _, m = wing
    n = m.named()
    assert n["dutch_roll"].real > 0.0
    assert period(n["dutch_roll"]) == pytest.approx(1.5, abs=0.2)
    assert n["roll"] < 0.0 and n["spiral"] < 0.0


def test_the_a37s_modes_are_all_stable():
    n = modes(load_fixedwing("sim_bridge/vehicles/a37.toml"), 100.0, 1000.0).named()
    assert all(z.real < 0 for z in n.values() if isinstance(z, complex)) and n["roll"] < 0 and n["spiral"] < 0


def test_left_alone_at_its_trim_the_wing_starts_to_rock_in_roll():
    """The unstable Dutch roll in the nonlinear model too: from level trim with a 1 deg/s roll
    disturbance, the roll grows (oscillating) instead of dying out."""
    vdef = load_vehicle("flying_wing")
    body = FixedWing(vdef, alt0=0.0)
    elevator, throttle = body.start_level(CRUISE, 100.0)
    body.omega = (math.radians(1.0), 0.0, 0.0)
    controls = [0.0] * 16
    for elevon in vdef.elevons:
        controls[elevon.channel] = elevator
    controls[vdef.thrust_channel] = throttle
    rolls = []
    for _ in range(int(6.0 / 0.004)):
        body.step(0.004, controls, (0.0, 0.0, 0.0))
        rolls.append(body.euler()[0])
    first, last = max(abs(r) for r in rolls[:250]), max(abs(r) for r in rolls[-250:])
    assert last > 2.0 * first


def test_the_loops_transfer_functions_are_4th_order_with_the_modes_as_poles(wing):
    """Elevator -> pitch and aileron -> roll, as the thesis derives them (ch. 6: both 4th order)."""
    import numpy as np

    from sim_bridge.dynamics.linear import transfer_function
    vdef, m = wing
    n = m.named()
    for loop, block in (("pitch", m.longitudinal), ("roll", [z for z in m.lateral if abs(z) > 1e-6])):
        num, den = transfer_function(vdef, CRUISE, 100.0, loop)
        assert len(den) == 5 and len(num) <= 4
        assert np.allclose(sorted(np.roots(den), key=lambda z: (z.real, z.imag)),
                           sorted(block, key=lambda z: (z.real, z.imag)), atol=1e-6)
    pitch_num, pitch_den = transfer_function(vdef, CRUISE, 100.0, "pitch")
    roll_num, roll_den = transfer_function(vdef, CRUISE, 100.0, "roll")
    assert pitch_num[-1] / pitch_den[-1] < 0          # trailing edge down pitches the nose down
    assert roll_num[-1] / roll_den[-1] > 0 and n["dutch_roll"].real > 0
