"""The FCC on the fleet's Zenoh bus: state topics out, fleet commands in (vocab/fleet.py).

A link like the ground-station sockets: opened once at start, kept across a
reboot (``bind`` attaches it to the rebuilt bus and router). The ``fleet``
task of the task table publishes every topic of vocab/fleet.py's TOPICS and
runs the fleet commands that arrived since its last run.

Zenoh calls the queryable from its own threads; the query is only queued
there (a deque, safe across threads) and answered from the task, so the
command runs between two ticks like any MAVLink message. It is run as the
COMMAND_LONG it names, through the router's dispatch to the same command
service a ground station reaches, and the COMMAND_ACK that service sends
becomes the reply.
"""
from __future__ import annotations

import math
from collections import deque

from pymavlink.dialects.v20 import common as mavlink

from fcc.topics import HealthStatus, MissionStatus, SensorBattery, VehicleAttitude, VehicleLocalPosition, VehicleStatus
from vocab import fleet, modes
from vocab.geodesy import ned_to_geodetic
from vocab.params import Param

PARAMS = (
    Param("FLEET_RATE_HZ", 5.0, 1.0, 50.0, "Rate of the fleet's Zenoh state topics (Hz, must divide 250)"),
)


class _AckCatcher:
    """Stands in for a ground-station endpoint: keeps what the command service sends back."""

    name = "fleet"

    def __init__(self):
        self.sent = []

    def send(self, msg) -> None:
        self.sent.append(msg)


class FleetLink:
    def __init__(self, options: fleet.ZenohOptions, sysid: int):
        self.options = options
        self.sysid = sysid
        self.session = options.open()
        self.queries = deque()
        self.publishers = {t: self.session.declare_publisher(fleet.key(options.prefix, sysid, t))
                           for t in fleet.TOPICS}
        self.queryable = self.session.declare_queryable(fleet.key(options.prefix, sysid, "command"),
                                                        self.queries.append)
        self.bus = self.router = None
        self.published = self.commands = 0

    def bind(self, bus, router) -> None:
        self.bus, self.router = bus, router

    def update(self, now_us: int) -> None:
        t_ms = now_us // 1000
        for topic, build in (("position", self._position), ("attitude", self._attitude), ("status", self._status),
                             ("health", self._health), ("mission", self._mission), ("battery", self._battery)):
            fields = build()
            if fields is not None:
                self.publishers[topic].put(fleet.encode({"sysid": self.sysid, "t_ms": t_ms, **fields}))
                self.published += 1
        while self.queries:
            self._answer(self.queries.popleft())

    def _answer(self, query) -> None:
        try:
            request = fleet.decode(query.payload.to_bytes() if query.payload is not None else b"")
            name = request.get("command")
            if name not in fleet.COMMANDS:
                raise ValueError(f"unknown fleet command {name!r}: one of {', '.join(fleet.COMMANDS)}")
            reply = {"command": name, **self._run(fleet.COMMANDS[name])}
        except ValueError as exc:
            reply = {"error": str(exc)}
        query.reply(fleet.key(self.options.prefix, self.sysid, "command"),
                    fleet.encode({"sysid": self.sysid, **reply}))
        query.drop()
        self.commands += 1

    def _run(self, command: tuple) -> dict:
        msg = mavlink.MAVLink_command_long_message(self.sysid, 1, command[0], 0, *command[1:])
        catcher = _AckCatcher()
        self.router.dispatch(msg, catcher)
        acks = [m for m in catcher.sent if m.get_type() == "COMMAND_ACK"]
        result = acks[0].result if acks else mavlink.MAV_RESULT_FAILED
        texts = [m.text for m in catcher.sent if m.get_type() == "STATUSTEXT"]
        return {"result": result, "result_name": fleet.RESULT_NAMES.get(result, str(result)),
                **({"reason": texts[0]} if texts else {})}

    def _position(self):
        p = self.bus.get(VehicleLocalPosition)
        if p is None:
            return None
        out = {"x": fleet.finite(p.x, 3), "y": fleet.finite(p.y, 3), "z": fleet.finite(p.z, 3),
               "vx": fleet.finite(p.vx, 3), "vy": fleet.finite(p.vy, 3), "vz": fleet.finite(p.vz, 3),
               "valid": bool(p.xy_valid and p.z_valid)}
        if p.xy_valid and p.ref_lat is not None and not math.isnan(p.ref_lat):
            lat, lon, alt = ned_to_geodetic((p.ref_lat, p.ref_lon, p.ref_alt), p.x, p.y, p.z)
            out.update(lat=fleet.finite(lat), lon=fleet.finite(lon), alt=fleet.finite(alt, 3))
        return out

    def _attitude(self):
        a = self.bus.get(VehicleAttitude)
        if a is None:
            return None
        return {k: fleet.finite(getattr(a, k), 5) for k in ("roll", "pitch", "yaw", "p", "q", "r")}

    def _status(self):
        s = self.bus.get(VehicleStatus)
        if s is None:
            return None
        return {"armed": bool(s.armed), "mode": modes.name(s.main_mode, s.sub_mode),
                "custom_mode": modes.encode(s.main_mode, s.sub_mode), "landed_state": int(s.landed_state),
                "failsafe": s.failsafe or ""}

    def _health(self):
        h = self.bus.get(HealthStatus)
        links = {ep.name: {"heard": ep.heard, "rx": ep.stats.rx_msgs, "tx": ep.stats.tx_msgs,
                           "bad": ep.stats.bad_frames} for ep in self.router.endpoints}
        flags = {} if h is None else {k: bool(getattr(h, k)) for k in HealthStatus.__slots__ if k != "t_us"}
        return {**flags, "links": links}

    def _mission(self):
        m = self.bus.get(MissionStatus)
        if m is None:
            return None
        return {"current": int(m.current), "reached": int(m.reached), "count": int(m.count),
                "finished": bool(m.finished)}

    def _battery(self):
        b = self.bus.get(SensorBattery)
        if b is None:
            return None
        return {"voltage": fleet.finite(b.voltage, 3), "current": fleet.finite(b.current, 3),
                "remaining": fleet.finite(b.remaining, 4), "consumed_mah": fleet.finite(b.consumed_mah, 1)}

    def close(self) -> None:
        self.session.close()
