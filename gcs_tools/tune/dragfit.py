"""Step 4 of seed 004 (section 3.3, Appendix B): C_thr, C_lon, C_lat, C_down by curve fitting.

The acceleration model (Eq. 2-4, fcc/model.py), lon/lat/down = NED rotated by yaw:

    a_lon  = -C_thr u_thr cos(phi) sin(theta) - C_lon v_lon             (2)
    a_lat  =  C_thr u_thr sin(phi)            - C_lat v_lat             (3)
    a_down = -C_thr u_thr cos(phi) cos(theta) + g - C_down v_down       (4)

C_thr first (Appendix B): at hover a = v = 0 and, level, C_thr = g / u_thr,hover.
``c_thr_from_hover`` takes the hover samples of the log (speed, acceleration
and tilt small) and uses g / median(u_thr cos(phi) cos(theta)) -- the tilt
correction is ours; level it is the paper's formula. ``fit_vertical`` is the
alternative the paper does not use: Eq. 4 by linear least squares in
(C_thr, C_down) at once, which needs no hover and uses climbs and descents.

Then each axis is the straight line of Table 8 (MATLAB Curve Fitting Toolbox
``poly1``, "the parameters correspond to the slope"):

    x = v_lon,  y = a_lon + C_thr u_thr cos(phi) sin(theta)        slope -C_lon
    x = v_lat,  y = a_lat - C_thr u_thr sin(phi)                   slope -C_lat
    x = v_down, y = a_down + C_thr u_thr cos(phi) cos(theta) - g   slope -C_down

with an intercept by default (it takes up accelerometer and thrust-constant
offsets; ``intercept=False`` forces the line through 0), RMSE of the line's
residuals in m/s^2 as Table 8. Velocities are inertial (Table 8's x data),
or air velocities when a wind estimate is given (horizontal only: Eq. 4
assumes no vertical wind, as the paper). The standard error of each slope is
reported from the residual variance (white-noise assumption: optimistic for
correlated flight data).

Inputs are the FCC's log quantities: acceleration (kinematic, gravity
removed: ``VehicleLocalPosition.ax/ay/az``) and velocity in NED, Euler
angles (rad), collective throttle u_thr (0..1, linear in thrust:
``ActuatorControls.thrust``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d

from vocab.atmosphere import G0 as G

__all__ = ["LineFit", "DragFit", "ned_to_lld", "c_thr_from_hover", "fit_vertical", "fit_line",
           "fit_drag", "fit_drag_lld"]


def ned_to_lld(vec_ned, yaw):
    """(N, 3) NED vectors -> (N, 3) lon/lat/down (rotation by -yaw about down)."""
    v = np.asarray(vec_ned, dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack((c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], v[:, 2]))


def _thrust_terms(u_thr, roll, pitch):
    """(cos(phi) sin(theta), sin(phi), cos(phi) cos(theta)) u_thr: the Eq. 2-4 regressors."""
    cr = np.cos(roll)
    return u_thr * cr * np.sin(pitch), u_thr * np.sin(roll), u_thr * cr * np.cos(pitch)


@dataclass
class LineFit:
    """One Table 8 row: y = slope x + intercept, slope = -C."""

    axis: str
    c: float                  # the drag constant, -slope (1/s)
    intercept: float          # m/s^2
    rmse: float               # m/s^2
    r2: float
    c_std: float              # standard error of c (white residuals)
    x: np.ndarray
    y: np.ndarray

    @property
    def residuals(self) -> np.ndarray:
        return self.y - (-self.c * self.x + self.intercept)


def fit_line(x, y, axis: str = "", intercept: bool = True) -> LineFit:
    """Least-squares line through (x, y); C = -slope."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 3 or np.ptp(x) == 0.0:
        raise ValueError(f"{axis or 'axis'}: the velocity does not vary: fly faster/slower to fit the drag")
    m = np.column_stack((x, np.ones_like(x))) if intercept else x[:, None]
    theta, *_ = np.linalg.lstsq(m, y, rcond=None)
    r = y - m @ theta
    dof = max(len(x) - m.shape[1], 1)
    s2 = float(r @ r) / dof
    cov = s2 * np.linalg.inv(m.T @ m)
    ss = float(np.sum((y - y.mean()) ** 2))
    return LineFit(axis=axis, c=float(-theta[0]), intercept=float(theta[1]) if intercept else 0.0,
                   rmse=math.sqrt(float(np.mean(r * r))), r2=1.0 - float(r @ r) / ss if ss > 0 else float("nan"),
                   c_std=math.sqrt(cov[0, 0]), x=x, y=y)


