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
    gcs fly FILE                 upload a mission, arm, fly it to the landing with a live
                                 progress line, print a summary
    gcs log summary PATH [--json]
                                 figures of a flight from its ULog (a run folder's newest,
                                 or a .ulg, or an fcc_log.npz) and the run's truth
    gcs log plot RUN_DIR [--mission FILE] [-o PNG]
                                 a PNG report: path vs plan, altitude, speed,
                                 cross-track, acceleration command vs response
    gcs log export PATH [--format csv|npz|parquet] [--truth] [-o OUT]
                                 a log's columns as tables
    gcs log list                 the vehicle's logs (MAVLink log protocol)
    gcs log download ID [FILE]   download one, as QGC and MAVProxy do
    gcs log erase                erase them (all but the one being written)
    gcs tune LOG [--out FILE] [--report-dir DIR] [--json] [--push]   (sitl tune: the same, --truth VEHICLE)
                                 the seed-004 tuning procedure on an identification
                                 flight's log: rate models, drag, designed gains, a
                                 parameter file, PNGs; --push sets them on the vehicle
                                 as ``params load`` does. A fixed-wing log takes the
                                 fixed-wing path (gcs_tools/tune/fixedwing.py): elevator
                                 -> pitch and aileron -> roll, seed 002's PID gains FWP_*
    gcs design gainsched VEHICLE --speed V [--du U --dw W] [--free-theta] [-o FILE] [--png PNG]
                                 seed 000's gain schedule for a fixed-wing vehicle file:
                                 trims, LQR, stability radii, the grid, as JSON (and a figure)
    gcs fleet [--once --json] [--expect N] [--send rtl|land|hold|mission_start|arm|disarm]
                                 every vehicle on the fleet's Zenoh bus (vocab/fleet.py): a live
                                 table, a snapshot, or a fleet command each vehicle acks

Every command that talks to a vehicle takes ``--connect URL`` (pymavlink
form, default ``udpin:127.0.0.1:15550 + N``: where vehicle instance N sends
its own ground-station link, vocab/ports.py; a PX4 autopilot's is
``udpin:0.0.0.0:14550``, where our fleets send too), ``--instance N`` and ``--timeout S`` (how long to wait for the
vehicle) and ``--tlog FILE`` (record the link, as MAVProxy does); ``gcs log
summary/plot/export`` read files only, and so does ``gcs tune`` unless
asked to ``--push``. A user's error -- a bad file (with its line), no
vehicle, a refusal with its MAVLink code, a log without what tuning needs
-- prints one line and exits 1.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time

from gcs_tools import flight_log, missionfile, report, sysid_client
from gcs_tools.log_client import LogClient
from gcs_tools.errors import FileFormatError, GcsError
from gcs_tools.link import Link, default_url, enum_name, mavlink as C, mavutil
from gcs_tools.mission_client import MissionClient, command_name
from gcs_tools.param_client import ParamClient, ParamFileError, read_file, write_file
from gcs_tools.mission_eval import expected_reached
from vocab import modes
from vocab.signing import read_keyfile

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
    link_options(parser, with_defaults=True)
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
    _fly_parser(sub)
    _log_parser(sub)
    _sysid_parser(sub)
    _tune_parser(sub)
    _design_parser(sub)
    _fleet_parser(sub)
    return parser


def _leaf(sub, name: str, run, help_text: str) -> argparse.ArgumentParser:
    parser = sub.add_parser(name, help=help_text, description=help_text)
    link_options(parser, with_defaults=False)
    parser.set_defaults(run=run)
    return parser


def link_options(parser, with_defaults: bool) -> None:
    """The link options, on the top parser (with defaults) and on every
    subcommand (defaults suppressed, so ``gcs upload F --instance 3`` and
    ``gcs --instance 3 upload F`` both work)."""
    def default(value):
        return value if with_defaults else argparse.SUPPRESS
    parser.add_argument("--connect", default=default(None), metavar="URL",
                        help="pymavlink connection (default udpin:127.0.0.1:15550 + instance, the vehicle's own port)")
    parser.add_argument("--instance", type=int, default=default(0), metavar="N",
                        help="SITL instance: shifts the default port by N")
    parser.add_argument("--timeout", type=float, default=default(VEHICLE_TIMEOUT_S), metavar="S",
                        help=f"seconds to wait for the vehicle (default {VEHICLE_TIMEOUT_S:g})")
    parser.add_argument("--tlog", default=default(None), metavar="FILE",
                        help="record the link as a .tlog (MAVProxy's format: mavlogdump.py, MAVExplorer)")
    parser.add_argument("--signing", default=default(None), metavar="KEYFILE",
                        help="sign the link with the key of this passphrase file (as sitl run --signing)")


