"""Topic logger: the FCC's flight log, a ULog file written as it flies, and a columnar copy.

A scheduler task samples the latest message of each logged topic at LOG_RATE_HZ.

- **ULog** (PX4's format, vocab/ulog.py), in the FCC's log folder (``<state dir>/log``, what
  the MAVLink log protocol serves: fcc/services/log_transfer.py), one file per flight as PX4's
  SDLOG_MODE chooses: from arming to disarming (0, PX4's default), from boot to disarming (1),
  or from boot to shutdown (2); -1 logs nothing. Files are ``NNNN.ulg``, numbered on from the
  folder's highest, so they sort by age. Each topic is a ULog message named as PX4 names its
  uORB topics (``VehicleLocalPosition`` -> ``vehicle_local_position``) with ``timestamp`` (the
  message's ``t_us``) and its numeric fields as doubles (flags 0/1, None NaN; text fields such
  as a failsafe's cause are left out: its STATUSTEXT is in the log). Also in it: the info block
  (``sys_name``, ``ver_sw``, ``ver_hw``, the airframe, its class and MAV_TYPE, and the
  launcher's ``--log-info`` keys such as the simulator's seed), the parameters at the start and
  every change in flight, and every event the FCC announces (STATUSTEXT) as a logged string at
  its severity. Written through a buffer flushed every LOG_FLUSH_S of flight: a ``kill -9``
  loses at most that much.
- **Columns**: at shutdown the whole run (boot to shutdown, whatever SDLOG_MODE; a session
    longer than MEMORY_S, an hour, keeps its newest hour: vocab/sample_window.py) as one
  ``.npz`` with an array per topic field, named ``<Topic>.<field>`` (``VehicleLocalPosition.x``),
  plus ``<Topic>.t_us`` and the parameters in force as 0-d arrays ``param.<NAME>``, for numpy
  and the tools that read it.
"""
from __future__ import annotations

import operator
import os
import re
import struct

import numpy as np

from fcc.topics import (AccelEstimate, AccelSetpoint, ActuatorControls, AirData, AttitudeSetpoint, BallisticCommand,
                        FallbackState,
                        FlightPathSetpoint, HealthStatus, SensorBattery, SysIdStatus, TaskFault, TrajectorySetpoint,
                        VehicleAttitude, VehicleLocalPosition, VehicleStatus)
from vocab.params import Param
from vocab.sample_window import SampleWindow
from vocab.ulog import ULogWriter

PARAMS = (
    Param("LOG_RATE_HZ", 25.0, 0.0, 250.0, "Flight-log sample rate (Hz, must divide 250); 0 = off"),
    Param("SDLOG_MODE", 0, -1, 2, "When a ULog is written (as PX4): -1 never, 0 from arming to disarming, "
          "1 from boot to disarming, 2 from boot to shutdown", integer=True),
    Param("LOG_FLUSH_S", 0.5, 0.05, 10.0, "The ULog is written to its file at least this often (s of flight): "
          "what a crash can lose"),
)
MEMORY_S = 3600.0                   # the columnar copy holds the newest hour of samples

LOGGED = (VehicleLocalPosition, VehicleAttitude, TrajectorySetpoint, AccelSetpoint, AccelEstimate,
          AttitudeSetpoint, ActuatorControls, VehicleStatus, HealthStatus, SensorBattery, SysIdStatus, TaskFault,
          FallbackState, AirData, FlightPathSetpoint, BallisticCommand)
TEXT_FIELDS = {"failsafe", "task"}       # the logged topics' fields that hold text
NAN = float("nan")


