"""Fixed-rate task scheduler modelled on ArduPilot's AP_Scheduler.

The whole timing of the FCC is one table of :class:`Task` rows
``(name, rate_hz, budget_us, priority, on_fault)``. The main loop is paced by IMU
samples: each sample is one *tick* of the loop (``loop_hz``). A task whose
rate divides the loop rate runs every ``loop_hz / rate_hz`` ticks; tasks due
in the same tick run in priority order (lower first), as the order of
AP_Scheduler's table does.

Accounting, per task: runs, errors (exceptions, counted, the first few
printed with their traceback, each handed to the ``on_fault`` hook -- the
FCC's reaction, fcc/task_faults.py; the loop goes on, as a firmware fault
handler would), overruns (a run took longer than its budget plus the
host's stall allowance SCHED_STALL_US, see below),
slips (the task was due but ran after the tick's time was already spent, so
on hardware it would have run late), and the loop's load =
busy time / loop period. ArduPilot sheds a task that doesn't fit the time
left in the tick; here the deadline is *virtual* in lockstep (the simulator
waits for us), so slipped tasks still run and are only counted -- shedding
would make a run depend on the host's speed and break reproducibility.

Budgets are the code's measured cost (benchmarks/task_costs.py: twice the
p99.9 of each task over the nominal flights). SITL shares its host: now and
then the host stalls whatever run is in progress (one run in a thousand of
a 2 us task took 20-60 us, the longest 370 us, on the CI VMs; thread CPU
time sees them too, so no clock removes them). SCHED_STALL_US is that
allowance: a run overruns when it exceeds budget + allowance. On a
real-time host it can be 0.
"""
from __future__ import annotations

import sys
import traceback
from array import array
from dataclasses import dataclass
from time import perf_counter_ns
from typing import Callable

from fcc.params import Param

PARAMS = (
    Param("SCHED_STALL_US", 400, 0, 100000,
          "Host stall allowance (us): a task run is an overrun beyond budget + this (0 on a real-time host)",
          integer=True),
)


@dataclass
class Task:
    """One row of the task table. ``fn(now_us)`` does the work; ``on_fault``
    is what the FCC does if it raises (fcc.task_faults.Reaction)."""

    name: str
    fn: Callable[[int], None]
    rate_hz: float
    budget_us: int
    priority: int = 50
    on_fault: int = 0
    runs: int = 0
    overruns: int = 0
    slips: int = 0
    busy_ns: int = 0
    max_ns: int = 0
    errors: int = 0
    samples: array | None = None      # every run's duration (ns) once recording is on
    _every: int = 1
    _limit_ns: int = 0

    @property
    def mean_us(self) -> float:
        return self.busy_ns / self.runs / 1000.0 if self.runs else 0.0