@contextlib.contextmanager
def _connected(args):
    try:
        key = read_keyfile(args.signing) if args.signing else None
    except ValueError as exc:
        raise GcsError(str(exc)) from None
    link = Link.connect(args.connect or default_url(args.instance), args.timeout, tlog=args.tlog, key=key)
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
    print(_load_file(args, args.file))


def _load_file(args, path) -> str:
    """Set the parameters of a QGC file that differ from the vehicle's (all checked first)."""
    entries = read_file(path)
    with _connected(args) as link:
        client = ParamClient(link)
        current = {p.name: p for p in client.list()}
        changes = _changes(path, entries, current)
        for name, value in changes:
            client.set(name, value)
    return f"loaded {path}: {len(changes)} changed, {len(entries) - len(changes)} unchanged"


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


# -- flying a mission --

FLY_TYPES = ("HEARTBEAT", "EXTENDED_SYS_STATE", "GLOBAL_POSITION_INT", "NAV_CONTROLLER_OUTPUT", "MISSION_CURRENT",
             "MISSION_ITEM_REACHED", "COMMAND_ACK", "STATUSTEXT")
GCS_HEARTBEAT_S = 1.0
ARM_RETRY_S = 1.0
ARMED_TIMEOUT_S = 5.0
COMMAND_TIMEOUT_S, COMMAND_TRIES = 1.5, 3
PROGRESS_PERIOD_S = 0.5
MISSION_ENDS_LANDED = (C.MAV_CMD_NAV_LAND, C.MAV_CMD_NAV_RETURN_TO_LAUNCH)


def _fly_parser(sub) -> None:
    fly = _leaf(sub, "fly", _fly, "fly a mission: upload, arm, start, follow to the landing")
    fly.add_argument("file", help="mission file (.waypoints or .plan)")
    fly.add_argument("--arm-timeout", type=float, default=60.0, metavar="S",
                     help="seconds to keep retrying the arming while pre-arm checks fail (default 60)")
    fly.add_argument("--mission-timeout", type=float, default=1800.0, metavar="S",
                     help="seconds the mission may take (default 1800)")
    fly.add_argument("--land-timeout", type=float, default=300.0, metavar="S",
                     help="seconds from the mission's end to landed and disarmed (default 300)")


def _fly(args) -> int:
    items = missionfile.read(args.file).items
    if not items:
        raise GcsError(f"{args.file}: no mission items")
    with _connected(args) as link:
        flight = _Flight(link, items, sys.stdout)
        flight.beat()
        MissionClient(link).upload(items)
        flight.event(f"uploaded {len(items)} items from {args.file}")
        expected = expected_reached(items)
        try:
            flight.arm(args.arm_timeout)
            flight.start()
            flight.follow(expected, args.mission_timeout)
            flight.land(items[expected[-1]].command not in MISSION_ENDS_LANDED, args.land_timeout)
        finally:
            flight.end_line()
    complete = flight.reached == expected
    print(flight.summary(args.file, expected, complete))
    if not complete:
        print(f"gcs: mission not completed: reached {flight.reached}, expected {expected}", file=sys.stderr)
        return 1
    return 0


