"""``python -m fcc``: run the flight control computer on its own.

Connects to a simulator speaking the PX4 simulator MAVLink API on TCP
4560 + instance (ours, or any other), and serves ground stations on UDP
(vocab/ports.py: 15550 + instance, 14540 + instance, and 14550 with
--gcs-shared-port); with --zenoh it joins the fleet's Zenoh bus. --signing
KEYFILE signs those links (MAVLink 2 signing, fcc/links/signing.py); --bind
opens them beyond localhost.
"""
from __future__ import annotations

import argparse
import ipaddress
import json
import signal
import sys

from fcc.app import FlightControlComputer, all_param_groups
from vocab import fleet
from vocab.params import collect, metadata
from vocab.signing import read_keyfile


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m fcc", description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default="quad_x", help="airframe name in fcc/airframes or a .toml path")
    ap.add_argument("--instance", type=int, default=0, help="shifts every port by N")
    ap.add_argument("--state-dir", default=None, help="per-instance folder for parameters (default state/<instance>)")
    ap.add_argument("--gcs-sync-hz", type=float, default=0.0,
                    help="hold GCS lockstep with a scripted ground station on the API port at this sim rate")
    ap.add_argument("--report", default=None, help="write scheduler/link statistics as JSON here on exit")
    ap.add_argument("--log", default=None,
                    help="write the whole run's topics as columns (.npz) here on exit (the ULog flight logs "
                         "are written as it flies, in the state folder's log/)")
    ap.add_argument("--tlog", default=None, help="record the ground-station links here (.tlog, as MAVProxy does)")
    ap.add_argument("--log-info", action="append", default=[], metavar="KEY=VALUE",
                    help="add KEY to the ULog's info block (repeatable; the launcher adds the simulator's seed)")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="override a parameter for this run (not stored)")
    ap.add_argument("--task-times", action="store_true",
                    help="record every task run's CPU time; the report gains p50/p99/p99.9 per task")
    ap.add_argument("--task-fault", action="append", default=[], metavar="TASK@T",
                    help="test hook: TASK raises on every run from sim time T s on (repeatable)")
    ap.add_argument("--task-slow", action="append", default=[], metavar="TASK=US",
                    help="test hook: every run of TASK takes US microseconds longer (repeatable)")
    ap.add_argument("--gcs-shared-port", type=int, default=0, metavar="PORT",
                    help="also send the ground-station link to this UDP port, the fleet's (14550 as PX4; 0: none)")
    ap.add_argument("--signing", metavar="KEYFILE",
                    help="sign the ground-station links with the key of this passphrase file (vocab/signing.py); "
                         "stored in the state folder")
    ap.add_argument("--bind", default="127.0.0.1", metavar="ADDR",
                    help="address the ground-station links listen on (default 127.0.0.1; 0.0.0.0: every "
                         "interface -- use --signing then)")
    fleet.add_arguments(ap, with_enable=True)
    ap.add_argument("--param-metadata", action="store_true",
                    help="print the parameter table as JSON metadata (vocab/fcc_parameters.json) and exit")
    return ap


def _pairs(items, flag: str, sep: str = "=") -> dict:
    """``NAME<sep>NUMBER`` arguments of ``flag`` as {name: float}."""
    out = {}
    for item in items:
        name, found, value = item.partition(sep)
        if not found:
            raise SystemExit(f"{flag} expects NAME{sep}NUMBER, got {item!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise SystemExit(f"{flag} {name}: {value!r} is not a number") from None
    return out


def _info(items) -> dict:
    """``KEY=VALUE`` arguments of --log-info: integers as such, the rest as text."""
    out = {}
    for item in items:
        key, found, value = item.partition("=")
        if not found or not key.strip():
            raise SystemExit(f"--log-info expects KEY=VALUE, got {item!r}")
        out[key.strip()] = int(value) if value.strip().lstrip("-").isdigit() else value
    return out


def _loopback(addr: str) -> bool:
    try:
        return ipaddress.ip_address(addr).is_loopback
    except ValueError:
        return addr == "localhost"


def terminate(signum, frame):
    raise SystemExit(0)


def build(args) -> FlightControlComputer:
    """The FCC the parsed arguments describe (KeyError, ValueError or OSError if they are bad)."""
    fcc = FlightControlComputer(args.vehicle, instance=args.instance, state_dir=args.state_dir or f"state/{args.instance}",
                                gcs_sync_hz=args.gcs_sync_hz, overrides=_pairs(args.param, "--param"),
                                task_faults=_pairs(args.task_fault, "--task-fault", "@"),
                                task_slow=_pairs(args.task_slow, "--task-slow"), log_info=_info(args.log_info),
                                tlog=args.tlog, gcs_shared_port=args.gcs_shared_port,
                                zenoh=fleet.options(args) if args.zenoh else None,
                                signing_key=read_keyfile(args.signing) if args.signing else None, bind=args.bind)
    if not _loopback(args.bind) and not fcc.signing.enabled:
        print(f"fcc: WARNING: listening on {args.bind} without signing: anyone who can reach these ports "
              "can arm the vehicle (--signing KEYFILE)", file=sys.stderr, flush=True)
    if args.task_times:
        fcc.scheduler.record_run_times()
    return fcc


def fly(fcc: FlightControlComputer, args, sim_link=None) -> int:
    """Run until the simulator goes away (or SIGTERM, Ctrl-C), then write the report and log."""
    try:
        fcc.run(sim_link)
    except ConnectionError as exc:
        print(f"fcc: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        pass
    finally:
        fcc.shutdown(args.report, args.log)
    return 0


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.param_metadata:
        print(json.dumps(metadata(collect(all_param_groups())), indent=1))
        return 0
    signal.signal(signal.SIGTERM, terminate)
    try:
        fcc = build(args)
    except (KeyError, ValueError, OSError) as exc:
        print(f"fcc: {exc}", file=sys.stderr)
        return 2
    return fly(fcc, args)


if __name__ == "__main__":
    sys.exit(main())
