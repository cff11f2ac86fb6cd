"""MAVLink 2 signing: what the vehicle and its ground stations agree on.

The devguide's "Message Signing" (https://mavlink.io/en/guide/message_signing.html):
a signed frame carries a link ID, a 48-bit timestamp in 10 us units since
1 January 2015 GMT, and the first 48 bits of SHA-256(secret key + header +
payload + CRC + link ID + timestamp). The 32-byte key is shared out of band
or by SETUP_SIGNING.

A key file holds a passphrase, and the key is its SHA-256, as MAVProxy's
``signing setup PASSPHRASE`` derives it (modules/mavproxy_signing.py,
passphrase_to_key): one file serves ``sitl run --signing``, ``gcs --signing``
and a MAVProxy user typing the same passphrase.
"""
from __future__ import annotations

import hashlib
import time

EPOCH_2015 = 1420070400          # 1 January 2015 GMT in Unix seconds: the signing epoch
KEY_BYTES = 32
WINDOW = 6000 * 1000             # one minute in timestamp units: how far behind a new stream may start
TRUST_BITS = {"gcs": 1, "api": 2}  # MAV_SIGN_TRUST: the links SETUP_SIGNING is accepted on


def key_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte key of a passphrase (ASCII, as MAVProxy encodes it)."""
    try:
        data = passphrase.encode("ascii")
    except UnicodeEncodeError:
        raise ValueError("a signing passphrase must be ASCII (MAVProxy hashes its ASCII bytes)") from None
    return hashlib.sha256(data).digest()


def read_keyfile(path: str) -> bytes:
    """The key of the passphrase in ``path`` (its first line, surrounding white space removed)."""
    try:
        with open(path, encoding="utf-8") as f:
            passphrase = f.readline().strip()
    except OSError as exc:
        raise ValueError(f"signing key file {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ValueError(f"signing key file {path}: not text") from None
    if not passphrase or " " in passphrase:
        raise ValueError(f"signing key file {path}: its first line must be a passphrase without spaces "
                         "(MAVProxy's 'signing setup PASSPHRASE' takes one word)")
    return key_from_passphrase(passphrase)


def timestamp_now(clock=time.time) -> int:
    """The signing timestamp of this instant (10 us units since 2015)."""
    return int((max(clock(), EPOCH_2015) - EPOCH_2015) * 1e5)
