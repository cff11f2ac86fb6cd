"""Fuzzing (fuzz/): CI's short fixed-seed pass of every target, and the crashes it found, replayed.

Each target runs 300 inputs from seed 1 under atheris (coverage-guided,
with the oracle of fuzz/vehicle.py), from its seed corpus; a crash or a
broken invariant fails the pass. Long runs are by hand: ``make fuzz
SECONDS=600``. Every input kept in tests/fuzz_regressions (named
``<target>-<what>.bin``) is replayed through its target; the crash it
found is also pinned down below as a deterministic test, since a fuzzer's
crash may need the state earlier inputs left.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import inst

ROOT = Path(__file__).resolve().parent.parent
REGRESSIONS = sorted((ROOT / "tests" / "fuzz_regressions").glob("*.bin"))
TARGETS = ("mavlink", "messages", "signing", "hil")


@pytest.mark.parametrize("target", TARGETS)
def test_fixed_seed_pass(target, tmp_path):
    env = dict(os.environ, FUZZ_INSTANCE=str(inst(64)))
    proc = subprocess.run([sys.executable, "-m", "fuzz.run", target, "--runs", "300", "--seed", "1",
                           "--work", str(tmp_path)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    assert "Done 300 runs" in out and not list(tmp_path.glob("crash-*")), out[-2000:]


@pytest.mark.parametrize("path", REGRESSIONS, ids=[p.name for p in REGRESSIONS])
def test_regression_inputs_replay_clean(path, monkeypatch):
    monkeypatch.setenv("FUZZ_INSTANCE", str(inst(65)))
    import fuzz.targets as targets
    monkeypatch.setattr(targets, "INSTANCE", inst(65))
    targets.TARGETS[path.name.split("-")[0]](path.read_bytes())
    for v in targets._vehicles.values():
        v.close()
    targets._vehicles.clear()


def test_a_gps_fix_off_the_earth_is_dropped_and_telemetry_never_fails_to_pack():
    """hil-global-position-range.bin: a HIL_GPS at lat 214.7 deg drove the estimate there, and the
    streams task raised packing GLOBAL_POSITION_INT (struct.error) -- a task fault, so the vehicle
    landed. Now such a fix is dropped and counted, and every integer field is held in its range."""
    from fcc.services import telemetry
    from fuzz.vehicle import FlyingVehicle
    from vocab import hil_codec
    v = FlyingVehicle(instance=inst(65))
    try:
        link = v.fcc.link
        bad = hil_codec.HIL_GPS.encode(1, 1, 51, link.now_us, 3, 2**31 - 1, 2**31 - 1, 1000, 100, 100, 0, 0, 0, 0,
                                       0, 10, 0, 0)
        before = link.bad_samples
        for msg in link.parser.parse(bad):
            link._handle(msg)
        v.run(50)
        assert link.bad_samples == before + 1
        assert sum(t.errors for t in v.fcc.scheduler.tasks) == 0 and v.fcc.commander.armed
    finally:
        v.close()
    assert telemetry._i32(300e7) == 2**31 - 1 and telemetry._i16(-1e9) == -2**15
    assert telemetry._u16(math.nan) == 65535 and telemetry._cdeg(math.nan) == 65535


def test_an_absurd_imu_sample_is_dropped_and_an_unpackable_message_never_faults_a_task():
    """hil-float32-overflow.bin: HIL_SENSOR accelerations of ~3e38 m/s^2 (finite) drove the position
    estimate past float32's range, and packing LOCAL_POSITION_NED raised OverflowError in the streams
    task. Now a sensor group with a magnitude of 1e6 or more is dropped and counted like a NaN, and a
    message whose value its field cannot hold is dropped and counted, not raised."""
    from fcc.links.gcs import GcsEndpoint
    from fuzz.vehicle import Capture, FlyingVehicle
    from pymavlink.dialects.v20 import common as M
    from vocab import hil_codec
    v = FlyingVehicle(instance=inst(65))
    try:
        link = v.fcc.link
        values = [3e38, 0.0, -9.8, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4, 1013.0, 0.0, 0.0, 20.0]
        frame = hil_codec.HIL_SENSOR.encode(1, 1, 51, link.now_us + 4000, *values, 0x1FFF, 0)
        before = link.bad_samples
        for msg in link.parser.parse(frame):
            link._handle(msg)
        v.run(50)
        assert link.bad_samples == before + 1 and v.fcc.commander.armed
        assert sum(t.errors for t in v.fcc.scheduler.tasks) == 0
    finally:
        v.close()
    ep = GcsEndpoint("gcs", 0, 9, M.MAVLink(None, srcSystem=1, srcComponent=1), lambda: 0)
    ep.sock.close()
    ep.sock = Capture()
    ep.send(M.MAVLink_local_position_ned_message(0, 1e39, 0.0, 0.0, 0.0, 0.0, 0.0))
    ep.send(M.MAVLink_local_position_ned_message(0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert ep.stats.unpackable == 1 and len(ep.sock.sent) == 1
