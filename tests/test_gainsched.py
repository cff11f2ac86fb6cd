"""Seed 000's gain-schedule design (gcs_tools/design/gainsched.py) on the A-37's vehicle file: its building
blocks -- trim points and their residuals, LQR, the stability radius, the balls, the grid, the blending."""
from __future__ import annotations

import json

import numpy as np
import pytest

from gcs_tools.design import gainsched as gs
from vocab import gain_schedule

VEHICLE = "sim_bridge/vehicles/a37.toml"


@pytest.fixture(scope="module")
def a37():
    v = gs.load(VEHICLE, altitude=1000.0)
    return v, gs.level(v, 100.0)


def test_the_level_point_is_a_true_trim_and_off_it_a_fixed_pitch_is_not(a37):
    """Eq. 31 at the nominal point: residuals ~0 (the paper's Table 1: 1e-6..1e-8). Off it, with the pitch
    held at the nominal's (the paper's choice), two inputs cannot null three accelerations: the residual
    is the steady-state error the paper's controller is left with (measured: w' -1.68 m/s^2, q' 0.24
    rad/s^2 at +5 m/s, +0.5 m/s)."""
    v, nominal = a37
    x, u, residual = gs.trim(v, nominal)
    assert np.abs(residual).max() < 1e-6 and 0.0 < u[0] < v.max_thrust
    _, _, off = gs.trim(v, (nominal[0] + 5.0, nominal[1] + 0.5), theta=float(x[0]))
    assert np.abs(off).max() > 0.1


def test_lqr_stabilises_the_point_and_the_ball_it_allows_has_a_size(a37):
    v, nominal = a37
    p = gs.design_point(v, nominal)
    assert np.all(np.linalg.eigvals(p.a - p.b @ p.k).real < 0.0)
    assert 0.0 < p.r_c < 10.0                                   # measured 0.24
    alpha = gs.ball(v, p)
    assert len(alpha) == gs.DIRECTIONS and alpha.min() > 0.01   # measured 0.075-0.95 m/s
    assert gs.perturbation(v, p, nominal) == pytest.approx(0.0, abs=1e-6)


def test_the_grid_fills_the_envelope_and_blending_is_exact_at_its_points(a37):
    v, nominal = a37
    s = gs.design(v, nominal, (nominal[0] - 0.3, nominal[0] + 0.3), (nominal[1] - 0.15, nominal[1] + 0.05))
    us = sorted({p.gamma[0] for p in s.points})
    step = us[1] - us[0]
    assert step == pytest.approx(s.nominal_alpha.min() * np.sqrt(2.0), rel=1e-6)
    assert all(np.all(np.linalg.eigvals(p.a - p.b @ p.k).real < 0.0) for p in s.points)
    p = s.points[len(s.points) // 2]
    k, u, x = s.table.blend(p.gamma)
    np.testing.assert_allclose(k, p.k)
    np.testing.assert_allclose(u, p.u)
    t = s.table
    centre = (0.5 * (t.u[0] + t.u[1]), 0.5 * (t.w[0] + t.w[1]))          # a cell's centre: its corners alike
    k_mid, _, _ = t.blend(centre)
    np.testing.assert_allclose(k_mid, t.k[:2, :2].mean(axis=(0, 1)), rtol=1e-9)
    k_out, _, _ = t.blend((t.u[0] - 5.0, t.w[0] - 5.0))                  # outside: the nearest corner's
    np.testing.assert_allclose(k_out, t.k[0, 0])
    (k_x, k_i), _, _ = t.blend(p.gamma, integral=True)
    assert k_x.shape == (2, 4) and k_i.shape == (2, 2)
    a_aug = np.block([[p.a - p.b @ k_x, -p.b @ k_i], [np.eye(4)[list(gs.INTEGRATED)], np.zeros((2, 2))]])
    assert np.all(np.linalg.eigvals(a_aug).real < 0.0)                   # the integral loop is stable too
    doc = s.as_dict()
    assert doc["points"][0]["k"] == s.points[0].k.tolist()
    again = gain_schedule.from_dict(json.loads(json.dumps(doc)))
    np.testing.assert_allclose(again.blend(centre)[0], k_mid)


def test_a_malformed_schedule_file_is_one_clear_error(tmp_path):
    bad = tmp_path / "bad.json"
    for text, words in (("{", "bad.json"), ('{"format": "other"}', "format"),
                        (json.dumps({"format": gain_schedule.FORMAT, "u": [1.0]}), "missing")):
        bad.write_text(text)
        with pytest.raises(ValueError, match=words):
            gain_schedule.load(bad)


def test_gcs_design_gainsched_writes_the_schedule_for_two_airframes(tmp_path):
    """The tool is not tied to one vehicle: the A-37 (elevator), seed 000's fighter (nozzle pitch) and seed 003's
    transport; a missing file is one line."""
    import json
    import subprocess
    import sys
    for vehicle, speed, alt in (("a37", 100.0, 1000.0), ("fx_tipn", 150.0, 3000.0), ("zero_g", 150.0, 6000.0)):
        out = tmp_path / f"{vehicle}.json"
        r = subprocess.run([sys.executable, "-m", "gcs_tools.cli", "design", "gainsched",
                            f"sim_bridge/vehicles/{vehicle}.toml", "--speed", str(speed), "--altitude", str(alt),
                            "--du", "0.05", "--dw", "0.04",
                            "-o", str(out), "--png", str(tmp_path / f"{vehicle}.png")], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        doc = json.loads(out.read_text())
        assert doc["vehicle"] == vehicle and doc["points"] and all(p["r_c"] > 0 for p in doc["points"])
        assert (tmp_path / f"{vehicle}.png").stat().st_size > 1000
    r = subprocess.run([sys.executable, "-m", "gcs_tools.cli", "design", "gainsched", "missing.toml", "--speed", "100"],
                       capture_output=True, text=True)
    assert r.returncode != 0 and r.stderr.count("\n") == 1 and "missing.toml" in r.stderr


def test_the_fighter_pitches_on_its_nozzles_in_the_design_model_as_in_the_simulator():
    """Nozzle pitch p_n at thrust T: the design model's moment x_n T sin p_n (Eq. 30) is the simulator's
    (sim_bridge/dynamics/fixedwing.vectored); its level trim at 150 m/s, 3000 m balances with the nozzles
    near neutral (0.4 deg) and its LQR on (T, p_n) stabilises it."""
    import math

    from sim_bridge.dynamics.fixedwing import vectored
    from sim_bridge.vehicle import load_vehicle
    v = gs.load("sim_bridge/vehicles/fx_tipn.toml", altitude=3000.0)
    assert v.nozzle_x == pytest.approx(-6.5)
    sim = load_vehicle("fx_tipn")
    p_n, thrust = math.radians(8.0), 60000.0
    f = vectored(sim.nozzles, (thrust / 2, thrust / 2), (p_n, p_n, 0.0, 0.0))
    x = (0.0, 150.0, 0.0, 0.0)
    d_on, d_off = gs.derivative(v, x, (thrust, p_n)), gs.derivative(v, x, (thrust, 0.0))
    assert (d_on[3] - d_off[3]) * v.iyy == pytest.approx(f[4], rel=1e-9)
    assert f[4] < 0.0 and f[5] == pytest.approx(0.0) and f[3] == pytest.approx(0.0)
    nominal = gs.level(v, 150.0)
    p = gs.design_point(v, nominal)
    assert abs(p.u[1]) < math.radians(1.0) and np.abs(p.residual).max() < 1e-6
    assert np.all(np.linalg.eigvals(p.a - p.b @ p.k).real < 0.0) and p.r_c > 0.0
