"""Topic logger: the FCC's flight log, columnar, for numpy/pandas.

A scheduler task samples the latest message of each logged topic at
LOG_RATE_HZ and appends its fields as one row; at shutdown the log is
written (atomically) as one ``.npz`` with an array per topic field, named
``<Topic>.<field>`` (e.g. ``VehicleLocalPosition.x``), plus ``<Topic>.t_us``.
``numpy.load`` opens it; ``pandas.DataFrame({k: v for k, v in log.items()
if k.startswith('VehicleAttitude.')})`` makes a table.
"""
from __future__ import annotations

import os

import numpy as np

from fcc.params import Param
from fcc.topics import (AccelEstimate, AccelSetpoint, ActuatorControls, AttitudeSetpoint,
                        TrajectorySetpoint, VehicleAttitude, VehicleLocalPosition, VehicleStatus)

PARAMS = (
    Param("LOG_RATE_HZ", 25.0, 0.0, 250.0, "Flight-log sample rate (Hz, must divide 250); 0 = off"),
)

LOGGED = (VehicleLocalPosition, VehicleAttitude, TrajectorySetpoint, AccelSetpoint, AccelEstimate,
          AttitudeSetpoint, ActuatorControls, VehicleStatus)


def _number(value) -> float:
    if value is None:
        return float("nan")
    return float(value)


class TopicLogger:
    def __init__(self, bus, topics=LOGGED):
        self.bus = bus
        self.topics = topics
        self.rows = {topic: [] for topic in topics}

    def configure(self, p) -> None:
        """The rate is fixed in the task table at start; nothing to reconfigure."""

    def update(self, now_us: int) -> None:
        get = self.bus.get
        for topic in self.topics:
            msg = get(topic)
            if msg is not None:
                self.rows[topic].append([_number(getattr(msg, f)) for f in topic.__slots__])

    def write(self, path: str) -> None:
        arrays = {}
        for topic, rows in self.rows.items():
            data = np.array(rows, dtype=float).reshape(-1, len(topic.__slots__))
            for i, field in enumerate(topic.__slots__):
                arrays[f"{topic.__name__}.{field}"] = data[:, i]
        folder = os.path.dirname(os.path.abspath(path))
        os.makedirs(folder, exist_ok=True)
        tmp = path + ".tmp.npz"
        np.savez(tmp, **arrays)
        os.replace(tmp, path)
