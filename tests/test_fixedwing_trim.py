"""The FCC's small-angle trim (fcc/fixedwing/trim.py, seed 001 Sec. IV) against the full model's equilibrium."""
from __future__ import annotations

import math

import pytest

from fcc.fixedwing.trim import LongitudinalModel, trim
from sim_bridge.dynamics.fixedwing import load_fixedwing
from sim_bridge.dynamics.fixedwing import level_trim as model_trim
from test_fixedwing_dynamics import A37


@pytest.fixture(scope="module")
def a37():
    v = load_fixedwing(A37)
    c = v.aero
    return v, LongitudinalModel(mass=v.mass, area=v.area, C_D0=c["C_D0"], C_Dalpha=c["C_Dalpha"], C_L0=c["C_L0"],
                                C_Lalpha=c["C_Lalpha"], C_Lde=c["C_Lde"], C_m0=c["C_m0"], C_malpha=c["C_malpha"],
                                C_mde=c["C_mde"])


@pytest.mark.parametrize("speed", [70.0, 100.0, 150.0])
def test_small_angle_trim_agrees_with_the_nonlinear_model(a37, speed):
    """Over the seed's Fig. 7 range the small-angle solution is the simulator's equilibrium to
    a few hundredths of a degree (cos alpha = 1 costs 0.8 % of the lift at 7 deg)."""
    vdef, model = a37
    t = trim(model, speed, 0.0, 1000.0)
    alpha, de, thrust = model_trim(vdef, speed, 1000.0)
    assert math.degrees(t.alpha) == pytest.approx(math.degrees(alpha), abs=0.1)
    assert math.degrees(t.elevator) == pytest.approx(math.degrees(de), abs=0.1)
    assert t.thrust == pytest.approx(thrust, rel=0.02)


def test_trim_follows_the_flight_path_angle_and_altitude(a37):
    _, model = a37
    level, climb = trim(model, 100.0, 0.0, 1000.0), trim(model, 100.0, math.radians(5.0), 1000.0)
    assert climb.thrust == pytest.approx(level.thrust + 2835.0 * 9.8034 * math.sin(math.radians(5.0)), rel=0.01)
    assert trim(model, 100.0, 0.0, 5000.0).alpha > level.alpha      # thinner air: more alpha for the weight


def test_a_speed_with_no_trim_is_refused(a37):
    _, model = a37
    with pytest.raises(ValueError, match="speed must be > 0"):
        trim(model, 0.0)
    with pytest.raises(ValueError, match="no trim"):
        trim(model, 5.0)
