"""``sitl``: the launcher.

    sitl run  [--speed 1|N|max] [--vehicle quad_x|x8|a37] [--instance N]
        start sim_bridge + fcc in lockstep and leave them up for ground stations
    sitl fault KIND [key=value ...] [--instance N]
        inject a fault into a running simulator now, e.g.
        `sitl fault motor_failure motor=1 thrust_factor=0.5`, `sitl fault sensor_stop target=gps`
    sitl fly  [MISSION_FILE] [--takeoff-alt 10] [--hover 20] [--json]
        start both free-running, fly the mission (upload, arm, start, follow to
        the end) or a take-off/hover/land, scripted on the sim clock; stop both,
        print a summary (non-zero exit when the flight failed)
"""
from __future__ import annotations

import argparse
import json
import signal
import socket
import sys

from gcs_tools import cli as gcs_cli
from gcs_tools import missionfile
from gcs_tools.errors import GcsError
from sitl.flight import HoverPlan, MissionPlan, fly_mission, run_flight
from sitl.processes import SitlConfig, SitlProcesses
from sitl.scenario_run import run_scenario
from sitl.experiments.report import format_experiment
from sitl.summary import format_summary
from vocab import ports
from vocab.pacing import parse_speed


def _gust(text: str) -> dict:
    try:
        n, e, d, length, start = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError("gust is N,E,D,LENGTH_M,START_S (m/s, m/s, m/s, m, s)") from None
    return {"amplitude": [n, e, d], "length_m": length, "start_s": start}


def _common(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--vehicle", default="quad_x",
                    help="quad_x (Iris-like), x8 (seed-004 octorotor) or a37 (seed-001 fixed-wing)")
    ap.add_argument("--instance", type=int, default=0, help="shifts every port by N")
    ap.add_argument("--seed", type=int, default=0, help="seed of every noise source")
    ap.add_argument("--wind-speed", type=float, default=0.0, help="steady wind (m/s)")
    ap.add_argument("--wind-dir", type=float, default=0.0, help="direction the wind blows from (deg)")
    ap.add_argument("--gust", type=_gust, help="1-cosine gust N,E,D,LENGTH_M,START_S")
    ap.add_argument("--turbulence", type=float, default=0.0, help="Dryden turbulence, wind at 20 ft (m/s)")
    ap.add_argument("--no-noise", action="store_true", help="ideal sensors")
    ap.add_argument("--run-dir", default=None, help="folder for logs (default runs/<command>-<instance>)")
    ap.add_argument("--no-pin", action="store_true", help="don't pin sim and fcc to one CPU core")
    ap.add_argument("--processes", type=int, choices=(1, 2), default=1,
                    help="1: simulator and FCC in one process (direct link, fastest); "
                         "2: two processes over TCP (the PX4 simulator API, as PX4 pairs with a simulator)")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="FCC parameter override for this run, e.g. ACC_CTRL=1 (repeatable)")


def _config(args, command: str) -> SitlConfig:
    env = {"wind_speed": args.wind_speed, "wind_dir_deg": args.wind_dir}
    if args.gust:
        env["gust"] = args.gust
    if args.turbulence:
        env["turbulence"] = {"w20": args.turbulence}
    return SitlConfig(vehicle=args.vehicle, instance=args.instance, seed=args.seed, env=env,
                      sensors={"noise": not args.no_noise}, pin=not args.no_pin, processes=args.processes,
                      fcc_args=[a for p in args.param for a in ("--param", p)],
                      run_dir=args.run_dir or f"runs/{command}-{args.instance}")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="sitl", description="Python MAVLink SITL: launcher",
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="start SITL for ground stations")
    _common(run)
    run.add_argument("--speed", type=parse_speed, default=1.0, help="real-time factor, or 'max'")
    fly = sub.add_parser("fly", help="fly a mission file, or a scripted take-off, hover and landing")
    _common(fly)
    fly.add_argument("mission", nargs="?", help="mission file (.waypoints or .plan); omit to hover")
    fly.add_argument("--scenario", help="scenario file or name in missions/scenarios (faults, battery, expectations)")
    fly.add_argument("--takeoff-alt", type=float, default=10.0, help="take-off altitude above home (m)")
    fly.add_argument("--hover", type=float, default=20.0, help="hover time (s, sim)")
    fly.add_argument("--json", action="store_true", help="print the summary as JSON")
    fault = sub.add_parser("fault", help="inject a fault into a running simulator (sim_bridge's UDP control port)")
    fault.add_argument("kind", help="sensor_stop, sensor_freeze, gps_degrade, motor_failure, wind, battery_drain")
    fault.add_argument("fields", nargs="*", metavar="KEY=VALUE", help="the fault's fields (see sim_bridge/faults.py)")
    fault.add_argument("--instance", type=int, default=0)
    tune = sub.add_parser("tune", help="gcs tune, and the identified constants against the simulator's vehicle",
                          description=gcs_cli.TUNE_DESCRIPTION + " Then puts the identified constants beside the "
                          "true ones of the simulator's vehicle file (sitl/tune_truth.py).")
    gcs_cli.add_tune_arguments(tune)
    gcs_cli.link_options(tune, with_defaults=True)          # for --push
    tune.add_argument("--truth", metavar="VEHICLE", required=True,
                      help="simulator vehicle (name or .toml) to compare the identified constants with")
    tune.add_argument("--airframe", metavar="NAME", help="FCC airframe for --truth (default: the vehicle's name)")
    return ap


