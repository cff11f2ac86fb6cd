"""Seed 000's gain-schedule design (Rademakers et al., "Modelling and gain scheduled control of a tailless
fighter"), for any fixed-wing vehicle file: trim points, LQR per point, the complex stability radius, the
balls it allows and the regular grid they size, gains blended by inverse distance.

The longitudinal model (the paper's Eq. 30, body axes, v = p = r = 0, wings level): x = [theta, u, w, q],
u = [T, delta] -- the thrust (N) and the pitch control (rad: the elevator here; the paper's nozzle pitch
angle on its thrust-vectoring fighter) --

    theta' = q,  u' = X/m - g sin(theta) - q w,  w' = Z/m + g cos(theta) + q u,  q' = M / Iyy

with the forces and moment of vocab/aero.py (seed 001's stability-axis coefficients, shared with the
simulator) at a fixed altitude (the paper holds the density fixed). The pitch control is the elevator
(the thrust along body x), or on a vehicle with ``[nozzles]`` the nozzles' pitch angle p_n, both
engines alike as the paper takes them: the thrust (T cos p_n, 0, -T sin p_n) at the exits x_n behind
the CG, its moment x_n T sin p_n (the paper's Eq. 30: T sin p_n X_CG).

- **Operating points** (Eq. 31): at scheduling point gamma = (u, w), the inputs (and, with
  ``free_theta``, the pitch angle) minimising the residual accelerations |(u', w', q')|^2 (scipy). The
  paper holds theta fixed too: then only two unknowns meet three equations, the point is no
  equilibrium, and the residual -- its Table 1 -- is what a controller designed there must fight: the
  steady-state error it reports. With theta free the points are true trims.
- **LQR** per point (python-control ``lqr``, Eq. 26-28) on the Jacobians (central differences); and
  (ours, to remove the steady-state error) the LQR of the state augmented with the integrals of the
  theta and u errors, each integral weighted as a STATE_SCALE error held INTEGRAL_S. Not u and w, the
  scheduling variables: on the fighter at 150 m/s the integral of w is all but uncontrollable (a
  closed-loop pole at -0.004/s whatever the weights) -- w is the angle of attack, and a true trim's
  pitch moves 1.25 rad per m/s of it; at a true trim fixing theta and u fixes w too.
- **Stability radius** (Eq. 9-12): r_c = 1 / ||H (sI - A_cl)^-1 E||_inf, an unstructured perturbation of
  the closed loop measured in the states' units (E = S, H = S^-1, S = diag(STATE_SCALE): our choice; the
  scan lost the paper's E and H -- with E = H = I the radian and m/s entries mixed and the balls shrank
  to 1.5 cm/s), by python-control's H-infinity norm.
- **Balls** (Sec. 3.4): gain K_i keeps the loop stable at gamma while r(gamma) = ||(A_i - B_i K_i) -
  (A_gamma - B_gamma K_i)||_2 < r_c(gamma_i); the radius alpha along each of 8 directions in the (u, w)
  plane is where r reaches r_c (bisection), scaled by ``scale`` = (du, dw) (m/s) to compare the axes.
- **Grid**: squares of the smallest alpha's size (its side alpha sqrt 2, inside the ball) fill the
  envelope; their centres are the operating points.
- **Blending** (Eq. 33): at gamma, the gains and trim inputs of the grid's points by inverse distance
  (vocab/gain_schedule.py: over the cell's four corners), exact at a point.

The schedule is written in vocab/gain_schedule.py's format, the file the FCC's gain-scheduled
controller loads (fcc/fixedwing/gain_scheduled.py).
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import control as ct
import numpy as np
from scipy.optimize import least_squares

from vocab.aero import COEFFICIENTS, Geometry, forces_and_moments
from vocab.atmosphere import air, gravity
from vocab.gain_schedule import GainSchedule

STEP = 1e-5
DIRECTIONS = 8


@dataclass(frozen=True)
class Longitudinal:
    """What the design needs of a vehicle: mass, Iyy, geometry, coefficients, thrust, the pitch control's
    limit, at ``altitude`` m."""
    name: str
    mass: float
    iyy: float
    geometry: Geometry
    aero: dict
    max_thrust: float
    delta_max: float
    altitude: float
    nozzle_x: float | None = None     # the nozzles' exits (body x, m): the pitch control is their angle

    @property
    def rho(self) -> float:
        return air(self.altitude).density

    @property
    def g(self) -> float:
        return gravity(self.altitude)


def load(path, altitude: float = 1000.0, pitch_input: str | None = None) -> Longitudinal:
    """A fixed-wing vehicle file (sim_bridge/vehicles/*.toml: [mass], [geometry], [aero], [thrust], an
    elevator or elevons, and maybe [nozzles]) as a longitudinal model; ``pitch_input`` "elevator" or
    "nozzle" (default: the nozzles where there are any); ValueError for anything else."""
    path = Path(path)
    try:
        d = tomllib.loads(path.read_text())
        m, geo, surfaces = d["mass"], d["geometry"], d["surfaces"]
        nozzle = (pitch_input or ("nozzle" if "nozzles" in d else "elevator")) == "nozzle"
        if nozzle and "nozzles" not in d:
            raise ValueError(f"{path}: no [nozzles] for a nozzle pitch input")
        limit = d["nozzles"]["max_deg"] if nozzle else surfaces.get("elevator", surfaces.get("elevon_left"))["max_deg"]
        return Longitudinal(d.get("name", path.stem), float(m["mass_kg"]), float(m["iyy_kg_m2"]),
                            Geometry(float(geo["span_m"]), float(geo["chord_m"]), float(geo["area_m2"])),
                            {k: float(d["aero"].get(k, 0.0)) for k in COEFFICIENTS}, float(d["thrust"]["max_n"]),
                            math.radians(float(limit)), float(altitude),
                            float(d["nozzles"]["x_m"]) if nozzle else None)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a fixed-wing vehicle file with an elevator (missing {exc})") from None


def derivative(v: Longitudinal, x, u) -> np.ndarray:
    """Eq. 30: d/dt [theta, u, w, q] for inputs [T, delta]."""
    theta, ub, wb, q = x
    thrust, delta = u
    vectoring = v.nozzle_x is not None
    fx, _, fz, _, my, _ = forces_and_moments(v.aero, v.geometry, (ub, 0.0, wb), (0.0, q, 0.0),
                                             (0.0, 0.0 if vectoring else delta, 0.0), v.rho)
    if vectoring:
        fx, fz, my = fx + thrust * math.cos(delta), fz - thrust * math.sin(delta), my + v.nozzle_x * thrust * math.sin(
            delta)
    else:
        fx += thrust
    g = v.g
    return np.array([q, fx / v.mass - g * math.sin(theta) - q * wb,
                     fz / v.mass + g * math.cos(theta) + q * ub, my / v.iyy])


@dataclass(frozen=True)
class Point:
    """An operating point: gamma = (u, w), the trim state and inputs, the residual accelerations, the
    Jacobians, the LQR gain and the stability radius."""
    gamma: tuple
    x: np.ndarray
    u: np.ndarray
    residual: np.ndarray          # (u', w', q') at the trim, m/s^2 and rad/s^2
    a: np.ndarray
    b: np.ndarray
    k: np.ndarray
    r_c: float
    k_x: np.ndarray               # the law with integral action: u = U - K_x (x - x_des) - K_I xi
    k_i: np.ndarray


def level(v: Longitudinal, speed: float):
    """The (u, w) of wings-level, level flight at airspeed ``speed``: the nominal point for a schedule."""
    def res(z):
        w, t, de = z
        return derivative(v, (math.atan2(w, speed), speed, w, 0.0), (t * v.max_thrust, de))[1:]
    sol = least_squares(res, [0.02 * speed, 0.3, 0.0], bounds=([-speed, 0.0, -v.delta_max], [speed, 1.0, v.delta_max]),
                        xtol=1e-12, ftol=1e-12, gtol=1e-12)
    return speed, float(sol.x[0])


def trim(v: Longitudinal, gamma, theta: float | None = None):
    """(x, u, residual) at gamma = (u, w): T and delta (and theta unless given) minimising |(u', w', q')|."""
    ub, wb = gamma
    def res(z):
        th = theta if theta is not None else z[2]
        d = derivative(v, (th, ub, wb, 0.0), (z[0] * v.max_thrust, z[1]))
        return d[1:]
    z0 = [0.3, 0.0] + ([] if theta is not None else [math.atan2(wb, ub)])
    lo = [0.0, -v.delta_max] + ([] if theta is not None else [-1.0])
    hi = [1.0, v.delta_max] + ([] if theta is not None else [1.0])
    sol = least_squares(res, z0, bounds=(lo, hi), xtol=1e-12, ftol=1e-12, gtol=1e-12)
    th = theta if theta is not None else sol.x[2]
    return np.array([th, ub, wb, 0.0]), np.array([sol.x[0] * v.max_thrust, sol.x[1]]), res(sol.x)


def jacobians(v: Longitudinal, x, u):
    """(A, B) by central differences, the inputs scaled: T in units of max_thrust... kept in N and rad."""
    def col(f, z, i, h):
        zp, zm = np.array(z, float), np.array(z, float)
        zp[i] += h
        zm[i] -= h
        return (f(zp) - f(zm)) / (2 * h)
    a = np.column_stack([col(lambda z: derivative(v, z, u), x, i, STEP * max(1.0, abs(x[i]))) for i in range(4)])
    b = np.column_stack([col(lambda z: derivative(v, x, z), u, i, STEP * max(1.0, abs(u[i]))) for i in range(2)])
    return a, b


STATE_SCALE = (0.05, 1.0, 1.0, 0.05)      # rad, m/s, m/s, rad/s: a state deviation of 'one unit'
INTEGRAL_S = 2.0                          # the integral states' unit: one STATE_SCALE of error held this long
INTEGRATED = (0, 1)                       # theta and u


def weights(v: Longitudinal):
    """Bryson's rule (ours: the paper's Q and R are lost): each state over STATE_SCALE, the thrust over a
    tenth of its maximum, the pitch control over a tenth of its limit, squared."""
    return (np.diag([1.0 / s ** 2 for s in STATE_SCALE]),
            np.diag([1.0 / (0.1 * v.max_thrust) ** 2, 1.0 / (0.1 * v.delta_max) ** 2]))


def design_point(v: Longitudinal, gamma, theta: float | None = None) -> Point:
    x, u, residual = trim(v, gamma, theta)
    a, b = jacobians(v, x, u)
    q, r = weights(v)
    k, _, _ = ct.lqr(a, b, q, r)
    r_c = stability_radius(a - b @ k)
    k_x, k_i = integral_gains(a, b, q, r)
    return Point(tuple(gamma), x, u, residual, a, b, np.asarray(k), r_c, k_x, k_i)


def integral_gains(a, b, q, r):
    """(K_x, K_I): LQR of [x; xi], xi' = (theta - theta_des, u - u_des) (ours: the paper has no integral action)."""
    c = np.zeros((2, 4))
    c[0, INTEGRATED[0]] = c[1, INTEGRATED[1]] = 1.0
    a_aug = np.block([[a, np.zeros((4, 2))], [c, np.zeros((2, 2))]])
    b_aug = np.vstack([b, np.zeros((2, 2))])
    q_i = np.diag([1.0 / (STATE_SCALE[i] * INTEGRAL_S) ** 2 for i in INTEGRATED])
    q_aug = np.block([[q, np.zeros((4, 2))], [np.zeros((2, 4)), q_i]])
    k, _, _ = ct.lqr(a_aug, b_aug, q_aug, r)
    k = np.asarray(k)
    return k[:, :4], k[:, 4:]


S = np.diag(STATE_SCALE)
S_INV = np.diag([1.0 / s for s in STATE_SCALE])


def stability_radius(a_cl) -> float:
    """r_c = 1 / ||H (sI - A_cl)^-1 E||_inf with E = S, H = S^-1 (S = diag(STATE_SCALE): a perturbation
    measured in the states' own units, ours); 0 for an unstable loop."""
    if np.any(np.linalg.eigvals(a_cl).real >= 0.0):
        return 0.0
    n = a_cl.shape[0]
    return 1.0 / float(ct.norm(ct.ss(a_cl, S, S_INV, np.zeros((n, n))), p="inf"))


def perturbation(v: Longitudinal, p: Point, gamma, theta: float | None = None) -> float:
    """r(gamma) = ||S^-1 ((A_i - B_i K_i) - (A_gamma - B_gamma K_i)) S||_2 (Sec. 3.4, scaled as r_c)."""
    x, u, _ = trim(v, gamma, theta)
    a, b = jacobians(v, x, u)
    return float(np.linalg.norm(S_INV @ ((p.a - p.b @ p.k) - (a - b @ p.k)) @ S, 2))


def ball(v: Longitudinal, p: Point, scale=(1.0, 1.0), theta: float | None = None, reach: float = 50.0):
    """alpha along each of DIRECTIONS directions (in units of ``scale``): where r(gamma) reaches r_c."""
    out = []
    for k in range(DIRECTIONS):
        ang = 2 * math.pi * k / DIRECTIONS
        d = np.array([math.cos(ang) * scale[0], math.sin(ang) * scale[1]])
        lo, hi = 0.0, reach
        if perturbation(v, p, np.add(p.gamma, hi * d), theta) < p.r_c:
            out.append(hi)
            continue
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if perturbation(v, p, np.add(p.gamma, mid * d), theta) < p.r_c else (lo, mid)
        out.append(lo)
    return np.array(out)


@dataclass
class Schedule:
    """A design: the schedule (vocab.gain_schedule, what the FCC loads), its points as designed, and the
    nominal point's ball (its radius in each of the 8 directions)."""
    table: GainSchedule
    points: list
    nominal_alpha: np.ndarray

    def as_dict(self) -> dict:
        return {**self.table.as_dict(), "nominal_alpha": [float(a) for a in self.nominal_alpha]}


def _table(v: Longitudinal, points: list, us, ws, free_theta: bool, nominal, scale) -> GainSchedule:
    def grid(fn):
        return np.array([fn(p) for p in points], float).reshape((len(us), len(ws)) + np.shape(fn(points[0])))
    return GainSchedule(v.name, v.altitude, free_theta, tuple(nominal), tuple(scale), tuple(us), tuple(ws),
                        grid(lambda p: p.x), grid(lambda p: p.u), grid(lambda p: p.k), grid(lambda p: p.k_x),
                        grid(lambda p: p.k_i), grid(lambda p: p.residual), grid(lambda p: p.r_c))


def design(v: Longitudinal, nominal, u_range, w_range, free_theta: bool = False, scale=(1.0, 1.0)) -> Schedule:
    """The schedule over the envelope u_range x w_range (m/s) about the ``nominal`` (u, w) operating point.
    Without ``free_theta`` every point's pitch is the nominal trim's (the paper's choice)."""
    x0, _, _ = trim(v, nominal)
    theta = None if free_theta else float(x0[0])
    p0 = design_point(v, nominal, theta)
    alpha = ball(v, p0, scale, theta)
    side = float(alpha.min()) * math.sqrt(2.0)       # a square inside the smallest ball
    us = _axis(u_range, side * scale[0], nominal[0])
    ws = _axis(w_range, side * scale[1], nominal[1])
    points = [_design_at(v, (uu, ww), theta) for uu in us for ww in ws]
    return Schedule(_table(v, points, us, ws, free_theta, nominal, scale), points, alpha)


def _design_at(v: Longitudinal, gamma, theta) -> Point:
    try:
        return design_point(v, gamma, theta)
    except ValueError as exc:        # numpy's LinAlgError too: a loop on its stability boundary
        _, _, residual = trim(v, gamma, theta)
        raise ValueError(f"operating point u {gamma[0]:.4f}, w {gamma[1]:.4f} m/s (residual accelerations "
                         f"{np.abs(residual).max():.3g}): {exc}") from None


def _axis(bounds, step: float, centre: float):
    """Grid values over [lo, hi] spaced ``step``, through ``centre``."""
    lo, hi = bounds
    if step <= 0.0:
        raise ValueError("the smallest ball has no size: the nominal loop is not robust to any change")
    n_lo, n_hi = int(math.floor((centre - lo) / step)), int(math.floor((hi - centre) / step))
    return [centre + k * step for k in range(-n_lo, n_hi + 1)]


def plot(s: Schedule, path) -> str:
    """The paper's Figs. 5-7 from the design: the grid's points over (u, w) coloured by their residual
    acceleration (left) and by their complex stability radius r_c (right, Fig. 6), with the nominal
    point's ball -- its 8 radii (Fig. 5) -- whose smallest sized the grid (Fig. 7)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(13, 5), sharey=True)
    g = np.array([p.gamma for p in s.points])
    centre, scale = s.table.nominal, s.table.scale
    ang = np.linspace(0, 2 * math.pi, DIRECTIONS, endpoint=False)
    r = np.append(s.nominal_alpha, s.nominal_alpha[0])
    a = np.append(ang, ang[0])
    for ax, values, label in ((axes[0], [float(np.abs(p.residual).max()) for p in s.points],
                               "largest residual acceleration at the point"),
                              (axes[1], [p.r_c for p in s.points], "complex stability radius r_c (Fig. 6)")):
        sc = ax.scatter(g[:, 0], g[:, 1], c=values, cmap="viridis", s=12)
        fig.colorbar(sc, ax=ax, label=label)
        ax.plot(centre[0] + r * np.cos(a) * scale[0], centre[1] + r * np.sin(a) * scale[1], "r-",
                label="the nominal gain's ball (8 radii, Fig. 5)")
        ax.set(xlabel="u (m/s)")
    axes[0].set(ylabel="w (m/s)", title=f"{s.table.vehicle}: operating points (Fig. 7's grid)")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return str(path)
