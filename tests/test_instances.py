"""Parallel test workers share neither a port nor a core: conftest's mapping, checked."""
from __future__ import annotations

import os

import pytest
from conftest import INSTANCE_STRIDE, MAX_WORKERS, inst

from sitl.processes import _pin_cpu
from vocab import ports as link_ports

def test_every_port_of_every_instance_is_distinct_and_below_the_ephemeral_range():
    """The clash of #3 (instance N's API port was instance N+10's GCS port) is gone for 0..999."""
    owner = {}
    for n in range(link_ports.MAX_INSTANCE + 1):
        for port in link_ports.udp_ports(n):
            assert port not in owner, f"UDP {port}: instances {owner[port]} and {n}"
            owner[port] = n
    assert link_ports.GCS_SHARED not in owner
    assert link_ports.api(0) == 14540 and link_ports.api(9) == 14549 and link_ports.local_gcs(0) == 18570
    tcp = {link_ports.sim(n) for n in range(link_ports.MAX_INSTANCE + 1)}
    assert len(tcp) == link_ports.MAX_INSTANCE + 1 and max(max(tcp), max(owner)) < 32768
    with pytest.raises(ValueError):
        link_ports.api(link_ports.MAX_INSTANCE + 1)


def test_workers_instances_are_distinct_and_inside_the_scheme():
    taken = {inst_of(k, n) for k in range(MAX_WORKERS) for n in range(100)}
    assert len(taken) == 100 * MAX_WORKERS and max(taken) <= link_ports.MAX_INSTANCE


def inst_of(worker: int, n: int) -> int:
    return n + INSTANCE_STRIDE * worker


def test_inst_is_the_number_itself_outside_xdist_and_refuses_out_of_range(monkeypatch):
    monkeypatch.delenv("PYTEST_XDIST_WORKER", raising=False)
    assert inst(0) == 0 and inst(99) == 99
    monkeypatch.setenv("PYTEST_XDIST_WORKER", "gw3")
    assert inst(25) == 25 + 3 * INSTANCE_STRIDE
    for bad in (100, -1):
        with pytest.raises(ValueError):
            inst(bad)


def test_sitl_cpu_chooses_the_core(monkeypatch):
    cpus = sorted(os.sched_getaffinity(0))
    monkeypatch.delenv("SITL_CPU", raising=False)
    assert _pin_cpu() == (cpus[-1] if len(cpus) >= 2 else None)
    monkeypatch.setenv("SITL_CPU", str(cpus[0]))
    assert _pin_cpu() == cpus[0]
    monkeypatch.setenv("SITL_CPU", str(max(cpus) + 1))
    with pytest.raises(ValueError, match="SITL_CPU"):
        _pin_cpu()
