"""The fixed-wing class as the FCC builds it: its parameters, modules and rows of the task table.

Air data after the estimator, the navigator at 50 Hz, the controller the airframe names
(``controller``: back-stepping in the air with ground laws on the runway, seed 001; seed
002's PID loops, fcc/fixedwing/pid_control.py; or seed 000's gain-scheduled LQR,
fcc/fixedwing/gain_scheduled.py) and the outputs at the IMU rate. The modes an airframe may add:
PARABOLA (FWZ_ENABLE, seed 003) and TRACK (FWG_ENABLE, seed 000). Failsafes map to what a plane can
do (fcc/commander.py's FAILSAFE_ACTIONS replaced): a critical battery returns (and lands with a
landing sequence) instead of landing where it is; GPS loss loiters level on dead reckoning.
No fallback control for this class yet: a raising navigator or air-data task lands through the
normal stack, a raising controller or mixer stops the outputs (fcc/task_faults.py's STOP).
"""
from __future__ import annotations

from fcc import land_detector
from fcc.fixedwing import air_data, backstepping, control, gain_scheduled, guidance, land_detector as fw_land, \
    launch, mission, navigator, parabola, pid_control, runway, track
from fcc.fixedwing.air_data import AirDataModule
from fcc.fixedwing.control import FixedWingControlModule
from fcc.fixedwing.gain_scheduled import GainScheduledControlModule
from fcc.fixedwing.land_detector import FixedWingLandDetector
from fcc.fixedwing.mixer import FixedWingMixer
from fcc.fixedwing.navigator import FixedWingNavigator
from fcc.fixedwing.parabolic import ParabolicModule
from fcc.fixedwing.pid_control import PidControlModule
from fcc.control import sysid
from fcc.scheduler import Task
from fcc.task_faults import Reaction as r
from vocab import modes

PARAM_GROUPS = (land_detector.PARAMS, fw_land.PARAMS, air_data.PARAMS, backstepping.PARAMS, control.PARAMS,
                guidance.PARAMS, mission.PARAMS, navigator.PARAMS, runway.PARAMS, launch.PARAMS, pid_control.PARAMS,
                sysid.PARAMS, parabola.PARAMS, track.PARAMS, gain_scheduled.PARAMS)
CONTROLLERS = {"backstepping": FixedWingControlModule, "pid": PidControlModule,
               "gainsched": GainScheduledControlModule}
FAILSAFE_ACTIONS = {
    "battery_critical": ("Critical battery: returning to land", modes.RTL),
    "gps_lost": ("GPS lost: loitering on dead reckoning", modes.LOITER),
}


def commander_options(p) -> dict:
    return {"land_detector": FixedWingLandDetector(p), "failsafe_actions": FAILSAFE_ACTIONS,
            "extra_modes": ((modes.PARABOLA,) if p["FWZ_ENABLE"] else ()) + ((modes.TRACK,) if p["FWG_ENABLE"] else ())}


def build(bus, p, airframe) -> dict:
    return {"air_data": AirDataModule(bus, p, airframe.aircraft), "navigator": FixedWingNavigator(bus, p),
            "control": CONTROLLERS[airframe.aircraft.controller](bus, p, airframe.aircraft),
            "mixer": FixedWingMixer(bus, airframe.aircraft), "sysid": sysid.SysIdModule(bus, p),
            "parabolic": ParabolicModule(bus, airframe.aircraft)}


def tasks(m: dict) -> list[Task]:
    """Budgets: twice each task's p99.9 CPU time in the A-37 mission (benchmarks/task_costs.py)."""
    return [
        Task("air_data", m["air_data"].update, 250, 150, 2, r.LAND),
        Task("navigator", m["navigator"].update, 50, 600, 20, r.LAND),
        Task("sysid", m["sysid"].update, 250, 100, 40, r.STOP),
        Task("parabolic", m["parabolic"].update, 50, 15000, 45, r.LAND),
        Task("fw_control", m["control"].update, 250, 400, 50, r.STOP),
        Task("mixer", m["mixer"].update, 250, 100, 60, r.STOP),
    ]