def hover_mask(a_lld, v_lld, roll, pitch, dt: float, v_tol: float = 0.3, a_tol: float = 0.3,
               tilt_tol_deg: float = 5.0, window_s: float = 0.5):
    """Samples at hover: |v| < v_tol, |a| (averaged over ``window_s``) < a_tol, tilt < tol."""
    n = max(int(round(window_s / dt)), 1)
    a_smooth = uniform_filter1d(np.asarray(a_lld, float), n, axis=0, mode="nearest")
    speed = np.linalg.norm(v_lld, axis=1)
    tilt = np.degrees(np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0)))
    return (speed < v_tol) & (np.linalg.norm(a_smooth, axis=1) < a_tol) & (tilt < tilt_tol_deg)


def c_thr_from_hover(u_thr, roll, pitch, mask, g: float = G):
    """Appendix B: C_thr = g / u_thr,hover, with u_thr,hover = median of
    u_thr cos(phi) cos(theta) over the hover samples ``mask``. Returns (C_thr, u_hover)."""
    mask = np.asarray(mask, bool)
    if mask.sum() < 10:
        raise ValueError("no hover in the log (need >= 10 samples with small speed, acceleration and tilt)")
    u_h = float(np.median((u_thr * np.cos(roll) * np.cos(pitch))[mask]))
    if not u_h > 0.0:
        raise ValueError("hover throttle is not positive")
    return g / u_h, u_h


def fit_vertical(a_down, v_down, u_thr, roll, pitch, g: float = G):
    """Eq. 4 as least squares in (C_thr, C_down): a_down - g = -C_thr U - C_down v_down,
    U = u_thr cos(phi) cos(theta). Returns (C_thr, C_down, rmse)."""
    uz = _thrust_terms(u_thr, roll, pitch)[2]
    m = np.column_stack((-uz, -np.asarray(v_down, float)))
    y = np.asarray(a_down, float) - g
    ok = np.all(np.isfinite(m), axis=1) & np.isfinite(y)
    theta, *_ = np.linalg.lstsq(m[ok], y[ok], rcond=None)
    r = y[ok] - m[ok] @ theta
    return float(theta[0]), float(theta[1]), math.sqrt(float(np.mean(r * r)))


@dataclass
class DragFit:
    """Appendix B results: C_thr (and how), Table 8 rows for lon, lat, down."""

    c_thr: float
    c_thr_method: str
    u_hover: float            # hover throttle (nan unless from hover)
    lon: LineFit
    lat: LineFit
    down: LineFit
    n_hover: int = 0

    def params(self) -> dict:
        """The FCC's model parameters (fcc/model.py)."""
        return {"MDL_C_THR": self.c_thr, "MDL_C_LON": self.lon.c, "MDL_C_LAT": self.lat.c,
                "MDL_C_DOWN": self.down.c}

    def table(self) -> list[dict]:
        """Rows of Table 8 (axis, x data, y data, parameter, value, RMSE)."""
        rows = [dict(axis="thrust", x="hover" if self.c_thr_method == "hover" else self.c_thr_method,
                     y="g / u_thr,hover", parameter="C_thr", value=self.c_thr, rmse=float("nan"))]
        for f, x, y in ((self.lon, "v_lon", "a_lon + C_thr u cos(phi) sin(theta)"),
                        (self.lat, "v_lat", "a_lat - C_thr u sin(phi)"),
                        (self.down, "v_down", "a_down + C_thr u cos(phi) cos(theta) - g")):
            rows.append(dict(axis=f.axis, x=x, y=y, parameter=f"C_{f.axis}", value=f.c, rmse=f.rmse))
        return rows


