"""MAVLink 2 signing on the ground-station links: the key, the check, the policy.

The frame format and the key derivation are vocab/signing.py's. pymavlink
signs what the FCC sends and checks what it receives; this module holds
the vehicle's side of it, as PX4's mavlink_sign_control and ArduPilot's
GCS_Signing do:

- **The key** lives in the state folder beside the parameters
  (``signing.key``: 32 bytes of key, then the last timestamp as 8 bytes,
  PX4's layout), written to a temporary file and renamed (mode 0600), so a
  kill never leaves half a key. It is never sent back and never logged: it
  is not a parameter, and the tlog skips SETUP_SIGNING frames.
- **One signing state** (pymavlink's MAVLinkSigning) is shared by every
  endpoint's parser and by the sender: a frame captured on one link and
  replayed on another is refused too (streams are keyed by link ID,
  system and component, as the devguide says).
- **The check, in the devguide's order**: signature first, then the
  stream's timestamp (later than the stream's last, or for a new stream no
  more than one minute behind the local timestamp). pymavlink's
  ``MAVLink.check_signature`` records the stream's timestamp before it
  compares the signature, so one forged frame with a far-future timestamp
  would make every genuine frame of that stream 'old': SignedParser checks
  in the right order.
- **Timestamps**: the local timestamp is at least the wall clock (the
  devguide: the larger of the system clock and the stored timestamp) and
  follows the newest accepted frame; it is stored at least once a minute.
- **Policy**, once a key is set (signing is on exactly when a key is set,
  as on PX4 and ArduPilot): every unsigned or badly signed frame is
  refused, except RADIO_STATUS -- a telemetry radio's own frame, which it
  cannot sign (accepted unsigned by ArduPilot, PX4 and MAVProxy's signing
  module; ArduPilot's RADIO, id 166, is not in the common dialect we parse:
  it arrives as an unknown message no service reads) -- and HEARTBEAT when
  MAV_SIGN_HB is 1. PX4 accepts
  unsigned HEARTBEATs for link discovery; by default we do not, because a
  HEARTBEAT on a link is the ground station's presence (the link-loss
  failsafe) and moves where the link replies. With MAV_SIGN_HB 1 an
  unsigned HEARTBEAT is delivered (a client is discovered) but does
  neither. A refusal is counted on its link (SYS_STATUS.errors_comm) and
  the first on each link is announced by STATUSTEXT.
- **Provisioning**: SETUP_SIGNING is accepted only on a link marked trusted
  (MAV_SIGN_TRUST, or the launcher's ``--trusted-link``), and once a key is
  set only signed with it (the parser refuses it otherwise). An all-zero
  key with timestamp 0 turns signing off (fcc/services/signing.py).
"""
from __future__ import annotations

import hashlib
import os
import tempfile
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from vocab.params import Param  # noqa: E402
from vocab.signing import KEY_BYTES, TRUST_BITS, WINDOW, timestamp_now  # noqa: E402

PARAMS = (
    Param("MAV_SIGN_TRUST", 0, 0, 3, "Links on which SETUP_SIGNING may set the signing key: bitmask, "
          "1 the ground-station link, 2 the API link", integer=True),
    Param("MAV_SIGN_HB", 0, 0, 1, "With signing on, deliver unsigned HEARTBEATs (link discovery, as PX4); "
          "they never count as the ground station's presence", integer=True),
)
UNSIGNED_OK = frozenset((mavlink.MAVLINK_MSG_ID_RADIO_STATUS,))
SAVE_EVERY_S = 60.0
REFUSED = "Invalid signature"        # pymavlink's reason of a refused frame (a BAD_DATA message)


