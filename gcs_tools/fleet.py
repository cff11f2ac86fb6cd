"""``gcs fleet``: every vehicle seen on the fleet's Zenoh bus, and fleet-wide commands.

A Zenoh subscriber to ``<prefix>/*/*`` (vocab/fleet.py) keeps each vehicle's
latest sample of each topic. ``table`` prints one row a vehicle: system ID,
mode, armed, position, battery, mission progress and link health (the
vehicle's own view of its MAVLink links, and how long ago Zenoh last heard
it). ``command`` sends a query to every vehicle (or one) and prints each
vehicle's answer: its MAV_RESULT.
"""
from __future__ import annotations

import threading
import time

from vocab import fleet

STALE_S = 3.0       # a vehicle unheard for this long is shown as lost


class FleetView:
    """The latest sample of every topic of every vehicle, updated from Zenoh's threads."""

    def __init__(self, options: fleet.ZenohOptions):
        self.options = options
        self.session = options.open()
        self.lock = threading.Lock()
        self.vehicles: dict[int, dict] = {}
        self.heard: dict[int, float] = {}
        self.bad = 0
        self.sub = self.session.declare_subscriber(f"{options.prefix}/*/*", self._on_sample)

    def _on_sample(self, sample) -> None:
        parts = str(sample.key_expr).split("/")
        try:
            sysid, topic = int(parts[-2]), parts[-1]
            obj = fleet.decode(sample.payload.to_bytes())
        except ValueError:
            self.bad += 1
            return
        if topic not in fleet.TOPICS:
            return
        with self.lock:
            self.vehicles.setdefault(sysid, {})[topic] = obj
            self.heard[sysid] = time.monotonic()

    def wait(self, count: int, timeout_s: float) -> bool:
        """Until ``count`` vehicles have sent every topic (or the timeout): whether they did."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if sum(len(v) == len(fleet.TOPICS) for v in self.vehicles.values()) >= count:
                    return True
            time.sleep(0.05)
        return False

    def snapshot(self) -> list[dict]:
        now = time.monotonic()
        with self.lock:
            return [{"sysid": sysid, "age_s": round(now - self.heard[sysid], 3),
                     **{t: dict(v) for t, v in topics.items()}} for sysid, topics in sorted(self.vehicles.items())]

    def command(self, name: str, sysid: int | None, timeout_s: float) -> list[dict]:
        """Each vehicle's answer to fleet command ``name`` (all vehicles when ``sysid`` is None)."""
        target = fleet.key(self.options.prefix, "*" if sysid is None else sysid, "command")
        replies = self.session.get(target, payload=fleet.encode({"command": name}), timeout=timeout_s)
        answers = []
        for reply in replies:
            try:
                answers.append(fleet.decode(reply.ok.payload.to_bytes()) if reply.ok is not None
                               else {"error": str(reply.err.payload.to_string())})
            except ValueError as exc:
                answers.append({"error": str(exc)})
        return sorted(answers, key=lambda a: a.get("sysid", 0))

    def close(self) -> None:
        self.session.close()


def _cell(value, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def row(v: dict) -> str:
    status, pos, bat = v.get("status", {}), v.get("position", {}), v.get("battery", {})
    mission, links = v.get("mission", {}), v.get("health", {}).get("links", {})
    remaining, down = bat.get("remaining"), pos.get("z")
    link = " ".join(f"{name}:{'up' if info['heard'] else 'wait'}/{info['rx']}rx" for name, info in links.items())
    heard = "LOST" if v["age_s"] > STALE_S else f"{v['age_s']:.1f}s"
    item = f"{mission.get('current', '-')}/{mission.get('count', '-')}"
    return (f"{v['sysid']:>5}  {status.get('mode', '?'):<9} {'ARMED' if status.get('armed') else 'disarmed':<8} "
            f"{_cell(pos.get('lat'), '11.7f')} {_cell(pos.get('lon'), '11.7f')} "
            f"{_cell(None if down is None else -down, '7.1f')} {_cell(bat.get('voltage'), '5.2f')}V "
            f"{_cell(None if remaining is None else 100 * remaining, '3.0f')}% {item:>7} {heard:>6}  {link}")


HEADER = ("sysid  mode      armed            lat         lon     alt  battery    item  heard  links\n"
          "-----  --------- -------- ----------- ----------- ------- --------- ------- ------  -----")


def table(vehicles: list[dict]) -> str:
    return "\n".join([HEADER, *(row(v) for v in vehicles)] if vehicles else [HEADER, "(no vehicle heard yet)"])
