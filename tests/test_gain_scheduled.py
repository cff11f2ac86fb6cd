"""Seed 000 on the FCC: the fighter's airframe and schedules, the thrust-vectoring mixer, and the gain-scheduled
LQR flying the paper's manoeuvre on the true state (sitl/experiments/gain_scheduled.py): the paper's
steady-state error, what predicts it, and the law that removes it."""
from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from fcc.airframes import AirframeError, load_airframe
from fcc.fixedwing.mixer import FixedWingMixer
from fcc.topics import ActuatorControls, Bus, VehicleStatus
from sitl.experiments import gain_scheduled as exp


def test_the_fighters_airframe_names_its_outputs_and_loads_both_schedules():
    a = load_airframe("fx_tipn").aircraft
    assert a.controller == "gainsched" and a.throttles == (3, 8)
    assert [s.channel for s in a.nozzles[0]] == [4, 5] and [s.channel for s in a.nozzles[1]] == [6, 7]
    paper, trims = a.schedules
    assert not paper.free_theta and trims.free_theta
    assert np.ptp(paper.x[..., 0]) == 0.0 and np.ptp(trims.x[..., 0]) > math.radians(1.0)  # pitch held / free
    assert np.abs(trims.residual).max() < 1e-9 < np.abs(paper.residual).max()


def test_a_missing_or_malformed_schedule_is_an_airframe_error(tmp_path):
    src = load_airframe.__globals__["FOLDER"]
    text = open(f"{src}/fx_tipn.toml").read()
    shutil.copy(f"{src}/fx_tipn.schedule.json", tmp_path / "fx_tipn.schedule.json")
    (tmp_path / "bad.json").write_text('{"format": "pysitl-gain-schedule/1", "u": [1.0]}')
    for replacement, words in (("missing.json", "missing.json"), ("bad.json", "not a gain schedule")):
        path = tmp_path / "fighter.toml"
        path.write_text(text.replace('schedule_trims = "fx_tipn.trims.schedule.json"',
                                     f'schedule_trims = "{replacement}"'))
        with pytest.raises(AirframeError, match=words):
            load_airframe(str(path))


def test_the_vectoring_mixer_pitches_and_yaws_on_the_nozzles_and_rolls_on_the_elevons():
    a = load_airframe("fx_tipn").aircraft
    bus = Bus()
    mixer = FixedWingMixer(bus, a)
    bus.publish(VehicleStatus(armed=True))
    bus.publish(ActuatorControls(roll=0.2, pitch=0.5, yaw=-0.3, thrust=0.4, brake=0.0))
    mixer.update(0)
    out = mixer.outputs
    assert out[3] == out[8] == 0.4
    assert out[4] == out[5] == 0.5 and out[6] == out[7] == -0.3
    assert out[0] == pytest.approx(-out[1]) and out[0] != 0.0           # elevons: roll only, no pitch


@pytest.fixture(scope="module")
def flights():
    """The paper's law (trims read at the reference) with a long final hold, and the law of true trims with
    integral action; both in the design's fixed atmosphere."""
    return {law: exp.fly(law, overrides=over) for law, over in (("paper, U at ref", {"FWG_END_S": 120.0}),
                                                                ("trims+int", {}))}


def test_the_papers_law_leaves_the_steady_state_error_its_residual_accelerations_predict(flights):
    """Seed 000's result: the grid points are no equilibria, so a steady-state error remains -- here equal to
    -(A - B K)^-1 d, d the schedule's residual accelerations at the final point (measured: theta and w within
    1 %, u 1.0 against 0.7 mm/s)."""
    law = "paper, U at ref"
    m = exp.metrics(flights[law], exp.parameters(law, {"FWG_END_S": 120.0}))
    predicted = exp.predicted_error(law)
    measured = np.array([m[f"e_{s}_steady"] for s in exp.STATES])
    assert np.abs(predicted[2]) > 1e-3                                   # a real error: 3 mm/s in w
    np.testing.assert_allclose(measured[[0, 2]], predicted[[0, 2]], rtol=0.1)
    assert measured[1] == pytest.approx(predicted[1], abs=5e-4)


def test_true_trims_and_integral_action_remove_it(flights):
    m = exp.metrics(flights["trims+int"])
    predicted = np.abs(exp.predicted_error("paper, U at ref"))
    for i, s in enumerate(exp.STATES[:3]):
        assert abs(m[f"e_{s}_steady"]) < 0.25 * predicted[i], s
    assert m["e_u_max"] < 0.05 and m["e_theta_max"] < math.radians(0.5)   # tracked through the steps too


def test_a_ground_station_flies_the_track_mode_on_the_fcc(tmp_path):
    """Through MAVLink (missions/scenarios/fighter_track_trims.toml): DO_SET_MODE to TRACK (custom main 4,
    sub 21) is accepted and shows in HEARTBEAT; the FCC flies the manoeuvre on its estimate and hands back
    to LOITER. Against ground truth (measured: pitch 0.0015 rad, u 0.04 m/s, w 0.8 m/s) the w error is the
    atmosphere's: the law climbs ~180 m, and the schedule knows one density (on the true state in that
    atmosphere, 0.29 m/s after 226 m; in the design's fixed density the law leaves 1e-5)."""
    from conftest import inst
    from sitl.scenario_run import run_scenario
    s = run_scenario("fighter_track_trims", instance=inst(72), run_dir=str(tmp_path / "run"))
    texts = [text for _, _, text in s["events"]]
    order = [texts.index(x) for x in ("Mode TRACK", "Track: manoeuvre started", "Mode LOITER")]
    assert order == sorted(order), texts
    f = s["figures"]
    assert s["passed"] and f["law"] == "trims+int", f
    assert f["e_theta_steady_abs"] < 0.005 and f["e_u_steady_abs"] < 0.15 and f["e_w_steady_abs"] < 1.6, f
    log = dict(np.load(tmp_path / "run" / "fcc_log.npz"))
    assert (log["VehicleStatus.sub_mode"] == 21).any()
    assert np.ptp(log["ActuatorControls.pitch"]) > 0.0 and np.ptp(log["ActuatorControls.yaw"]) > 0.0   # nozzles


def test_the_track_mode_is_refused_where_the_airframe_does_not_offer_it():
    from fcc.app import param_groups
    from fcc.commander import Commander
    from fcc.fixedwing import vehicle
    from fcc.params import ParamStore
    from vocab import modes
    from vocab.params import collect
    for name, offered in (("a37", False), ("fx_tipn", True)):
        p = ParamStore(collect(param_groups("fixedwing")), load_airframe(name).params)
        ok, why = Commander(Bus(), p, **vehicle.commander_options(p)).set_mode(*modes.TRACK)
        assert ok == offered and (offered or "not available" in why), (name, why)
