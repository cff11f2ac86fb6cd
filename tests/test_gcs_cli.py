"""The ``gcs`` command line against the real two-process SITL (conftest ``sitl_factory``).

Commands run in-process through ``gcs_tools.cli.main(argv)`` on the SITL's
ground-station port (vocab/ports.py's gcs(instance), wall clock, as QGC sees it); the
console script itself is run once as a subprocess. Instances 60-63 (SITL)
and 69 (nothing listening), each through conftest.inst.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import inst
from gcs_tools import example_missions, missionfile
from gcs_tools.cli import main
from gcs_tools.link import Link, default_url
from gcs_tools.mission_client import MissionClient, MissionError
from vocab import ports
from vocab.geodesy import DEFAULT_HOME

VEHICLE_WAIT_S = "30"          # the first command waits for the SITL to come up
GCS = str(Path(sys.executable).with_name("gcs"))


def gcs(capsys, instance: int, *argv: str) -> tuple[int, str, str]:
    rc = main([*argv, "--instance", str(instance), "--timeout", VEHICLE_WAIT_S])
    out, err = capsys.readouterr()
    return rc, out, err


def same(a, b) -> bool:
    """Item lists equal, NaN included."""
    return repr(list(a)) == repr(list(b))


def one_line_error(rc: int, err: str, *words: str) -> None:
    assert rc == 1 and err.count("\n") == 1 and err.startswith("gcs: "), err
    assert "Traceback" not in err and all(w in err for w in words), err


def test_missions_upload_download_clear(sitl_factory, capsys, tmp_path):
    instance = inst(60)
    sitl_factory(instance)
    # every bundled mission, each direction once: .waypoints -> .plan and .plan -> .waypoints
    for n, name in enumerate(sorted(example_missions.MISSIONS)):
        waypoints, plan = example_missions.paths(name)
        src, ext = (waypoints, ".plan") if n % 2 == 0 else (plan, ".waypoints")
        expected = missionfile.read(src).items
        rc, out, err = gcs(capsys, instance, "upload", src)
        assert rc == 0 and out == f"uploaded {len(expected)} items from {src}\n", err
        dst = tmp_path / f"{name}{ext}"
        rc, out, err = gcs(capsys, instance, "download", str(dst))
        assert rc == 0 and f"downloaded {len(expected)} items" in out, err
        back = missionfile.read(dst)
        assert same(back.items, expected), name
        assert back.home is not None and back.home.lat == pytest.approx(DEFAULT_HOME[0] * 1e7, abs=1000)

    rc, out, _ = gcs(capsys, instance, "download")            # the last one, as a table
    table = out.splitlines()
    assert rc == 0 and table[0].split()[:2] == ["seq", "command"]
    assert len(table) == 1 + len(expected) and "NAV_TAKEOFF" in table[1]

    refused = tmp_path / "servo.waypoints"
    refused.write_text("QGC WPL 110\n0\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10\t1\n1\t0\t2\t183\t1\t1500\t0\t0\t0\t0\t0\t1\n")
    rc, _, err = gcs(capsys, instance, "upload", str(refused))
    one_line_error(rc, err, "item 1 (DO_SET_SERVO) refused, MAV_MISSION_UNSUPPORTED")
    assert gcs(capsys, instance, "download")[1] == out           # the stored mission is unchanged

    rc, out, _ = gcs(capsys, instance, "clear")
    assert rc == 0 and out == "mission cleared\n"
    assert gcs(capsys, instance, "download")[1] == "no mission\n"


def test_set_current(sitl_factory):
    sitl_factory(inst(63))
    link = Link.connect(default_url(inst(63)), timeout_s=30.0)
    try:
        client = MissionClient(link)
        client.upload(missionfile.read(example_missions.paths("square")[1]).items)
        client.set_current(3)
        current = link.recv("MISSION_CURRENT", 3.0, lambda m: m.seq == 3)
        assert current is not None
        with pytest.raises(MissionError, match="set current item 99: MAV_RESULT_FAILED"):
            client.set_current(99)
    finally:
        link.close()


def test_params(sitl_factory, capsys, tmp_path):
    n = inst(61)
    sitl_factory(n)
    assert gcs(capsys, n, "params", "set", "ACC_TKO_FRAC", "0.75")[1] == "ACC_TKO_FRAC = 0.75\n"
    assert gcs(capsys, n, "params", "get", "ACC_TKO_FRAC")[1] == "ACC_TKO_FRAC = 0.75\n"
    assert gcs(capsys, n, "params", "set", "ACC_CTRL", "1")[1] == "ACC_CTRL = 1\n"    # integer, byte-wise
    assert gcs(capsys, n, "params", "get", "ACC_CTRL")[1] == "ACC_CTRL = 1\n"

    rc, _, err = gcs(capsys, n, "params", "set", "ACC_TKO_FRAC", "5")
    one_line_error(rc, err, "set ACC_TKO_FRAC 5: MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE")
    rc, _, err = gcs(capsys, n, "params", "get", "NO_SUCH_PARAM")
    one_line_error(rc, err, "MAV_PARAM_ERROR_DOES_NOT_EXIST")
    rc, _, err = gcs(capsys, n, "params", "set", "ACC_CTRL", "0.5")
    one_line_error(rc, err, "ACC_CTRL is an integer parameter")

    rc, out, _ = gcs(capsys, n, "params", "list")
    listed = dict(line.split() for line in out.splitlines())
    assert rc == 0 and listed["ACC_TKO_FRAC"] == "0.75" and listed["ACC_CTRL"] == "1" and len(listed) > 20

    saved = tmp_path / "vehicle.params"
    rc, out, _ = gcs(capsys, n, "params", "save", str(saved))
    assert rc == 0 and out == f"saved {len(listed)} parameters to {saved}\n"
    assert "1\t1\tACC_TKO_FRAC\t0.75\t9" in saved.read_text().splitlines()
    gcs(capsys, n, "params", "set", "ACC_TKO_FRAC", "0.5")
    gcs(capsys, n, "params", "set", "ACC_CTRL", "0")
    rc, out, _ = gcs(capsys, n, "params", "load", str(saved))
    assert rc == 0 and out == f"loaded {saved}: 2 changed, {len(listed) - 2} unchanged\n"
    assert gcs(capsys, n, "params", "get", "ACC_TKO_FRAC")[1] == "ACC_TKO_FRAC = 0.75\n"

    mavproxy_style = tmp_path / "bad.parm"
    mavproxy_style.write_text("# MAVProxy style\nACC_TKO_FRAC 0.6\nNO_SUCH_PARAM 1\n")
    rc, _, err = gcs(capsys, n, "params", "load", str(mavproxy_style))
    one_line_error(rc, err, f"{mavproxy_style}:3: the vehicle has no parameter NO_SUCH_PARAM")
    assert gcs(capsys, n, "params", "get", "ACC_TKO_FRAC")[1] == "ACC_TKO_FRAC = 0.75\n"   # nothing set


def test_monitor_prints_count_lines(sitl_factory, capsys):
    n = inst(62)
    sitl_factory(n)
    rc, out, _ = gcs(capsys, n, "monitor", "--count", "3")
    lines = out.splitlines()
    assert rc == 0 and len(lines) == 3
    assert all(line.split()[1] == "disarmed" for line in lines)
    assert "GPS 3D" in lines[-1] and " alt " in lines[-1] and "gs " in lines[-1]
    towards_fcc = f"udpout:127.0.0.1:{ports.local_gcs(n)}"      # the vehicle learns our address from a PING
    assert main(["monitor", "--count", "1", "--connect", towards_fcc, "--timeout", "10"]) == 0
    assert "disarmed" in capsys.readouterr().out


def test_console_script_user_errors_are_one_line(tmp_path):
    """No vehicle needed: file errors come before connecting; no vehicle is an error too."""
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t0\t3\t16\n")
    run = subprocess.run([GCS, "upload", str(bad)], capture_output=True, text=True, timeout=60)
    one_line_error(run.returncode, run.stderr, f"{bad}:2: expected 12 tab-separated columns")
    nobody = str(inst(69))
    run = subprocess.run([GCS, "--instance", nobody, "--timeout", "0.5", "clear"], capture_output=True, text=True,
                         timeout=60)
    one_line_error(run.returncode, run.stderr,
                   f"no vehicle heartbeat on udpin:127.0.0.1:{ports.gcs(int(nobody))} within 0.5 s")
    run = subprocess.run([GCS, "download", str(tmp_path / "out.kml"), "--instance", nobody, "--timeout", "0.5"],
                         capture_output=True, text=True, timeout=60)
    one_line_error(run.returncode, run.stderr, "out.kml: unknown mission file type")