class _Flight:
    """One ``gcs fly`` session: the vehicle's latest telemetry and what it reported.

    Unlike the short-lived commands, this is a ground station flying the
    vehicle for minutes, so it sends the 1 Hz GCS HEARTBEAT one owes the
    vehicle (its GCS-loss failsafe keys on them). Every wait goes through
    :meth:`wait`, which keeps the heartbeat, the telemetry and the progress
    line going in this one thread: nothing else writes to the link.
    """

    def __init__(self, link, items, out):
        self.link, self.items, self.out = link, items, out
        self.live = out.isatty()
        self.latest = {"HEARTBEAT": link.heartbeat}
        self.reached, self.acks = [], []
        self.last_text, self.max_xtrack = "", 0.0
        self.armed_at = self.disarmed_at = None
        self._beat_due = self._line_due = time.monotonic()

    # -- vehicle state --

    @property
    def armed(self) -> bool:
        return bool(self.latest["HEARTBEAT"].base_mode & C.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def landed(self) -> bool:
        ext = self.latest.get("EXTENDED_SYS_STATE")
        return ext is not None and ext.landed_state == C.MAV_LANDED_STATE_ON_GROUND

    def _clock(self) -> tuple[float, float | None]:
        """(wall s, vehicle boot s or None): flight times in both clocks, as a
        SITL at a speed-up runs the vehicle's faster than ours. The disarm is
        seen in a 1 Hz HEARTBEAT, so the end is up to one wall second late."""
        pos = self.latest.get("GLOBAL_POSITION_INT")
        return time.monotonic(), pos.time_boot_ms / 1000.0 if pos is not None else None

    # -- the loop --

    def wait(self, cond, timeout_s: float) -> bool:
        """Read telemetry until ``cond()`` holds (True) or ``timeout_s`` passes (False)."""
        deadline = time.monotonic() + timeout_s
        while not cond():
            now = time.monotonic()
            if now >= deadline:
                return False
            self._tick(now)
            msg = self.link.recv(FLY_TYPES, min(deadline, self._beat_due, self._line_due) - now)
            if msg is not None:
                self._take(msg)
        return True

    def expect(self, cond, timeout_s: float, what: str) -> None:
        if not self.wait(cond, timeout_s):
            reason = f" (vehicle: {self.last_text})" if self.last_text else ""
            raise GcsError(f"{what}: not within {timeout_s:g} s{reason}")

    def beat(self) -> None:
        self.link.send(C.MAVLink_heartbeat_message(C.MAV_TYPE_GCS, C.MAV_AUTOPILOT_INVALID, 0, 0,
                                                   C.MAV_STATE_ACTIVE, 3))
        self._beat_due = time.monotonic() + GCS_HEARTBEAT_S

    def _tick(self, now: float) -> None:
        if now >= self._beat_due:
            self.beat()
        if now >= self._line_due:
            if self.live:
                self.out.write(f"\r{self.progress_line()}\x1b[K")
                self.out.flush()
            self._line_due = now + PROGRESS_PERIOD_S

    def _take(self, msg) -> None:
        kind = msg.get_type()
        self.latest[kind] = msg
        if kind == "MISSION_ITEM_REACHED":
            self.reached.append(msg.seq)
            self.event(f"reached item {msg.seq} {self._item_name(msg.seq)}")
        elif kind == "COMMAND_ACK" and self.link.addressed_to_us(msg):
            self.acks.append(msg)
        elif kind == "STATUSTEXT" and msg.text != self.last_text:
            self.last_text = msg.text
            self.event(f"vehicle: {msg.text}")
        elif kind == "NAV_CONTROLLER_OUTPUT":
            self.max_xtrack = max(self.max_xtrack, abs(msg.xtrack_error))

    # -- output --

    def event(self, text: str) -> None:
        """A line of its own, above the live progress line."""
        self.out.write(f"\r{text}\x1b[K\n" if self.live else text + "\n")
        self.out.flush()

    def end_line(self) -> None:
        if self.live:
            self.out.write("\n")

    def progress_line(self) -> str:
        """item i/N, mode, altitude, distance to the next waypoint, cross-track."""
        cur = self.latest.get("MISSION_CURRENT")
        parts = [f"item {cur.seq}/{len(self.items)}" if cur is not None else "item -",
                 _mode(self.latest["HEARTBEAT"]), "ARMED" if self.armed else "disarmed"]
        if (pos := self.latest.get("GLOBAL_POSITION_INT")) is not None:
            parts.append(f"alt {pos.relative_alt * 1e-3:.1f} m")
        if (nav := self.latest.get("NAV_CONTROLLER_OUTPUT")) is not None:
            parts.append(f"to wp {nav.wp_dist} m  xtrack {nav.xtrack_error:+.2f} m")
        return "  ".join(parts)

    def _item_name(self, seq: int) -> str:
        return f"({command_name(self.items[seq].command)})" if 0 <= seq < len(self.items) else "(not in our mission)"

    def summary(self, path: str, expected: list, complete: bool) -> str:
        lines = [f"mission {path}: {'all' if complete else 'NOT all'} items reached, "
                 f"{len(self.reached)}/{len(expected)}: {' '.join(map(str, self.reached))}"]
        (w0, v0), (w1, v1) = self.armed_at, self.disarmed_at
        vehicle = f"{v1 - v0:.1f} s vehicle clock, " if v0 is not None and v1 is not None else ""
        lines.append(f"flight time {vehicle}{w1 - w0:.1f} s wall")
        lines.append(f"max cross-track error {self.max_xtrack:.2f} m")
        return "\n".join(lines)

    # -- the steps of a flight --

    def command(self, command: int, *params: float) -> int:
        """Send a COMMAND_LONG until its COMMAND_ACK comes; the MAV_RESULT."""
        def acked():
            return any(a.command == command for a in self.acks)
        for _ in range(COMMAND_TRIES):
            self.acks.clear()
            self.link.send(self.link.command_msg(command, *params))
            if self.wait(acked, COMMAND_TIMEOUT_S):
                return next(a.result for a in self.acks if a.command == command)
        raise GcsError(f"{command_name(command)}: no COMMAND_ACK after {COMMAND_TRIES} tries")

    def arm(self, timeout_s: float) -> None:
        """Retry every second until the pre-arm checks pass: a vehicle just
        booted needs a GPS fix and a converged estimate first."""
        deadline = time.monotonic() + timeout_s
        while self.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1) != C.MAV_RESULT_ACCEPTED:
            if time.monotonic() > deadline:
                raise GcsError(f"could not arm within {timeout_s:g} s (vehicle: {self.last_text or 'no reason'})")
            self.wait(lambda: False, ARM_RETRY_S)
        self.armed_at = self._clock()           # the ACK is prompt, the HEARTBEAT up to a second late
        self.expect(lambda: self.armed, ARMED_TIMEOUT_S, "armed in the HEARTBEAT")
        self.event("armed")

    def start(self) -> None:
        result = self.command(C.MAV_CMD_MISSION_START, 0, 0)
        if result != C.MAV_RESULT_ACCEPTED:
            raise GcsError(f"mission start refused: {enum_name('MAV_RESULT', result)}")
        self.reached.clear()
        self.event("mission started")

    def follow(self, expected: list, timeout_s: float) -> None:
        """Until the mission's last item is reached (its last time round, with
        DO_JUMP loops) or the vehicle disarms."""
        last, rounds = expected[-1], expected.count(expected[-1])
        self.expect(lambda: self.reached.count(last) >= rounds or not self.armed, timeout_s, "mission complete")

    def land(self, ends_airborne: bool, timeout_s: float) -> None:
        """A mission that doesn't end in LAND or RTL leaves the vehicle
        hovering: land it where it is."""
        if ends_airborne and self.armed:
            result = self.command(C.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan)
            if result != C.MAV_RESULT_ACCEPTED:
                raise GcsError(f"land refused: {enum_name('MAV_RESULT', result)}")
            self.event("mission ended in the air: landing")
        self.expect(lambda: self.landed and not self.armed, timeout_s, "landed and disarmed")
        self.disarmed_at = self._clock()
        self.event("landed and disarmed")


