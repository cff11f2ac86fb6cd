"""The AP_Scheduler-style task table: rates, order, overruns, slips, load."""
import time

import pytest

from fcc.scheduler import Scheduler, Task


def _table(log, slow_us=0):
    def rec(name, sleep_us=0):
        def fn(now_us):
            log.append((now_us, name))
            if sleep_us:
                end = time.perf_counter() + sleep_us / 1e6
                while time.perf_counter() < end:
                    pass
        return fn
    return [
        Task("mixer", rec("mixer"), 250, 100, priority=60),
        Task("estimator", rec("estimator"), 250, 100, priority=0),
        Task("position", rec("position", slow_us), 50, 50, priority=30),
        Task("nav", rec("nav"), 10, 100, priority=20),
    ]


def test_each_task_runs_at_its_rate_for_one_second():
    log = []
    s = Scheduler(_table(log), 250)
    for k in range(250):
        s.tick(k * 4000)
    runs = {t.name: t.runs for t in s.tasks}
    assert runs == {"estimator": 250, "mixer": 250, "position": 50, "nav": 10}


def test_tasks_of_one_tick_run_in_priority_order():
    log = []
    s = Scheduler(_table(log), 250)
    s.tick(0)
    assert [name for _, name in log] == ["estimator", "nav", "position", "mixer"]


def test_overrun_counted_when_a_task_exceeds_its_budget():
    log = []
    s = Scheduler(_table(log, slow_us=400), 250)
    for k in range(25):
        s.tick(k * 4000)
    pos = next(t for t in s.tasks if t.name == "position")
    assert pos.runs == 5 and pos.overruns == 4          # every run but the first (not judged: cold caches)
    assert s.overruns == 4
    assert "position" in s.table()


def test_slip_counted_when_tick_time_is_spent_but_task_still_runs():
    log = []
    tasks = [Task("hog", lambda now: time.sleep(0.006), 250, 10000, priority=0),
             Task("late", lambda now: log.append(now), 250, 100, priority=1)]
    s = Scheduler(tasks, 250)
    s.tick(0)
    late = s.tasks[1]
    assert late.slips == 1 and log == [0]   # counted, not shed: lockstep stays reproducible
    assert s.long_loops == 1


def test_load_is_busy_fraction_of_the_period():
    tasks = [Task("busy", lambda now: time.sleep(0.001), 250, 5000)]
    s = Scheduler(tasks, 250)
    for k in range(250):
        s.tick(k * 4000)
    assert 0.2 < s.load < 0.9


def test_rate_that_does_not_divide_the_loop_is_refused():
    with pytest.raises(ValueError, match="does not divide"):
        Scheduler([Task("odd", lambda now: None, 60, 10)], 250)
