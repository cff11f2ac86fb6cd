"""Parallel test workers share neither a port nor a core: conftest's mapping, checked."""
from __future__ import annotations

import os

import pytest
from conftest import INSTANCE_STRIDE, MAX_WORKERS, inst

from sitl.processes import _pin_cpu
from vocab import ports as link_ports

# every port an instance N opens or is sent to, as its offset from N
BASES = tuple(value for name, value in vars(link_ports).items() if name.isupper())


def ports(worker: int) -> set:
    return {base + n + INSTANCE_STRIDE * worker for base in BASES for n in range(100)}


def test_workers_ports_are_disjoint_and_below_the_ephemeral_range():
    taken = [ports(k) for k in range(MAX_WORKERS)]
    for k in range(MAX_WORKERS):
        for j in range(k):
            assert not taken[k] & taken[j], (k, j, sorted(taken[k] & taken[j])[:5])
    assert max(map(max, taken)) < 32768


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
