"""Real time under load: ``sitl run --speed 1`` while other work saturates the machine.

Starts SITL at speed 1, then (unless ``--no-load``) one CPU-bound process
per core plus one process writing and fsyncing a file in a loop, and
measures for ``--seconds`` of wall time:
- command-ACK latency: COMMAND_LONG (REQUEST_MESSAGE of AUTOPILOT_VERSION)
  to its COMMAND_ACK, p50 / p99 / max, on the GCS port;
- pacing lag: how far the FCC's clock (ATTITUDE.time_boot_ms) falls behind
  the wall clock over the run (speed 1: ideally 0), and its worst dip;
- a 500-item mission upload (pymavlink, the mission protocol by hand).

    python benchmarks/load_realtime.py [--seconds 20] [--no-load] [--instance 6]
"""
from __future__ import annotations

import argparse
import multiprocessing
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as C  # noqa: E402

from sitl.processes import SitlConfig, SitlProcesses  # noqa: E402
from vocab import ports  # noqa: E402


def _burn() -> None:
    while True:
        pass


def _write(path: str) -> None:
    block = os.urandom(1 << 20)
    while True:
        with open(path, "wb") as f:
            for _ in range(16):
                f.write(block)
            f.flush()
            os.fsync(f.fileno())


def start_load(tmpdir: str) -> list:
    procs = [multiprocessing.Process(target=_burn, daemon=True) for _ in range(os.cpu_count() or 2)]
    procs.append(multiprocessing.Process(target=_write, args=(os.path.join(tmpdir, "load.bin"),), daemon=True))
    for p in procs:
        p.start()
    return procs


def _ack_latency(conn, target) -> float | None:
    t0 = time.perf_counter()
    conn.mav.command_long_send(*target, C.MAV_CMD_REQUEST_MESSAGE, 0, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                               0, 0, 0, 0, 0, 0)
    m = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=5,
                        condition=f"COMMAND_ACK.command == {C.MAV_CMD_REQUEST_MESSAGE}")
    return None if m is None else time.perf_counter() - t0


def _upload(conn, target, n: int = 500) -> float | None:
    t0 = time.perf_counter()
    conn.mav.mission_count_send(*target, n, 0)
    while time.perf_counter() - t0 < 60:
        m = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True,
                            timeout=1.0)
        if m is None:
            continue
        if m.get_type() == "MISSION_ACK":
            return time.perf_counter() - t0 if m.type == C.MAV_MISSION_ACCEPTED else None
        seq = m.seq
        conn.mav.mission_item_int_send(*target, seq, 6, 22 if seq == 0 else 16, int(seq == 0), 1, 0, 0, 0,
                                       float("nan"), 473977420 + seq, 85455940, 10.0, 0)
    return None


def measure(instance: int, seconds: float) -> dict:
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{ports.gcs(instance)}", source_system=250)
    try:
        hb = conn.wait_heartbeat(timeout=60)
        target = (hb.get_srcSystem(), hb.get_srcComponent())
        lags, acks, misses = [], [], 0
        while conn.recv_match(blocking=False) is not None:    # the reference: a fresh ATTITUDE, not a queued one
            pass
        att = conn.recv_match(type="ATTITUDE", blocking=True, timeout=10)
        w0, f0 = time.monotonic(), att.time_boot_ms / 1000
        while time.monotonic() - w0 < seconds:
            latency = _ack_latency(conn, target)
            if latency is None:
                misses += 1
            else:
                acks.append(latency)
            while conn.recv_match(blocking=False) is not None:
                pass
            att = conn.recv_match(type="ATTITUDE", blocking=True, timeout=5)
            if att is not None:
                lags.append((time.monotonic() - w0) - (att.time_boot_ms / 1000 - f0))
            time.sleep(0.05)
        upload_s = _upload(conn, target)
    finally:
        conn.close()
    acks.sort()
    return {"ack_p50_ms": 1e3 * statistics.median(acks), "ack_p99_ms": 1e3 * acks[int(0.99 * (len(acks) - 1))],
            "ack_max_ms": 1e3 * acks[-1], "ack_missed": misses, "acks": len(acks),
            "lag_end_s": lags[-1], "lag_max_s": max(lags), "upload_500_s": upload_s}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--no-load", action="store_true")
    ap.add_argument("--instance", type=int, default=6)
    ap.add_argument("--processes", type=int, choices=(1, 2), default=1)
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="load-bench-")
    cfg = SitlConfig(instance=args.instance, speed=1.0, run_dir=tmp, processes=args.processes)
    with SitlProcesses(cfg):
        load = [] if args.no_load else start_load(tmp)
        try:
            r = measure(args.instance, args.seconds)
        finally:
            for p in load:
                p.terminate()
    what = "idle" if args.no_load else f"{os.cpu_count()} CPU burners + a disk writer"
    print(f"sitl run --speed 1, {args.processes} process(es), {what}, {args.seconds:g} s:")
    print(f"  command ACK latency: p50 {r['ack_p50_ms']:.1f} ms, p99 {r['ack_p99_ms']:.1f} ms, "
          f"max {r['ack_max_ms']:.1f} ms ({r['acks']} ACKs, {r['ack_missed']} missing after 5 s)")
    print(f"  pacing lag (wall - FCC clock): {r['lag_end_s'] * 1e3:.0f} ms at the end, worst {r['lag_max_s'] * 1e3:.0f} ms")
    upload = f"{r['upload_500_s']:.3f} s" if r["upload_500_s"] is not None else "FAILED"
    print(f"  500-item mission upload: {upload}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
