"""A task that raises is a failure the vehicle and the user know about (fcc/task_faults.py).

Unit level: the scheduler hands each exception to the monitor, which says it
once per task (STATUSTEXT CRITICAL), publishes TaskFault with the worst
reaction and the SYS_STATUS bits to clear; a slowed task is counted as
overrunning; the fallback descent idles the motors on touchdown by itself
(the case where the commander, which alone may disarm, is the failed task).

SITL level: a task made to raise mid-flight (scenario [[task_faults]]),
judged on ground truth, the flight log and what the ground station saw:
position -> level descent on the attitude loop, attitude -> levelling
descent on the mixer's rate feedback, mixer -> motors stopped.
"""
import numpy as np
import pytest

from conftest import inst
from fcc import commander, land_detector, model, scheduler
from fcc.app import PARAM_GROUPS
from fcc.multirotor.control import attitude, fallback, fl_accel
from fcc.navigation import navigator
from fcc.params import ParamStore
from fcc.scheduler import Scheduler, Task
from fcc.task_faults import UNHEALTHY, InjectedFault, Reaction, TaskFaultMonitor, inject
from fcc.topics import (AttitudeSetpoint, Bus, TaskFault, VehicleAttitude, VehicleLocalPosition,
                        VehicleStatus)
from sim_bridge.scenario import load_scenario
from sitl.scenario_run import run_scenario
from vocab.params import collect

G = model.G


def _table(bus):
    calls = []
    tasks = [Task("ok", lambda now: calls.append(now), 250, 100, 0, Reaction.STOP),
             Task("log", lambda now: None, 250, 100, 5, Reaction.WARN),
             Task("pos", lambda now: None, 250, 100, 10, Reaction.DESCEND)]
    return tasks, calls


def test_first_exception_of_a_task_is_announced_once_and_the_worst_reaction_wins():
    bus = Bus()
    tasks, calls = _table(bus)
    inject(tasks, {"pos": 0.001, "log": 0.005}, {})
    monitor = TaskFaultMonitor(bus, tasks)
    sched = Scheduler(tasks, 250, on_fault=monitor.record)
    for k in range(10):
        sched.tick(k * 4000)
    texts = [text for _, text in bus.drain_events()]
    assert texts == ["pos task failed: level descent", "log task failed: flying on"]
    fault = bus.get(TaskFault)
    assert fault.reaction == Reaction.DESCEND and fault.task == "pos"
    assert fault.failed == 0b110 and fault.errors == sum(t.errors for t in tasks) == 9 + 8
    assert fault.unhealthy == UNHEALTHY.get("pos", 0) | UNHEALTHY.get("log", 0)
    assert len(calls) == 10                      # the healthy task kept running


def test_unknown_task_to_inject_is_refused_by_name():
    tasks, _ = _table(Bus())
    with pytest.raises(ValueError, match="no task nope.*tasks: ok, log, pos"):
        inject(tasks, {"nope": 1.0}, {})


def test_injected_fault_raises_from_its_time_on():
    tasks, _ = _table(Bus())
    inject(tasks, {"ok": 0.5}, {})
    tasks[0].fn(499_999)
    with pytest.raises(InjectedFault):
        tasks[0].fn(500_000)


def test_a_slowed_task_is_counted_as_overrunning():
    """--task-slow: every run costs 300 us more than its 100 us budget."""
    bus = Bus()
    tasks, _ = _table(bus)
    inject(tasks, {}, {"log": 300})
    sched = Scheduler(tasks, 250)
    for k in range(20):
        sched.tick(k * 4000)
    by = {t.name: t for t in tasks}
    assert by["log"].overruns == by["log"].runs - 1 == 19       # the first run is not judged
    assert by["log"].max_ns >= 300_000


def test_a_run_that_loses_the_cpu_is_a_stall_not_an_overrun():
    """Wall time the thread does not run (here: it sleeps, as in a VM's steal
    or blocking I/O) is counted apart from the code's own cost. With the
    host's jitter allowance, as in flight: without it one 2 ms sleep in ten
    was once charged over 100 us of CPU time on a busy machine."""
    import time
    tasks = [Task("sleepy", lambda now: time.sleep(0.002), 250, 100, 0),
             Task("busy", lambda now: None, 250, 100, 5)]
    inject(tasks, {}, {"busy": 2000})
    sched = Scheduler(tasks, 250, jitter_us=500)
    for k in range(10):
        sched.tick(k * 4000)
    sleepy, busy = sched.tasks
    assert (sleepy.stalls, sleepy.overruns) == (9, 0)            # the first run is not judged
    assert (busy.stalls, busy.overruns) == (0, 9)