def _field(text: str):
    key, sep, value = text.partition("=")
    if not sep:
        raise SystemExit(f"sitl fault: expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def cmd_fault(args) -> int:
    """Send one fault to the simulator's control port and print its answer."""
    spec = {"kind": args.kind, **dict(_field(f) for f in args.fields)}
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(3.0)
        sock.sendto(json.dumps({"fault": spec}).encode(), ("127.0.0.1", ports.SIM_CONTROL + args.instance))
        try:
            reply = json.loads(sock.recv(65536))
        except (socket.timeout, ConnectionRefusedError):
            print(f"sitl fault: no simulator answered on udp:{ports.SIM_CONTROL + args.instance}", file=sys.stderr)
            return 1
    print(json.dumps(reply))
    return 0 if reply.get("ok") else 1


def cmd_run(args) -> int:
    cfg = _config(args, "run")
    cfg.speed = args.speed
    try:
        with SitlProcesses(cfg) as procs:
            _announce(args, cfg)
            procs.wait()
    except KeyboardInterrupt:
        pass
    return 0


def _announce(args, cfg) -> None:
    i = args.instance
    speed = "max" if args.speed <= 0 else f"{args.speed:g}x"
    print(f"SITL up: {args.vehicle}, lockstep at {speed} real time, logs in {cfg.run_dir}\n"
          f"  ground stations (QGC, MAVProxy): FCC sends to udp:127.0.0.1:{14550 + i}\n"
          f"  API clients (MAVSDK udpin://0.0.0.0:{14540 + i}): FCC sends to udp:127.0.0.1:{14540 + i}\n"
          f"  simulator: tcp:127.0.0.1:{4560 + i}\n"
          f"Ctrl-C to stop.", flush=True)


def cmd_fly(args) -> int:
    if args.scenario:
        return _fly_scenario(args)
    if args.mission:
        try:
            mission = missionfile.read(args.mission)
        except (OSError, ValueError) as exc:
            print(f"sitl fly: {exc}", file=sys.stderr)
            return 2
        summary = run_flight(_config(args, "fly"), MissionPlan(args.mission, mission.items), script=fly_mission)
    else:
        summary = run_flight(_config(args, "fly"), HoverPlan(takeoff_alt=args.takeoff_alt, hover_s=args.hover))
    print(json.dumps(summary, indent=1) if args.json else format_summary(summary))
    return 0 if summary.get("ok") else 1


def _terminate(signum, frame):
    raise SystemExit(128 + signum)


def _fly_scenario(args) -> int:
    try:
        summary = run_scenario(args.scenario, instance=args.instance, run_dir=args.run_dir, pin=not args.no_pin)
    except (OSError, ValueError) as exc:
        print(f"sitl fly: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(summary, indent=1, default=str))
    else:
        if "vehicle" in summary:                 # a mission was flown (pick_and_place too)
            print(format_summary(summary))
        if "experiment" in summary:
            print(format_experiment(summary))
        print(f"  scenario {summary['scenario']}: {'PASSED' if summary['passed'] else 'FAILED'}")
        for key, verdict in summary["expect"].items():
            print(f"    {'ok ' if verdict['ok'] else 'BAD'} {key}: {verdict['measured']}")
        for t, _, text in summary.get("events", []):
            print(f"    [{t:7.2f} s] {text}")
    return 0 if summary["passed"] else 1


def cmd_tune(args) -> int:
    """``gcs tune`` with the identified constants compared against the simulator's vehicle."""
    from sitl import tune_truth          # fcc, scipy and python-control: only here
    try:
        airframe = tune_truth.check_vehicle(args.truth, args.airframe)       # a typo fails before the fitting
        gcs_cli._tune(args, annotate=lambda result: tune_truth.truth_table(result, args.truth, airframe))
    except GcsError as exc:
        print(f"sitl tune: {exc}", file=sys.stderr)
        return 1
    return 0


def main(argv=None) -> int:
    signal.signal(signal.SIGTERM, _terminate)
    args = build_parser().parse_args(argv)
    return {"run": cmd_run, "fly": cmd_fly, "fault": cmd_fault, "tune": cmd_tune}[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