def fit_drag_lld(t, a_lld, v_lld, roll, pitch, u_thr, *, c_thr="hover", intercept: bool = True,
                 mask=None, hover=None, g: float = G, hover_kw=None) -> DragFit:
    """The Appendix B fit on lon/lat/down arrays (N x 3): ``c_thr`` is 'hover'
    (the paper), 'joint' (``fit_vertical``) or a number (given). ``mask``
    selects the samples used for the lines (e.g. airborne only); ``hover`` the
    hover samples (default :func:`hover_mask` with ``hover_kw``)."""
    t = np.asarray(t, float)
    a, v = np.asarray(a_lld, float), np.asarray(v_lld, float)
    roll, pitch, u_thr = (np.asarray(x, float) for x in (roll, pitch, u_thr))
    n = len(t)
    if not (a.shape == v.shape == (n, 3) and roll.shape == pitch.shape == u_thr.shape == (n,)):
        raise ValueError("need t, roll, pitch, u_thr of length N and accel, velocity of shape (N, 3)")
    sel = np.ones(n, bool) if mask is None else np.asarray(mask, bool)
    u_hover, n_hover = float("nan"), 0
    if isinstance(c_thr, str):
        if c_thr == "hover":
            if hover is None:
                hover = hover_mask(a, v, roll, pitch, float(np.median(np.diff(t))), **(hover_kw or {}))
            hm = np.asarray(hover, bool) & sel
            c_thr_value, u_hover = c_thr_from_hover(u_thr, roll, pitch, hm, g)
            n_hover = int(hm.sum())
        elif c_thr == "joint":
            c_thr_value = fit_vertical(a[sel, 2], v[sel, 2], u_thr[sel], roll[sel], pitch[sel], g)[0]
        else:
            raise ValueError("c_thr must be 'hover', 'joint' or a number")
        method = c_thr
    else:
        c_thr_value, method = float(c_thr), "given"
    xs, ys, zs = _thrust_terms(u_thr, roll, pitch)
    lon = fit_line(v[sel, 0], (a[:, 0] + c_thr_value * xs)[sel], "lon", intercept)
    lat = fit_line(v[sel, 1], (a[:, 1] - c_thr_value * ys)[sel], "lat", intercept)
    down = fit_line(v[sel, 2], (a[:, 2] + c_thr_value * zs - g)[sel], "down", intercept)
    return DragFit(c_thr=c_thr_value, c_thr_method=method, u_hover=u_hover, lon=lon, lat=lat, down=down,
                   n_hover=n_hover)


def fit_drag(t, accel_ned, vel_ned, roll, pitch, yaw, u_thr, *, wind_ned=None, **kw) -> DragFit:
    """Appendix B from NED log arrays: acceleration (gravity removed) and velocity
    (N x 3), Euler angles and u_thr (N). ``wind_ned`` (3 or N x 3, m/s): fit the
    horizontal drag on the air velocity instead of the inertial one. See
    :func:`fit_drag_lld` for the options."""
    yaw = np.asarray(yaw, float)
    v = np.array(vel_ned, dtype=float)
    a_lld = ned_to_lld(accel_ned, yaw)
    if wind_ned is not None:
        if kw.get("hover") is None and kw.get("c_thr", "hover") == "hover":   # hover: inertial speed ~ 0
            kw["hover"] = hover_mask(a_lld, v, roll, pitch, float(np.median(np.diff(t))),
                                     **(kw.get("hover_kw") or {}))
        w = np.broadcast_to(np.asarray(wind_ned, float), v.shape).copy()
        w[:, 2] = 0.0                    # Eq. 4: no vertical wind
        v = v - w
    return fit_drag_lld(t, a_lld, ned_to_lld(v, yaw), roll, pitch, u_thr, **kw)
