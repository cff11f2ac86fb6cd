"""``python -m sim_bridge``: run the physics process on its own.

Listens on TCP 4560 + instance for one autopilot (ours or PX4), runs in
lockstep with it and exits when it disconnects. Faults: ``--faults-json``
schedules a list of them from the start; UDP 4660 + instance takes more at
run time (see sim_bridge/server.py and sim_bridge/faults.py). ``--world``
adds a moving landing platform (its camera detections go to UDP 4760 +
instance as LANDING_TARGET) and objects for a gripper (sim_bridge/world.py).
"""
from __future__ import annotations

import argparse
import json
import sys

from sim_bridge.server import SimServer
from sim_bridge.simulation import Simulation
from vocab.pacing import parse_speed


def _json(text: str, kind: type):
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not JSON: {exc}") from None
    if not isinstance(value, kind):
        raise argparse.ArgumentTypeError(f"expected a JSON {'object' if kind is dict else 'list'}")
    return value


def _json_dict(text: str) -> dict:
    return _json(text, dict)


def _json_list(text: str) -> list:
    return _json(text, list)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m sim_bridge", description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default="quad_x", help="vehicle name in sim_bridge/vehicles or a .toml path")
    ap.add_argument("--instance", type=int, default=0, help="shifts the TCP port: 4560 + instance")
    ap.add_argument("--speed", type=parse_speed, default=1.0, help="real-time factor, or 'max' to run free")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rate", type=float, default=250.0, help="physics/IMU rate in Hz")
    ap.add_argument("--env", type=_json_dict, default={}, help="environment config as JSON (wind, gust, turbulence)")
    ap.add_argument("--sensors", type=_json_dict, default={}, help="sensor config as JSON (noise, rates)")
    ap.add_argument("--battery", type=_json_dict, default={},
                    help='overrides of the vehicle\'s [battery] as JSON, e.g. {"initial_soc": 0.3}')
    ap.add_argument("--faults-json", type=_json_list, default=[],
                    help='faults as a JSON list, e.g. [{"kind": "sensor_stop", "target": "gps", "at_s": 30}]')
    ap.add_argument("--world", type=_json_dict, default={},
                    help='world objects as JSON, e.g. {"platform": {"path": "curve", "speed": 2}, '
                         '"objects": [{"name": "box", "position_ned": [5, 0], "mass_kg": 0.3}]}')
    ap.add_argument("--start", type=_json_dict, default={},
                    help='a fixed-wing\'s in-air start as JSON, e.g. {"speed": 100, "altitude": 1000, "heading_deg": 90}')
    ap.add_argument("--truth-log", help="write ground truth to this .npz when the run ends")
    ap.add_argument("--max-sim-s", type=float, default=float("inf"), help="stop after this much sim time")
    return ap


def build_server(args) -> SimServer:
    """The simulation and its server the parsed arguments describe (ValueError or OSError if bad)."""
    sim = Simulation(args.vehicle, env=args.env, sensors=args.sensors, seed=args.seed, rate_hz=args.rate,
                     battery=args.battery, faults=args.faults_json, world=args.world, start=args.start)
    return SimServer(sim, instance=args.instance, speed=args.speed, truth_log=args.truth_log,
                     max_sim_s=args.max_sim_s)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        server = build_server(args)
    except (ValueError, OSError) as exc:
        print(f"sim_bridge: {exc}", file=sys.stderr)
        return 2
    srv = server.listen()
    if server.control:
        print(f"sim_bridge: fault control on udp:{server.host}:{server.control_port}", flush=True)
    print(f"sim_bridge: {server.sim.vehicle.name} listening on tcp:{server.host}:{server.port}", flush=True)
    try:
        server.serve(srv)
    except KeyboardInterrupt:
        pass
    print(f"sim_bridge: stopped after {server.steps} steps ({server.sim.time_usec / 1e6:.1f} s sim)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
