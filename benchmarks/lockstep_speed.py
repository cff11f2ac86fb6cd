"""Lockstep speed: sim-seconds per wall-second for a 60 s hover.

Flies take-off, a 60 s hover and a landing with every loop at its default
rate (IMU/estimator/attitude/mixer 250 Hz, FL 125 Hz, position 50 Hz,
navigator 10 Hz, GCS 50 Hz, GCS lockstep 10 Hz), sensor noise on, and
prints the real-time factor of the hover alone and of the whole flight.

    python benchmarks/lockstep_speed.py [--no-pin] [--vehicle x8] [--profile] [--processes 1 2]

``--vehicle a37`` (the fixed-wing class) flies its runway take-off and climb-out to 150 m
instead and prints that flight's real-time factor.

Both SITL modes fly, one after the other in the same run: one process
(simulator and FCC with a direct link, sitl/one_process.py) and two
processes over TCP (the PX4 simulator API). With PX4_BUILD set, PX4 SIH
(speed factor 100) hovers in the same run and the ratios are printed.

``--profile`` runs both processes under cProfile (slower) and prints where
their time goes; ``--breakdown`` runs simulator and FCC in one process
without sockets, flying the same hover, and prints the microseconds per
tick of each stage (the rest of a lockstep tick is the two socket
hand-overs).
"""
from __future__ import annotations

import argparse
import os
import pstats
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from fcc.airframes import load_airframe  # noqa: E402
from sitl.flight import HoverPlan, TakeoffPlan, fly_takeoff, run_flight  # noqa: E402
from sitl.processes import SitlConfig  # noqa: E402
from vocab import ports  # noqa: E402

PERIOD_US = 4000


class _Capture:
    def sendall(self, data):
        self.data = data


def breakdown(vehicle: str, sim_s: float = 40.0) -> None:
    """Per-stage cost of one tick, in-process, during take-off and hover, with the flight log
    (ULog, fcc/logger.py) written and without it, one after the other."""
    costs = {mode: _breakdown(vehicle, sim_s, mode) for mode in (0, -1)}
    on, off = costs[0], costs[-1]
    print(f"\nthe flight log's cost: {on - off:+.1f} us per tick of compute with the ULog written (SDLOG_MODE 0) "
          f"against none (-1): {on:.1f} against {off:.1f} us, {100 * (on - off) / off:+.1f} %")


def _breakdown(vehicle: str, sim_s: float, sdlog_mode: int) -> float:
    from time import perf_counter as pc

    from fcc.app import FlightControlComputer
    from sim_bridge.server import SimServer
    from sim_bridge.simulation import Simulation
    sim = Simulation(vehicle)
    server = SimServer(sim)
    fcc = FlightControlComputer(vehicle, instance=19, state_dir=tempfile.mkdtemp(),
                                overrides={"SDLOG_MODE": sdlog_mode})
    fcc.link.sock = _Capture()
    cost = dict.fromkeys(("sim decode", "fcc decode", "fcc tasks", "fcc encode", "sim step+sensors+encode"), 0.0)
    data, n = server._outgoing(), int(sim_s * 1e6 / PERIOD_US)
    import gc
    gc.collect()
    gc.freeze()          # as FlightControlComputer.run does: the 1 Hz gc task then sees only new objects
    gc.disable()
    for k in range(n):
        if k == 500:
            fcc.commander.arm(force=True)
            fcc.commander.takeoff(10.0)
        t0 = pc()
        msgs = fcc.link.parser.parse(data)
        t1 = pc()
        for m in msgs:
            if fcc.link._handle(m):
                motors, armed = fcc._tick(fcc.link.now_us)
                t2 = pc()
                fcc.link._send_actuators(motors, armed)
        t3 = pc()
        controls = server.parser.parse(fcc.link.sock.data)[0].controls
        t4 = pc()
        sim.step(controls)
        data = server._outgoing()
        t5 = pc()
        for key, dt in zip(cost, (t4 - t3, t1 - t0, t2 - t1, t3 - t2, t5 - t4)):
            cost[key] += dt
    total = sum(cost.values())
    logger = next(r for r in fcc.scheduler.report() if r["name"] == "logger")
    fcc.logger.close()
    for ep in fcc.endpoints:           # the next run binds the same ports
        ep.close()
    print(f"\nin-process breakdown, {vehicle}, {n} ticks (take-off + hover), SDLOG_MODE {sdlog_mode}, us per tick:")
    for key, value in cost.items():
        print(f"  {key:<26}{value / n * 1e6:7.1f}")
    print(f"  {'total compute':<26}{total / n * 1e6:7.1f}  (= {PERIOD_US / (total / n * 1e6):.1f}x real time before IPC)")
    print(f"  of it the logger task       {logger['mean_us'] * logger['runs'] / n:7.1f}  "
          f"({logger['runs']} runs of {logger['mean_us']:.1f} us)")
    print(fcc.scheduler.table())
    return total / n * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default="quad_x")
    ap.add_argument("--hover", type=float, default=60.0)
    ap.add_argument("--no-pin", action="store_true")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--instance", type=int, default=7)
    ap.add_argument("--breakdown", action="store_true")
    ap.add_argument("--processes", type=int, nargs="+", choices=(1, 2), default=[1, 2],
                    help="the modes to fly, one after the other (default both: 1 = one process, 2 = TCP)")
    args = ap.parse_args()
    if args.breakdown:
        breakdown(args.vehicle)
        return 0
    results = {}
    for processes in args.processes:
        results[processes] = _fly(args, processes)
        if results[processes] is None:
            return 1
    if os.environ.get("PX4_BUILD"):
        px4 = px4_sih_speed(os.environ["PX4_BUILD"], args.hover)
        print(f"PX4 SIH (speed factor 100), hovering: {px4:.1f}x real time")
        for processes, ours in results.items():
            print(f"  ratio ours / PX4, {processes} process(es): {ours / px4:.2f}")
    return 0


