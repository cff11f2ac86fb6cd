"""Task faults: a task that raises is a failure the vehicle and the user know about.

The scheduler catches every exception a task raises, counts it and goes on
(fcc/scheduler.py); its ``on_fault`` hook lands here. The *first* exception
of each task makes it a failed task:

- one STATUSTEXT CRITICAL, ``<task> task failed: <what the vehicle does>``;
- the TaskFault topic (flight log; SYS_STATUS clears the health bits of
  what the task provides, :data:`UNHEALTHY`);
- the reaction of its row in the task table (the ``on_fault`` column,
  fcc/app.py), carried out by the commander (mode, failsafe, disarm), the
  fallback control tasks (fcc/multirotor/control/fallback.py) and the main loop
  (motor outputs).

A failed task stays failed until reboot, like a PX4 failsafe: code that
raised once in this flight is not trusted again. It keeps running, its
exceptions keep being counted, but the fallback's outputs replace its own.

Reactions, mildest first; the worst among the failed tasks is in force:

- WARN: tell the user and fly on (the flight log stopped).
- LAND: land through the normal stack (the health monitor or the
  ground-station link failed: nothing flies wrong, but the vehicle can no
  longer be watched or commanded).
- DESCEND: a task above the attitude loop failed (commander, navigator,
  position, accel_ctrl, sysid). The vehicle lands on the last good attitude
  control: the ``descent`` task replaces the acceleration loop's output
  with a level, drift-damped descent. The commander switches to LAND and
  disarms on touchdown; if the commander itself failed, the descent idles
  the motors on touchdown (only the commander may disarm).
- LEVEL: the attitude loop (or the descent) failed. Choice: keep the
  mixer's angular-rate feedback (the seed's rate-stabilised vehicle) and
  put the ``leveller`` task's P law on the estimated roll and pitch in
  place of the attitude PID, under the descent's thrust. It has less
  damping than the attitude loop, but it lands the vehicle where cutting
  the motors would drop it (tests/test_task_faults.py measures both).
- STOP: the estimator, the mixer or the leveller failed: nothing left
  knows the attitude or can command the motors. Choice: motors off at once
  and disarm, PX4's flight termination. Holding the last motor commands
  (what a raising mixer did before) is never an option.

Test hooks: :func:`inject` makes a task raise from a given time on, or
costs it extra microseconds per run (``python -m fcc --task-fault NAME@T
--task-slow NAME=US``, scenario ``[[task_faults]]``).
"""
from __future__ import annotations

import os
from enum import IntEnum
from time import thread_time_ns

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc.topics import TaskFault  # noqa: E402


class Reaction(IntEnum):
    NONE = 0
    WARN = 1
    LAND = 2
    DESCEND = 3
    LEVEL = 4
    STOP = 5


SAYS = {Reaction.WARN: "flying on", Reaction.LAND: "landing", Reaction.DESCEND: "level descent",
        Reaction.LEVEL: "levelling descent", Reaction.STOP: "motors stopped"}

S = mavlink
XYZ = S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
UNHEALTHY = {  # task -> the SYS_STATUS onboard_control_sensors bits it provides
    "estimator": S.MAV_SYS_STATUS_AHRS,
    "health": S.MAV_SYS_STATUS_SENSOR_BATTERY | S.MAV_SYS_STATUS_GEOFENCE,
    "commander": S.MAV_SYS_STATUS_PREARM_CHECK,
    "navigator": S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL,
    "position": XYZ,
    "accel_ctrl": XYZ,
    "sysid": S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION,
    "descent": XYZ,
    "attitude": S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | S.MAV_SYS_STATUS_SENSOR_YAW_POSITION,
    "leveller": S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION,
    "mixer": S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | S.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL,
    "logger": S.MAV_SYS_STATUS_LOGGING,
}


class TaskFaultMonitor:
    """The scheduler's ``on_fault(task, now_us)`` hook: keeps the TaskFault topic."""

    def __init__(self, bus, tasks):
        self.bus = bus
        self._row = {t.name: i for i, t in enumerate(tasks)}
        self.reaction = Reaction.NONE
        self.failed = self.unhealthy = self.errors = 0
        self.first = ""

    def record(self, task, now_us: int) -> None:
        self.errors += 1
        bit = 1 << self._row[task.name]
        if not self.failed & bit:
            self.failed |= bit
            self.unhealthy |= UNHEALTHY.get(task.name, 0)
            self.reaction = max(self.reaction, Reaction(task.on_fault))
            self.first = self.first or task.name
            self.bus.emit(mavlink.MAV_SEVERITY_CRITICAL, f"{task.name} task failed: {SAYS[task.on_fault]}")
        self.bus.publish(TaskFault(t_us=now_us, failed=self.failed, reaction=int(self.reaction),
                                   errors=self.errors, unhealthy=self.unhealthy, task=self.first))


class InjectedFault(RuntimeError):
    """Raised by a task made to fail on purpose (:func:`inject`)."""


def inject(tasks, fail_at_s: dict, slow_us: dict) -> None:
    """Wrap task functions: ``fail_at_s`` {name: sim time s} raise InjectedFault
    on every run from then on; ``slow_us`` {name: us} spin that much more CPU time
    on every run. Unknown task names are a ValueError naming the known ones."""
    by_name = {t.name: t for t in tasks}
    unknown = sorted((set(fail_at_s) | set(slow_us)) - set(by_name))
    if unknown:
        raise ValueError(f"no task {', '.join(unknown)} (tasks: {', '.join(by_name)})")
    for name, at_s in fail_at_s.items():
        by_name[name].fn = _raising(by_name[name].fn, int(at_s * 1e6), name)
    for name, us in slow_us.items():
        by_name[name].fn = _slowed(by_name[name].fn, int(us * 1000))


def _raising(fn, at_us: int, name: str):
    def run(now_us: int) -> None:
        if now_us >= at_us:
            raise InjectedFault(f"{name}: injected fault")
        fn(now_us)
    return run


def _slowed(fn, extra_ns: int):
    """Spins for ``extra_ns`` of the thread's CPU time: slower code, which the
    scheduler must count as an overrun even if the host also preempts it."""
    def run(now_us: int) -> None:
        fn(now_us)
        end = thread_time_ns() + extra_ns
        while thread_time_ns() < end:
            pass
    return run