# -- flight logs --

def _log_parser(sub) -> None:
    log = sub.add_parser("log", help="summarise or plot a flight log").add_subparsers(dest="log_command",
                                                                                       required=True)
    summary = log.add_parser("summary", help="figures of a flight",
                             description="Figures of a flight from fcc_log.npz (and truth.npz beside it).")
    summary.add_argument("path", metavar="RUN_DIR_OR_LOG", help="a run folder, or its fcc_log.npz")
    summary.add_argument("--json", action="store_true", help="print the figures as JSON")
    summary.set_defaults(run=_log_summary)
    plot = log.add_parser("plot", help="a PNG report of a flight",
                          description="A PNG report: path vs plan (top-down, 3-D), altitude, speed, "
                                      "cross-track, acceleration command vs response.")
    plot.add_argument("path", metavar="RUN_DIR", help="a run folder, or its fcc_log.npz")
    plot.add_argument("--mission", metavar="FILE", help="mission file whose planned path to draw")
    plot.add_argument("-o", "--output", metavar="PNG", help="where to write it (default RUN_DIR/report.png)")
    plot.set_defaults(run=_log_plot)
    export = log.add_parser("export", help="a flight log's columns as csv, npz or parquet",
                            description="The FCC's flight log (a ULog, an fcc_log.npz, or a run folder's newest "
                                        "ULog), or with --truth the simulator's, as tables: npz (one file), "
                                        "csv or parquet (a folder, one file per topic; parquet needs the "
                                        "'parquet' extra, pyarrow).")
    export.add_argument("path", metavar="LOG_OR_RUN_DIR")
    export.add_argument("--format", choices=flight_log.FORMATS, default="csv")
    export.add_argument("--truth", action="store_true", help="export the simulator's truth log instead")
    export.add_argument("-o", "--output", metavar="PATH",
                        help="where (default: beside the log, <name>.npz or <name>_<format>/)")
    export.set_defaults(run=_log_export)
    for name, run, text in (("list", _log_list, "the vehicle's logs (MAVLink log protocol: LOG_REQUEST_LIST)"),
                            ("download", _log_download, "download a log from the vehicle (LOG_REQUEST_DATA)"),
                            ("erase", _log_erase, "erase the vehicle's logs but the one being written (LOG_ERASE)")):
        leaf = log.add_parser(name, help=text, description=text)
        link_options(leaf, with_defaults=False)
        leaf.set_defaults(run=run)
        if name == "download":
            leaf.add_argument("id", type=int, help="the log's id, as 'gcs log list' prints it")
            leaf.add_argument("file", nargs="?", help="where to write it (default log_<id>.ulg)")


