"""``gcs``: missions, parameters and live telemetry from the command line.

    gcs upload FILE              upload a .waypoints or .plan mission
    gcs download [FILE]          print the vehicle's mission, or save it (.waypoints / .plan)
    gcs clear                    clear the vehicle's mission
    gcs params get NAME          print a parameter
    gcs params set NAME VALUE    set one (the vehicle's echo confirms it)
    gcs params list              print them all
    gcs params save FILE         save them all (QGC parameter file)
    gcs params load FILE         set those in a QGC / MAVProxy file that differ
    gcs monitor [--count N]      one refreshing line: mode, armed, position, speed,
                                 battery, GPS, mission item

Every command takes ``--connect URL`` (pymavlink form, default
``udpin:127.0.0.1:14550``: where a PX4-style autopilot sends ground-station
traffic), ``--instance N`` (shifts that default port by N, as ``sitl run
--instance N`` does) and ``--timeout S`` (how long to wait for the vehicle).
A user's error -- a bad file (with its line), no vehicle, a refusal with
its MAVLink code -- prints one line and exits 1.
"""
from __future__ import annotations

import argparse
import contextlib
import sys
import time

from fcc import modes
from gcs_tools import missionfile
from gcs_tools.errors import FileFormatError, GcsError
from gcs_tools.link import Link, default_url, mavlink as C, mavutil
from gcs_tools.mission_client import MissionClient, command_name
from gcs_tools.param_client import ParamClient, ParamFileError, read_file, write_file

