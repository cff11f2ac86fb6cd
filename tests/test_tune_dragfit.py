"""Step 4 of the seed-004 procedure (Appendix B): C_thr, C_lon, C_lat, C_down from a synthetic log.

The log is Eq. 2-4 integrated forward (the FCC's model, fcc/model.py) with
known constants: 8 s of hover, then smooth random attitude and throttle
excursions (turning, so lon/lat and NED differ), accelerometer noise, a
little velocity noise. The fit must return the constants within 2 %.
"""
import numpy as np
import pytest

from fcc.model import G, thrust_accel
from gcs_tools.tune import dragfit, report

TRUE = dict(c_thr=19.61, c=(0.30, 0.25, 0.15))


def synthetic_log(c_thr, c, dt=0.004, t_end=90.0, noise=0.5, wind=(0.0, 0.0), seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, t_end, dt)
    n = len(t)

    def wander(scale, f_max):
        out = sum(np.sin(2 * np.pi * rng.uniform(0.02, f_max) * t + rng.uniform(0, 2 * np.pi)) for _ in range(6))
        return scale * out / 3.0

    ramp = np.clip((t - 8.0) / 4.0, 0.0, 1.0)          # hover first
    roll, pitch = ramp * wander(0.35, 0.15), ramp * wander(0.35, 0.15)
    yaw = ramp * wander(1.0, 0.05)
    u = (G / c_thr + ramp * wander(0.1, 0.06)) / (np.cos(roll) * np.cos(pitch))
    a, v = np.zeros((n, 3)), np.zeros((n, 3))
    vel = np.array([wind[0], wind[1], 0.0])            # drifting with the air at first
    for k in range(n):
        cy, sy = np.cos(yaw[k]), np.sin(yaw[k])
        an, ae = vel[0] - wind[0], vel[1] - wind[1]
        air_lon, air_lat = cy * an + sy * ae, -sy * an + cy * ae
        tl, tt, td = thrust_accel(c_thr, u[k], roll[k], pitch[k])
        al, at, ad = tl - c[0] * air_lon, tt - c[1] * air_lat, td + G - c[2] * vel[2]
        a[k] = (cy * al - sy * at, sy * al + cy * at, ad)
        v[k] = vel
        vel = vel + a[k] * dt
    return (t, a + rng.normal(0.0, noise, (n, 3)), v + rng.normal(0.0, 0.05, (n, 3)), roll, pitch, yaw, u)


@pytest.fixture(scope="module")
def still_air():
    return synthetic_log(**TRUE)


def check(fit, tol=0.02):
    assert fit.c_thr == pytest.approx(TRUE["c_thr"], rel=tol)
    for f, c in zip((fit.lon, fit.lat, fit.down), TRUE["c"]):
        assert f.c == pytest.approx(c, rel=tol), (f.axis, f.c, c)
        assert abs(f.c - c) < 4 * f.c_std + 1e-3, (f.axis, f.c, f.c_std)


def test_hover_c_thr_and_table8_lines(still_air, tmp_path):
    fit = dragfit.fit_drag(*still_air)
    assert fit.c_thr_method == "hover" and fit.n_hover > 500
    assert fit.u_hover == pytest.approx(G / TRUE["c_thr"], rel=1e-6)   # g / u_hover exactly at trim
    check(fit)
    for f in (fit.lon, fit.lat, fit.down):
        assert f.rmse == pytest.approx(0.5, rel=0.05)                    # the accelerometer noise
        assert abs(np.mean(f.residuals)) < 1e-9 and abs(f.intercept) < 0.05
    assert set(fit.params()) == {"MDL_C_THR", "MDL_C_LON", "MDL_C_LAT", "MDL_C_DOWN"}
    assert [r["parameter"] for r in fit.table()] == ["C_thr", "C_lon", "C_lat", "C_down"]
    png = report.plot_drag_fit(fit, tmp_path / "drag.png")
    assert png.stat().st_size > 50_000


def test_joint_vertical_fit_needs_no_hover(still_air):
    t, a, v, roll, pitch, yaw, u = still_air
    airborne = t > 12.0                                        # the hover cut away
    fit = dragfit.fit_drag(t, a, v, roll, pitch, yaw, u, c_thr="joint", mask=airborne)
    check(fit)
    with pytest.raises(ValueError, match="no hover"):
        dragfit.fit_drag(t, a, v, roll, pitch, yaw, u, mask=airborne)


def test_air_velocity_with_a_wind_estimate():
    """In wind the log has no hover (this one drifts with the air, level, at first):
    C_thr from Eq. 4, the lines on the air velocity."""
    wind = (4.0, -3.0)
    log = synthetic_log(**TRUE, wind=wind, seed=1)
    check(dragfit.fit_drag(*log, wind_ned=(*wind, 0.0), c_thr="joint"))
    inertial = dragfit.fit_drag(*log, c_thr="joint")   # turning in wind: inertial velocity is the wrong x
    assert inertial.lon.rmse > 1.2 * 0.5


def test_given_c_thr_and_through_origin():
    log = synthetic_log(**TRUE, t_end=40.0, seed=2)
    fit = dragfit.fit_drag(*log, c_thr=TRUE["c_thr"], intercept=False)
    assert fit.c_thr_method == "given" and fit.lon.intercept == 0.0
    check(fit, tol=0.03)
