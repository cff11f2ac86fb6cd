"""A flying vehicle to fuzz: simulator and FCC in this process, and the oracle.

The simulator steps in lockstep with the FCC as in sitl/one_process.py
(the same HIL bytes, handed over by a call); the FCC's ground-station
sockets are replaced by a capture, so what the FCC answers is seen and
nothing leaves the process. The vehicle arms, takes off to 10 m and
hovers (LOITER) before the first input; the battery is sized for days of
fuzzing so it never triggers a failsafe of its own.

The oracle (:meth:`FlyingVehicle.check`) is more than "no exception". After
each input, compared with the state before it:

- the vehicle is still armed and in the air, and in the same mode -- unless
  the FCC has accepted something that may change them (a command ACCEPTED
  other than a request for a message, a SET_MODE, a changed parameter);
  from then on the vehicle is *steered*, those invariants are off, and the
  next input starts on a fresh vehicle;
- the stored mission (items and version) changed only if the FCC sent
  MISSION_ACK ACCEPTED for a mission upload or clear;
- each parameter changed only if the FCC echoed it with its new value in
  PARAM_VALUE (the parameter protocol's acknowledgement);
- no task raised (the scheduler's error counters), no handler raised (the
  router's), and the loop still ticks.

A violated invariant raises :class:`InvariantError`: atheris reports it as
a crash, with the input that caused it.
"""
from __future__ import annotations

import math
import os
import struct
import tempfile

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc.app import FlightControlComputer  # noqa: E402
from sim_bridge.server import SimServer  # noqa: E402
from sim_bridge.simulation import Simulation  # noqa: E402
from vocab import modes  # noqa: E402

TICKS_PER_INPUT = 5                 # one run of the 50 Hz gcs task (protocol timers, deferred answers)
BATTERY = {"capacity_ah": 5.1 * 10_000}
ACCEPTED_KINDS = ("COMMAND_ACK", "MISSION_ACK", "PARAM_VALUE")
ASKING = (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_REQUEST_MESSAGE,
          mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION)


class InvariantError(AssertionError):
    """The vehicle's state changed in a way no accepted request explains."""


class Capture:
    """A ground-station socket: what the FCC sends is kept (never read: nothing ever arrives)."""

    def __init__(self):
        self.sent = []

    def sendto(self, frame, addr) -> None:
        self.sent.append(bytes(frame))

    def recvfrom(self, size):
        raise BlockingIOError

    def setblocking(self, flag) -> None:
        pass

    def close(self) -> None:
        pass


class _SimSocket:
    def sendall(self, data) -> None:
        self.data = data


