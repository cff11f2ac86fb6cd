"""Campaigns (sitl/campaign.py): a crashed run is retried then recorded, an interrupted
campaign resumes, a case flies to the same figures alone, locally and on a Dask cluster."""
from __future__ import annotations

import json
import os

import pytest
from dask.distributed import LocalCluster

from sitl import campaign as campaigns
from sitl.cli import main as sitl_main

pytestmark = pytest.mark.long


def _file(tmp_path, sweep: str, seeds: int = 1):
    path = tmp_path / "c.toml"
    path.write_text(f'scenario = "square_wind"\nseeds = {seeds}\nrank = "max_cross_track_m"\n[sweep]\n{sweep}')
    return campaigns.load(path)


def test_a_crash_is_retried_then_recorded_and_an_interrupted_campaign_resumes(tmp_path, capsys):
    # MAV_SYS_ID 0 is out of its range: that FCC refuses to start, a crash every time
    c = _file(tmp_path, '"params.MAV_SYS_ID" = {values = [1, 0]}')
    out = str(tmp_path / "out")
    first = campaigns.run(c, out, workers=2, progress=False)
    good, crashed = first
    assert good["status"] == "ok" and good["passed"] and good["ok:land_error_max_m"]
    assert crashed["status"] == "error" and crashed["attempts"] == 2 and "MAV_SYS_ID" in crashed["error"]
    assert crashed["log"].endswith("fcc.log") and "MAV_SYS_ID" in open(crashed["log"]).read()
    text = campaigns.write_report(c, first, out)
    assert "2 runs, 1 passed (50.0 %), 0 failed, 1 errors" in text
    assert json.load(open(os.path.join(out, "worst.json")))[0]["id"] == crashed["id"]
    for png in ("distributions.png", "pass_rate.png"):
        assert os.path.getsize(os.path.join(out, png)) > 5000
    # interrupted before the good case was written: only it is flown again, to the same figures
    with open(os.path.join(out, "results.jsonl"), "w") as f:
        f.write(json.dumps(crashed) + "\n" + '{"id": "torn')
    again = campaigns.run(c, out, workers=2, progress=False)
    assert campaigns.same_figures(again[0], good) == [] and again[1] == crashed
    assert list(campaigns.done_rows(out)) == [crashed["id"], good["id"]]
    # the CLI reruns one case alone and finds the campaign's figures
    assert sitl_main(["campaign", str(c.path), "--out", out, "--case", good["id"]]) == 0
    assert "the same figures as in the campaign" in capsys.readouterr().out


def test_a_campaign_on_a_dask_cluster_gives_the_local_figures(tmp_path):
    c = _file(tmp_path, '"env.wind_speed" = {values = [2.0, 9.0]}\n"env.wind_dir_deg" = {values = [45.0]}')
    local = campaigns.run(c, str(tmp_path / "local"), workers=2, progress=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = campaigns.run(c, str(tmp_path / "dask"), dask=cluster.scheduler_address, progress=False)
    assert [r["passed"] for r in remote] == [True, True]
    assert [campaigns.same_figures(a, b) for a, b in zip(local, remote)] == [[], []]
    assert remote[1]["max_cross_track_m"] > remote[0]["max_cross_track_m"]        # 9 m/s blows it further off


def test_a_grid_over_vehicle_fields_sensors_and_parameters_builds_checked_scenarios(tmp_path):
    c = _file(tmp_path, '"vehicle.mass_kg" = {values = [1.5, 1.8]}\n"sensors.noise_scale" = {uniform = [0.5, 2.0]}\n'
                        '"params.GDN_VEL_K" = {values = [1.0]}', seeds=2)
    cases = c.cases()
    assert len(cases) == 2 * 3 * 1 * 2 and cases == c.cases()
    assert {x["values"]["sensors.noise_scale"] for x in cases} == {0.5, 1.25, 2.0}
    heavy = next(x for x in cases if x["values"]["vehicle.mass_kg"] == 1.8 and x["seed"] == 1)
    scenario = campaigns.scenario_for(c, heavy, str(tmp_path))
    from sim_bridge.vehicle import load_vehicle
    assert load_vehicle(scenario.vehicle).mass == 1.8 and scenario.airframe == "quad_x" and scenario.seed == 1
    assert scenario.params["GDN_VEL_K"] == 1.0 and scenario.sensors["noise_scale"] in (0.5, 1.25, 2.0)
    bad = tmp_path / "bad.toml"
    bad.write_text('scenario = "square_wind"\n[sweep]\n"vehicle.mass" = {values = [1.0]}\n')
    with pytest.raises(ValueError, match="mass: unknown field"):
        campaigns.load(bad)
