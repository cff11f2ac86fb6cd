"""A scripted ground station that lives on the simulated clock.

``sitl fly`` and the tests drive the FCC with it. It listens where MAVSDK
would (UDP ports.api(instance)) and holds the FCC in *GCS lockstep* (see
fcc/links/gcs.py): the FCC stops at each TIMESYNC request until we answer,
so everything we send in reaction to what we saw at sim time T is applied
at T. Scripts read as plain sequential code::

    gcs.wait_heartbeat()
    gcs.command(MAV_CMD_COMPONENT_ARM_DISARM, 1)
    gcs.wait(lambda: gcs.armed, timeout_s=5)

``wait`` evaluates its condition only at barrier instants, on the telemetry
received up to them, and times out in *simulated* seconds -- which is what
makes scripted runs reproducible. A wall-clock guard catches a dead FCC.
"""
from __future__ import annotations

import os
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from vocab import modes, ports  # noqa: E402

WALL_GUARD_S = 60.0
# POSITION_TARGET_TYPEMASK (a set bit = ignore): what an offboard setpoint commands, yaw always
MASK_ACCEL = 1 | 2 | 4 | 8 | 16 | 32 | 2048           # acceleration only
MASK_POSITION = 8 | 16 | 32 | 64 | 128 | 256 | 2048   # position only


class GcsTimeout(RuntimeError):
    """A wait ran out of simulated (or wall-clock guard) time."""


