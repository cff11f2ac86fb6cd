"""A PX4 SITL peer for the benchmarks and the interop test (not part of the product).

PX4 is built with ``../shared/tools/px4-peer/`` (its README); ``PX4_BUILD``
names the build folder. ``start`` runs one headless instance with the
peer's ``start_px4.sh``; ``stop`` ends it the way its README says: SIGINT,
then SIGKILL after 5 s (an instance still waiting for its simulator ignores
SIGINT); ``px4_peer`` is both around a ``with`` block.
"""
from __future__ import annotations

import os
import subprocess
import time
from contextlib import contextmanager

# PX4's rcS sends offboard traffic to 14540 + instance only for instances 0-9;
# the benchmarks use 8, the interop test 9 (no test of ours uses either)
BENCH_INSTANCE, TEST_INSTANCE = 8, 9
START = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "tools", "px4-peer", "start_px4.sh")


def start(build: str, mode: str, instance: int, speed: float = 1.0, workdir: str | None = None) -> int:
    """Start PX4 (``mode`` 'sih' or 'none') on ``instance``; returns its PID."""
    env = dict(os.environ, PX4_BUILD=build, MODE=mode, SPEED=f"{speed:g}", INSTANCE=str(instance))
    if workdir is not None:
        env["WORKDIR"] = workdir
    out = subprocess.run(["bash", START], env=env, capture_output=True, text=True, check=True).stdout
    return int(out.split()[-1])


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