def _log_summary(args) -> None:
    s = report.summary(args.path)
    print(json.dumps(s, indent=1) if args.json else report.format_summary(s))


def _log_list(args) -> None:
    with _connected(args) as link:
        entries = LogClient(link).entries()
    if not entries:
        print("no logs")
    for e in entries:
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(e.time_utc)) if e.time_utc else "-"
        print(f"{e.id:>4}  {e.size:>10} bytes  {when} UTC")


def _log_download(args) -> None:
    path = args.file or f"log_{args.id}.ulg"
    with _connected(args) as link:
        t0 = time.monotonic()
        size = LogClient(link).download(args.id, path)
    print(f"downloaded log {args.id}: {size} bytes to {path} in {time.monotonic() - t0:.1f} s")


def _log_erase(args) -> None:
    with _connected(args) as link:
        LogClient(link).erase()
    print("logs erased")


def _log_export(args) -> None:
    if args.truth:
        log = flight_log.truth(args.path)
        log = {f"Truth.{k}": v for k, v in log.items() if k != "t"} | {"Truth.t_us": log["t"] * 1e6}
        source = os.path.join(args.path, "truth") if os.path.isdir(args.path) else os.path.splitext(args.path)[0]
    else:
        source = flight_log.fcc_log_path(args.path)
        log = flight_log.fcc_log(source)
        source = os.path.splitext(source)[0]
    out = args.output or (source + ".npz" if args.format == "npz" else f"{source}_{args.format}")
    written = flight_log.export(log, args.format, out)
    print(f"wrote {len(written)} file(s): {written[0] if len(written) == 1 else os.path.dirname(written[0])}")


def _log_plot(args) -> None:
    _, out = report.plot(args.path, args.mission, args.output)
    print(f"wrote {out}")


# -- tuning from a flight log --

def _c_thr(text: str):
    if text in ("hover", "joint"):
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'hover', 'joint' or a number, got {text!r}") from None


def _sysid_parser(sub) -> None:
    sysid = _leaf(sub, "sysid", _sysid, "fly an identification excitation (DO_SYSID) on a vehicle in the air")
    sysid.add_argument("axis", choices=tuple(sysid_client.AXES), help="mixer input to excite (stop: end one)")
    sysid.add_argument("--signal", choices=tuple(sysid_client.SIGNALS), default="chirp")
    sysid.add_argument("--amp", type=float, default=0.0, help="amplitude, mixer-input units (0: SID_AMP)")
    sysid.add_argument("--duration", type=float, default=0.0, help="seconds (0: SID_T_S)")
    sysid.add_argument("--f0", type=float, default=0.0,
                       help="chirp start Hz, or the doublet/3211 unit time s (0: SID_F0_HZ / SID_UNIT_S)")
    sysid.add_argument("--f1", type=float, default=0.0, help="chirp end Hz (0: SID_F1_HZ)")
    sysid.add_argument("--no-wait", action="store_true", help="return once the vehicle accepted it")


def _sysid(args) -> None:
    with _connected(args) as link:
        sysid_client.run_sysid(link, args.axis, args.signal, args.amp, args.duration, args.f0, args.f1,
                               wait=not args.no_wait)


