"""Soak: a day of simulated flying at --speed max, to show nothing leaks.

One SITL instance (one process, as ``sitl run`` starts it, with its truth
log, flight logs and tlog) flies the square mission again and again. Each
mission gets one random fault from the simulator's catalogue
(sim_bridge/faults.py), scheduled at a random instant of the flight for a
random duration: a stopped or frozen magnetometer or barometer, degraded
GPS, a short GPS fix loss, a weak motor, a wind step. Left out, each for a
reason: an IMU stop (the FCC stops the motors, by design: the vehicle
falls), a dead motor (a quad cannot fly on three), a battery drain (the
soak has no battery swap; the pack is sized for the day instead, and
nothing else about it changes). Meanwhile a second ground station on the
wall clock connects to the ground-station port, asks for the parameter
list and the mission, and drops off again, over and over.

Every simulated minute it records the FCC process's RSS memory and open
file descriptors, the size of everything it has written, and the time a
4 ms tick takes (SYS_STATUS.load, the scheduler's busy share of the
period). At the end: RSS slope after the warm-up (per cent of the mean per
simulated hour, by least squares; the issue's bound is 1 %), every
mission's outcome (completed, ended by a failsafe landing, or lost: a
mission that neither completed nor landed in its time is lost), the wall
time. soak.csv, soak.json and soak.png (memory and tick time over the
simulated hours) go to --out.

    python benchmarks/soak.py [--hours 24] [--warmup-hours 2] [--out runs/soak] [--instance 580]
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import random
import socket
import sys
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numpy as np  # noqa: E402
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from gcs_tools import missionfile  # noqa: E402
from gcs_tools.simgcs import GcsTimeout, SimClockGcs  # noqa: E402
from sitl.processes import SitlConfig, SitlProcesses  # noqa: E402
from vocab import ports  # noqa: E402

MISSION = "missions/square.waypoints"
MISSION_TIMEOUT_S = 400.0          # sim s: the square takes ~90 s; a failsafe landing less
FAULTS = (                         # (spec, shortest and longest duration s)
    ({"kind": "sensor_stop", "target": "mag"}, 5, 30),
    ({"kind": "sensor_stop", "target": "baro"}, 5, 30),
    ({"kind": "sensor_freeze", "target": "mag"}, 5, 20),
    ({"kind": "sensor_freeze", "target": "baro"}, 5, 20),
    ({"kind": "gps_degrade", "noise_m": 2.0}, 10, 40),
    ({"kind": "gps_degrade", "fix_loss": True}, 2, 8),
    ({"kind": "motor_failure", "motor": 1, "thrust_factor": 0.85}, 10, 40),
    ({"kind": "wind", "speed": 6.0, "dir_deg": 270.0}, 10, 60),
)
BATTERY = {"capacity_ah": 5.1 * 200}   # a day of hovering on one pack (no swap in the soak)


class DroppingGcs(threading.Thread):
    """A wall-clock ground station that connects, asks, and vanishes, again and again."""

    def __init__(self, instance: int, seed: int):
        super().__init__(daemon=True)
        self.port, self.rng = ports.gcs(instance), random.Random(seed)
        self.sessions = self.answers = 0
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            self._session(self.rng.uniform(1.0, 6.0))
            self.stop.wait(self.rng.uniform(1.0, 8.0))          # gone: the socket is closed

    def _session(self, seconds: float) -> None:
        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}", source_system=250, source_component=190)
        try:
            self.sessions += 1
            end, asked = time.monotonic() + seconds, False
            while time.monotonic() < end and not self.stop.is_set():
                conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                if not asked and conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0) is not None:
                    conn.mav.param_request_list_send(1, 1)
                    conn.mav.mission_request_list_send(1, 1, 0)
                    asked = True
                m = conn.recv_match(type=["PARAM_VALUE", "MISSION_COUNT"], blocking=True, timeout=0.5)
                self.answers += m is not None
        finally:
            conn.close()


class Recorder:
    """One row per simulated minute (module docstring)."""

    def __init__(self, procs: SitlProcesses, gcs: SimClockGcs):
        self.procs, self.gcs = procs, gcs
        self.rows, self.next_s, self.wall0 = [], 0.0, time.monotonic()
        self.missions = {"completed": 0, "failsafe": 0, "lost": 0}

    def __call__(self, msg) -> None:
        if self.gcs.sim_s >= self.next_s:
            self.next_s += 60.0
            self.rows.append(self.sample())

    def sample(self) -> dict:
        pid = self.procs.fcc.pid
        with open(f"/proc/{pid}/status") as f:
            rss_kb = next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
        status = self.gcs.latest.get("SYS_STATUS")
        return {"sim_h": self.gcs.sim_s / 3600, "wall_s": time.monotonic() - self.wall0, "rss_mb": rss_kb / 1024,
                "fds": len(os.listdir(f"/proc/{pid}/fd")), "written_mb": _size(self.procs.cfg.run_dir) / 2**20,
                "tick_us": status.load / 1000 * 4000 if status is not None else float("nan"),
                **self.missions}


def _size(folder: str) -> int:
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, files in os.walk(folder) for f in files)


def fly_one(gcs: SimClockGcs, items, rng: random.Random, procs: SitlProcesses) -> str:
    """One mission with one fault; its outcome ('completed', 'failsafe' or 'lost')."""
    for kept in (gcs.reached, gcs.statustexts, gcs.acks):     # the script's own lists: a day of them
        kept.clear()
    if gcs.upload_mission(items) != mavlink.MAV_MISSION_ACCEPTED:
        return "lost"
    gcs.arm(120.0)
    if gcs.command_ok(mavlink.MAV_CMD_MISSION_START, 0, 0) != mavlink.MAV_RESULT_ACCEPTED:
        return "lost"
    spec, shortest, longest = rng.choice(FAULTS)
    _inject(gcs, procs.cfg.instance, {**spec, "at_s": gcs.sim_s + rng.uniform(5.0, 80.0),
                                      "duration_s": rng.uniform(shortest, longest)})
    last = len(items) - 1
    gcs.wait(lambda: any(seq == last for _, seq in gcs.reached) or not gcs.armed, MISSION_TIMEOUT_S, "mission")
    completed = any(seq == last for _, seq in gcs.reached)
    if gcs.armed and gcs.landed_state != mavlink.MAV_LANDED_STATE_ON_GROUND:
        gcs.command_ok(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, float("nan"))
    gcs.wait(lambda: not gcs.armed, 300.0, "landed and disarmed")
    gcs.hold(5.0)
    return "completed" if completed else "failsafe"


def _inject(gcs: SimClockGcs, instance: int, spec: dict) -> None:
    """Schedule a fault through the simulator's control port. The FCC is held at the scripted
    ground station's barrier meanwhile, and the simulator answers between steps: let sim time
    run while the answer comes."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.sendto(json.dumps({"fault": spec}).encode(), ("127.0.0.1", ports.sim_control(instance)))
        gcs.hold(0.2)
        sock.settimeout(5.0)
        reply = json.loads(sock.recv(65536))
    if not reply.get("ok"):
        raise RuntimeError(f"fault refused: {reply}")


