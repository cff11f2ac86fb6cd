"""``sitl``: the launcher.

    sitl run  [--speed 1|N|max] [--vehicle quad_x|x8|a37] [--instance N] [--count N]
        start sim_bridge + fcc in lockstep and leave them up for ground stations;
        --count N: a fleet of N (system IDs 1..N, instances N.., sitl/fleet.py);
        --signing KEYFILE: MAVLink 2 signing (a passphrase file, as MAVProxy's);
        --bind 0.0.0.0: ground stations on other machines
    sitl campaign FILE.toml [--workers N | --dask tcp://HOST:8786] [--out DIR] [--case ID]
        fly a scenario over a grid or sample of its inputs and seeds, one results table and
        plots (sitl/campaign.py); --case ID reruns one case alone
    sitl fault KIND [key=value ...] [--instance N]
        inject a fault into a running simulator now, e.g.
        `sitl fault motor_failure motor=1 thrust_factor=0.5`, `sitl fault sensor_stop target=gps`
    sitl fly  [MISSION_FILE ...] [--count N] [--takeoff-alt 10] [--hover 20] [--json]
        start both free-running, fly the mission (upload, arm, start, follow to
        the end) or a take-off/hover/land, scripted on the sim clock; stop both,
        print a summary (non-zero exit when the flight failed); with --count N
        (or several files) a fleet flies them at once, file k on vehicle k
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import sys
import time

from gcs_tools import cli as gcs_cli
from gcs_tools import missionfile
from gcs_tools.errors import GcsError
from sitl import fleet as sitl_fleet
from sitl.flight import HoverPlan, MissionPlan, fly_mission, run_flight
from sitl.processes import SitlConfig
from sitl.summary import format_summary
from vocab import fleet, ports
from vocab.pacing import parse_speed
from vocab.signing import TRUST_BITS, read_keyfile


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
    ap.add_argument("--count", type=int, default=1, help="a fleet of N vehicles (sitl/fleet.py)")
    ap.add_argument("--gcs-shared-port", type=int, default=ports.GCS_SHARED, metavar="PORT",
                    help="every vehicle also sends its ground-station link here (default 14550, as PX4; 0: none)")
    ap.add_argument("--zenoh", action=argparse.BooleanOptionalAction, default=None,
                    help="publish each vehicle's state on Zenoh (vocab/fleet.py; default: on for run and fleets)")
    fleet.add_arguments(ap, with_enable=False)


def _config(args, command: str) -> SitlConfig:
    env = {"wind_speed": args.wind_speed, "wind_dir_deg": args.wind_dir}
    if args.gust:
        env["gust"] = args.gust
    if args.turbulence:
        env["turbulence"] = {"w20": args.turbulence}
    on_zenoh = args.zenoh if args.zenoh is not None else (command == "run" or args.count > 1)
    return SitlConfig(vehicle=args.vehicle, instance=args.instance, seed=args.seed, env=env,
                      sensors={"noise": not args.no_noise}, pin=not args.no_pin, processes=args.processes,
                      fcc_args=[a for p in args.param for a in ("--param", p)],
                      run_dir=args.run_dir or f"runs/{command}-{args.instance}",
                      gcs_shared_port=args.gcs_shared_port, zenoh=fleet.options(args) if on_zenoh else None)


def _fleet(args, command: str) -> list[SitlConfig]:
    try:
        return sitl_fleet.configs(_config(args, command), args.count)
    except ValueError as exc:
        raise SystemExit(f"sitl {command}: {exc}") from None


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="sitl", description="Python MAVLink SITL: launcher",
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="start SITL for ground stations")
    _common(run)
    run.add_argument("--speed", type=parse_speed, default=1.0, help="real-time factor, or 'max'")
    run.add_argument("--signing", metavar="KEYFILE",
                     help="MAVLink 2 signing: the key of this passphrase file (as MAVProxy's 'signing setup "
                          "PASSPHRASE'); unsigned commands are then refused")
    run.add_argument("--trusted-link", action="append", choices=("gcs", "api"), default=[],
                     help="a link on which SETUP_SIGNING may set the key (MAV_SIGN_TRUST; repeatable)")
    run.add_argument("--bind", default="127.0.0.1", metavar="ADDR",
                     help="address the ground-station links listen on (0.0.0.0 for a remote GCS: use --signing)")
    fly = sub.add_parser("fly", help="fly a mission file, or a scripted take-off, hover and landing")
    _common(fly)
    fly.add_argument("mission", nargs="*", help="mission file(s) (.waypoints or .plan); omit to hover")
    fly.add_argument("--scenario", help="scenario file or name in missions/scenarios (faults, battery, expectations)")
    fly.add_argument("--takeoff-alt", type=float, default=10.0, help="take-off altitude above home (m)")
    fly.add_argument("--hover", type=float, default=20.0, help="hover time (s, sim)")
    fly.add_argument("--json", action="store_true", help="print the summary as JSON")
    campaign = sub.add_parser("campaign", help="a scenario over a grid or sample of its inputs and seeds",
                              description="sitl/campaign.py: the file format, resuming, retries, the report")
    campaign.add_argument("file", help="campaign file (missions/campaigns/*.toml)")
    campaign.add_argument("--out", help="results folder (default runs/campaign-<name>); an unfinished one resumes")
    campaign.add_argument("--workers", type=int, help="parallel runs on this machine (default: one per core)")
    campaign.add_argument("--dask", metavar="ADDRESS", help="run on this Dask scheduler, e.g. tcp://host:8786")
    campaign.add_argument("--case", help="rerun this case alone and compare it with the campaign's row")
    campaign.add_argument("--no-progress", action="store_true", help="no progress bar")
    campaign.add_argument("--keep-runs", choices=("failed", "all", "none"), default="failed",
                          help="whose run folders (logs, truth: ~5 MB a run) stay (default: the failed runs')")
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
        sock.sendto(json.dumps({"fault": spec}).encode(), ("127.0.0.1", ports.sim_control(args.instance)))
        try:
            reply = json.loads(sock.recv(65536))
        except (socket.timeout, ConnectionRefusedError):
            print(f"sitl fault: no simulator answered on udp:{ports.sim_control(args.instance)}", file=sys.stderr)
            return 1
    print(json.dumps(reply))
    return 0 if reply.get("ok") else 1


def cmd_run(args) -> int:
    cfgs = _fleet(args, "run")
    trust = sum(TRUST_BITS[name] for name in set(args.trusted_link))
    link_args = ["--bind", args.bind, *(["--signing", os.path.abspath(args.signing)] if args.signing else []),
                 *(["--param", f"MAV_SIGN_TRUST={trust}"] if trust else [])]
    if args.signing:
        try:
            read_keyfile(args.signing)
        except ValueError as exc:
            print(f"sitl run: {exc}", file=sys.stderr)
            return 2
    for cfg in cfgs:
        cfg.speed = args.speed
        cfg.fcc_args = [*link_args, *cfg.fcc_args]
    try:
        with sitl_fleet.Fleet(cfgs) as vehicles:
            _announce(args, cfgs)
            vehicles.wait()
    except KeyboardInterrupt:
        pass
    return 0


def _announce(args, cfgs) -> None:
    speed = "max" if args.speed <= 0 else f"{args.speed:g}x"
    shared = cfgs[0].gcs_shared_port
    print(f"SITL up: {len(cfgs)} x {args.vehicle}, lockstep at {speed} real time, logs in {args.run_dir or 'runs/'}"
          + (f"\n  every vehicle's ground-station link (QGC, MAVProxy, MAVSDK): udp:127.0.0.1:{shared}" if shared else "")
          + (f"\n  Zenoh: {cfgs[0].zenoh.prefix}/<sysid>/<topic> (gcs fleet)" if cfgs[0].zenoh else ""), flush=True)
    for c in cfgs:
        i = c.instance
        print(f"  vehicle {c.sysid} (instance {i}): its own ground-station port udp:{ports.gcs(i)}, "
              f"API (MAVSDK udpin://0.0.0.0:{ports.api(i)}), simulator tcp:{ports.sim(i)}", flush=True)
    print("Ctrl-C to stop.", flush=True)


def cmd_fly(args) -> int:
    if args.scenario:
        if args.count > 1 or len(args.mission) > 1:
            print("sitl fly: a scenario flies one vehicle (a campaign runs many: sitl campaign)", file=sys.stderr)
            return 2
        return _fly_scenario(args)
    args.count = max(args.count, len(args.mission))
    try:
        plans = [MissionPlan(path, missionfile.read(path).items) for path in args.mission]
    except (OSError, ValueError) as exc:
        print(f"sitl fly: {exc}", file=sys.stderr)
        return 2
    flights = [(run_flight, cfg, plans[k % len(plans)], fly_mission) if plans else
               (run_flight, cfg, HoverPlan(takeoff_alt=args.takeoff_alt, hover_s=args.hover))
               for k, cfg in enumerate(_fleet(args, "fly"))]
    summaries = sitl_fleet.fly_all(flights)
    if args.json:
        print(json.dumps(summaries[0] if len(summaries) == 1 else summaries, indent=1))
    else:
        for k, summary in enumerate(summaries, 1):
            print((f"vehicle {k}: " if len(summaries) > 1 else "") + format_summary(summary))
    return 0 if all(s.get("ok") for s in summaries) else 1


def _terminate(signum, frame):
    raise SystemExit(128 + signum)


def _fly_scenario(args) -> int:
    from sitl.experiments.report import format_experiment    # the experiments load matplotlib, python-control
    from sitl.scenario_run import run_scenario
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


def cmd_campaign(args) -> int:
    from sitl import campaign as campaigns           # dask, tqdm, matplotlib: only here
    try:
        campaign = campaigns.load(args.file)
    except ValueError as exc:
        print(f"sitl campaign: {exc}", file=sys.stderr)
        return 2
    out = args.out or f"runs/campaign-{campaign.path.stem}"
    if args.case:
        return _rerun_case(campaigns, campaign, args.case, out)
    before, started = set(campaigns.done_rows(out)), time.monotonic()
    rows = campaigns.run(campaign, out, workers=args.workers, dask=args.dask, progress=not args.no_progress,
                         keep_runs=args.keep_runs)
    wall = time.monotonic() - started
    flown = [r for r in rows if r["id"] not in before]
    print(campaigns.write_report(campaign, rows, out))
    print(f"results: {out}/results.csv, plots: {out}/distributions.png, {out}/pass_rate.png; {len(flown)} runs flown "
          f"now in {wall:.0f} s wall" + (f", {campaigns.throughput(flown, wall):.1f} sim-s per wall-s" if flown else ""))
    return 0 if all(r["passed"] for r in rows) else 1


def _rerun_case(campaigns, campaign, case_id: str, out: str) -> int:
    try:
        again, before = campaigns.rerun(campaign, case_id, out)
    except ValueError as exc:
        print(f"sitl campaign: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(again, indent=1, default=str))
    if before is None:
        print(f"case {case_id}: not in {out}/results.jsonl yet, nothing to compare")
        return 0 if again["passed"] else 1
    differ = campaigns.same_figures(again, before)
    print(f"case {case_id} rerun alone: " + ("the same figures as in the campaign" if not differ else
                                             f"DIFFERS from the campaign in {differ}"))
    return 0 if not differ else 1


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
    return {"run": cmd_run, "fly": cmd_fly, "fault": cmd_fault, "tune": cmd_tune,
            "campaign": cmd_campaign}[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