class Signing:
    """The vehicle's key and signing state (module docstring)."""

    def __init__(self, path: str, clock=time.time):
        self.path = path
        self.clock = clock
        self.state = mavlink.MAVLinkSigning()
        self.state.allow_unsigned_callback = self._allow_unsigned
        self.unsigned_heartbeat = False
        self.trusted = 0
        self.emit = lambda severity, text: None        # the bus's event queue (STATUSTEXT)
        self._announced = set()
        self._saved_at = 0.0
        self._load()

    @property
    def enabled(self) -> bool:
        return self.state.secret_key is not None

    def configure(self, params) -> None:
        self.trusted = int(params["MAV_SIGN_TRUST"])
        self.unsigned_heartbeat = bool(params["MAV_SIGN_HB"])

    def is_trusted(self, link: str) -> bool:
        return bool(self.trusted & TRUST_BITS.get(link, 0))

    def set_key(self, key: bytes, initial_timestamp: int = 0) -> None:
        """Sign with ``key`` from now on (stored at once); an all-zero key turns signing off."""
        if len(key) != KEY_BYTES:
            raise ValueError(f"a signing key has {KEY_BYTES} bytes, not {len(key)}")
        if not any(key):
            self.state.secret_key, self.state.sign_outgoing = None, False
            self._remove()
            return
        self.state.secret_key, self.state.sign_outgoing = bytes(key), True
        self.state.timestamp = max(self.state.timestamp, int(initial_timestamp), timestamp_now(self.clock))
        self.state.stream_timestamps.clear()
        self._announced.clear()
        self.save()

    def refresh(self) -> None:
        """Keep the local timestamp at least the wall clock's; store it once a minute."""
        state = self.state
        state.timestamp = max(state.timestamp, timestamp_now(self.clock))
        if self.clock() - self._saved_at >= SAVE_EVERY_S:
            self.save(durable=False)      # in the loop: no fsync (the rename is atomic against a kill)

    def refused(self, link: str) -> None:
        """A frame was refused on ``link``: the first there is announced."""
        if link not in self._announced:
            self._announced.add(link)
            self.emit(mavlink.MAV_SEVERITY_WARNING,
                      f"Signing: unsigned/bad-sig msg refused, {link} link")   # STATUSTEXT: 50 chars

    def _allow_unsigned(self, mav, msg_id: int) -> bool:
        return msg_id in UNSIGNED_OK or (self.unsigned_heartbeat and msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT)

    # -- storage --

    def save(self, durable: bool = True) -> None:
        if not self.enabled:
            return
        self._saved_at = self.clock()
        folder = os.path.dirname(self.path) or "."
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".signing-")
        try:
            os.fchmod(fd, 0o600)
            with os.fdopen(fd, "wb") as f:
                f.write(self.state.secret_key + self.state.timestamp.to_bytes(8, "little"))
                if durable:
                    f.flush()
                    os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    def _load(self) -> None:
        try:
            with open(self.path, "rb") as f:
                data = f.read()
        except FileNotFoundError:
            return
        if len(data) != KEY_BYTES + 8 or not any(data[:KEY_BYTES]):
            print(f"fcc: {self.path} is not a signing key (40 bytes); signing stays off", flush=True)
            return
        self.state.secret_key, self.state.sign_outgoing = data[:KEY_BYTES], True
        self.state.timestamp = max(int.from_bytes(data[KEY_BYTES:], "little"), timestamp_now(self.clock))

    def _remove(self) -> None:
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass


class SignedParser(mavlink.MAVLink):
    """pymavlink's parser with the signature checked before the stream's timestamp (module docstring)."""

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        state = self.signing
        h = hashlib.sha256(state.secret_key)
        h.update(msgbuf[:-6])
        if h.digest()[:6] != msgbuf[-6:]:
            return False
        timestamp = int.from_bytes(msgbuf[-12:-6], "little")
        stream = (msgbuf[-13], srcSystem, srcComponent)
        last = state.stream_timestamps.get(stream)
        if (timestamp <= last) if last is not None else (timestamp + WINDOW < state.timestamp):
            return False
        state.stream_timestamps[stream] = timestamp
        state.timestamp = max(state.timestamp, timestamp)
        return True
