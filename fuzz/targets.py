"""The fuzz targets: each one input path of the FCC, with its oracle (fuzz/vehicle.py).

- ``mavlink``: raw bytes as one datagram on the ground-station link: the
  MAVLink parser, then the router and whatever service a frame that
  survives reaches.
- ``messages``: structured -- the input picks up to six messages from the
  ones the FCC's services handle (commands, mission protocol, parameters,
  offboard setpoints, FTP, log transfer, signing setup, timesync ...) and
  fills their fields (NaN, inf and out-of-range values included); each is
  framed validly, so it gets past the CRC a random byte string almost
  never passes, and reaches the handlers' own checks.
- ``signing``: the same structured messages on a vehicle with a signing
  key, each frame signed with the key, with another key, with a damaged
  signature or timestamp, or not at all. Beyond the vehicle's invariants:
  every message delivered was signed with the key (or is a RADIO_STATUS),
  and the key never changes (no link is trusted here).
- ``hil``: the simulator's side: raw bytes, or a HIL_SENSOR / HIL_GPS with
  fuzzed values, on the simulator link of a flying FCC. Oracle: no task
  raises, the loop ticks, the estimate stays finite.

``one_input(name)`` gives the function atheris calls (and the regression
tests replay), building the vehicle on first use.
"""
from __future__ import annotations

import math
import os
import struct

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as M  # noqa: E402

from fcc.topics import VehicleLocalPosition  # noqa: E402
from fuzz.vehicle import FlyingVehicle, InvariantError  # noqa: E402

MESSAGES = [getattr(M, f"MAVLink_{n}_message") for n in (
    "command_long", "command_int", "mission_count", "mission_item_int", "mission_item", "mission_request_list",
    "mission_request_int", "mission_request", "mission_ack", "mission_clear_all", "mission_set_current",
    "mission_write_partial_list", "mission_request_partial_list", "param_request_list", "param_request_read",
    "param_set", "set_mode", "set_position_target_local_ned", "set_position_target_global_int",
    "timesync", "ping", "file_transfer_protocol", "log_request_list", "log_request_data", "log_erase",
    "log_request_end", "heartbeat", "setup_signing", "request_data_stream", "radio_status")]
COMMANDS = [16, 17, 20, 21, 22, 176, 178, 179, 183, 192, 193, 300, 400, 410, 511, 512, 520, 246, 241, 189, 201,
            211, 252]
PARAM_NAMES = ["NAV_ACC_RAD", "MIS_MAX_ITEMS", "GF_ENABLE", "MAV_SYS_ID", "SCHED_JITTER_US", "LOG_RATE_HZ",
               "MAV_SIGN_TRUST", "BAT_LOW_CELL", "FL_H_KP", "SDLOG_MODE", "NAV_RTL_ALT"]
INT_RANGES = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-2**15, 2**15 - 1), "uint16_t": (0, 2**16 - 1),
              "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1), "int64_t": (-2**63, 2**63 - 1),
              "uint64_t": (0, 2**64 - 1)}

_vehicles: dict = {}
INSTANCE = int(os.environ.get("FUZZ_INSTANCE", "590"))    # the vehicles' ports: this instance and the next two


def _vehicle(name: str, **kw) -> FlyingVehicle:
    if name not in _vehicles:
        _vehicles[name] = FlyingVehicle(**kw)
    v = _vehicles[name]
    v.reset_if_needed()
    return v


def _message(fdp, sender: M.MAVLink):
    """One message the FCC handles, fields drawn from the input."""
    cls = MESSAGES[fdp.ConsumeIntInRange(0, len(MESSAGES) - 1)]
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    values = [_field(fdp, name, kind, lengths[name]) for name, kind in zip(cls.fieldnames, cls.fieldtypes)]
    msg = cls(*values)
    return msg.pack(sender)


def _field(fdp, name: str, kind: str, length: int):
    if name == "target_system":
        return fdp.PickValueInList([1, 1, 1, 0, 7])
    if name == "target_component":
        return fdp.PickValueInList([1, 1, 0, 190])
    if name == "command":
        return fdp.PickValueInList(COMMANDS) if fdp.ConsumeBool() else fdp.ConsumeIntInRange(0, 65535)
    if kind == "char":
        if name == "param_id" and fdp.ConsumeBool():
            return fdp.PickValueInList(PARAM_NAMES).encode()
        return fdp.ConsumeBytes(fdp.ConsumeIntInRange(0, length or 1))
    if length:
        return [_scalar(fdp, kind) for _ in range(length)]
    return _scalar(fdp, kind)


def _scalar(fdp, kind: str):
    if kind in ("float", "double"):
        if fdp.ConsumeBool():
            return fdp.PickValueInList([0.0, 1.0, -1.0, 10.0, math.nan, math.inf, -math.inf, 1e9])
        value = fdp.ConsumeRegularFloat()
        return value if kind == "double" or abs(value) < 3e38 else math.copysign(3e38, value)
    lo, hi = INT_RANGES[kind]
    return fdp.ConsumeIntInRange(max(lo, -1000), min(hi, 70000)) if fdp.ConsumeBool() else fdp.ConsumeIntInRange(lo, hi)


