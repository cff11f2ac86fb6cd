"""Ground-truth recording for evaluation (never sent to the FCC's control path).

Streamed as it runs, a ULog beside the ``.npz`` path (``truth.npz`` -> ``truth.ulg``,
vocab/ulog.py), so a ``kill -9`` of the simulator loses at most FLUSH_S of simulated time:
topic ``truth`` (timestamp = sim time us; ``n, e, d`` m, ``vn, ve, vd`` m/s NED, ``qw, qx,
qy, qz`` body->NED, ``on_ground`` 0/1, ``battery_v, battery_a, battery_soc``, ``airspeed`` m/s
the wind ``wn, we, wd`` m/s NED at the vehicle, the acceleration ``an, ae, ad`` m/s^2 NED), topic
``touchdown`` (``v_down`` m/s, at each touchdown's time) and each fault event as a logged
string; the info block holds the vehicle and the seed. The world's arrays (below) are in the
``.npz`` only.

The simulator also writes one ``.npz`` when the run ends (its newest KEEP_S, an hour, of samples;
a longer session's whole record is the ULog): ``t`` (s), ``pos``/``vel`` (NED, m and m/s), ``quat``
(w, x, y, z body->NED), ``euler`` (roll, pitch, yaw rad), ``on_ground``, and
``touchdowns`` (rows of sim time s, vertical speed m/s). ``sitl fly`` and the
tests compute accuracy figures from it. Battery, at the same instants:
``battery_v`` (terminal voltage V), ``battery_a`` (current A), ``battery_soc``
(0..1); ``airspeed`` (|v - wind|, m/s), ``wind`` (NED m/s) and ``accel`` (NED m/s^2, gravity
included: the specific force an accelerometer at the CG feels is accel - g). Faults: ``fault_t`` (s) and ``fault_event`` (text: the faults active
from then on), one entry per fault event.

World (sim_bridge/world.py), only when one is configured, at the same instants:
with a platform, ``platform_pos`` (N x 3: the marker, i.e. the deck centre's
north, east and deck-top z, m), ``platform_vel`` (N x 3, m/s, down always
0) and ``deck_touchdowns`` (rows of time_s, v_down, rel_pos_n, rel_pos_e,
rel_vel_n, rel_vel_e: vehicle minus marker at contact, m and m/s); with
objects, ``object_names`` (K), ``object_pos`` (N x K x 3, each base centre
NED m), ``object_attached`` (N x K, held by the magnet), ``object_final_pos``
(K x 3, where each is when the run ends) and ``gripper`` (N, the gripper
channel's command; > 0.5 = magnet on).
"""
from __future__ import annotations

import os
import struct
from collections import deque

import numpy as np

from vocab import truth_format
from vocab.frames import quats_to_euler
from vocab.sample_window import SampleWindow
from vocab.ulog import ULogWriter

FLUSH_S = 0.5
KEEP_S = 3600.0               # the .npz holds the newest hour of samples (the ULog all: vocab/sample_window.py)
ROW = struct.Struct("<22d")   # t s, then the truth fields (record)


class TruthLog:
    """Collects truth samples every ``1/rate_hz`` of sim time."""

    def __init__(self, path: str, sim, rate_hz: float = 50.0, info: dict | None = None):
        self.path = path
        self.sim = sim
        self.every = max(1, int(round(sim.rate_hz / rate_hz)))
        self.rows = SampleWindow(ROW.size // 8, int(KEEP_S * rate_hz))
        self.world_rows = deque(maxlen=self.rows.max_rows)     # aligned with the window's rows
        self._n = 0
        self._touchdowns = self._faults = 0
        self.ulog = ULogWriter(os.path.splitext(path)[0] + ".ulg", sim.time_usec,
                               {truth_format.TOPIC: [("double", f) for f in truth_format.FIELDS],
                                "touchdown": [("double", "v_down")]},
                               info=info, flush_every_us=int(FLUSH_S * 1e6))

    def record(self) -> None:
        self._n += 1
        if self._n % self.every:
            return
        body = self.sim.body
        t = self.sim.time_usec
        bat = self.sim.battery
        row = (*body.p, *body.v, *body.q, float(body.on_ground), bat.voltage, bat.current, bat.soc,
               self.sim.airspeed(), *self.sim.wind, *body.accel_ned)
        self.rows.append(ROW.pack(t / 1e6, *row))
        self.ulog.data(truth_format.TOPIC, t, row)
        self._stream_events()
        self.ulog.tick(t)
        if self.sim.world is not None:
            self.world_rows.append(self.sim.world.sample(t / 1e6))

    def _stream_events(self) -> None:
        """Touchdowns and fault events since the last sample."""
        touchdowns, events = self.sim.body.touchdowns, self.sim.fault_events
        for t, v_down in touchdowns[self._touchdowns:]:
            self.ulog.data("touchdown", round(t * 1e6), (v_down,))
        for t, text in events[self._faults:]:
            self.ulog.text(6, round(t * 1e6), text)
        self._touchdowns, self._faults = len(touchdowns), len(events)

    def write(self) -> None:
        self._stream_events()
        self.ulog.close()
        data = self.rows.to_numpy()
        events = self.sim.fault_events
        touchdowns = np.array([(t, vz) for t, vz in self.sim.body.touchdowns], dtype=float).reshape(-1, 2)
        folder = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(folder, exist_ok=True)
        tmp = self.path + ".tmp.npz"
        np.savez(tmp, t=data[:, 0], pos=data[:, 1:4], vel=data[:, 4:7], quat=data[:, 7:11],
                 euler=quats_to_euler(data[:, 7:11]), on_ground=data[:, 11] > 0.5, touchdowns=touchdowns,
                 battery_v=data[:, 12], battery_a=data[:, 13], battery_soc=data[:, 14], airspeed=data[:, 15],
                 wind=data[:, 16:19], accel=data[:, 19:22],
                 fault_t=np.array([t for t, _ in events], dtype=float),
                 fault_event=np.array([text for _, text in events], dtype=str), **self._world_arrays())
        os.replace(tmp, self.path)

    def _world_arrays(self) -> dict:
        """The world's keys (see the module docstring); none without a world."""
        world, rows, out = self.sim.world, self.world_rows, {}
        if world is None:
            return out
        if world.platform is not None:
            out["platform_pos"] = np.array([r.platform_pos for r in rows], dtype=float).reshape(-1, 3)
            out["platform_vel"] = np.array([r.platform_vel for r in rows], dtype=float).reshape(-1, 3)
            out["deck_touchdowns"] = np.array(world.deck_touchdowns, dtype=float).reshape(-1, 6)
        if world.gripper is not None:
            objects = world.gripper.objects
            k = len(objects)
            out["object_names"] = np.array([o.cfg.name for o in objects], dtype=str)
            out["object_pos"] = np.array([r.object_pos for r in rows], dtype=float).reshape(-1, k, 3)
            out["object_attached"] = np.array([r.object_attached for r in rows], dtype=bool).reshape(-1, k)
            out["object_final_pos"] = np.array([o.position(self.sim.body.t) for o in objects], dtype=float)
            out["gripper"] = np.array([r.gripper for r in rows], dtype=float)
        return out
