"""Flight logs as the tools read them: one dict of numpy arrays, from a ULog or the columns.

- ``fcc_log(path)``: the FCC's log with keys ``<Topic>.<field>`` and ``<Topic>.t_us`` (the topic
  by its class name: the ULog's ``vehicle_local_position`` is ``VehicleLocalPosition``, its
  ``timestamp`` is ``t_us``) and ``param.<NAME>`` (0-d: the values in force at the log's end, the
  ULog's initial parameters with its changes applied). ``path``: a ``.ulg``, a ``.npz``
  (fcc/logger.py's columns) or a run folder -- its newest ULog (``state/log/``), else its
  ``fcc_log.npz``.
- ``truth(path)``: the simulator's truth with ``truth.npz``'s keys (sim_bridge/truth_log.py:
  ``t, pos, vel, quat, euler, on_ground, touchdowns, battery_v/a/soc, fault_t, fault_event``);
  ``path``: ``truth.npz``, ``truth.ulg`` (what survives a crash of the simulator) or a run folder
  (the .npz if it was written, else the ULog).
- ``export(log, fmt, out)``: the columns as ``npz`` (one file), ``csv`` (a folder, one file per
  topic) or ``parquet`` (a folder, one file per topic; pyarrow, the ``parquet`` extra).

A file that is missing or cannot be read is a :class:`LogError` naming it.
"""
from __future__ import annotations

import csv
import os
import zipfile

import numpy as np

from gcs_tools.errors import GcsError
from vocab import truth_format
from vocab.frames import quats_to_euler

FORMATS = ("csv", "npz", "parquet")


class LogError(GcsError):
    """A log that is missing or unreadable."""


def camel(ulog_name: str) -> str:
    """uORB-style name -> topic class name: vehicle_local_position -> VehicleLocalPosition."""
    return "".join(part.capitalize() for part in ulog_name.split("_"))


def _ulog(path: str):
    from pyulog import ULog
    from pyulog.exceptions import ULogException
    try:
        return ULog(path)
    except (ULogException, OSError, ValueError, IndexError, KeyError) as exc:   # pyulog's on a foreign file
        raise LogError(f"cannot read {path} as a ULog: {exc}") from None


def _npz(path: str) -> dict:
    try:
        with np.load(path) as data:
            return dict(data)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise LogError(f"cannot read {path}: {exc}") from None


def fcc_log_path(path) -> str:
    """The log file ``fcc_log`` reads for ``path`` (module docstring)."""
    path = str(path)
    if os.path.isdir(path):
        log_dir = os.path.join(path, "state", "log")
        ulogs = sorted(n for n in os.listdir(log_dir) if n.endswith(".ulg")) if os.path.isdir(log_dir) else []
        path = os.path.join(log_dir, ulogs[-1]) if ulogs else os.path.join(path, "fcc_log.npz")
    if not os.path.isfile(path):
        raise LogError(f"no flight log {path}")
    return path


def fcc_log(path) -> dict:
    path = fcc_log_path(path)
    if not path.endswith(".ulg"):
        return _npz(path)
    log = _ulog(path)
    out = {}
    for d in log.data_list:
        topic = camel(d.name)
        for key, values in d.data.items():
            out[f"{topic}.{'t_us' if key == 'timestamp' else key}"] = values.astype(float)
    params = dict(log.initial_parameters)
    params.update({name: value for _, name, value in log.changed_parameters})
    out.update({f"param.{name}": np.array(float(value)) for name, value in params.items()})
    return out


def truth(path) -> dict:
    path = str(path)
    if os.path.isdir(path):
        npz = os.path.join(path, "truth.npz")
        path = npz if os.path.isfile(npz) else os.path.join(path, "truth.ulg")
    if not os.path.isfile(path):
        raise LogError(f"no truth log {path}")
    if not path.endswith(".ulg"):
        return _npz(path)
    log = _ulog(path)
    data = log.get_dataset(truth_format.TOPIC).data
    out = {"t": data["timestamp"] * 1e-6}
    for key, names in truth_format.GROUPS.items():
        out[key] = np.stack([data[n] for n in names], axis=-1)
    out["euler"] = quats_to_euler(out["quat"])
    out.update({key: data[key] for key in truth_format.SCALARS})
    out["on_ground"] = data["on_ground"] > 0.5
    touchdowns = [d for d in log.data_list if d.name == "touchdown"]
    out["touchdowns"] = (np.stack([touchdowns[0].data["timestamp"] * 1e-6, touchdowns[0].data["v_down"]], axis=-1)
                         if touchdowns else np.zeros((0, 2)))
    events = log.logged_messages
    out["fault_t"] = np.array([m.timestamp * 1e-6 for m in events], dtype=float)
    out["fault_event"] = np.array([m.message for m in events], dtype=str)
    return out


def _tables(log: dict) -> dict:
    """{topic: (columns, N x k array)} of the log's topics, time stamp first; an N x m field is m
    columns ``field[i]``; what is not one row per sample (touchdowns, events) stays in the npz."""
    tables = {}
    for key, stamps in log.items():
        topic, _, field = key.partition(".")
        if topic == "param" or field != "t_us":
            continue
        names, columns = ["t_us"], [stamps]
        for k in sorted(k for k in log if k.startswith(topic + ".") and k != key):
            values = np.asarray(log[k])
            if values.shape[:1] != stamps.shape or values.dtype.kind not in "biuf":
                continue
            name = k.split(".", 1)[1]
            parts = values.reshape(len(stamps), -1).T
            names += [name] if values.ndim == 1 else [f"{name}[{i}]" for i in range(len(parts))]
            columns += list(parts)
        tables[topic] = (names, np.stack(columns, axis=-1).astype(float))
    return tables


def export(log: dict, fmt: str, out: str) -> list[str]:
    """Write the log as ``fmt`` (FORMATS) to ``out``; the files written."""
    if fmt == "npz":
        np.savez(out, **log)
        return [out if out.endswith(".npz") else out + ".npz"]
    if fmt not in FORMATS:
        raise LogError(f"unknown export format {fmt!r} (known: {', '.join(FORMATS)})")
    writer = _parquet_writer() if fmt == "parquet" else None
    os.makedirs(out, exist_ok=True)
    written = []
    for topic, (names, rows) in _tables(log).items():
        path = os.path.join(out, f"{topic}.{fmt}")
        if writer is None:
            with open(path, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(names)
                w.writerows(rows.tolist())
        else:
            writer(names, rows, path)
        written.append(path)
    return written


def _parquet_writer():
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise LogError("parquet export needs pyarrow: pip install 'pysitl[parquet]'") from None

    def write(names, rows, path):
        pyarrow.parquet.write_table(pyarrow.table({n: rows[:, i] for i, n in enumerate(names)}), path)
    return write