def _sender(key: bytes | None = None) -> M.MAVLink:
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
    return mav


# -- targets --------------------------------------------------------------------------------------

def mavlink_input(data: bytes) -> None:
    v = _vehicle("mavlink", instance=INSTANCE)
    before = v.snapshot()
    v.check(before, *v.feed(data))


_gcs_sender = _sender()


def messages_input(data: bytes) -> None:
    import atheris
    fdp = atheris.FuzzedDataProvider(data)
    v = _vehicle("messages", instance=INSTANCE)
    for _ in range(fdp.ConsumeIntInRange(1, 6)):
        frame = _message(fdp, _gcs_sender)
        before = v.snapshot()
        v.check(before, *v.feed(frame))


SIGNING_KEY = bytes(range(32))
_signed_sender = _sender(SIGNING_KEY)
_wrong_sender = _sender(bytes(32 - i for i in range(32)))


def signing_input(data: bytes) -> None:
    import atheris
    from vocab.signing import timestamp_now
    fdp = atheris.FuzzedDataProvider(data)
    v = _vehicle("signing", instance=INSTANCE + 1, signing_key=SIGNING_KEY)
    for _ in range(fdp.ConsumeIntInRange(1, 6)):
        how = fdp.ConsumeIntInRange(0, 4)
        sender = (_signed_sender, _wrong_sender, _signed_sender, _signed_sender, _gcs_sender)[how]
        sender.signing.timestamp = max(sender.signing.timestamp, timestamp_now())
        frame = bytearray(_message(fdp, sender))
        if how == 2 and len(frame) > 13:          # a damaged signature or timestamp
            frame[-fdp.ConsumeIntInRange(1, 12)] ^= fdp.ConsumeIntInRange(1, 255)
        elif how == 3 and len(frame) > 13:        # a timestamp from the past (a replay, or a stale stream)
            frame[-12:-6] = struct.pack("<Q", max(0, timestamp_now() - fdp.ConsumeIntInRange(0, 10**9)))[:6]
        before = v.snapshot()
        delivered, sent = v.feed(bytes(frame))
        v.check(before, delivered, sent)
        for msg in delivered:
            if not msg.get_signed() and msg.get_type() != "RADIO_STATUS":
                raise InvariantError(f"an unsigned {msg.get_type()} was delivered")
        if v.fcc.signing.state.secret_key != SIGNING_KEY:
            raise InvariantError("the signing key changed")


def hil_input(data: bytes) -> None:
    import atheris
    fdp = atheris.FuzzedDataProvider(data)
    v = _vehicle("hil", instance=INSTANCE + 2)
    link = v.fcc.link
    before = v.snapshot()
    if fdp.ConsumeBool():
        frames = fdp.ConsumeBytes(fdp.ConsumeIntInRange(0, 600))
    else:
        frames = _hil_message(fdp, link.now_us)
    for msg in link.parser.parse(frames):
        if link._handle(msg):
            v.fcc._tick(link.now_us)
    v.run(5)
    after = v.snapshot()
    if after["task_errors"] != before["task_errors"] or after["ticks"] <= before["ticks"]:
        raise InvariantError("the loop faulted or stopped on simulator input")
    pos = v.fcc.bus.get(VehicleLocalPosition)
    if pos is not None and not all(math.isfinite(x) for x in (pos.x, pos.y, pos.z)):
        raise InvariantError("the position estimate is not finite")


def _hil_message(fdp, now_us: int) -> bytes:
    from vocab import hil_codec
    values = [fdp.PickValueInList([0.0, 9.81, -9.81, math.nan, math.inf, 1e30, -1e30, 1e-30])
              if fdp.ConsumeBool() else fdp.ConsumeRegularFloat() for _ in range(13)]
    values = [v if not math.isfinite(v) or abs(v) < 3e38 else 3e38 for v in values]
    if fdp.ConsumeBool():
        return hil_codec.HIL_SENSOR.encode(1, 1, 51, now_us + 4000, *values, fdp.ConsumeIntInRange(0, 0x1FFF), 0)
    ints = [fdp.ConsumeIntInRange(-2**31, 2**31 - 1) for _ in range(3)]
    return hil_codec.HIL_GPS.encode(1, 1, 51, now_us, fdp.ConsumeIntInRange(0, 6), *ints,
                                    *(fdp.ConsumeIntInRange(0, 65535) for _ in range(3)),
                                    *(fdp.ConsumeIntInRange(-32768, 32767) for _ in range(3)),
                                    fdp.ConsumeIntInRange(0, 65535), fdp.ConsumeIntInRange(0, 255), 0, 0)


TARGETS = {"mavlink": mavlink_input, "messages": messages_input, "signing": signing_input, "hil": hil_input}
