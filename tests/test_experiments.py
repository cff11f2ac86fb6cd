"""Seed 004's three experiments (sitl/experiments): the scenarios fly and meet the paper's claims.

The flights run the bundled scenario files exactly as ``sitl fly --scenario``
does; the pieces (excitation profile, marker filter, Eq. 32 law, scenario
checks) are tested on their own first.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import inst
from companion.landing import LandingGains, LandingLaw
from companion.marker_filter import MarkerFilter
from sim_bridge.scenario import load_scenario, parse_scenario
from sitl import experiments
from sitl.experiments.accel_steps import AccelStepPlan, Segment, headline
from sitl.scenario_run import judge_figures, run_scenario


# -- pieces --

@pytest.mark.parametrize("shape", ["step", "ramp"])
def test_doublets_end_at_rest_where_they_started(shape):
    seg = Segment("lon", shape, amp=5.0, hold_s=3.0, ramp_s=1.0)
    dt = 1e-3
    a = np.array([seg.command(t) for t in np.arange(0.0, seg.duration, dt)])
    v = np.cumsum(a) * dt
    assert abs(v[-1]) < 1e-9 and abs(np.sum(v) * dt) < 1e-6          # zero velocity, back at the start
    levels = [(seg.command(0.5 * (s + e)), target) for s, e, _, target in seg.edges()]
    assert all(value == target for value, target in levels) and [t for _, t in levels] == [5.0, -5.0, 5.0]


def test_the_plan_covers_every_axis_and_amplitude_with_steps_and_ramps():
    plan = AccelStepPlan(amplitudes=(1.0, 3.0), down_amplitudes=(2.0,))
    kinds = {(s.axis, s.amp, s.shape) for s in plan.segments}
    assert len(kinds) == len(plan.segments) == 2 * (2 + 2 + 1)
    assert ("down", 2.0, "ramp") in kinds and all(s.hold_s == plan.down_hold_s for s in plan.segments
                                                  if s.axis == "down")


def test_marker_filter_tracks_a_platform_on_a_curve():
    """Noisy 20 Hz detections (5 cm per axis) with dropouts: the position better than one
    detection's, the velocity within 0.1 m/s."""
    rng = np.random.default_rng(0)
    f = MarkerFilter()
    speed, radius = 2.0, 20.0
    truth = lambda t: (radius * math.sin(speed * t / radius), radius * (1 - math.cos(speed * t / radius)), -0.5)
    errors = []
    for k in range(400):
        t = k / 20.0
        if rng.random() < 0.1:
            continue
        f.update(t, np.add(truth(t), rng.normal(0.0, 0.05, 3)), 3.0)
        if t > 5.0:
            p, v, _ = f.state(t)
            v_true = (speed * math.cos(speed * t / radius), speed * math.sin(speed * t / radius), 0.0)
            errors.append((np.linalg.norm(p - truth(t)), np.linalg.norm(v - v_true)))
    errors = np.array(errors)
    raw = 0.05 * math.sqrt(3)
    assert np.sqrt(np.mean(errors[:, 0] ** 2)) < 0.6 * raw and np.sqrt(np.mean(errors[:, 1] ** 2)) < 0.1
    assert f.state(20.0)[1][2] == 0.0                  # the deck does not move vertically


def test_eq32_law_tracks_then_descends_and_commits_near_the_deck():
    law = LandingLaw(LandingGains())
    v_mark, v_cur = np.array([1.0, 0.0, 0.0]), np.array([0.5, 0.0, 0.0])
    a, v_cmd = law.command(0.0, (0.5, 0.0, 5.0), v_mark, v_cur)
    g = law.g
    assert v_cmd[0] == pytest.approx(1.0 + g.k_p * 0.5 + g.k_d * 0.5)                   # Eq. 32
    assert a[0] == pytest.approx(g.k_a * (v_cmd[0] - 0.5))
    assert v_cmd[2] == pytest.approx(g.descent_speed)          # 5 m above, approach height 3 m: sink, limited
    for k in range(60):                                        # aligned and matched: descend after align_time
        law.command(0.1 * k, (0.0, 0.0, 2.9), v_mark, v_mark)
    assert law.phase == "descend"
    law.command(7.0, (1.0, 0.0, 0.3), v_mark, v_mark)          # blown off within commit height: keep going
    assert law.phase == "descend"
    law.command(7.1, (1.0, 0.0, 2.0), v_mark, v_mark)          # far off, well above: back to tracking
    assert law.phase == "track"


