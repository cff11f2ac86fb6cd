"""Shared fixtures: a running SITL (both processes) for protocol tests.

``sitl_factory(instance, **cfg)`` starts sim_bridge + fcc free-running
(``--speed max``) with the ground-station links on the wall clock, as a real
client sees them, and stops them at the end of the test. Each test uses its
own instance number so ports never collide, and passes it through ``inst``
so that tests running at once in pytest-xdist workers do not collide either.
"""
from __future__ import annotations

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))
os.environ.setdefault("MAVLINK20", "1")

from sitl.processes import SitlConfig, SitlProcesses  # noqa: E402
from vocab import ports  # noqa: E402


# --- hypothesis (tests/test_properties_*.py) ---------------------------------------------
# Reproducible in CI: derandomized, no example database carried between runs, no
# per-example deadline (a loaded machine is slow, not wrong). Hypothesis also draws
# constants from the project modules already imported, so a one-file run may try
# other examples than the full suite. HYPOTHESIS_PROFILE=default explores at random.
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", derandomize=True, deadline=None, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


# --- parallel workers (pytest-xdist) --------------------------------------------------
# Every port of every instance 0..999 is distinct (vocab/ports.py). Tests pick distinct
# N below 100; worker k adds INSTANCE_STRIDE * k, so 8 workers stay below 800 and
# never share a port (tests/test_instances.py checks it). The launcher's ad-hoc runs
# (500-599) and the campaigns' slots (900+) share numbers with workers 5-7 and 9: run
# those beside at most 5 workers.
INSTANCE_STRIDE = 100
MAX_WORKERS = 8


def worker_index() -> int:
    """0, 1, ... for xdist workers gw0, gw1, ...; 0 when not under xdist."""
    return int(os.environ.get("PYTEST_XDIST_WORKER", "gw0")[2:])


def inst(n: int) -> int:
    """The SITL instance number a test's own number ``n`` (0-99) is on this worker."""
    k = worker_index()
    if not (0 <= n < 100 and k < MAX_WORKERS):
        raise ValueError(f"instance {n} on worker {k}: tests use 0-99 on at most {MAX_WORKERS} workers")
    return n + INSTANCE_STRIDE * k


def pytest_configure(config):
    config.addinivalue_line("markers", "long: takes a minute or more; parallel workers start it first")
    # Each worker's SITL pair on its own core (sitl.processes._pin_cpu reads SITL_CPU),
    # counting from the last as the launcher does alone: pinned to one shared core,
    # the workers' lockstep pairs would queue behind each other.
    cpus = sorted(os.sched_getaffinity(0))
    if "PYTEST_XDIST_WORKER" in os.environ and len(cpus) >= 2 and "SITL_CPU" not in os.environ:
        os.environ["SITL_CPU"] = str(cpus[-1 - worker_index() % len(cpus)])


def pytest_collection_modifyitems(config, items):
    # Under xdist the 'long' tests go first (the rest keep their order): started last,
    # a two-minute test would end the run alone while the other workers wait.
    if "PYTEST_XDIST_WORKER" in os.environ:
        items.sort(key=lambda item: item.get_closest_marker("long") is None)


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


def mavlink_client(instance: int, port=ports.api, sysid: int = 245):
    """A pymavlink connection listening where the FCC sends (udpin): ``port(instance)``, the API link's by default."""
    from pymavlink import mavutil
    return mavutil.mavlink_connection(f"udpin:127.0.0.1:{port(instance)}", source_system=sysid,
                                      source_component=190)
