"""``gcs log`` on a real SITL flight's run folder, and ``gcs fly`` against a live SITL.

One scripted square mission (``sitl fly``'s code, instance 70) gives the run
folder both ``log`` tests read; ``gcs fly`` flies the same mission against a
SITL paced at 10x real time (instance 71), on the wall clock as a ground
station sees it. Commands run in-process through ``gcs_tools.cli.main``.
"""
from __future__ import annotations

import json
import struct

import pytest

from conftest import inst
from gcs_tools import example_missions, missionfile, report
from gcs_tools.cli import main
from sitl.flight import MissionPlan, fly_mission, run_flight
from sitl.processes import SitlConfig

SQUARE = example_missions.paths("square")[0]
PANELS = 8          # top-down, 3-D, altitude, speed, cross-track, acceleration lon/lat/down


@pytest.fixture(scope="module")
def square_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("square") / "run"
    summary = run_flight(SitlConfig(instance=inst(70), run_dir=str(run_dir)),
                         MissionPlan(SQUARE, missionfile.read(SQUARE).items), script=fly_mission)
    assert summary["ok"], summary
    return run_dir


def test_log_summary(square_run, capsys):
    assert main(["log", "summary", str(square_run)]) == 0
    text = capsys.readouterr().out
    for words in ("duration", "max altitude", "cross-track error on legs", "acceleration tracking RMS error",
                  "ground truth: path length"):
        assert words in text, text

    assert main(["log", "summary", str(square_run / "fcc_log.npz"), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert 60 < s["duration_s"] < 200 and s["armed_s"] < s["duration_s"]
    assert s["max_altitude_m"] == pytest.approx(10.0, abs=1.0)          # the mission flies at 10 m
    assert 1.0 < s["max_horizontal_speed_mps"] < 15.0
    assert 0.0 < s["rms_cross_track_m"] < s["max_cross_track_m"] < 2.0
    assert 0.0 < s["max_tilt_deg"] < 45.0
    assert set(s["accel_rms_error_mps2"]) == {"lon", "lat", "down"}
    assert all(0.0 < e < 2.0 for e in s["accel_rms_error_mps2"].values())
    # up 10, out 10*sqrt(2), a 30 m square, down 10: about 152 m
    assert s["truth_path_length_m"] == pytest.approx(10 + 14.1 + 120 + 10, rel=0.1)
    assert len(s["touchdowns"]) >= 1 and s["touchdowns"][-1]["speed_mps"] < 1.5
    # the run folder's ULog (the flight, arming to disarming) gives the flight's figures as the columns do
    assert main(["log", "summary", str(square_run), "--json"]) == 0
    u = json.loads(capsys.readouterr().out)
    assert u["log"].endswith("state/log/0001.ulg")
    assert u["max_cross_track_m"] == s["max_cross_track_m"] and u["truth_path_length_m"] == s["truth_path_length_m"]
    assert u["max_altitude_m"] == s["max_altitude_m"]


def test_log_plot(square_run, capsys, tmp_path):
    png = tmp_path / "report.png"
    assert main(["log", "plot", str(square_run), "--mission", SQUARE, "-o", str(png)]) == 0
    assert capsys.readouterr().out == f"wrote {png}\n"
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    width, height = struct.unpack(">II", data[16:24])
    assert (width, height) == (1600, 2000)
    log, truth, _ = report.load(str(square_run))
    assert len(report.report_figure(log, truth, missionfile.read(SQUARE).items, "panels").axes) == PANELS


def test_log_errors(tmp_path, capsys):
    assert main(["log", "summary", str(tmp_path)]) == 1
    assert capsys.readouterr().err == f"gcs: no flight log {tmp_path / 'fcc_log.npz'}\n"


def test_fly(sitl_factory, capsys):
    sitl_factory(inst(71), speed=10.0)
    assert main(["fly", SQUARE, "--instance", str(inst(71)), "--timeout", "30", "--mission-timeout", "60"]) == 0
    out = capsys.readouterr().out
    n = len(missionfile.read(SQUARE).items)
    assert f"all items reached, {n}/{n}: {' '.join(map(str, range(n)))}" in out, out
    assert "landed and disarmed" in out and "flight time" in out and "max cross-track error" in out
