"""The multirotor class as the FCC builds it: its parameters, modules and rows of the task table.

fcc/app.py asks the airframe's class (this module, or fcc/fixedwing/vehicle.py) for what it
flies with and adds what every class shares (estimator, health, commander, links, logger).
"""
from __future__ import annotations

from fcc import land_detector
from fcc.control import sysid
from fcc.multirotor import guidance
from fcc.multirotor.control import cascade
from fcc.multirotor.control.fallback import FallbackModule
from fcc.navigation import navigator
from fcc.navigation.navigator import Navigator
from fcc.scheduler import Task
from fcc.task_faults import Reaction as r

PARAM_GROUPS = (land_detector.PARAMS, navigator.PARAMS, guidance.PARAMS, sysid.PARAMS, *cascade.PARAM_GROUPS)


def commander_options(p) -> dict:
    return {}                    # the commander's defaults are the multirotor's


def build(bus, p, airframe) -> dict:
    """The class's modules by name (the app keeps each as an attribute of that name)."""
    return {"navigator": Navigator(bus, p), "position": cascade.PositionModule(bus, p),
            "accel": cascade.AccelModule(bus, p), "sysid": sysid.SysIdModule(bus, p),
            "fallback": FallbackModule(bus, p), "attitude": cascade.AttitudeModule(bus, p),
            "mixer": cascade.MixerModule(bus, p, airframe.rotors)}


def tasks(m: dict) -> list[Task]:
    """The class's rows of the task table (fcc/app.py's docstring says how budgets were measured)."""
    return [
        Task("navigator", m["navigator"].update, 10, 440, 20, r.DESCEND),
        Task("position", m["position"].update, 50, 360, 30, r.DESCEND),
        Task("accel_ctrl", m["accel"].update, 125, 280, 40, r.DESCEND),
        Task("sysid", m["sysid"].update, 250, 90, 45, r.DESCEND),
        Task("descent", m["fallback"].descend, 125, 110, 47, r.LEVEL),    # stands by: replaces the above
        Task("attitude", m["attitude"].update, 250, 190, 50, r.LEVEL),
        Task("leveller", m["fallback"].level, 250, 100, 55, r.STOP),      # stands by: replaces attitude
        Task("mixer", m["mixer"].update, 250, 230, 60, r.STOP),
    ]
