"""Ground-station transfers at speed 1, as a user at 1x feels them.

Starts ``sitl run`` at ``--speed`` (default 1, wall clock), then measures
- a MAVSDK MissionRaw upload of 500 and 2000 waypoints (median of 3 each),
- a full parameter download with pymavlink (PARAM_REQUEST_LIST until every
  index has arrived),
- the rate ATTITUDE arrives at after SET_MESSAGE_INTERVAL asks for 200 Hz.

    python benchmarks/gcs_transfers.py [--speed 1] [--instance 9] [--processes 1|2]

With PX4_BUILD set, PX4 SITL (SIH quad, ../shared/tools/px4-peer/start_px4.sh)
is measured the same way in the same run and printed beside ours.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402

from sitl.processes import SitlConfig, SitlProcesses  # noqa: E402
from sitl.px4_peer import BENCH_INSTANCE, gcs_port, px4_peer  # noqa: E402
from vocab import ports  # noqa: E402

ATTITUDE_ID = 30


def _items(n: int):
    from mavsdk.plugins.mission_raw.mission_raw import MissionItem
    return [MissionItem(i, 6, 16, int(i == 0), 1, 0.0, 0.0, 0.0, float("nan"),
                        int((47.397742 + 1e-5 * (i % 100)) * 1e7), int((8.545594 + 1e-5 * (i // 100)) * 1e7),
                        10.0, 0) for i in range(n)]


def mission_uploads(api_port: int, counts=(500, 2000), rounds: int = 3) -> dict:
    """Median wall seconds of a MissionRaw upload of each count."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw.mission_raw import MissionRaw
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sdk.add_any_connection(f"udpin://0.0.0.0:{api_port}")
    system = sdk.first_autopilot(60.0)
    if system is None:
        raise RuntimeError("MAVSDK found no autopilot")
    mission = MissionRaw(system)
    out = {}
    try:
        for n in counts:
            items, times = _items(n), []
            for _ in range(rounds):
                t0 = time.perf_counter()
                try:
                    mission.upload_mission(items)
                except Exception as exc:  # noqa: BLE001 -- MissionRawError's text lists every item
                    raise RuntimeError(f"{n}-item upload failed: {getattr(exc, 'result', type(exc).__name__)}") from None
                times.append(time.perf_counter() - t0)
            out[n] = statistics.median(times)
    finally:
        mission.destroy()
        system.destroy()
        sdk.destroy()
    return out


def params_and_attitude(gcs_port: int) -> tuple[int, float, float]:
    """(parameter count, download seconds, ATTITUDE Hz when 200 Hz is asked for)."""
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=250, source_component=190)
    try:
        hb = conn.wait_heartbeat(timeout=60)
        if hb is None:
            raise RuntimeError("no heartbeat on the GCS port")
        target = (hb.get_srcSystem(), hb.get_srcComponent())
        t0 = time.perf_counter()
        conn.mav.param_request_list_send(*target)
        seen, total = set(), None
        while total is None or len(seen) < total:
            m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=10)
            if m is None:
                raise RuntimeError(f"parameter download stalled at {len(seen)} of {total}")
            total = m.param_count
            seen.add(m.param_index)
        download_s = time.perf_counter() - t0
        conn.mav.command_long_send(*target, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                   ATTITUDE_ID, 5000, 0, 0, 0, 0, 0)
        time.sleep(1.0)                 # let the new rate settle
        while conn.recv_match(blocking=False) is not None:
            pass
        count, t0 = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - t0) < 3.0:
            if conn.recv_match(type="ATTITUDE", blocking=True, timeout=0.5) is not None:
                count += 1
        return total, download_s, count / elapsed
    finally:
        conn.close()


def measure(api_port: int, gcs_port: int) -> dict:
    uploads = mission_uploads(api_port)
    n, download_s, attitude_hz = params_and_attitude(gcs_port)
    return {"upload_500_s": uploads[500], "upload_2000_s": uploads[2000], "params": n,
            "params_s": download_s, "attitude_hz": attitude_hz}


def ours(args) -> dict:
    cfg = SitlConfig(instance=args.instance, speed=args.speed, run_dir=tempfile.mkdtemp(prefix="gcs-bench-"),
                     processes=args.processes)
    with SitlProcesses(cfg):
        return measure(ports.api(args.instance), ports.gcs(args.instance))


def px4(build: str, instance: int) -> dict:
    with px4_peer(build, "sih", instance, speed=1):
        return measure(ports.api(instance), gcs_port(instance))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--instance", type=int, default=9)
    ap.add_argument("--processes", type=int, choices=(1, 2), default=1)
    args = ap.parse_args()
    rows = {"this project": ours(args)}
    if os.environ.get("PX4_BUILD"):
        rows["PX4 SITL (SIH)"] = px4(os.environ["PX4_BUILD"], BENCH_INSTANCE)
    print(f"ground-station transfers, sitl run --speed {args.speed:g}, {args.processes} process(es)")
    print(f"{'':<16}{'500 items':>11}{'2000 items':>12}{'params':>16}{'ATTITUDE @200':>15}")
    for name, r in rows.items():
        print(f"{name:<16}{r['upload_500_s']:>10.3f}s{r['upload_2000_s']:>11.3f}s"
              f"{r['params']:>6} in {r['params_s']:.2f}s{r['attitude_hz']:>12.0f} Hz")
    if len(rows) == 2:
        a, b = rows.values()
        print(f"upload ratio (PX4 / ours): 500 items {b['upload_500_s'] / a['upload_500_s']:.2f}, "
              f"2000 items {b['upload_2000_s'] / a['upload_2000_s']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