VEHICLE_TIMEOUT_S = 10.0
HOME_TIMEOUT_S = 1.0
MONITOR_PERIOD_S = 0.5
LINK_LOST_S = 3.0
UNKNOWN_U16 = 0xFFFF
GPS_FIX = {0: "no GPS", 1: "no fix", 2: "2D", 3: "3D", 4: "DGPS", 5: "RTK float", 6: "RTK fixed"}


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        return args.run(args) or 0
    except (GcsError, FileFormatError) as exc:
        print(f"gcs: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


# -- arguments --

def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gcs", description="Missions, parameters and telemetry over MAVLink.")
    _link_options(parser, with_defaults=True)
    sub = parser.add_subparsers(dest="command", required=True)
    _leaf(sub, "upload", _upload, "upload a mission file").add_argument("file")
    _leaf(sub, "download", _download, "print or save the vehicle's mission").add_argument("file", nargs="?")
    _leaf(sub, "clear", _clear, "clear the vehicle's mission")
    monitor = _leaf(sub, "monitor", _monitor, "live telemetry on one line")
    monitor.add_argument("--count", type=int, help="print N updates, one a line, and exit")
    params = sub.add_parser("params", help="get, set, list, save, load parameters").add_subparsers(
        dest="params_command", required=True)
    _leaf(params, "get", _param_get, "print one parameter").add_argument("name")
    param_set = _leaf(params, "set", _param_set, "set one parameter")
    param_set.add_argument("name")
    param_set.add_argument("value", type=float)
    _leaf(params, "list", _param_list, "print all parameters")
    _leaf(params, "save", _param_save, "save all parameters to a file").add_argument("file")
    _leaf(params, "load", _param_load, "set the parameters of a file").add_argument("file")
    return parser


def _leaf(sub, name: str, run, help_text: str) -> argparse.ArgumentParser:
    parser = sub.add_parser(name, help=help_text, description=help_text)
    _link_options(parser, with_defaults=False)
    parser.set_defaults(run=run)
    return parser


def _link_options(parser, with_defaults: bool) -> None:
    """The link options, on the top parser (with defaults) and on every
    subcommand (defaults suppressed, so ``gcs upload F --instance 3`` and
    ``gcs --instance 3 upload F`` both work)."""
    def default(value):
        return value if with_defaults else argparse.SUPPRESS
    parser.add_argument("--connect", default=default(None), metavar="URL",
                        help="pymavlink connection (default udpin:127.0.0.1:14550 + instance)")
    parser.add_argument("--instance", type=int, default=default(0), metavar="N",
                        help="SITL instance: shifts the default port by N")
    parser.add_argument("--timeout", type=float, default=default(VEHICLE_TIMEOUT_S), metavar="S",
                        help=f"seconds to wait for the vehicle (default {VEHICLE_TIMEOUT_S:g})")


@contextlib.contextmanager
def _connected(args):
    link = Link.connect(args.connect or default_url(args.instance), args.timeout)
    try:
        yield link
    finally:
        link.close()


# -- missions --

def _upload(args) -> None:
    plan = missionfile.read(args.file)
    with _connected(args) as link:
        MissionClient(link).upload(plan.items)
    print(f"uploaded {len(plan.items)} items from {args.file}")


def _download(args) -> None:
    if args.file:
        missionfile.formatter(args.file)
    with _connected(args) as link:
        items = MissionClient(link).download()
        home = _vehicle_home(link) if args.file else None
    if args.file:
        missionfile.write(args.file, items, home)
        print(f"downloaded {len(items)} items to {args.file}")
    else:
        print(mission_table(items))


def _clear(args) -> None:
    with _connected(args) as link:
        MissionClient(link).clear()
    print("mission cleared")


def _vehicle_home(link):
    """The vehicle's HOME_POSITION, asked for with REQUEST_MESSAGE, or None
    (not set yet): it becomes the file's home row / plannedHomePosition."""
    link.send(link.command_msg(C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_HOME_POSITION))
    msg = link.recv("HOME_POSITION", HOME_TIMEOUT_S)
    if msg is None:
        return None
    return missionfile.Home(msg.latitude, msg.longitude, missionfile.float32(msg.altitude / 1000.0))


def mission_table(items) -> str:
    if not items:
        return "no mission"
    head = f"{'seq':>4}  {'command':<22}{'frame':>5}  {'param1':>8}{'param2':>8}{'param3':>8}{'param4':>8}" \
           f"  {'x / lat':>12}  {'y / lon':>12}  {'z / alt':>8}  auto"
    return "\n".join([head, *(_table_row(item) for item in items)])


def _table_row(item) -> str:
    digits = missionfile.xy_digits(item.frame)
    params = "".join(f"{missionfile.float32_text(p):>8}" for p in (item.param1, item.param2, item.param3, item.param4))
    return (f"{item.seq:>4}  {command_name(item.command):<22}{item.frame:>5}  {params}"
            f"  {missionfile.fixed_text(item.x, digits):>12}  {missionfile.fixed_text(item.y, digits):>12}"
            f"  {missionfile.float32_text(item.z):>8}  {item.autocontinue:>4}")


# -- parameters --

def _param_get(args) -> None:
    with _connected(args) as link:
        p = ParamClient(link).get(args.name)
    print(f"{p.name} = {p.text}")


def _param_set(args) -> None:
    with _connected(args) as link:
        p = ParamClient(link).set(args.name, args.value)
    print(f"{p.name} = {p.text}")


def _param_list(args) -> None:
    with _connected(args) as link:
        params = ParamClient(link).list()
    width = max((len(p.name) for p in params), default=0)
    print("\n".join(f"{p.name:<{width}}  {p.text}" for p in params))


def _param_save(args) -> None:
    with _connected(args) as link:
        params = ParamClient(link).list()
        write_file(args.file, params, link.target_system, link.target_component)
    print(f"saved {len(params)} parameters to {args.file}")


def _param_load(args) -> None:
    entries = read_file(args.file)
    with _connected(args) as link:
        client = ParamClient(link)
        current = {p.name: p for p in client.list()}
        changes = _changes(args.file, entries, current)
        for name, value in changes:
            client.set(name, value)
    print(f"loaded {args.file}: {len(changes)} changed, {len(entries) - len(changes)} unchanged")


def _changes(path, entries, current: dict) -> list:
    """(name, value) of the file's entries that differ from the vehicle;
    every entry is checked before anything is set."""
    changes = []
    for line, name, value in entries:
        p = current.get(name)
        if p is None:
            raise ParamFileError(path, f"the vehicle has no parameter {name}", line)
        if p.integer and not value.is_integer():
            raise ParamFileError(path, f"{name} is an integer parameter, {value:g} is not an integer", line)
        try:
            wanted = value if p.integer else missionfile.float32(value)
        except ValueError as exc:
            raise ParamFileError(path, f"{name}: {value:g} {exc}", line) from None
        if wanted != p.value:
            changes.append((name, value))
    return changes


# -- telemetry --

MONITOR_TYPES = ("HEARTBEAT", "GLOBAL_POSITION_INT", "VFR_HUD", "SYS_STATUS", "GPS_RAW_INT", "MISSION_CURRENT")


def _monitor(args) -> None:
    out = sys.stdout
    refresh = out.isatty() and args.count is None
    with _connected(args) as link:
        latest = {"HEARTBEAT": link.heartbeat}
        seen = {"HEARTBEAT": time.monotonic()}
        shown, due = 0, time.monotonic()
        try:
            while args.count is None or shown < args.count:
                msg = link.recv(MONITOR_TYPES, max(0.0, due - time.monotonic()))
                if msg is not None:
                    latest[msg.get_type()], seen[msg.get_type()] = msg, time.monotonic()
                    continue
                line = telemetry_line(latest, time.monotonic() - seen["HEARTBEAT"])
                out.write(f"\r{line}\x1b[K" if refresh else line + "\n")
                out.flush()
                shown, due = shown + 1, due + MONITOR_PERIOD_S
        except KeyboardInterrupt:
            pass                     # Ctrl-C is how a live monitor ends
        finally:
            if refresh:
                out.write("\n")


def telemetry_line(latest: dict, heartbeat_age_s: float) -> str:
    """One line of the latest telemetry (fields the vehicle never sent are left out)."""
    hb = latest["HEARTBEAT"]
    parts = [_mode(hb), "ARMED" if hb.base_mode & C.MAV_MODE_FLAG_SAFETY_ARMED else "disarmed"]
    if heartbeat_age_s > LINK_LOST_S:
        parts.append(f"LINK LOST {heartbeat_age_s:.0f}s")
    if (pos := latest.get("GLOBAL_POSITION_INT")) is not None:
        parts.append(f"{pos.lat * 1e-7:.7f} {pos.lon * 1e-7:.7f}  alt {pos.relative_alt * 1e-3:.1f} m "
                     f"({pos.alt * 1e-3:.1f} AMSL)")
    if (hud := latest.get("VFR_HUD")) is not None:
        parts.append(f"gs {hud.groundspeed:.1f} m/s  climb {hud.climb:+.1f}")
    if (status := latest.get("SYS_STATUS")) is not None and status.voltage_battery != UNKNOWN_U16:
        remaining = f" {status.battery_remaining}%" if status.battery_remaining >= 0 else ""
        parts.append(f"bat {status.voltage_battery * 1e-3:.1f} V{remaining}")
    if (gps := latest.get("GPS_RAW_INT")) is not None:
        sats = f" {gps.satellites_visible} sats" if gps.satellites_visible != 255 else ""
        parts.append(f"GPS {GPS_FIX.get(gps.fix_type, gps.fix_type)}{sats}")
    if (cur := latest.get("MISSION_CURRENT")) is not None:
        total = {UNKNOWN_U16: None, 0: ""}.get(cur.total, f"/{cur.total}")   # 0: a sender without the field
        parts.append("no mission" if total is None else f"item {cur.seq}{total}")
    return "  ".join(parts)


def _mode(hb) -> str:
    """PX4's custom_mode encoding for PX4 and generic autopilots (what this FCC
    and MAVSDK use), pymavlink's tables for the others."""
    if hb.autopilot in (C.MAV_AUTOPILOT_PX4, C.MAV_AUTOPILOT_GENERIC):
        if not hb.base_mode & C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return "no mode"
        return modes.name(*modes.decode(hb.custom_mode))
    return mavutil.mode_string_v10(hb)


if __name__ == "__main__":
    sys.exit(main())
