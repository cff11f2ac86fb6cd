"""Topic logger: the FCC's flight log, columnar, for numpy/pandas.

A scheduler task samples the latest message of each logged topic at
LOG_RATE_HZ and appends its fields as one row; at shutdown the log is
written (atomically) as one ``.npz`` with an array per topic field, named
``<Topic>.<field>`` (e.g. ``VehicleLocalPosition.x``), plus ``<Topic>.t_us``.
``numpy.load`` opens it; ``pandas.DataFrame({k: v for k, v in log.items()
if k.startswith('VehicleAttitude.')})`` makes a table. The parameters in
force at the end are added as 0-d arrays ``param.<NAME>`` (what a tuning
tool needs to know about the flight: the rate-feedback gains flown, ...).
"""
from __future__ import annotations

import os
from array import array

import numpy as np

from fcc.topics import (AccelEstimate, AccelSetpoint, ActuatorControls, AirData, AttitudeSetpoint, FallbackState,
                        FlightPathSetpoint, HealthStatus, SensorBattery, SysIdStatus, TaskFault, TrajectorySetpoint, VehicleAttitude,
                        VehicleLocalPosition, VehicleStatus)
from vocab.params import Param

PARAMS = (
    Param("LOG_RATE_HZ", 25.0, 0.0, 250.0, "Flight-log sample rate (Hz, must divide 250); 0 = off"),
)

LOGGED = (VehicleLocalPosition, VehicleAttitude, TrajectorySetpoint, AccelSetpoint, AccelEstimate,
          AttitudeSetpoint, ActuatorControls, VehicleStatus, HealthStatus, SensorBattery, SysIdStatus, TaskFault,
          FallbackState, AirData, FlightPathSetpoint)


def _number(value) -> float:
    if value is None:
        return float("nan")
    return float(value)


def _numeric_fields(msg) -> tuple:
    """The fields a column can hold (numbers, flags, None); text such as a
    failsafe cause is announced by STATUSTEXT and kept in the .tlog instead."""
    return tuple(f for f in type(msg).__slots__
                 if getattr(msg, f) is None or isinstance(getattr(msg, f), (int, float)))


class TopicLogger:
    """Rows go into one flat ``array('d')`` per topic, not a list per row: a
    list is an object the garbage collector must visit, and a flight's worth
    of them made every full collection slower (32 ms pauses, counted as
    overruns of whichever task they fell in)."""

    def __init__(self, bus, topics=LOGGED):
        self.bus = bus
        self.topics = topics
        self.rows = {topic: array("d") for topic in topics}
        self.fields = {}

    def configure(self, p) -> None:
        """The rate is fixed in the task table at start; nothing to reconfigure."""

    def update(self, now_us: int) -> None:
        get = self.bus.get
        for topic in self.topics:
            msg = get(topic)
            if msg is None:
                continue
            fields = self.fields.get(topic) or self.fields.setdefault(topic, _numeric_fields(msg))
            self.rows[topic].extend([_number(getattr(msg, f)) for f in fields])

    def write(self, path: str, params=None) -> None:
        arrays = {f"param.{name}": np.array(float(params[name])) for name in (params or ())}
        for topic, rows in self.rows.items():
            if not rows:                  # never published this flight (e.g. no identification run)
                continue
            fields = self.fields[topic]
            data = np.frombuffer(rows, dtype=float).reshape(-1, len(fields))
            for i, field in enumerate(fields):
                arrays[f"{topic.__name__}.{field}"] = data[:, i]
        folder = os.path.dirname(os.path.abspath(path))
        os.makedirs(folder, exist_ok=True)
        tmp = path + ".tmp.npz"
        np.savez(tmp, **arrays)
        os.replace(tmp, path)