def test_experiment_tables_are_checked_before_flying(tmp_path):
    base = {"vehicle": "quad_x", "experiment": {"kind": "accel_steps", "hold_s": 2.0}}
    assert experiments.plan_for(parse_scenario(base, tmp_path / "a.toml")).hold_s == 2.0
    for bad, message in (({"kind": "accel_steps", "hold": 2.0}, "hold: unknown field"),
                         ({"kind": "accel_steps", "controllers": ["FL", "PID"]}, "controllers"),
                         ({"kind": "accel_steps", "amplitudes": [1.0, -2.0]}, "amplitudes"),
                         ({"kind": "moving_platform"}, "needs a \\[world.platform\\]")):
        with pytest.raises(ValueError, match=message):
            experiments.plan_for(parse_scenario({**base, "experiment": bad}, tmp_path / "b.toml"))
    with pytest.raises(ValueError, match="kind"):
        parse_scenario({**base, "experiment": {"kind": "dance"}}, tmp_path / "c.toml")


def test_headline_and_expectations():
    axes = {"lon": {"ss_error_max": 0.04, "ss_error_mean": 0.01}, "down": {"ss_error_max": 0.02, "ss_error_mean": 0.02}}
    ff = {"lon": {"ss_error_max": 1.0, "ss_error_mean": 0.3}, "down": {"ss_error_max": 0.2, "ss_error_mean": 0.15}}
    fig = headline({"FL": {"axes": axes}, "FF-PID": {"axes": ff}})
    assert fig["fl_ss_error_max"] == 0.04 and fig["ss_ratio"] == pytest.approx(0.225 / 0.015)
    verdict = judge_figures({"fl_ss_error_max": 0.05, "ss_ratio_min": 20.0, "object_from_target_max_m": 0.05}, fig)
    assert verdict["fl_ss_error_max"]["ok"] and not verdict["ss_ratio_min"]["ok"]
    assert not verdict["object_from_target_max_m"]["ok"]        # a figure the run did not produce fails


def test_bundled_experiment_scenarios_load():
    kinds = {load_scenario(name).experiment["kind"] for name in
             ("fl_vs_ffpid", "moving_platform", "moving_platform_curve", "pick_and_place")}
    assert kinds == {"accel_steps", "moving_platform", "pick_and_place"}


# -- the experiments, flown --

@pytest.mark.long
def test_fl_drives_the_steady_state_error_to_zero_where_ff_pid_keeps_one(tmp_path):
    """Seed 004 Fig. 8: the same steps and ramps, 3 m/s wind, sensor noise, truth."""
    s = run_scenario("fl_vs_ffpid", instance=inst(73), run_dir=str(tmp_path))
    assert s["ok"], {name: r.get("error") for name, r in s["controllers"].items()}
    fig = s["figures"]
    assert fig["fl_ss_error_max"] < 0.05                          # every held level, every axis
    assert fig["ffpid_ss_error_mean"] >= 3 * fig["fl_ss_error_mean"]
    assert s["controllers"]["FL"]["max_tilt_deg"] > 30.0          # large commands were flown
    for axis in ("lon", "lat", "down"):                           # FL also tracks the largest command
        big = s["controllers"]["FL"]["axes"][axis]["segments"][-2]
        assert big["shape"] == "step" and max(e["ss_error"] for e in big["edges"]) < 0.05
    obs = s["observer"]
    for a in ("lon", "lat", "down"):          # Figs. 3-4: the observer adds no bias and removes noise
        assert abs(obs[a]["est_bias"] - obs[a]["meas_bias"]) < 0.005 and obs[a]["noise_reduction"] > 1.05
    assert s["passed"] and len(s["pngs"]) == 2