def test_a_preemption_at_the_tick_start_does_not_excuse_a_slow_run(monkeypatch):
    """The kernel preempts a thread at a system call's exit, and reading the
    thread's CPU clock is one: a 2 ms preemption at the tick's start (after
    the CPU clock was read) lies before the run and must not make a 300 us
    run of a 100 us task a stall. (Seen in a fresh clone's suite: 2 of 20.)"""
    clock = {"wall": 0, "cpu": 0}

    def cpu_read():                      # preempted on the way out of the call
        value = clock["cpu"]
        clock["wall"] += 2_000_000
        return value

    def run(now):
        clock["wall"] += 300_000
        clock["cpu"] += 300_000
    monkeypatch.setattr(scheduler, "perf_counter_ns", lambda: clock["wall"])
    monkeypatch.setattr(scheduler, "thread_time_ns", cpu_read)
    sched = Scheduler([Task("slow", run, 250, 100, 0)], 250)
    sched.tick(0)                        # a first run is not judged
    sched.tick(4000)
    assert (sched.tasks[0].overruns, sched.tasks[0].stalls) == (1, 0)


def _fallback_bus():
    p = ParamStore(collect((model.PARAMS, land_detector.PARAMS, navigator.PARAMS, fl_accel.PARAMS,
                            attitude.PARAMS, commander.PARAMS)))
    bus = Bus()
    u = G / p["MDL_C_THR"]
    bus.publish(AttitudeSetpoint(t_us=0, roll=0.0, pitch=0.0, yaw=0.0, yaw_rate=0.0, thrust=u, active=True))
    bus.publish(VehicleAttitude(t_us=0, roll=0.0, pitch=0.0, yaw=0.0, p=0.0, q=0.0, r=0.0, converged=True))
    bus.publish(VehicleStatus(t_us=0, armed=True, landed_state=commander.IN_AIR))
    bus.publish(TaskFault(t_us=0, failed=1, reaction=int(Reaction.DESCEND), errors=1, unhealthy=0, task="commander"))
    return bus, fallback.FallbackModule(bus, p), u


def _position(bus, vz):
    bus.publish(VehicleLocalPosition(t_us=0, x=1.0, y=2.0, z=-5.0, vx=0.0, vy=0.0, vz=vz, xy_valid=True,
                                     z_valid=True))


def test_fallback_descends_at_hover_thrust_and_idles_on_touchdown_by_itself():
    """The commander is the failed task (VehicleStatus stale): the descent's own
    land detector puts the motors to idle after touchdown."""
    bus, fb, u_hover = _fallback_bus()
    _position(bus, 0.0)
    fb.descend(0)
    sp = bus.get(AttitudeSetpoint)
    assert sp.active and sp.thrust == pytest.approx(u_hover * (1 - fallback.K_V * fb.v_land / G))
    t = 4000
    for vz in [fb.v_land] * 100 + [0.0] * 400:    # descending, then standing on the ground
        _position(bus, vz)
        fb.descend(t)
        t += 8000
    sp = bus.get(AttitudeSetpoint)
    assert not sp.active and sp.thrust == fb.thr_min


def test_fallback_speeding_up_from_a_hover_is_not_a_touchdown():
    """Regression (first SITL run): below LND_VZ_MAX under a descending reference
    while accelerating from the hover, the land detector's 'hit ground' rule
    fired at 10 m and the motors went to idle (13 m/s impact)."""
    bus, fb, _ = _fallback_bus()
    t = 0
    for k in range(200):                          # 1.6 s at vz 0.2 m/s: still speeding up
        _position(bus, 0.2)
        fb.descend(t)
        t += 8000
    assert bus.get(AttitudeSetpoint).active


