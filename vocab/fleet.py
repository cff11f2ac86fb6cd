"""The fleet on Eclipse Zenoh: key space, encoding, commands, session configuration.

Every FCC started with ``--zenoh`` publishes its state under::

    <prefix>/<sysid>/<topic>       prefix 'fleet' by default, sysid = MAV_SYS_ID

with ``topic`` one of ``TOPICS``, at FLEET_RATE_HZ of its own clock. A
sample is a JSON object (UTF-8, Zenoh encoding ``application/json``) whose
``"v"`` is ``ENCODING_VERSION``, with ``"sysid"`` and ``"t_ms"`` (the FCC's
boot time, ms) and the topic's fields in SI units (angles in rad, NED
metres, lat/lon in degrees). A reader refuses samples of another version
(``decode``); fields are only ever added within one version.

Commands go the other way on a Zenoh *query* to ``<prefix>/<sysid>/command``
(``<prefix>/*/command`` reaches the whole fleet), payload
``{"v": 1, "command": NAME}``, NAME from ``COMMANDS``. Each FCC hands it to its
own MAVLink command service as the COMMAND_LONG it names (MAVLink stays the
vehicle's control interface) and replies with that command's result:
``{"v": 1, "sysid": N, "command": NAME, "result": MAV_RESULT, "result_name": ...}``.

Sessions are peers by default: on one machine they find each other by
multicast scouting, with no router. Given explicit endpoints (``connect``,
``listen``: Zenoh locators such as ``tcp/10.0.0.2:7447``, a ``zenohd``
router's or another peer's) scouting is off and they meet only there, as
processes on two machines would. In a fleet started on one machine,
vehicle k listens on each given port + k - 1.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

ENCODING_VERSION = 1
PREFIX = "fleet"
TOPICS = ("position", "attitude", "status", "health", "mission", "battery")

# name -> (MAV_CMD, param1..param7) of the COMMAND_LONG each FCC runs
COMMANDS = {
    "rtl": (20, 0, 0, 0, 0, 0, 0, 0),                        # MAV_CMD_NAV_RETURN_TO_LAUNCH
    "land": (21, 0, 0, 0, 0, 0, 0, 0),                       # MAV_CMD_NAV_LAND
    "mission_start": (300, 0, 0, 0, 0, 0, 0, 0),             # MAV_CMD_MISSION_START
    "hold": (176, 1, 4, 3, 0, 0, 0, 0),                      # DO_SET_MODE custom AUTO.LOITER (PX4 encoding)
    "arm": (400, 1, 0, 0, 0, 0, 0, 0),                       # MAV_CMD_COMPONENT_ARM_DISARM
    "disarm": (400, 0, 0, 0, 0, 0, 0, 0),
}
RESULT_NAMES = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED",
                5: "IN_PROGRESS"}


def key(prefix: str, sysid, topic: str) -> str:
    return f"{prefix}/{sysid}/{topic}"


def encode(obj: dict) -> bytes:
    return json.dumps({"v": ENCODING_VERSION, **obj}, allow_nan=False, separators=(",", ":")).encode()


def decode(payload: bytes) -> dict:
    """The sample's object; ValueError when it is not JSON of this encoding version."""
    try:
        obj = json.loads(payload)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"not a fleet sample: {exc}") from None
    if not isinstance(obj, dict) or obj.get("v") != ENCODING_VERSION:
        raise ValueError(f"fleet encoding version {obj.get('v') if isinstance(obj, dict) else '?'}, "
                         f"expected {ENCODING_VERSION}")
    return obj


def finite(value: float, digits: int = 7):
    """JSON has no NaN: an unknown value is null."""
    return None if value != value or value in (float("inf"), float("-inf")) else round(float(value), digits)


@dataclass
class ZenohOptions:
    """How a process joins the fleet (``--zenoh-*`` flags of the FCC and of ``gcs fleet``)."""
    prefix: str = PREFIX
    connect: list = field(default_factory=list)
    listen: list = field(default_factory=list)

    def config(self):
        import zenoh                       # only processes that join a fleet load it
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        if self.connect or self.listen:
            conf.insert_json5("scouting/multicast/enabled", "false")
        if self.connect:
            conf.insert_json5("connect/endpoints", json.dumps(self.connect))
        if self.listen:
            conf.insert_json5("listen/endpoints", json.dumps(self.listen))
        return conf

    def open(self):
        """A Zenoh session (OSError when Zenoh refuses the configuration, e.g. a listen port in use)."""
        import zenoh
        try:
            return zenoh.open(self.config())
        except zenoh.ZError as exc:
            raise OSError(f"zenoh: {exc}") from None

    def for_vehicle(self, k: int) -> "ZenohOptions":
        """Vehicle k's of a fleet on one machine: each listen locator's port shifted by k - 1."""
        def shift(locator: str) -> str:
            head, _, port = locator.rpartition(":")
            return f"{head}:{int(port) + k - 1}" if port.isdigit() else locator
        return ZenohOptions(self.prefix, list(self.connect), [shift(e) for e in self.listen])

    def as_args(self) -> list:
        return ["--zenoh", "--zenoh-prefix", self.prefix, *[a for e in self.connect for a in ("--zenoh-connect", e)],
                *[a for e in self.listen for a in ("--zenoh-listen", e)]]


def add_arguments(parser, with_enable: bool) -> None:
    """The ``--zenoh-*`` flags (``--zenoh`` itself only where joining is optional)."""
    if with_enable:
        parser.add_argument("--zenoh", action="store_true", help="publish on Zenoh for the fleet (vocab/fleet.py)")
    parser.add_argument("--zenoh-prefix", default=PREFIX, help=f"the fleet's key prefix (default {PREFIX})")
    parser.add_argument("--zenoh-connect", action="append", default=[], metavar="LOCATOR",
                        help="a Zenoh endpoint to connect to, e.g. tcp/10.0.0.2:7447 (a zenohd router); "
                             "turns multicast scouting off")
    parser.add_argument("--zenoh-listen", action="append", default=[], metavar="LOCATOR",
                        help="a Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447; turns multicast scouting off")


def options(args) -> ZenohOptions:
    return ZenohOptions(args.zenoh_prefix, list(args.zenoh_connect), list(args.zenoh_listen))
