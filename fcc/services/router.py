"""Routes ground-station traffic: endpoints in, services' answers out.

Two scheduler tasks: ``update`` (50 Hz) drains every endpoint, hands each
message to the service registered for its type, runs the protocol timers
and turns queued events into STATUSTEXT; ``send_streams`` (250 Hz, the
loop rate, so a client may ask for up to 250 Hz) sends the telemetry
streams due on each endpoint's own clock. After the tick the main loop holds
the GCS-lockstep barrier when it is due, so a scripted ground station
decides on the telemetry of this very instant. Messages addressed to another
system or component are counted and dropped.

Wall time (DESIGN.md 'Time'): whenever the FCC waits for the simulator --
the pacing at speed 1 or 10, or the simulator's step in two-process mode --
``serve`` answers the wall-clock endpoints' messages as they arrive, so a
mission upload, a parameter list or a command is answered within a
millisecond or two, not at the next 50 Hz tick of simulated time. Between
ticks, in the main thread: flight logic sees the change at its next tick,
as it would from the 50 Hz task. Sim-clock endpoints (scripted ground
stations) are served only by the ticks, which keeps them reproducible.
"""
from __future__ import annotations

import select
import sys
import time
import traceback

from fcc.links.gcs import GcsEndpoint
from fcc.services.telemetry import statustext
from vocab.params import Param

PARAMS = (
    Param("MAV_SYS_ID", 1, 1, 254, "MAVLink system ID of this vehicle (and its Zenoh fleet key); after a reboot",
          integer=True),
)


class Router:
    def __init__(self, endpoints: list[GcsEndpoint], bus, sysid: int = 1, compid: int = 1):
        self.endpoints = endpoints
        self.bus = bus
        self.sysid = sysid
        self.compid = compid
        self.handlers = {}
        self.streams = []
        self.tickers = []
        self.unhandled = 0
        self.handler_errors = 0

    def register(self, msg_type: str, handler) -> None:
        """``handler(msg, endpoint)`` for every message of ``msg_type``."""
        self.handlers[msg_type] = handler

    def add_streams(self, streams) -> None:
        self.streams.extend(streams)

    def add_ticker(self, fn) -> None:
        """``fn(now_us)`` once per GCS task run: protocol timers (which read
        the endpoint's own clock, ``ep.now_us()``), deferred sends."""
        self.tickers.append(fn)

    def update(self, now_us: int) -> None:
        for ep in self.endpoints:
            for msg in ep.poll():
                self.dispatch(msg, ep)
        for tick in self.tickers:
            tick(now_us)
        for severity, text in self.bus.drain_events():
            self.broadcast_text(severity, text)

    def send_streams(self, now_us: int) -> None:
        """Streams due on each endpoint's clock; an endpoint is skipped until
        its earliest stream is due (most 4 ms ticks send nothing)."""
        for ep in self.endpoints:
            now = ep.now_us()
            if now < ep.next_stream_us:
                continue
            ep.next_stream_us = min(stream.send_if_due(ep, now) for stream in self.streams)

    def serve(self, timeout_s: float | None, wake=None) -> None:
        """Answer the wall-clock endpoints' messages as they arrive, for
        ``timeout_s`` (None: no limit) or until ``wake`` (a socket) is readable."""
        eps = {ep.sock: ep for ep in self.endpoints if ep.on_wall_clock}
        socks = [*eps, wake] if wake is not None else list(eps)
        if not socks:
            if timeout_s:
                time.sleep(timeout_s)
            return
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                return
            ready, _, _ = select.select(socks, [], [], left)
            for sock in ready:
                ep = eps.get(sock)
                if ep is not None:
                    for msg in ep.poll():
                        self.dispatch(msg, ep)
            if wake is not None and wake in ready:
                return

    def hold_barriers(self, now_us: int) -> None:
        """GCS lockstep: wait for sim-clock ground stations whose barrier is due.

        Called by the main loop after the tick, outside the task table: the
        wait is the outside world holding the clock (like the simulator's
        lockstep), not work of the FCC, so it is not charged to any task."""
        for ep in self.endpoints:
            if ep.sync_due(now_us):
                ep.sync(now_us, self.dispatch)

    def dispatch(self, msg, ep: GcsEndpoint) -> None:
        if not self._addressed_to_us(msg):
            ep.stats.foreign_target += 1
            return
        handler = self.handlers.get(msg.get_type())
        if handler is None:
            self.unhandled += 1
            return
        try:
            handler(msg, ep)
        except Exception:  # noqa: BLE001 -- a bad message must never take the FCC down
            self.handler_errors += 1
            if self.handler_errors <= 5:
                print(f"fcc: error handling {msg.get_type()} (counted, ignored):\n{traceback.format_exc()}",
                      file=sys.stderr, flush=True)

    def _addressed_to_us(self, msg) -> bool:
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self.sysid) and component in (0, self.compid)

    def broadcast(self, msg) -> None:
        for ep in self.endpoints:
            ep.send(msg)

    def broadcast_text(self, severity: int, text: str) -> None:
        self.broadcast(statustext(severity, text))
