"""A PX4 SITL peer for the benchmarks and the interop test (not part of the product).

PX4 is built with ``../shared/tools/px4-peer/`` (its README); ``PX4_BUILD``
names the build folder. ``start`` runs one headless instance with the
peer's ``start_px4.sh``; ``stop`` ends it the way its README says: SIGINT,
then SIGKILL after 5 s (an instance still waiting for its simulator ignores
SIGINT); ``px4_peer`` is both around a ``with`` block.

PX4's GCS link sends to UDP 14550 whatever the instance (its
px4-rc.mavlink gives that ``mavlink start`` no ``-o``): 50 Hz ATTITUDE and
positions from system 10 land on the port of our instance 0, where a test
of ours listens for its own vehicle. So the peer runs from an overlay of
the build (``_overlay``): its ``bin`` and a copy of its ``etc`` whose GCS
link sends to ``gcs_port(instance)`` instead: that instance's own
ground-station port (vocab/ports.py's ``gcs``), as one of ours would.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from contextlib import contextmanager

from vocab import ports

# PX4's rcS sends offboard traffic to 14540 + instance only for instances 0-9;
# the benchmarks use 8, the interop test 9 (no test of ours uses either)
BENCH_INSTANCE, TEST_INSTANCE = 8, 9
START = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "tools", "px4-peer", "start_px4.sh")


_overlays: dict[int, str] = {}     # PID -> its overlay build folder, removed by stop
GCS_LINK = "mavlink start -x -u $udp_gcs_port_local -r 4000000 -f"


def gcs_port(instance: int) -> int:
    """Where the peer's GCS link sends (PX4 itself: 14550 for every instance)."""
    return ports.gcs(instance)


def _overlay(build: str, instance: int) -> str:
    """A build folder for the peer: ``bin`` linked, ``etc`` copied with the GCS link moved."""
    root = tempfile.mkdtemp(prefix=f"px4-build-{instance}-")
    os.symlink(os.path.join(os.path.abspath(build), "bin"), os.path.join(root, "bin"))
    shutil.copytree(os.path.join(build, "etc"), os.path.join(root, "etc"), symlinks=True)
    rc = os.path.join(root, "etc", "init.d-posix", "px4-rc.mavlink")
    with open(rc) as f:
        text = f.read()
    if GCS_LINK not in text:
        raise RuntimeError(f"{rc}: no '{GCS_LINK}' line to move off port 14550")
    with open(rc, "w") as f:
        f.write(text.replace(GCS_LINK, f"{GCS_LINK} -o {gcs_port(instance)}", 1))
    return root


def start(build: str, mode: str, instance: int, speed: float = 1.0, workdir: str | None = None) -> int:
    """Start PX4 (``mode`` 'sih' or 'none') on ``instance``; returns its PID."""
    overlay = _overlay(build, instance)
    env = dict(os.environ, PX4_BUILD=overlay, MODE=mode, SPEED=f"{speed:g}", INSTANCE=str(instance))
    if workdir is not None:
        env["WORKDIR"] = workdir
    out = subprocess.run(["bash", START], env=env, capture_output=True, text=True, check=True).stdout
    pid = int(out.split()[-1])
    _overlays[pid] = overlay
    return pid


@contextmanager
def px4_peer(build: str, mode: str, instance: int, speed: float = 1.0, workdir: str | None = None):
    """PX4 running for the ``with`` block (see ``start``); yields its PID."""
    pid = start(build, mode, instance, speed, workdir)
    try:
        yield pid
    finally:
        stop(pid)


def stop(pid: int, grace_s: float = 5.0) -> None:
    subprocess.run(["kill", "-INT", str(pid)], check=False, capture_output=True)
    time.sleep(grace_s)
    subprocess.run(["kill", "-KILL", str(pid)], check=False, capture_output=True)
    overlay = _overlays.pop(pid, None)
    if overlay is not None:
        shutil.rmtree(overlay, ignore_errors=True)