def test_companion_lands_on_the_platform_moving_at_2_m_s(tmp_path):
    s = run_scenario("moving_platform", instance=inst(74), run_dir=str(tmp_path))
    assert s["ok"], (s.get("error"), s.get("fcc_log_tail"))
    assert s["touchdown_from_marker_m"] < 0.15
    assert s["touchdown_rel_speed_h"] < 0.3 and s["touchdown_v_down"] < 1.0
    assert s["on_deck_at_end"]                                   # it rode the deck until disarmed
    assert [e for _, e in s["companion"]["events"]][-2:] == ["landed", "disarmed"]
    truth = np.load(tmp_path / "truth.npz")
    assert np.linalg.norm(truth["platform_vel"][-1]) == pytest.approx(2.0)   # still moving at the end
    assert s["passed"]


def test_x8_picks_up_the_object_and_places_it_on_the_target(tmp_path):
    s = run_scenario("pick_and_place", instance=inst(75), run_dir=str(tmp_path))
    assert s["ok"], s.get("error")
    assert len(s["object_attached_s"]) == 2                      # gripped once, released once
    assert s["figures"]["object_from_target_m"] < 0.05
    log = np.load(tmp_path / "fcc_log.npz")
    t, thr = log["ActuatorControls.t_us"] * 1e-6, log["ActuatorControls.thrust"]
    picked, placed = s["object_attached_s"]
    free = thr[(t > picked - 10.0) & (t < picked - 4.0)].mean()     # descending onto it at 0.5 m/s ...
    carry = thr[(t > placed - 18.0) & (t < placed - 8.0)].mean()    # ... and onto the target, with it
    assert carry / free == pytest.approx((6.2 + 0.5) / 6.2, rel=0.02)  # the 0.5 kg is carried
    assert s["passed"]


def test_do_gripper_command_reaches_the_gripper_actuator():
    """A companion's COMMAND_LONG DO_GRIPPER publishes the gripper command the HIL link puts
    on the actuator channel after the motors; a bad action is refused."""
    from types import SimpleNamespace
    from pymavlink.dialects.v20 import common as mavlink
    from fcc.services.commands import CommandService
    from fcc.topics import Bus, GripperCommand
    bus, sent = Bus(), []
    service = CommandService(commander=None, bus=bus)
    ep = SimpleNamespace(send=sent.append)
    msg = lambda action: SimpleNamespace(command=mavlink.MAV_CMD_DO_GRIPPER, param1=1.0, param2=action,  # noqa: E731
                                         get_srcSystem=lambda: 255, get_srcComponent=lambda: 190)
    service.handle(msg(1.0), ep)
    assert sent[-1].result == mavlink.MAV_RESULT_ACCEPTED and bus.get(GripperCommand).action == 1
    service.handle(msg(2.0), ep)                               # GRIPPER_ACTION_HOLD: nothing to hold
    assert sent[-2].result == mavlink.MAV_RESULT_DENIED and bus.get(GripperCommand).action == 1


def test_sitl_fly_prints_an_experiment_that_flew_no_mission(monkeypatch, capsys):
    """`sitl fly --scenario tune_x8` (and the other self-flying experiments) print their
    figures and verdicts, not a mission summary they do not have."""
    from sitl import cli
    summary = {"experiment": "tune", "ok": True, "scenario": "tune_x8", "passed": True, "pngs": ["r/drag.png"],
               "figures": {"drag_error_max_pct": 4.7},
               "tune": {"truth": [{"quantity": "MDL_C_LON", "identified": 0.294, "true": 0.3, "error_pct": -2.1}],
                        "params_file": "r/params.json"},
               "expect": {"drag_error_max_pct": {"ok": True, "measured": 4.7}}}
    from sitl import scenario_run
    monkeypatch.setattr(scenario_run, "run_scenario", lambda *a, **k: summary)
    assert cli.main(["fly", "--scenario", "tune_x8"]) == 0
    out = capsys.readouterr().out
    assert "| MDL_C_LON | 0.294 | 0.3 | -2.1 % |" in out and "scenario tune_x8: PASSED" in out
    assert "figure: r/drag.png" in out and "SITL flight" not in out
