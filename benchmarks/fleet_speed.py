"""How many vehicles this machine flies at speed 1, and how campaigns scale with workers.

1. **Fleet at speed 1.** N quads (sitl/fleet.py: each instance one process,
   simulator and FCC in it, pinned round robin over the cores; Zenoh on, as
   ``sitl run --count`` starts them) take off to 10 m and hover. One pymavlink
   connection on the fleet's shared ground-station port reads every vehicle's
   ATTITUDE for ``--seconds`` (a raw socket: ``worst_lags``). A vehicle's pacing lag at a sample is the wall
   time since its first sample minus its FCC clock (ATTITUDE.time_boot_ms)
   since then: how far it fell behind real time; the figure is the worst over
   the window. N = 1, 2, ... until one vehicle's worst lag passes 10 ms
   (``--lag-ms``) or ``--max`` vehicles.
2. **Campaign throughput.** The same campaign (the square_wind scenario,
   ``--runs`` cases) on 1 worker and on 2: sim-seconds flown per wall-second,
   and the ratio.

Prints its figures; it asserts nothing (tests never time anything).
"""
from __future__ import annotations

import argparse
import os
import socket
import struct
import sys
import tempfile
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as C  # noqa: E402

from sitl import campaign as campaigns  # noqa: E402
from sitl import fleet  # noqa: E402
from sitl.processes import SitlConfig  # noqa: E402
from vocab import ports  # noqa: E402
from vocab.fleet import ZenohOptions  # noqa: E402

BASE = 560                      # instances 560.. (the launcher's ad-hoc range)
SHARED = ports.gcs(599)         # the fleet's ground-station port here: instance 599's own, unused
ATTITUDE_ID = C.MAVLINK_MSG_ID_ATTITUDE.to_bytes(3, "little")


def _take_off_all(conn, n: int, timeout_s: float = 90.0) -> None:
    """ARM each vehicle until it accepts, then NAV_TAKEOFF to 10 m; returns when every one is in the air."""
    armed, flying, deadline, next_try = set(), set(), time.monotonic() + timeout_s, 0.0
    while len(flying) < n:
        if time.monotonic() > deadline:
            raise RuntimeError(f"only {sorted(flying)} of {n} vehicles took off within {timeout_s:g} s")
        if time.monotonic() > next_try:
            for sysid in range(1, n + 1):
                if sysid not in armed:
                    conn.mav.command_long_send(sysid, 1, C.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            next_try = time.monotonic() + 1.0
        m = conn.recv_match(type=["COMMAND_ACK", "EXTENDED_SYS_STATE"], blocking=True, timeout=0.5)
        if m is None:
            continue
        sysid = m.get_srcSystem()
        if m.get_type() == "COMMAND_ACK" and m.command == C.MAV_CMD_COMPONENT_ARM_DISARM and m.result == 0:
            if sysid not in armed:
                armed.add(sysid)
                conn.mav.command_long_send(sysid, 1, C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, float("nan"), 0, 0, 10.0)
        elif m.get_type() == "EXTENDED_SYS_STATE" and m.landed_state == C.MAV_LANDED_STATE_IN_AIR:
            flying.add(sysid)


def worst_lags(port: int, n: int, seconds: float) -> dict:
    """Each vehicle's worst pacing lag (s) over ``seconds`` of wall time, from its ATTITUDE.

    A raw socket and only the two fields needed (MAVLink 2 header: system ID at byte 5, message
    ID at bytes 7-9; ATTITUDE's time_boot_ms first in its payload): parsing all of N vehicles'
    streams in pymavlink would make this reader the laggard it measures."""
    first, worst = {}, {}
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.settimeout(1.0)
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            try:
                data = sock.recv(2048)
            except socket.timeout:
                continue
            now = time.monotonic()
            if len(data) < 14 or data[0] != 0xFD or data[7:10] != ATTITUDE_ID:
                continue
            sysid, fcc_s = data[5], struct.unpack_from("<I", data, 10)[0] / 1000
            w0, f0 = first.setdefault(sysid, (now, fcc_s))
            worst[sysid] = max(worst.get(sysid, 0.0), (now - w0) - (fcc_s - f0))
    finally:
        sock.close()
    missing = [k for k in range(1, n + 1) if k not in first]
    if missing:
        raise RuntimeError(f"no ATTITUDE from vehicles {missing}")
    return dict(sorted(worst.items()))


def fleet_at_speed_1(n: int, seconds: float, run_dir: str, pin: bool) -> dict:
    base = SitlConfig(instance=BASE, speed=1.0, run_dir=run_dir, gcs_shared_port=SHARED, pin=pin,
                      zenoh=ZenohOptions(prefix=f"bench{os.getpid()}"))
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{SHARED}", source_system=250)
    try:
        with fleet.Fleet(fleet.configs(base, n)):
            _take_off_all(conn, n)
            conn.close()                      # the port is the raw reader's now
            time.sleep(2.0)                  # the climb's end
            return worst_lags(SHARED, n, seconds)
    finally:
        conn.close()


def campaign_throughput(workers: int, runs: int, out: str) -> tuple[float, float]:
    path = os.path.join(out, "bench.toml")
    with open(path, "w") as f:
        f.write(f'scenario = "square_wind"\nseeds = {runs}\n[sweep]\n"env.wind_speed" = {{values = [4.0]}}\n')
    campaign = campaigns.load(path)
    started = time.monotonic()
    rows = campaigns.run(campaign, os.path.join(out, f"w{workers}"), workers=workers, progress=False)
    wall = time.monotonic() - started
    if not all(r["passed"] for r in rows):
        raise RuntimeError(f"a benchmark run failed: {[r.get('error') for r in rows if not r['passed']]}")
    return campaigns.throughput(rows, wall), wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="hover window per fleet size (wall s)")
    ap.add_argument("--lag-ms", type=float, default=10.0)
    ap.add_argument("--max", type=int, default=12, help="the largest fleet tried")
    ap.add_argument("--runs", type=int, default=6, help="campaign runs per worker count (0: no campaign)")
    ap.add_argument("--skip-fleet", action="store_true")
    ap.add_argument("--no-pin", action="store_true", help="let the OS place the vehicles (sitl run --no-pin)")
    args = ap.parse_args()
    cores = len(os.sched_getaffinity(0))
    print(f"fleet_speed on {cores} cores, {time.strftime('%Y-%m-%d %H:%M')}, vehicles "
          + ("placed by the OS" if args.no_pin else "pinned round robin"))
    out = tempfile.mkdtemp(prefix="fleet-speed-")
    held = 0
    for n in [] if args.skip_fleet else range(1, args.max + 1):
        lags = fleet_at_speed_1(n, args.seconds, os.path.join(out, f"fleet{n}"), pin=not args.no_pin)
        worst = max(lags.values())
        print(f"  {n:2d} vehicles hovering at speed 1: worst pacing lag {1e3 * worst:6.1f} ms "
              f"(per vehicle: {' '.join(f'{1e3 * v:.1f}' for v in lags.values())})", flush=True)
        if worst * 1e3 >= args.lag_ms:
            break
        held = n
    if not args.skip_fleet:
        print(f"most vehicles at speed 1 with every pacing lag under {args.lag_ms:g} ms: {held}")
    if args.runs < 1:
        return 0
    one, wall1 = campaign_throughput(1, args.runs, out)
    two, wall2 = campaign_throughput(2, args.runs, out)
    print(f"campaign of {args.runs} square_wind runs: 1 worker {one:.1f} sim-s/wall-s ({wall1:.0f} s), "
          f"2 workers {two:.1f} sim-s/wall-s ({wall2:.0f} s): {two / one:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
