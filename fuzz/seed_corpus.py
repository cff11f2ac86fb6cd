"""``python -m fuzz.seed_corpus TLOG [--per-type 3]``: the seed corpus from a recorded session.

A ground-station link recorded as a .tlog (``sitl run``/``sitl fly`` write
gcs.tlog; vocab/tlog.py marks each frame's direction in its time stamp)
gives the frames a ground station really sent: the first few of each
message type go to fuzz/corpus/mavlink, one file per frame, and a mission
upload's frames in one datagram. The simulator's side (fuzz/corpus/hil)
comes from a few steps of the simulator itself: its HIL_SENSOR, HIL_GPS
and BATTERY_STATUS frames as a session carries them.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import struct

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as M  # noqa: E402

from vocab.tlog import TO_VEHICLE  # noqa: E402

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus")


def frames_to_vehicle(path: str, limit_bytes: int = 50 << 20):
    """(message type, frame bytes) of every frame a ground station sent, in order."""
    with open(path, "rb") as f:
        data = f.read(limit_bytes)
    parser = M.MAVLink(None)
    parser.robust_parsing = True
    i = 0
    while i + 8 < len(data):
        stamp = struct.unpack(">Q", data[i:i + 8])[0]
        i += 8
        start = i
        msg = None
        while msg is None and i < len(data):
            msg = parser.parse_char(data[i:i + 1])
            i += 1
        if msg is not None and stamp & 3 == TO_VEHICLE and msg.get_type() != "BAD_DATA":
            yield msg.get_type(), data[start:i]


def _write(folder: str, blob: bytes) -> None:
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, hashlib.sha1(blob).hexdigest()[:16]), "wb") as f:
        f.write(blob)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tlog")
    ap.add_argument("--per-type", type=int, default=3)
    args = ap.parse_args(argv)
    seen: dict[str, int] = {}
    upload = b""
    for kind, frame in frames_to_vehicle(args.tlog):
        if kind in ("MISSION_COUNT", "MISSION_ITEM_INT") and len(upload) < 1500:
            upload += frame
        if seen.get(kind, 0) < args.per_type:
            seen[kind] = seen.get(kind, 0) + 1
            _write(os.path.join(ROOT, "mavlink"), frame)
    if upload:
        _write(os.path.join(ROOT, "mavlink"), upload)
    _hil_seeds()
    print(f"seed corpus: {sum(seen.values())} frames of {len(seen)} types ({', '.join(sorted(seen))})")
    return 0


def _hil_seeds() -> None:
    from sim_bridge.server import SimServer
    from sim_bridge.simulation import Simulation
    server = SimServer(Simulation("quad_x"))
    for step in range(60):
        out = server.advance([0.0] * 16)
        if step in (0, 1, 49, 59):
            _write(os.path.join(ROOT, "hil"), out)


if __name__ == "__main__":
    raise SystemExit(main())