class Scheduler:
    """Runs the task table once per tick; see the module docstring."""

    def __init__(self, tasks: list[Task], loop_hz: float, on_fault=None, stall_us: int = 0):
        """``on_fault(task, now_us)`` is called after each exception a task raises;
        ``stall_us``: the host stall allowance (SCHED_STALL_US)."""
        self.loop_hz = float(loop_hz)
        self.on_fault = on_fault
        self.period_ns = int(1e9 / loop_hz)
        self.tasks = sorted(tasks, key=lambda t: t.priority)
        for task in self.tasks:
            every = loop_hz / task.rate_hz
            if task.rate_hz > loop_hz or abs(every - round(every)) > 1e-9:
                raise ValueError(f"task {task.name}: {task.rate_hz} Hz does not divide the {loop_hz} Hz loop")
            task._every = int(round(every))
            task._limit_ns = (task.budget_us + stall_us) * 1000
        self.ticks = 0
        self.long_loops = 0
        self.busy_ns = 0
        self._window_busy_ns = 0
        self._window_ticks = 0
        self.load = 0.0

    def tick(self, now_us: int) -> None:
        """Run every task due at this tick (call once per IMU sample)."""
        tick = self.ticks
        start = perf_counter_ns()
        deadline = start + self.period_ns
        for task in self.tasks:
            if tick % task._every:
                continue
            t0 = perf_counter_ns()
            if t0 > deadline:
                task.slips += 1
            try:
                task.fn(now_us)
            except Exception:  # noqa: BLE001 -- a faulty task must not stop the loop (firmware fault handler)
                self._fault(task, now_us)
            took = perf_counter_ns() - t0
            task.runs += 1
            task.busy_ns += took
            if took > task.max_ns:
                task.max_ns = took
            if took > task._limit_ns:
                task.overruns += 1
        busy = perf_counter_ns() - start
        self.busy_ns += busy
        if busy > 1.2 * self.period_ns:
            self.long_loops += 1
        self._update_load(busy)
        self.ticks = tick + 1

    def _fault(self, task: Task, now_us: int) -> None:
        """Count a task's exception, print the first few with their traceback, tell the hook."""
        task.errors += 1
        if task.errors <= 3:
            print(f"fcc: task {task.name} raised (counted, loop continues):\n{traceback.format_exc()}",
                  file=sys.stderr, flush=True)
        if self.on_fault is not None:
            self.on_fault(task, now_us)

    def _update_load(self, busy_ns: int) -> None:
        """Load over one-second windows, like AP_Scheduler's 'load' figure."""
        self._window_busy_ns += busy_ns
        self._window_ticks += 1
        if self._window_ticks >= self.loop_hz:
            self.load = self._window_busy_ns / (self._window_ticks * self.period_ns)
            self._window_busy_ns = 0
            self._window_ticks = 0

    def record_run_times(self) -> None:
        """Keep every run's duration (``Task.samples``), measured inside a
        wrapper around ``fn`` so the wrapper itself is not in it: the data the
        budgets of the task table are set from (benchmarks/task_costs.py)."""
        for task in self.tasks:
            task.samples = array("Q")
            task.fn = _recorded(task.fn, task.samples)

    @property
    def overruns(self) -> int:
        return sum(t.overruns for t in self.tasks)

    @property
    def slips(self) -> int:
        return sum(t.slips for t in self.tasks)

    def report(self) -> list[dict]:
        """Per-task statistics for telemetry and logs (with run-time quantiles when recorded)."""
        return [dict(name=t.name, rate_hz=t.rate_hz, budget_us=t.budget_us, priority=t.priority,
                     runs=t.runs, overruns=t.overruns, slips=t.slips, errors=t.errors,
                     mean_us=round(t.mean_us, 2), max_us=round(t.max_ns / 1000.0, 1),
                     **(_quantiles_us(t.samples) if t.samples else {}))
                for t in self.tasks]

    def table(self) -> str:
        """The task table and its counters as readable text (ArduPilot's PERF dump)."""
        lines = [f"{'task':<14}{'Hz':>6}{'budget':>8}{'prio':>5}{'runs':>9}{'over':>6}{'slip':>6}{'mean_us':>9}{'max_us':>8}"]
        for r in self.report():
            lines.append(f"{r['name']:<14}{r['rate_hz']:>6g}{r['budget_us']:>8}{r['priority']:>5}{r['runs']:>9}"
                         f"{r['overruns']:>6}{r['slips']:>6}{r['mean_us']:>9.1f}{r['max_us']:>8.1f}")
        lines.append(f"load {self.load:.3f}  long loops {self.long_loops}  ticks {self.ticks}")
        return "\n".join(lines)


def _recorded(fn, samples: array):
    def run(now_us: int) -> None:
        t0 = perf_counter_ns()
        try:
            fn(now_us)
        finally:
            samples.append(perf_counter_ns() - t0)
    return run


def _quantiles_us(samples: array) -> dict:
    ordered = sorted(samples)
    n = len(ordered)
    return {f"{name}_us": round(ordered[min(n - 1, int(q * n))] / 1000.0, 1)
            for name, q in (("p50", 0.5), ("p99", 0.99), ("p999", 0.999))}
