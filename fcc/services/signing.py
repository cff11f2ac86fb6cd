"""SETUP_SIGNING: a ground station provisions the signing key (fcc/links/signing.py).

MAVLink has no acknowledgement for SETUP_SIGNING; the outcome is a
STATUSTEXT, as PX4 logs it. Accepted only on a trusted link (MAV_SIGN_TRUST)
and, once a key is set, only signed with that key -- the parser refuses an
unsigned one before it gets here; the check below keeps that true for any
future allow-list. An all-zero key with initial timestamp 0 turns signing
off (the message's own definition; MAVProxy's ``signing remove``). The key
is never echoed: the text names the link, not the key.
"""
from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402


class SigningService:
    def __init__(self, signing, bus):
        self.signing = signing
        self.bus = bus

    def register(self, router) -> None:
        router.register("SETUP_SIGNING", self._setup)

    def _setup(self, msg, ep) -> None:
        signing = self.signing
        if not signing.is_trusted(ep.name):
            self._say(mavlink.MAV_SEVERITY_WARNING, f"SETUP_SIGNING refused: {ep.name} link not trusted")
            return
        if signing.enabled and not msg.get_signed():
            self._say(mavlink.MAV_SEVERITY_WARNING, "SETUP_SIGNING refused: unsigned, and a key is set")
            return
        key = bytes(msg.secret_key)
        if not any(key) and msg.initial_timestamp == 0:
            signing.set_key(key)
            self._say(mavlink.MAV_SEVERITY_NOTICE, f"Signing off (key removed on the {ep.name} link)")
            return
        signing.set_key(key, msg.initial_timestamp)
        self._say(mavlink.MAV_SEVERITY_NOTICE, f"Signing on: key set on the {ep.name} link")

    def _say(self, severity: int, text: str) -> None:
        self.bus.emit(severity, text)