class FlyingVehicle:
    def __init__(self, instance: int = 590, signing_key: bytes | None = None):
        self.instance, self.key = instance, signing_key
        self.state_dir = tempfile.mkdtemp(prefix="fuzz-fcc-")
        self.sim = Simulation("quad_x", battery=BATTERY)
        self.server = SimServer(self.sim)
        self.fcc = FlightControlComputer("quad_x", instance=instance, state_dir=self.state_dir,
                                         overrides={"SDLOG_MODE": -1}, signing_key=signing_key)
        for ep in self.fcc.endpoints:
            ep.sock.close()
            ep.sock = Capture()
        self.fcc.link.sock = _SimSocket()
        self._data = self.server._outgoing()
        self.ep = self.fcc.endpoints[0]
        self.steered = False
        self.reader = mavlink.MAVLink(None)
        if signing_key is not None:
            self.reader.signing.secret_key = signing_key
        self._take_off()

    def _take_off(self) -> None:
        self.run(250)
        self.fcc.commander.arm(force=True)
        self.fcc.commander.takeoff(10.0)
        self.run(2500)
        if not (self.fcc.commander.armed and self.fcc.commander.mode == modes.LOITER):
            raise RuntimeError("the fuzz vehicle did not reach its hover")

    def run(self, ticks: int) -> None:
        """``ticks`` lockstep ticks of simulator and FCC."""
        link = self.fcc.link
        for _ in range(ticks):
            for m in link.parser.parse(self._data):
                if link._handle(m):
                    motors, armed = self.fcc._tick(link.now_us)
                    link._send_actuators(motors, armed)
            self._data = self.server.advance(self.server.actuators(link.sock.data))

    # -- inputs --

    def feed(self, data: bytes, ep=None) -> tuple[list, list]:
        """Bytes as one datagram on a ground-station link, every message dispatched, then the
        ticks of one gcs task run; returns (the messages delivered, what the FCC sent meanwhile)."""
        ep = ep or self.ep
        for sock in (e.sock for e in self.fcc.endpoints):
            sock.sent.clear()
        delivered = ep._decode(data, ("127.0.0.1", 15550))
        for msg in delivered:
            self.fcc.router.dispatch(msg, ep)
        self.run(TICKS_PER_INPUT)
        return delivered, self.sent()

    def sent(self) -> list:
        out = []
        for ep in self.fcc.endpoints:
            for frame in ep.sock.sent:
                out.extend(m for m in (self.reader.parse_buffer(frame) or []) if m.get_type() in ACCEPTED_KINDS)
        return out

    # -- the oracle --

    def snapshot(self) -> dict:
        c, m = self.fcc.commander, self.fcc.mission
        return {"armed": c.armed, "mode": c.mode, "in_air": self.sim.body.p[2] < -2.0,
                "mission": (m.items, m.version), "params": dict(self.fcc.params),
                "task_errors": sum(t.errors for t in self.fcc.scheduler.tasks),
                "handler_errors": self.fcc.router.handler_errors, "ticks": self.fcc.scheduler.ticks}

    def check(self, before: dict, delivered: list, sent: list) -> None:
        after = self.snapshot()
        if after["task_errors"] != before["task_errors"]:
            raise InvariantError(f"a task raised: {after['task_errors'] - before['task_errors']} errors")
        if after["handler_errors"] != before["handler_errors"]:
            raise InvariantError("a message handler raised")
        if after["ticks"] <= before["ticks"]:
            raise InvariantError("the loop stopped ticking")
        accepted = (_accepted(sent) or after["params"] != before["params"]
                    or any(m.get_type() == "SET_MODE" for m in delivered))        # SET_MODE has no ACK
        for key in ("armed", "mode", "in_air"):
            if after[key] != before[key] and not (accepted or self.steered):
                raise InvariantError(f"{key} changed {before[key]} -> {after[key]} with nothing accepted")
        self.steered |= accepted
        if after["mission"] != before["mission"] and not any(
                m.get_type() == "MISSION_ACK" and m.type == mavlink.MAV_MISSION_ACCEPTED for m in sent):
            raise InvariantError("the stored mission changed without MISSION_ACK ACCEPTED")
        echoed = {m.param_id: _echoed_value(m) for m in sent if m.get_type() == "PARAM_VALUE"}
        for name, value in after["params"].items():
            old = before["params"][name]
            if value != old and not (name in echoed and _close(echoed[name], value)):
                raise InvariantError(f"parameter {name} changed {old} -> {value} without its PARAM_VALUE")

    def reset_if_needed(self) -> None:
        """A fuzzer may legitimately land, disarm, move or reconfigure the vehicle, and an accepted
        request takes effect over the inputs after it (a reposition descends for seconds, a
        landing ends in a disarm): once the vehicle has been ``steered`` -- anything accepted that
        may change its flight -- the state invariants hold no more, and the next input gets a
        fresh vehicle, flown to its hover from the start."""
        if self.steered:
            self.close()
            self.__init__(self.instance, self.key)

    def close(self) -> None:
        self.fcc.logger.close()


def _accepted(sent: list) -> bool:
    """Did the FCC accept a command that may change the flight (not a request for a message)?"""
    return any(m.get_type() == "COMMAND_ACK" and m.result == mavlink.MAV_RESULT_ACCEPTED
               and m.command not in ASKING for m in sent)


def _echoed_value(m) -> float:
    """A PARAM_VALUE's value: integers travel bytewise in the float's bits (fcc/services/params.py)."""
    if m.param_type in (mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_REAL64):
        return m.param_value
    return float(struct.unpack("<i", struct.pack("<f", m.param_value))[0])


def _close(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 1e-6 * max(1.0, abs(b))
