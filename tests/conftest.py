"""Shared fixtures: a running SITL (both processes) for protocol tests.

``sitl_factory(instance, **cfg)`` starts sim_bridge + fcc free-running
(``--speed max``) with the ground-station links on the wall clock, as a real
client sees them, and stops them at the end of the test. Each test uses its
own instance number so ports never collide.
"""
from __future__ import annotations

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))
os.environ.setdefault("MAVLINK20", "1")

from sitl.processes import SitlConfig, SitlProcesses  # noqa: E402


# --- hypothesis (tests/test_properties_*.py) ---------------------------------------------
# Reproducible in CI: the same examples on every run and machine (derandomized,
# no example database carried between runs), and no per-example deadline (a
# loaded machine is slow, not wrong). HYPOTHESIS_PROFILE=default explores at random.
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", derandomize=True, deadline=None, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture
def sitl_factory(tmp_path):
    started = []

    def start(instance: int, run_dir=None, **cfg_kw) -> SitlProcesses:
        cfg_kw.setdefault("speed", 0.0)
        cfg = SitlConfig(instance=instance, run_dir=str(run_dir or tmp_path / f"sitl{instance}"), **cfg_kw)
        procs = SitlProcesses(cfg)
        procs.start()
        started.append(procs)
        return procs

    yield start
    for procs in started:
        procs.stop()


def mavlink_client(instance: int, port_base: int = 14540, sysid: int = 245):
    """A pymavlink connection listening where the FCC sends (udpin)."""
    from pymavlink import mavutil
    return mavutil.mavlink_connection(f"udpin:127.0.0.1:{port_base + instance}", source_system=sysid,
                                      source_component=190)
