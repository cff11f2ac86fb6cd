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
host's jitter allowance SCHED_JITTER_US, and not because the host stole
the CPU: see below), stalls (runs over that limit only because the host
stole the CPU),
slips (the task was due but ran after the tick's time was already spent, so
on hardware it would have run late), and the loop's load =
busy time / loop period. ArduPilot sheds a task that doesn't fit the time
left in the tick; here the deadline is *virtual* in lockstep (the simulator
waits for us), so slipped tasks still run and are only counted -- shedding
would make a run depend on the host's speed and break reproducibility.

Budgets are the code's measured cost (benchmarks/task_costs.py: twice the
p99.9 of each task over the nominal flights). SITL shares its host, which
disturbs a run now and then in two ways, seen on the 2-core CI VM:
- it takes the CPU away (a VM's steal: 0.8-3 ms in the middle of a 20 us
  mixer run, a few times a flight). The thread's CPU time does not advance
  meanwhile, so a run over its limit is checked against wall time minus the
  CPU time the thread lost since the tick began; one that fits without it
  is counted as a *stall*, not an overrun. A task that blocks (I/O inside
  the loop) loses CPU time the same way and shows up there too.
- it charges the thread for work not its own (interrupts, caches refilled
  after a steal): one run in a thousand of a 2 us task took 20-60 us, and a
  few runs a flight are several hundred us over their budget in CPU time
  too. SCHED_JITTER_US is the allowance for that: a run overruns when it
  exceeds budget + allowance (on a real-time host it can be 0).
A task's first run is not judged: it builds caches and first messages
(the streams task's first run, every stream due at once and built for the
first time, took 1.4 ms against ~20 us later).
"""
from __future__ import annotations

import sys
import traceback
from array import array
from dataclasses import dataclass
from time import perf_counter_ns, thread_time_ns
from typing import Callable

from vocab.params import Param

PARAMS = (
    Param("SCHED_JITTER_US", 1000, 0, 100000,
          "Host jitter allowance (us): a task run is an overrun beyond budget + this (0 on a real-time host)",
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
    stalls: int = 0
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

    def __init__(self, tasks: list[Task], loop_hz: float, on_fault=None, jitter_us: int = 0):
        """``on_fault(task, now_us)`` is called after each exception a task raises;
        ``jitter_us``: the host jitter allowance (SCHED_JITTER_US)."""
        self.loop_hz = float(loop_hz)
        self.on_fault = on_fault
        self.period_ns = int(1e9 / loop_hz)
        self.tasks = sorted(tasks, key=lambda t: t.priority)
        for task in self.tasks:
            every = loop_hz / task.rate_hz
            if task.rate_hz > loop_hz or abs(every - round(every)) > 1e-9:
                raise ValueError(f"task {task.name}: {task.rate_hz} Hz does not divide the {loop_hz} Hz loop")
            task._every = int(round(every))
            task._limit_ns = (task.budget_us + jitter_us) * 1000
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
        ref = self._reference()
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
            if took > task._limit_ns and task.runs > 1:     # a first run (cold caches) is not judged
                ref = self._over_limit(task, took, ref)
        busy = perf_counter_ns() - start
        self.busy_ns += busy
        if busy > 1.2 * self.period_ns:
            self.long_loops += 1
        self._update_load(busy)
        self.ticks = tick + 1

    @staticmethod
    def _over_limit(task: Task, took: int, ref: tuple[int, int]) -> tuple[int, int]:
        """A run over its budget + allowance is an overrun -- unless the thread
        lost the CPU meanwhile (wall minus thread CPU time since ``ref``: the
        tick's start or the previous such check) and the run fits without
        that: a stall. Returns the new reference, so a later run of the tick
        is not excused by this one's loss."""
        wall = perf_counter_ns()
        lost = (wall - ref[0]) - (thread_time_ns() - ref[1])
        if took - max(lost, 0) > task._limit_ns:
            task.overruns += 1
        else:
            task.stalls += 1
        return Scheduler._reference()

    @staticmethod
    def _reference() -> tuple[int, int]:
        """(wall, thread CPU) time a loss of the CPU is measured from. The
        wall clock is read after the CPU clock: reading the CPU clock is a
        system call, and the kernel preempts a thread at a system call's exit
        -- a preemption there comes before the run, and read the other way
        round it excused an overrun (a slowed task's run counted a stall in
        7 of 600 runs beside a process waking up on the same core)."""
        cpu = thread_time_ns()
        return perf_counter_ns(), cpu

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
        """Keep every run's cost (``Task.samples``): thread CPU time, so time the
        host stole is not in it, measured inside a wrapper around ``fn`` so the
        wrapper itself is not either -- the data the budgets of the task table
        are set from (benchmarks/task_costs.py)."""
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
                     runs=t.runs, overruns=t.overruns, stalls=t.stalls, slips=t.slips, errors=t.errors,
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
        t0 = thread_time_ns()
        try:
            fn(now_us)
        finally:
            samples.append(thread_time_ns() - t0)
    return run


def _quantiles_us(samples: array) -> dict:
    ordered = sorted(samples)
    n = len(ordered)
    return {f"{name}_us": round(ordered[min(n - 1, int(q * n))] / 1000.0, 1)
            for name, q in (("p50", 0.5), ("p99", 0.99), ("p999", 0.999))}
