"""A pymavlink connection shared by the gcs_tools protocol clients.

pymavlink's ``recv_match(type=...)`` throws away every message that does
not match, so a mission upload on a connection would eat the telemetry
another part of a script is waiting for. :class:`Link` reads everything
itself and keeps what the current wait did not ask for in a bounded
backlog (``BACKLOG`` messages, oldest dropped first) that later waits, and
other users through :meth:`Link.take`, read first. pymavlink's own
``conn.messages`` (the latest message of each type) stays up to date as well.

Timeouts are wall-clock seconds: these clients are ground stations, and a
ground station's timers run on its own clock (DESIGN.md, 'Time').

``record(path)`` keeps a .tlog of the link (vocab/tlog.py, MAVProxy's format): every frame sent
(through pymavlink's send callback, whoever sends it) and every frame received.

The link never sends HEARTBEATs: a vehicle starts its GCS-loss timer on the
first GCS heartbeat (DESIGN.md), and a short-lived command-line tool would
trip it when it exits.
"""
from __future__ import annotations

import os
import time
from collections import deque

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from gcs_tools.errors import GcsError  # noqa: E402
from vocab import ports  # noqa: E402
from vocab.signing import timestamp_now  # noqa: E402
from vocab.tlog import TlogWriter  # noqa: E402

BACKLOG = 1000
PROBE_S = 1.0
# messages only an autopilot sends: the first of them names the vehicle on the link
VEHICLE_ONLY = ("HEARTBEAT", "SYS_STATUS", "ATTITUDE", "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT",
                "LOCAL_POSITION_NED", "EXTENDED_SYS_STATE", "GPS_RAW_INT", "VFR_HUD", "BATTERY_STATUS")
SOURCE_SYSTEM, SOURCE_COMPONENT = 255, mavlink.MAV_COMP_ID_MISSIONPLANNER


def default_url(instance: int = 0) -> str:
    """Listen where instance ``instance`` of the SITL sends (vocab/ports.py: 15550 + instance)."""
    return f"udpin:127.0.0.1:{ports.gcs(instance)}"


def _names(types) -> set:
    """Message type names from one name or several."""
    return {types} if isinstance(types, str) else set(types)


def enum_name(enum: str, value: int) -> str:
    """A MAVLink enum value's name ('MAV_MISSION_DENIED'), or the number if unknown."""
    entry = mavlink.enums.get(enum, {}).get(value)
    return entry.name if entry is not None and not entry.name.endswith("_ENUM_END") else f"{enum} {value}"