def soak(args) -> dict:
    cfg = SitlConfig(vehicle="quad_x", instance=args.instance, run_dir=args.out, seed=args.seed, speed=0.0,
                     gcs_on_sim_clock=True, sim_args=["--battery", json.dumps(BATTERY)])
    items = missionfile.read(MISSION).items
    rng = random.Random(args.seed)
    gcs = SimClockGcs(cfg.instance)
    procs = SitlProcesses(cfg)
    dropping = DroppingGcs(cfg.instance, args.seed)
    rec = Recorder(procs, gcs)
    gcs.on_message = rec
    with procs:
        gcs.wait_heartbeat()
        dropping.start()
        while gcs.sim_s < args.hours * 3600:
            try:
                outcome = fly_one(gcs, items, rng, procs)
            except (GcsTimeout, RuntimeError) as exc:
                outcome = "lost"
                print(f"mission lost at {gcs.sim_s / 3600:.2f} h: {exc}", flush=True)
            rec.missions[outcome] += 1
            if sum(rec.missions.values()) % 20 == 0:
                print(f"{gcs.sim_s / 3600:6.2f} h sim, {time.monotonic() - rec.wall0:7.0f} s wall: {rec.missions}, "
                      f"RSS {rec.rows[-1]['rss_mb']:.1f} MB", flush=True)
        rec.rows.append(rec.sample())
        dropping.stop.set()
        gcs.close()
    dropping.join(20)
    return report(args, rec, dropping, procs)


def report(args, rec: Recorder, dropping: DroppingGcs, procs: SitlProcesses) -> dict:
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "soak.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rec.rows[0]))
        w.writeheader()
        w.writerows(rec.rows)
    h = np.array([r["sim_h"] for r in rec.rows])
    rss = np.array([r["rss_mb"] for r in rec.rows])
    after = h >= args.warmup_hours
    slope = np.polyfit(h[after], rss[after], 1)[0] if after.sum() > 2 else float("nan")
    fds = [r["fds"] for r in rec.rows]
    ticks = np.array([r["tick_us"] for r in rec.rows], dtype=float)
    summary = {
        "sim_hours": float(h[-1]), "wall_s": rec.rows[-1]["wall_s"], "missions": rec.missions,
        "rss_mb_start_end": [float(rss[after][0]) if after.any() else None, float(rss[-1])],
        "rss_slope_pct_per_h": float(100 * slope / rss[after].mean()) if after.any() else None,
        "rss_max_mb": float(rss.max()), "fds_min_max": [min(fds), max(fds)],
        "written_mb": rec.rows[-1]["written_mb"],
        "tick_us_p50_p99_max": [float(np.nanpercentile(ticks, q)) for q in (50, 99, 100)],
        "gcs_sessions": dropping.sessions, "gcs_answers": dropping.answers,
        "fcc_exit": procs.fcc.returncode,
    }
    with open(os.path.join(args.out, "soak.json"), "w") as f:
        json.dump(summary, f, indent=1)
    _plot(args.out, h, rss, ticks, [r["written_mb"] for r in rec.rows], args.warmup_hours)
    return summary


def _plot(out: str, h, rss, ticks, written, warmup_h: float) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b, c) = plt.subplots(3, 1, sharex=True, figsize=(9, 8))
    a.plot(h, rss)
    a.axvline(warmup_h, color="grey", ls=":")
    a.set_ylabel("FCC+sim RSS (MB)")
    b.plot(h, ticks, lw=0.6)
    b.set_ylabel("tick compute (us of 4000)")
    c.plot(h, written)
    c.set_ylabel("written (MB)")
    c.set_xlabel("simulated hours")
    fig.suptitle("soak: memory, tick time and logs over a simulated day")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "soak.png"), dpi=110)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=24.0)
    ap.add_argument("--warmup-hours", type=float, default=2.0)
    ap.add_argument("--out", default="runs/soak")
    ap.add_argument("--instance", type=int, default=580)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    summary = soak(args)
    print(json.dumps(summary, indent=1))
    ok = summary["missions"]["lost"] == 0 and (summary["rss_slope_pct_per_h"] or 0.0) < 1.0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