def ulog_name(topic: type) -> str:
    """PX4's uORB naming: VehicleLocalPosition -> vehicle_local_position."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", topic.__name__).lower()


def fields(topic: type) -> tuple:
    """The fields a column holds: every one but the time stamp and text."""
    return tuple(f for f in topic.__slots__ if f != "t_us" and f not in TEXT_FIELDS)


def _number(value) -> float:
    return float(value) if isinstance(value, (int, float)) else NAN


class _Column:
    """How one topic is sampled: its fields read at once, packed as one row of doubles (time stamp
    first) for the columns; the ULog packs the same values."""
    __slots__ = ("topic", "fields", "name", "read", "row", "rows")

    def __init__(self, topic):
        self.topic, self.fields, self.name = topic, fields(topic), ulog_name(topic)
        self.read = operator.attrgetter("t_us", *self.fields)
        self.row = struct.Struct(f"<{len(self.fields) + 1}d")
        self.rows = SampleWindow(len(self.fields) + 1, 1)          # sized by TopicLogger.configure


class TopicLogger:
    """Rows go into flat ``array('d')`` chunks per topic (a SampleWindow), not a list per row: a
    list is an object the garbage collector must visit, and a flight's worth
    of them made every full collection slower (32 ms pauses, counted as
    overruns of whichever task they fell in). A sample is packed once and
    appended whole, so a value that is no number (None, text) cannot leave
    half a row: that sample is packed again with NaN for it."""

    def __init__(self, bus, topics=LOGGED, log_dir: str | None = None, info: dict | None = None):
        self.bus = bus
        self.columns = [_Column(topic) for topic in topics]
        self.log_dir, self.info = log_dir, dict(info or {})
        self.ulog: ULogWriter | None = None
        self._params, self._logged_params = None, {}
        self._was_armed = self._booted = False

    def configure(self, p) -> None:
        """Parameters: the ULog's mode and flush period; a change is logged in the open ULog."""
        self._params = p
        self.mode, self.flush_us = int(p["SDLOG_MODE"]), int(p["LOG_FLUSH_S"] * 1e6)
        rows = max(1, int(MEMORY_S * p["LOG_RATE_HZ"]))
        for c in self.columns:
            if c.rows.max_rows != rows and not c.rows:           # before the first sample (a boot)
                c.rows = SampleWindow(len(c.fields) + 1, rows)
        if self.ulog is not None:
            values = _values(p)
            for name, value in values.items():
                if self._logged_params.get(name) != value:
                    self.ulog.param(name, value)
            self._logged_params = values

    def update(self, now_us: int) -> None:
        get = self.bus.get
        closing = self._open_or_close(now_us, get(VehicleStatus))
        ulog = self.ulog
        for column in self.columns:
            msg = get(column.topic)
            if msg is None:
                continue
            values = column.read(msg)
            try:
                packed = column.row.pack(*values)
            except struct.error:
                values = [_number(v) for v in values]
                packed = column.row.pack(*values)
            column.rows.append(packed)
            if ulog is not None:
                t_us = values[0]
                ulog.data(column.name, t_us if isinstance(t_us, int) and t_us >= 0 else now_us, values[1:])
        events = self.bus.drain_log_events()
        if ulog is not None:
            for severity, text in events:
                ulog.text(severity, now_us, text)
            ulog.tick(now_us)
        if closing:
            self.close()

    def _open_or_close(self, now_us: int, status) -> bool:
        """SDLOG_MODE: 0 opens at arming, 1 at boot and at arming, 2 at boot; True: close after this
        sample (0 and 1 at disarming, so the disarming's own events are in)."""
        armed = bool(status is not None and status.armed)
        arming, disarming = armed and not self._was_armed, self._was_armed and not armed
        boot, self._was_armed, self._booted = not self._booted, armed, True
        if self.ulog is None and self.log_dir and ((arming and self.mode in (0, 1)) or (boot and self.mode in (1, 2))):
            self._open(now_us)
        return self.ulog is not None and disarming and self.mode in (0, 1)

    def _open(self, now_us: int) -> None:
        os.makedirs(self.log_dir, exist_ok=True)
        numbers = [int(n[:-4]) for n in os.listdir(self.log_dir) if n.endswith(".ulg") and n[:-4].isdigit()]
        path = os.path.join(self.log_dir, f"{max(numbers, default=0) + 1:04d}.ulg")
        formats = {c.name: [("double", f) for f in c.fields] for c in self.columns}
        self._logged_params = _values(self._params) if self._params is not None else {}
        self.ulog = ULogWriter(path, now_us, formats, self.info, self._logged_params, flush_every_us=self.flush_us)

    @property
    def ulog_path(self) -> str | None:
        """The ULog being written now (None between flights)."""
        return None if self.ulog is None else self.ulog.path

    def close(self) -> None:
        """Close the open ULog (a flight's end, a reboot, the shutdown)."""
        if self.ulog is not None:
            self.ulog.close()
            self.ulog = None

    def write(self, path: str, params=None) -> None:
        arrays = {f"param.{name}": np.array(float(params[name])) for name in (params or ())}
        for c in self.columns:
            if not c.rows:                # never published this flight (e.g. no identification run)
                continue
            names = ("t_us",) + c.fields
            data = c.rows.to_numpy()
            for i, field in enumerate(names):
                arrays[f"{c.topic.__name__}.{field}"] = data[:, i]
        folder = os.path.dirname(os.path.abspath(path))
        os.makedirs(folder, exist_ok=True)
        tmp = path + ".tmp.npz"
        np.savez(tmp, **arrays)
        os.replace(tmp, path)


def _values(p) -> dict:
    """The parameter table as ULog parameters: integers as int32, the rest as float."""
    return {name: (int(p[name]) if p.table[name].integer else float(p[name])) for name in p}