class Link:
    def __init__(self, conn):
        self.conn = conn
        self.mav = conn.mav
        self.backlog = deque(maxlen=BACKLOG)
        self.heartbeat = None        # the vehicle's first HEARTBEAT (autopilot type, target)
        self.target_system = self.target_component = 1
        self.tlog = None

    def record(self, path: str) -> None:
        """Record the link from now on as a .tlog at ``path``."""
        self.tlog = TlogWriter(path)
        self.mav.set_send_callback(lambda msg: self.tlog.write(msg.get_msgbuf(), to_vehicle=True))

    def _read(self, blocking: bool, timeout_s: float | None = None):
        m = self.conn.recv_match(blocking=blocking, timeout=timeout_s)
        if m is not None and self.tlog is not None and m.get_type() != "BAD_DATA":
            self.tlog.write(m.get_msgbuf(), to_vehicle=False)
        return m

    @classmethod
    def connect(cls, url: str, timeout_s: float, tlog: str | None = None, key: bytes | None = None) -> "Link":
        """Open ``url`` (pymavlink form) and wait for a vehicle on it; with ``tlog``, recording from the start;
        with ``key``, MAVLink 2 signing: every frame sent signed, only frames signed with it heard."""
        try:
            conn = mavutil.mavlink_connection(url, source_system=SOURCE_SYSTEM, source_component=SOURCE_COMPONENT)
        except Exception as exc:  # noqa: BLE001 -- pymavlink raises OSError, ValueError or its own
            raise GcsError(f"cannot open {url}: {exc}") from None
        if key is not None:
            conn.setup_signing(key, sign_outgoing=True, initial_timestamp=timestamp_now())
        link = cls(conn)
        if tlog:
            link.record(tlog)
        try:
            link.wait_vehicle(url, timeout_s)
        except GcsError as exc:
            link.close()
            if key is not None and conn.mav.signing.badsig_count + conn.mav.signing.reject_count:
                raise GcsError(f"{exc}; frames were heard but refused by signing (another key, or none?)") from None
            raise
        return link

    def wait_vehicle(self, url: str, timeout_s: float) -> None:
        """Take the first vehicle as the target and get its HEARTBEAT (autopilot
        type). We PING at once and each silent second: on a link we open
        towards the vehicle (udpout) it only learns where we are when we speak
        (a udpin link with no peer yet sends nothing). The first message only a
        vehicle sends names it; unless that was its HEARTBEAT we ask for one
        (REQUEST_MESSAGE) rather than wait up to a second for the 1 Hz one."""
        deadline = time.monotonic() + timeout_s
        not_gcs = lambda m: m.get_type() != "HEARTBEAT" or m.type != mavlink.MAV_TYPE_GCS  # noqa: E731
        first = None
        while first is None and (left := deadline - time.monotonic()) > 0:
            self.send(mavlink.MAVLink_ping_message(int(time.time() * 1e6), 0, 0, 0))
            first = self.recv(VEHICLE_ONLY, min(left, PROBE_S), not_gcs, any_source=True)
        if first is None:
            raise GcsError(f"no vehicle heartbeat on {url} within {timeout_s:g} s")
        self.target_system, self.target_component = first.get_srcSystem(), first.get_srcComponent()
        hb = first if first.get_type() == "HEARTBEAT" else None
        if hb is None:
            self.send(self.command_msg(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HEARTBEAT))
            hb = self.recv("HEARTBEAT", max(deadline - time.monotonic(), 0.0))
        if hb is None:
            raise GcsError(f"no vehicle heartbeat on {url} within {timeout_s:g} s")
        self.heartbeat = hb

    def send(self, msg) -> None:
        self.mav.send(msg)

    def recv(self, types, timeout_s: float, cond=None, any_source: bool = False):
        """The first message of ``types`` (a name or a list) from the vehicle for
        which ``cond(msg)`` holds, backlog first, within ``timeout_s``; else None."""
        wanted = _names(types)

        def match(m):
            return (m.get_type() in wanted and (any_source or self._from_vehicle(m))
                    and (cond is None or cond(m)))

        for m in self.backlog:
            if match(m):
                self.backlog.remove(m)
                return m
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            m = self._read(True, left)
            if m is None or m.get_type() == "BAD_DATA":
                continue
            if match(m):
                return m
            self.backlog.append(m)
        return None

    def take(self, types) -> list:
        """Remove and return the backlog's messages of ``types``, oldest first."""
        wanted = _names(types)
        taken = [m for m in self.backlog if m.get_type() in wanted]
        kept = [m for m in self.backlog if m.get_type() not in wanted]
        self.backlog.clear()
        self.backlog.extend(kept)
        return taken

    def flush(self, types) -> None:
        """Drop answers of ``types`` left over from earlier exchanges (also those
        still in the socket), so an operation only sees replies to itself."""
        while (m := self._read(False)) is not None:
            if m.get_type() != "BAD_DATA":
                self.backlog.append(m)
        self.take(types)

    def command_msg(self, command: int, *params: float):
        """A COMMAND_LONG to the vehicle."""
        p = list(params) + [0.0] * (7 - len(params))
        return mavlink.MAVLink_command_long_message(self.target_system, self.target_component, command, 0, *p)

    def _from_vehicle(self, m) -> bool:
        return m.get_srcSystem() == self.target_system and m.get_srcComponent() == self.target_component

    def addressed_to_us(self, m) -> bool:
        """A targeted message meant for us (or broadcast), not for another ground station."""
        return m.target_system in (0, self.mav.srcSystem) and m.target_component in (0, self.mav.srcComponent)

    def close(self) -> None:
        if self.tlog is not None:
            self.tlog.close()
        self.conn.close()