TUNE_HELP = "tune the FCC from an identification flight's log (seed 004 sec. 3.3; fixed wing: seed 002 ch. 6-7)"
TUNE_DESCRIPTION = ("Rate models from the DO_SYSID excitations (Step 1), drag and C_thr (Step 4), attitude PID / "
                    "yaw FF-PI by ISE optimisation (Steps 2-3), observer, FL and position gains (Step 5) from one "
                    "fcc_log.npz; writes a parameter file, PNGs and summary.json. A fixed-wing log "
                    "(FlightPathSetpoint, FWP_* parameters) takes the fixed-wing path instead: elevator -> pitch and "
                    "aileron -> roll "
                    "transfer functions from the roll/pitch excitations (frequency responses, CIFER-cost fits), "
                    "seed 002's PID gains FWP_PIT_* / FWP_ROL_* by Complex-RF (nominal and robust).")


def _fleet_parser(sub) -> None:
    from vocab import fleet
    text = ("every vehicle on the fleet's Zenoh bus (vocab/fleet.py): a live table, a --once --json snapshot, "
            "or a fleet command each vehicle answers")
    parser = sub.add_parser("fleet", help="the fleet on Zenoh: table, snapshot, commands", description=text)
    fleet.add_arguments(parser, with_enable=False)
    parser.add_argument("--once", action="store_true", help="print one snapshot and exit")
    parser.add_argument("--json", action="store_true", help="the snapshot as JSON")
    parser.add_argument("--expect", type=int, default=0, metavar="N",
                        help="wait for N vehicles (every topic of each); exit 1 if fewer came")
    parser.add_argument("--wait", type=float, default=2.0, metavar="S",
                        help="how long to listen before a snapshot, or for --expect vehicles (default 2 s)")
    parser.add_argument("--send", choices=sorted(fleet.COMMANDS), metavar="COMMAND",
                        help=f"send this fleet command and print each vehicle's ack: {', '.join(fleet.COMMANDS)}")
    parser.add_argument("--sysid", type=int, help="the command's one vehicle (default: every vehicle)")
    parser.set_defaults(run=_fleet)


def _fleet(args) -> int:
    from gcs_tools import fleet as fleet_view
    from vocab import fleet
    view = fleet_view.FleetView(fleet.options(args))
    try:
        if args.send:
            return _fleet_command(view, args)
        complete = view.wait(args.expect, args.wait) if args.expect else view.wait(1 << 30, args.wait)
        while not args.once:
            print("\x1b[2J\x1b[H" + fleet_view.table(view.snapshot()), flush=True)
            time.sleep(1.0)
        vehicles = view.snapshot()
        print(json.dumps(vehicles, indent=1) if args.json else fleet_view.table(vehicles))
        return 0 if complete or not args.expect else 1
    finally:
        view.close()


def _fleet_command(view, args) -> int:
    if args.expect:
        view.wait(args.expect, args.wait)
    answers = view.command(args.send, args.sysid, timeout_s=max(args.wait, 1.0))
    if args.json:
        print(json.dumps(answers, indent=1))
    for a in [] if args.json else answers:
        print(f"vehicle {a.get('sysid', '?')}: {args.send} -> {a.get('result_name', a.get('error'))}"
              + (f" ({a['reason']})" if a.get("reason") else ""))
    accepted = sum(a.get("result") == 0 for a in answers)
    return 0 if accepted == len(answers) and len(answers) >= max(args.expect, 1) else 1


