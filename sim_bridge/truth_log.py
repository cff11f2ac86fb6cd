"""Ground-truth recording for evaluation (never sent to the FCC's control path).

The simulator samples its true state at a fixed rate and writes one ``.npz``
when the run ends: ``t`` (s), ``pos``/``vel`` (NED, m and m/s), ``quat``
(w, x, y, z body->NED), ``euler`` (roll, pitch, yaw rad), ``on_ground``, and
``touchdowns`` (rows of sim time s, vertical speed m/s). ``sitl fly`` and the
tests compute accuracy figures from it. Battery, at the same instants:
``battery_v`` (terminal voltage V), ``battery_a`` (current A), ``battery_soc``
(0..1). Faults: ``fault_t`` (s) and ``fault_event`` (text: the faults active
from then on), one entry per fault event.
"""
from __future__ import annotations

import os

import numpy as np


def quat_to_euler(q):
    """Z-Y-X Euler angles (roll, pitch, yaw) of arrays of (w, x, y, z) quaternions."""
    w, x, y, z = (np.asarray(q)[..., i] for i in range(4))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


class TruthLog:
    """Collects truth samples every ``1/rate_hz`` of sim time."""

    def __init__(self, path: str, sim, rate_hz: float = 50.0):
        self.path = path
        self.sim = sim
        self.every = max(1, int(round(sim.rate_hz / rate_hz)))
        self.rows = []
        self._n = 0

    def record(self) -> None:
        self._n += 1
        if self._n % self.every:
            return
        body = self.sim.body
        t = self.sim.time_usec
        bat = self.sim.battery
        self.rows.append((t / 1e6, *body.p, *body.v, *body.q, float(body.on_ground),
                          bat.voltage, bat.current, bat.soc))

    def write(self) -> None:
        data = np.array(self.rows, dtype=float).reshape(-1, 15)
        events = self.sim.fault_events
        touchdowns = np.array([(t, vz) for t, vz in self.sim.body.touchdowns], dtype=float).reshape(-1, 2)
        folder = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(folder, exist_ok=True)
        tmp = self.path + ".tmp.npz"
        np.savez(tmp, t=data[:, 0], pos=data[:, 1:4], vel=data[:, 4:7], quat=data[:, 7:11],
                 euler=quat_to_euler(data[:, 7:11]), on_ground=data[:, 11] > 0.5, touchdowns=touchdowns,
                 battery_v=data[:, 12], battery_a=data[:, 13], battery_soc=data[:, 14],
                 fault_t=np.array([t for t, _ in events], dtype=float),
                 fault_event=np.array([text for _, text in events], dtype=str))
        os.replace(tmp, self.path)
