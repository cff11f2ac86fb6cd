"""``gcs sysid``: fly an identification excitation on a live vehicle (DO_SYSID, fcc/control/sysid.py).

The vehicle must be in the air (a hover in LOITER is what the identification
wants); it answers COMMAND_ACK and announces the start and the end by
STATUSTEXT. The flight log (LOG_RATE_HZ 250 for identification) is what
``gcs tune`` reads afterwards.
"""
from __future__ import annotations

import os
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from gcs_tools.errors import GcsError  # noqa: E402

MAV_CMD_DO_SYSID = mavlink.MAV_CMD_USER_1
AXES = {"roll": 1, "pitch": 2, "yaw": 3, "thrust": 4, "stop": 0}
SIGNALS = {"chirp": 0, "doublets": 1, "3211": 2}
ACK_TIMEOUT_S = 3.0
END_MARGIN_S = 10.0


def run_sysid(link, axis: str, signal: str = "chirp", amplitude: float = 0.0, duration_s: float = 0.0,
              f0: float = 0.0, f1: float = 0.0, wait: bool = True, say=print) -> None:
    """Start one excitation (0 = the vehicle's SID_* parameter) and, with ``wait``, follow it to its end."""
    if axis not in AXES or signal not in SIGNALS:
        raise GcsError(f"axis must be one of {', '.join(AXES)} and signal one of {', '.join(SIGNALS)}")
    link.flush(["COMMAND_ACK", "STATUSTEXT"])
    link.send(link.command_msg(MAV_CMD_DO_SYSID, AXES[axis], SIGNALS[signal], amplitude, duration_s, f0, f1))
    ack = link.recv("COMMAND_ACK", ACK_TIMEOUT_S, lambda m: m.command == MAV_CMD_DO_SYSID)
    if ack is None:
        raise GcsError(f"no COMMAND_ACK for DO_SYSID within {ACK_TIMEOUT_S:g} s")
    if ack.result != mavlink.MAV_RESULT_ACCEPTED:
        why = link.recv("STATUSTEXT", 1.0)
        raise GcsError(f"DO_SYSID refused ({mavlink.enums['MAV_RESULT'][ack.result].name})"
                       + (f": {why.text}" if why is not None else ""))
    if not wait or axis == "stop":
        return
    deadline = time.monotonic() + (duration_s or 300.0) + END_MARGIN_S
    while (left := deadline - time.monotonic()) > 0:
        text = link.recv("STATUSTEXT", left, lambda m: m.text.startswith("SysId"))
        if text is None:
            break
        say(text.text)
        if "done" in text.text or "stopped" in text.text:
            return
    raise GcsError("the excitation did not report its end")