def _design_parser(sub) -> None:
    design = sub.add_parser("design", help="control design tools").add_subparsers(dest="design_command",
                                                                                   required=True)
    gs = design.add_parser("gainsched", help="seed 000's gain schedule for a fixed-wing vehicle file",
                           description="Operating points over u +- DU, w from the level trim's -DW to +DW/4 "
                                       "(to the level trim's w with --free-theta: above it no true trim exists), "
                                       "LQR per point, the complex stability radius, "
                                       "the grid its balls size (gcs_tools/design/gainsched.py); the schedule "
                                       "as JSON")
    gs.add_argument("vehicle", metavar="VEHICLE", help="a fixed-wing vehicle .toml (sim_bridge/vehicles/)")
    gs.add_argument("--speed", type=float, required=True, help="the nominal level-flight airspeed (m/s)")
    gs.add_argument("--altitude", type=float, default=1000.0, help="the design altitude (m, default 1000)")
    gs.add_argument("--du", type=float, default=0.3, help="the envelope's half width in u (m/s, default 0.3)")
    gs.add_argument("--dw", type=float, default=0.15, help="the envelope's depth in w (m/s, default 0.15)")
    gs.add_argument("--free-theta", action="store_true", help="trim the pitch at every point (true equilibria)")
    gs.add_argument("--input", choices=("elevator", "nozzle"), help="the pitch control (default: the nozzles' "
                                                                     "pitch where the vehicle has [nozzles])")
    gs.add_argument("-o", "--out", metavar="FILE", help="the schedule as JSON (default: print it)")
    gs.add_argument("--png", metavar="PNG", help="draw the balls and the grid")
    gs.set_defaults(run=_gainsched)


def _gainsched(args) -> None:
    from gcs_tools.design import gainsched as gs
    try:
        v = gs.load(args.vehicle, args.altitude, args.input)
        nominal = gs.level(v, args.speed)
        s = gs.design(v, nominal, (nominal[0] - args.du, nominal[0] + args.du),
                      (nominal[1] - args.dw, nominal[1] + (0.0 if args.free_theta else args.dw / 4)),
                      free_theta=args.free_theta)
    except ValueError as exc:
        raise GcsError(str(exc)) from None
    text = json.dumps(s.as_dict(), indent=1)
    if args.png:
        gs.plot(s, args.png)
    if args.out:
        try:
            with open(args.out, "w") as f:
                f.write(text)
        except OSError as exc:
            raise GcsError(f"cannot write {args.out}: {exc}") from None
        worst = max(abs(float(r)) for p in s.points for r in p.residual)
        print(f"{len(s.points)} operating points, smallest ball {s.nominal_alpha.min():.3f} m/s, largest residual "
              f"acceleration {worst:.3g}: wrote {args.out}")
    else:
        print(text)


def _tune_parser(sub) -> None:
    tune = _leaf(sub, "tune", _tune, TUNE_HELP)
    tune.description = TUNE_DESCRIPTION
    add_tune_arguments(tune)


def add_tune_arguments(tune) -> None:
    """``gcs tune``'s arguments (``sitl tune`` adds --truth to them)."""
    tune.add_argument("log", metavar="LOG", help="fcc_log.npz, or the run folder holding it")
    tune.add_argument("--out", metavar="FILE",
                      help="parameter file: .params (QGC), .json (FCC state), .toml (airframe); "
                           "default LOG_DIR/tuned.params")
    tune.add_argument("--report-dir", metavar="DIR", help="PNGs and summary.json (default LOG_DIR/tune)")
    tune.add_argument("--json", action="store_true", help="print the summary as JSON")
    tune.add_argument("--push", action="store_true", help="set the tuned parameters on the vehicle (as params load)")
    what = tune.add_argument_group("what to tune")
    what.add_argument("--roll-from-pitch", action="store_true",
                      help="no roll excitation: give roll the pitch gains (the seed's symmetry)")
    what.add_argument("--drag-only", action="store_true", help="drag, C_thr and observer only (no excitation needed)")
    what.add_argument("--yaw-order", type=int, choices=(1, 2),
                      help="yaw model: 1 = Table 7's b0/(s+a0), 2 = second order (default: the one the data "
                           "favours)")
    what.add_argument("--no-drag", action="store_true", help="rate models and attitude gains only")
    des = tune.add_argument_group("design")
    des.add_argument("--nominal", action="store_true", help="design on the identified model only (not robust)")
    des.add_argument("--perturb", choices=("gain", "time", "both"), help="robust models: +/- gain, time "
                     "constants, or both (default both)")
    des.add_argument("--frac", type=float, metavar="F", help="robust perturbation (default 0.1)")
    des.add_argument("--pm-min", type=float, metavar="DEG", help="phase margin to keep (default 45)")
    des.add_argument("--gm-min", type=float, metavar="DB", help="gain margin to keep (default 6)")
    des.add_argument("--yaw-ki-min", type=float, metavar="K",
                     help="lowest yaw-rate K_I (default 0: a reference step has no use for it, a torque "
                          "offset has)")
    des.add_argument("--c-thr", type=_c_thr, metavar="hover|joint|VALUE",
                     help="C_thr from the hover (default), the Eq. 4 least squares, or given")
    fw = tune.add_argument_group("fixed wing")
    fw.add_argument("--surface-max-deg", type=float, metavar="DEG",
                    help="surface deflection at command 1 (default: the log's, else 20)")
    fw.add_argument("--servo-lag", type=float, metavar="S", dest="servo_lag_s",
                    help="a first-order servo lag added to the identified plant for the design (default 0: the "
                         "data hold the servo flown)")
    bw = tune.add_argument_group("bandwidths (default: those flown, from the log's parameters)")
    for flag, name, text in (("--obs-bw-h", "obs_bw_h", "horizontal observer error bandwidth (rad/s, Eq. 30)"),
                             ("--obs-bw-v", "obs_bw_v", "vertical observer error bandwidth (rad/s)"),
                             ("--fl-bw-h", "fl_bw_h", "horizontal FL acceleration-loop bandwidth (rad/s, Eq. 22)"),
                             ("--fl-bw-v", "fl_bw_v", "vertical FL acceleration-loop bandwidth (rad/s)"),
                             ("--pos-wn-h", "pos_wn_h", "horizontal position-loop w_n (rad/s, Eq. 34)"),
                             ("--pos-zeta-h", "pos_zeta_h", "horizontal position-loop damping"),
                             ("--pos-wn-v", "pos_wn_v", "vertical position-loop w_n (rad/s)"),
                             ("--pos-zeta-v", "pos_zeta_v", "vertical position-loop damping")):
        bw.add_argument(flag, dest=name, type=float, metavar="X", help=text)