def px4_sih_speed(build: str, seconds: float) -> float:
    """PX4 SIH's real-time factor at speed factor 100 after a take-off to a
    hover: its boot clock (SYSTEM_TIME.time_boot_ms) against the wall clock
    over ``seconds`` of sim time."""
    import time

    from pymavlink import mavutil

    from sitl.px4_peer import BENCH_INSTANCE, px4_peer
    with px4_peer(build, "sih", BENCH_INSTANCE, speed=100):
        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{ports.api(BENCH_INSTANCE)}", source_system=250)
        try:
            hb = conn.wait_heartbeat(timeout=60)
            target = (hb.get_srcSystem(), hb.get_srcComponent())
            for _ in range(100):          # arm and take off once the estimator is ready
                conn.mav.command_long_send(*target, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0,
                                           0, 0)
                ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0)
                if ack is not None and ack.result == 0:
                    break
            conn.mav.command_long_send(*target, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, float("nan"),
                                       float("nan"), float("nan"), 10.0)
            t0 = conn.recv_match(type="SYSTEM_TIME", blocking=True, timeout=10)
            w0 = time.monotonic()
            while True:
                m = conn.recv_match(type="SYSTEM_TIME", blocking=True, timeout=10)
                if (m.time_boot_ms - t0.time_boot_ms) / 1000 >= seconds:
                    return (m.time_boot_ms - t0.time_boot_ms) / 1000 / (time.monotonic() - w0)
        finally:
            conn.close()


def _fly(args, processes: int) -> int:
    run_dir = tempfile.mkdtemp(prefix="lockstep-bench-")
    cfg = SitlConfig(vehicle=args.vehicle, instance=args.instance, pin=not args.no_pin, run_dir=run_dir,
                     profile=args.profile, processes=processes)
    fixed_wing = load_airframe(args.vehicle).vehicle_class == "fixedwing"
    if fixed_wing:                 # the runway take-off and climb-out to 150 m (what the A-37 flies so far)
        s = run_flight(cfg, TakeoffPlan(), script=fly_takeoff)
    else:
        s = run_flight(cfg, HoverPlan(takeoff_alt=10.0, hover_s=args.hover))
    if not s.get("ok"):
        print("flight failed:", s.get("error"))
        return None
    mode = "one process (direct link)" if processes == 1 else "two processes (TCP)"
    print(f"vehicle {args.vehicle}, {mode}, pinned to one core: {not args.no_pin}, profiled: {args.profile}")
    key = "climb_speedup" if fixed_wing else "hover_speedup"
    what = "take-off and climb-out" if fixed_wing else f"hover  {args.hover:.0f} s sim"
    print(f"  {what}: {s[key]:.1f}x real time")
    print(f"  flight {s['sim_time_s']:.1f} s sim in {s['wall_time_s']:.1f} s wall: {s['speedup']:.1f}x real time")
    print(f"  FCC load {s['fcc']['load']:.3f} of the 4 ms period, overruns {s['fcc']['overruns']}")
    if args.profile:
        for name in ("sitl.one_process",) if processes == 1 else ("fcc", "sim_bridge"):
            print(f"\n=== {name}: top functions by own time ===")
            pstats.Stats(os.path.join(run_dir, f"{name}.prof")).sort_stats("tottime").print_stats(18)
    return s[key]


if __name__ == "__main__":
    sys.exit(main())