class SimClockGcs:
    def __init__(self, instance: int = 0, sysid: int = 255, compid: int = 190, vehicle: int = 1):
        self.vehicle = vehicle                    # the FCC's MAV_SYS_ID, the target of every request
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{ports.api(instance)}",
                                               source_system=sysid, source_component=compid)
        self.mav = self.conn.mav
        self.sim_ns = 0
        self.latest = {}
        self.statustexts = []
        self.acks = []
        self.reached = []
        self.mission_requests = []
        self.mission_acks = []
        self._pending_sync = None
        self._next_heartbeat_ns = 0
        self.link_down = lambda sim_s: False      # a scripted radio failure: no heartbeat while true
        self.on_message = lambda msg: None        # a script's tap on every message received

    # -- clock and state --

    @property
    def sim_s(self) -> float:
        return self.sim_ns / 1e9

    @property
    def armed(self) -> bool:
        hb = self.latest.get("HEARTBEAT")
        return bool(hb and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> tuple[int, int] | None:
        hb = self.latest.get("HEARTBEAT")
        return modes.decode(hb.custom_mode) if hb else None

    @property
    def landed_state(self) -> int:
        ext = self.latest.get("EXTENDED_SYS_STATE")
        return ext.landed_state if ext else 0

    # -- sending --

    def send(self, msg) -> None:
        self.mav.send(msg)

    def setpoint(self, mask: int, pos=(0.0, 0.0, 0.0), acc=(0.0, 0.0, 0.0), yaw: float = 0.0) -> None:
        """An offboard SET_POSITION_TARGET_LOCAL_NED (local NED) stamped with the sim time."""
        self.send(mavlink.MAVLink_set_position_target_local_ned_message(
            int(self.sim_s * 1000), self.vehicle, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, *pos, 0.0, 0.0, 0.0, *acc, yaw, 0.0))

    def command(self, command: int, *params: float, target=None) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        target = target or (self.vehicle, 1)
        self.mav.command_long_send(target[0], target[1], command, 0, *p)

    def command_ack(self, command: int, timeout_s: float = 3.0) -> int:
        """Send-and-wait helpers use this: the result of the next ACK for ``command``."""
        start = len(self.acks)
        self.wait(lambda: any(a.command == command for a in self.acks[start:]), timeout_s,
                  what=f"COMMAND_ACK for {command}")
        return next(a.result for a in self.acks[start:] if a.command == command)

    def command_ok(self, command: int, *params: float, timeout_s: float = 3.0) -> int:
        self.command(command, *params)
        return self.command_ack(command, timeout_s)

    def arm(self, timeout_s: float) -> None:
        """Retry arming once per sim second until the pre-arm checks pass."""
        deadline = self.sim_s + timeout_s
        while True:
            if self.command_ok(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED:
                self.wait(lambda: self.armed, 5.0, "armed in the heartbeat")
                return
            if self.sim_s > deadline:
                raise GcsTimeout(f"could not arm within {timeout_s:g} s sim time")
            self.hold(1.0)

    def take_off(self, altitude: float, timeout_s: float) -> None:
        """NAV_TAKEOFF to ``altitude`` m; returns hovering at it (LOITER, in the air)."""
        result = self.command_ok(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, altitude)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            raise RuntimeError(f"take-off refused (MAV_RESULT {result})")
        self.wait(lambda: self.mode == modes.LOITER and self.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR,
                  timeout_s, "take-off complete")

    # -- waiting --

    def wait(self, condition, timeout_s: float, what: str = "condition") -> None:
        """Run the FCC until ``condition()`` holds at a barrier instant."""
        deadline_ns = self.sim_ns + int(timeout_s * 1e9)
        while True:
            if self._pending_sync is not None:
                if condition():
                    return
                if self.sim_ns > deadline_ns:
                    raise GcsTimeout(f"{what}: not met within {timeout_s:g} s sim time (t={self.sim_s:.2f} s)")
                self._release()
            self._receive_until_barrier(what)

    def wait_heartbeat(self, timeout_s: float = 30.0) -> None:
        self.wait(lambda: "HEARTBEAT" in self.latest, timeout_s, "vehicle heartbeat")

    def parked(self, condition, what: str, wall_timeout_s: float = 10.0) -> None:
        """Exchange messages while the FCC is parked at a barrier (sim time
        stands still, so this is instant and deterministic) until
        ``condition()`` holds -- for request/response protocols."""
        if self._pending_sync is None:
            self.wait(lambda: True, 5.0, what)
        deadline = time.monotonic() + wall_timeout_s
        while not condition():
            msg = self.conn.recv_match(blocking=True, timeout=0.5)
            if msg is not None:
                self._absorb(msg)
            elif time.monotonic() > deadline:
                raise GcsTimeout(f"{what}: no answer from the parked FCC in {wall_timeout_s:g} s")

    def upload_mission(self, items) -> int:
        """Mission upload (devguide protocol) with the FCC parked: returns the
        MAV_MISSION_RESULT of the final MISSION_ACK."""
        self.mission_acks.clear()
        self.parked(lambda: True, "mission upload")
        self.mav.mission_count_send(self.vehicle, 1, len(items), 0)
        while True:
            self.parked(lambda: self.mission_requests or self.mission_acks, "mission request")
            if self.mission_acks:
                return self.mission_acks[-1].type
            seq = self.mission_requests.pop(0)
            if 0 <= seq < len(items):
                self.send(items[seq].to_msg(self.vehicle, 1))

    def hold(self, seconds: float) -> None:
        """Let ``seconds`` of sim time pass."""
        end = self.sim_ns + int(seconds * 1e9)
        self.wait(lambda: self.sim_ns >= end, seconds + 1.0, "hold")

    def _release(self) -> None:
        if self.sim_ns >= self._next_heartbeat_ns and not self.link_down(self.sim_s):
            self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._next_heartbeat_ns = self.sim_ns + 1_000_000_000
        self.mav.timesync_send(self.sim_ns or 1, self._pending_sync)
        self._pending_sync = None

    def _receive_until_barrier(self, what: str) -> None:
        guard = time.monotonic() + WALL_GUARD_S
        while self._pending_sync is None:
            msg = self.conn.recv_match(blocking=True, timeout=1.0)
            if msg is None:
                if time.monotonic() > guard:
                    raise GcsTimeout(f"{what}: FCC silent for {WALL_GUARD_S:g} s wall time")
                continue
            self._absorb(msg)

    def _absorb(self, msg) -> None:
        kind = msg.get_type()
        if kind == "TIMESYNC":
            if msg.tc1 == 0:
                self.sim_ns = max(self.sim_ns, msg.ts1)
                self._pending_sync = msg.ts1
            return
        if kind == "BAD_DATA":
            return
        self.latest[kind] = msg
        self.on_message(msg)
        if kind == "STATUSTEXT":
            self.statustexts.append((self.sim_s, msg.severity, msg.text))
        elif kind == "COMMAND_ACK":
            self.acks.append(msg)
        elif kind == "MISSION_ITEM_REACHED":
            self.reached.append((self.sim_s, msg.seq))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self.mission_requests.append(msg.seq)
        elif kind == "MISSION_ACK":
            self.mission_acks.append(msg)

    def close(self) -> None:
        """Release a pending barrier and stop listening."""
        if self._pending_sync is not None:
            self._release()
        self.conn.close()