def _tune(args, annotate=None) -> None:
    """``annotate(result)``, if given, adds to the result before it is written (sitl tune's truth table)."""
    from gcs_tools.tune import fixedwing, paramfile, pipeline     # scipy, python-control, matplotlib: only here
    log = pipeline.load_log(args.log)
    folder = args.log if os.path.isdir(args.log) else os.path.dirname(os.path.abspath(args.log))
    out = args.out or os.path.join(folder, "tuned.params")
    report_dir = args.report_dir or os.path.join(folder, "tune")
    design = dict(robust=not args.nominal, perturb=args.perturb, frac=args.frac, pm_min=args.pm_min,
                  gm_min_db=args.gm_min)
    if fixedwing.is_fixed_wing(log):
        path = fixedwing
        if annotate is not None:
            raise GcsError("sitl tune --truth: the fixed-wing path has no identified-vs-true table yet "
                           "(tests/test_tune_fixedwing.py compares with sim_bridge/dynamics/linear.py)")
        result = fixedwing.tune_from_log(log, fixedwing.options_from(
            surface_max_deg=args.surface_max_deg, servo_lag_s=args.servo_lag_s, **design))
    else:
        path = pipeline
        options = pipeline.options_from(
            roll_from_pitch=args.roll_from_pitch, yaw_order=args.yaw_order, rates=not args.drag_only,
            drag=not args.no_drag, c_thr=args.c_thr, yaw_ki_min=args.yaw_ki_min, **design,
            **{k: getattr(args, k) for k in ("obs_bw_h", "obs_bw_v", "fl_bw_h", "fl_bw_v", "pos_wn_h",
                                             "pos_zeta_h", "pos_wn_v", "pos_zeta_v")})
        result = pipeline.tune_from_log(log, options)
        if annotate is not None:
            annotate(result)
    try:
        files = path.write_outputs(result, out, report_dir, log)
        push_file = out
        if args.push and os.path.splitext(out)[1].lower() in (".json", ".toml"):   # params load reads QGC
            push_file = os.path.join(report_dir, "tuned.params")
            paramfile.write_param_file(push_file, result.params)
    except OSError as exc:
        raise GcsError(f"cannot write the results: {exc}") from None
    pushed = _load_file(args, push_file) if args.push and result.params else None
    if args.json:
        summary = result.summary()
        summary["files"] = files
        if pushed:
            summary["pushed"] = pushed
        print(json.dumps(summary, indent=1))
        return
    print(result.text())
    if "params" in files:
        print(f"wrote {files['params']} ({len(result.params)} parameters)")
    print(f"wrote {report_dir}: {', '.join(os.path.basename(p) for k, p in files.items() if k != 'params')}")
    if pushed:
        print(pushed)


if __name__ == "__main__":
    sys.exit(main())