def test_commander_takes_the_fallbacks_landed_verdict_braking_at_altitude_is_no_touchdown():
    """Regression (SITL, task_fault_position): at the take-over the reference
    descends while the vehicle still holds its height; the commander's own
    detector called that 'hit ground' -- 'Landing detected' 0.6 s after the
    fault, ON_GROUND in mid-air, a disarm had it lasted 2 s. It follows the
    fallback's verdict while the fallback flies."""
    bus, fb, u_hover = _fallback_bus()
    cmd = commander.Commander(bus, ParamStore(collect(PARAM_GROUPS)))
    cmd.armed, cmd.home = True, (0.0, 0.0, 0.0, 0.0)
    cmd.land_detector.landed = False
    t = 0
    for k in range(500):                          # 4 s at 10 m, not yet descending
        _position(bus, 0.0)
        fb.descend(t)
        cmd.update(t)
        t += 8000
    assert cmd.armed and bus.get(VehicleStatus).landed_state != commander.ON_GROUND
    assert "Landing detected" not in [text for _, text in bus.drain_events()]
    for vz in [fb.v_land] * 100 + [0.0] * 500:    # descends, then stands on the ground
        _position(bus, vz)
        fb.descend(t)
        cmd.update(t)
        t += 8000
    assert not cmd.armed


def _after(truth, t_s):
    return np.searchsorted(truth["t"], t_s)


@pytest.mark.parametrize("name, reaction", [("task_fault_position", Reaction.DESCEND),
                                            ("task_fault_attitude", Reaction.LEVEL)])
def test_control_task_fault_in_flight_lands_level_where_it_happened(tmp_path, name, reaction):
    """position: while loitering; attitude: at 5 m/s along a leg (the fallback
    brakes back to where it took over). Distance and touchdown speed are the
    scenario's [expect]; here the tilt, the log and the one CRITICAL text."""
    summary = run_scenario(name, instance=inst(82), run_dir=str(tmp_path))
    assert summary["passed"], (summary["expect"], summary.get("error"), summary["events"])
    truth = dict(np.load(tmp_path / "truth.npz"))
    i = _after(truth, load_scenario(name).task_faults[0]["at_s"])
    tilt = np.degrees(np.arccos(np.cos(truth["euler"][i:, 0]) * np.cos(truth["euler"][i:, 1])))
    assert tilt.max() < 15.0                     # the fallback's 10 deg limit, plus the leveller's overshoot
    log = np.load(tmp_path / "fcc_log.npz")
    assert log["TaskFault.reaction"][-1] == reaction and log["TaskFault.errors"][-1] > 0
    critical = [text for _, sev, text in summary["events"] if sev <= 2]
    assert sum("task failed" in text for text in critical) == 1
    landings = [t for t, _, text in summary["events"] if text == "Landing detected"]
    on_ground = truth["t"][np.argmax(truth["on_ground"][i:]) + i]
    assert len(landings) == 1 and landings[0] >= on_ground       # told once, and only on the ground


def test_mixer_fault_in_flight_stops_the_motors_at_once(tmp_path):
    """STOP: disarmed within a tick, and the truth shows free fall from the
    fault on (held motor commands would keep it hovering)."""
    summary = run_scenario("task_fault_mixer", instance=inst(82), run_dir=str(tmp_path))
    assert summary["passed"], (summary["expect"], summary.get("error"), summary["events"])
    truth = dict(np.load(tmp_path / "truth.npz"))
    i0, i1 = _after(truth, 38.1), _after(truth, 38.6)
    dt = truth["t"][i1] - truth["t"][i0]
    accel_down = (truth["vel"][i1, 2] - truth["vel"][i0, 2]) / dt
    assert accel_down > 0.9 * G
    disarm = next(t for t, _, text in summary["events"] if text == "Disarmed")
    assert disarm - 38.0 < 0.2


def test_a_slowed_task_in_the_running_fcc_is_counted_as_overrunning(sitl_factory, tmp_path):
    """--task-slow navigator=2000: each navigator run costs 2 ms more than its
    budget (440 us) plus the host allowance (SCHED_JITTER_US, 1000 us); the report counts
    every one of them as an overrun. Waits for 5 s of FCC time (ATTITUDE's
    time_boot_ms), then stops the FCC, which writes the report."""
    import json
    from conftest import mavlink_client
    procs = sitl_factory(inst(83), run_dir=tmp_path / "slow", fcc_args=["--task-slow", "navigator=2000"])
    conn = mavlink_client(procs.cfg.instance)
    msg = conn.recv_match(type="ATTITUDE", blocking=True, timeout=60,
                          condition="ATTITUDE.time_boot_ms > 5000")
    conn.close()
    assert msg is not None, "no ATTITUDE past 5 s of FCC time"
    procs.stop()
    rows = {r["name"]: r for r in json.loads((tmp_path / "slow" / "fcc_report.json").read_text())["scheduler"]}
    nav = rows["navigator"]
    assert nav["runs"] >= 50 and nav["overruns"] == nav["runs"] - 1 and nav["mean_us"] > 2000   # all but the first
