"""The fixed-wing controller's limits (fcc/fixedwing/control.py), at its door: what the navigator
asks for and what the cascade is given, one step at a time, on the A-37 airframe with its
parameters. The airspeed command within FW_AIRSPD_MIN..MAX, no climbing below FW_AIRSPD_STALL,
no descending below FW_MIN_ALT above home -- except on a take-off or landing (a centreline set)."""
from __future__ import annotations

import math

import pytest

from fcc.airframes import load_airframe
from fcc.app import param_groups
from fcc.fixedwing.control import FixedWingControlModule
from fcc.fixedwing.phases import FLY
from fcc.topics import AirData, Bus, FlightPathSetpoint, VehicleAttitude, VehicleLocalPosition, VehicleStatus

HOME_Z = 0.0
NAN = math.nan


def params():
    airframe = load_airframe("a37")
    p = {q.name: q.default for group in param_groups("fixedwing") for q in group}
    p.update(airframe.params)
    p["FWC_CMD_TAU"] = 0.0           # no prefilter: the step's command is what reaches the cascade
    return airframe, p


def command(speed, gamma, *, tas=90.0, height=500.0, line_chi=NAN):
    """The (speed, gamma) the cascade is given for a FLY setpoint, in level flight at ``tas``."""
    airframe, p = params()
    bus = Bus()
    module = FixedWingControlModule(bus, p, airframe.aircraft)
    bus.publish(FlightPathSetpoint(t_us=4000, speed=speed, gamma=gamma, chi=0.0, phase=FLY, line_n=0.0, line_e=0.0,
                                   line_chi=line_chi, brake=0.0))
    bus.publish(VehicleAttitude(t_us=4000, qw=1.0, qx=0.0, qy=0.0, qz=0.0, roll=0.0, pitch=0.0, yaw=0.0, p=0.0,
                                q=0.0, r=0.0, converged=True))
    bus.publish(VehicleLocalPosition(t_us=4000, x=0.0, y=0.0, z=HOME_Z - height, vx=tas, vy=0.0, vz=0.0, ax=0.0,
                                     ay=0.0, az=0.0, xy_valid=True, z_valid=True, ref_lat=47.0, ref_lon=8.0,
                                     ref_alt=400.0))
    bus.publish(AirData(t_us=4000, ias=tas, tas=tas, wind_n=0.0, wind_e=0.0, wind_d=0.0, alpha=0.03, beta=0.0,
                        rho=1.2, valid=True, flying=True))
    bus.publish(VehicleStatus(t_us=4000, armed=True, main_mode=4, sub_mode=4, landed_state=2, ground_contact=False,
                              home_x=0.0, home_y=0.0, home_z=HOME_Z, home_yaw=0.0, home_valid=True, takeoff_alt=150.0,
                              prearm_ok=True, return_x=0.0, return_y=0.0, return_z=0.0, battery_ok=True,
                              system_status=4))
    module.update(8000)
    speed_c, gamma_c, _ = module._cmd
    return speed_c, gamma_c, p


def test_the_airspeed_command_is_kept_within_the_limits():
    fast, _, p = command(400.0, 0.0)
    slow, _, _ = command(20.0, 0.0)
    assert (fast, slow) == (p["FW_AIRSPD_MAX"], p["FW_AIRSPD_MIN"])
    assert command(95.0, 0.0)[0] == 95.0


def test_below_the_stall_speed_climbing_is_cut_to_level_flight_and_descending_is_left_alone():
    _, p = params()
    stalling = p["FW_AIRSPD_STALL"] - 1.0
    assert command(90.0, 0.1, tas=stalling)[1] == 0.0
    assert command(90.0, -0.05, tas=stalling)[1] == -0.05
    assert command(90.0, 0.1, tas=p["FW_AIRSPD_STALL"] + 1.0)[1] == 0.1


def test_below_the_minimum_altitude_descending_is_cut_except_on_a_landing():
    _, p = params()
    low = p["FW_MIN_ALT"] - 10.0
    assert command(90.0, -0.05, height=low)[1] == 0.0
    assert command(90.0, 0.05, height=low)[1] == 0.05
    assert command(90.0, -0.05, height=low, line_chi=0.0)[1] == -0.05      # an approach to the runway
    assert command(90.0, -0.05, height=p["FW_MIN_ALT"] + 10.0)[1] == -0.05


def test_the_limits_are_the_airframes_parameters():
    _, p = params()
    assert (p["FW_AIRSPD_MIN"], p["FW_AIRSPD_MAX"], p["FW_AIRSPD_STALL"], p["FW_MIN_ALT"]) == pytest.approx(
        (55.0, 150.0, 48.0, 50.0))
