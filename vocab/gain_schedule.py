"""Seed 000's gain schedule as a file: what ``gcs design gainsched`` writes (gcs_tools/design/gainsched.py)
and the FCC's gain-scheduled controller loads (fcc/fixedwing/gain_scheduled.py), with its blending.

A schedule is a regular grid of operating points over the scheduling variables gamma = (u, w), the
body-axes forward and downward airspeeds (m/s), at one altitude. Each point carries its trim state
x_i = (theta, u, w, q), its trim inputs U_i = (T N, delta rad), the residual accelerations
(u', w', q') left at that trim (the paper's Table 1: zero at a true equilibrium), the LQR gain K_i
(2 x 4, u = U - K (x - x_des), Eq. 34) and, for a law with integral action, the gain of the LQR
designed on the state augmented with the integrals of the theta and u errors: K_x,i (2 x 4) and
K_I,i (2 x 2), u = U - K_x (x - x_des) - K_I xi, xi' = (theta - theta_des, u - u_des).

Blending (Eq. 33, with a change of ours): the paper weights all of its 25 points by inverse distance.
Over a grid of a thousand points that sum is nearly the mean of them all, so here the weights are
1 / d^2 over the four corners of the grid cell that holds gamma (d in the schedule's ``scale``
units), exact at a point. Outside the grid, gamma is first moved onto its edge: the schedule does
not extrapolate.

The file is JSON: ``format`` FORMAT, ``vehicle``, ``altitude_m``, ``free_theta`` (true trims, or the
paper's pitch held at the nominal trim's), ``nominal`` (u, w), ``scale_mps``, the axes ``u`` and
``w``, and ``points`` in u-major order (w varying fastest), each with ``u``, ``w``, ``theta``,
``thrust_n``, ``delta_rad``, ``residual``, ``k``, ``k_x``, ``k_i`` and ``r_c``.
"""
from __future__ import annotations

import bisect
import json
import math
from dataclasses import dataclass

import numpy as np

FORMAT = "pysitl-gain-schedule/1"


@dataclass(frozen=True)
class GainSchedule:
    vehicle: str
    altitude: float
    free_theta: bool
    nominal: tuple
    scale: tuple
    u: tuple                  # the grid's axes (m/s), ascending
    w: tuple
    x: np.ndarray             # (nu, nw, 4): theta, u, w, q at each point
    inputs: np.ndarray        # (nu, nw, 2): T (N), delta (rad)
    k: np.ndarray             # (nu, nw, 2, 4)
    k_x: np.ndarray           # (nu, nw, 2, 4)
    k_i: np.ndarray           # (nu, nw, 2, 2)
    residual: np.ndarray      # (nu, nw, 3)
    r_c: np.ndarray           # (nu, nw): each point's complex stability radius (the design's)

    def weights(self, gamma):
        """[((i, j), weight)] of the points that blend at gamma = (u, w): Eq. 33 over the cell's corners."""
        cu, cw = min(max(gamma[0], self.u[0]), self.u[-1]), min(max(gamma[1], self.w[0]), self.w[-1])
        corners = [(i, j) for i in _cell(self.u, cu) for j in _cell(self.w, cw)]
        dist = [math.hypot((cu - self.u[i]) / self.scale[0], (cw - self.w[j]) / self.scale[1]) for i, j in corners]
        near = min(range(len(corners)), key=dist.__getitem__)
        if dist[near] < 1e-12:
            return [(corners[near], 1.0)]
        inv = [1.0 / (d * d) for d in dist]
        total = sum(inv)
        return [(c, v / total) for c, v in zip(corners, inv)]

    def blend(self, gamma, integral: bool = False):
        """(K, U, x_trim) at gamma; with ``integral`` K is (K_x, K_I) of the law with integral action."""
        wts = self.weights(gamma)

        def mix(table):
            return sum(wt * table[i, j] for (i, j), wt in wts)
        k = (mix(self.k_x), mix(self.k_i)) if integral else mix(self.k)
        return k, mix(self.inputs), mix(self.x)

    def as_dict(self) -> dict:
        nu, nw = len(self.u), len(self.w)
        points = [{"u": self.u[i], "w": self.w[j], "theta": float(self.x[i, j, 0]),
                   "thrust_n": float(self.inputs[i, j, 0]), "delta_rad": float(self.inputs[i, j, 1]),
                   "residual": self.residual[i, j].tolist(), "k": self.k[i, j].tolist(),
                   "k_x": self.k_x[i, j].tolist(), "k_i": self.k_i[i, j].tolist(), "r_c": float(self.r_c[i, j])}
                  for i in range(nu) for j in range(nw)]
        return {"format": FORMAT, "vehicle": self.vehicle, "altitude_m": self.altitude,
                "free_theta": self.free_theta, "nominal": list(self.nominal), "scale_mps": list(self.scale),
                "u": list(self.u), "w": list(self.w), "points": points}


def _cell(axis, value) -> tuple:
    """The indices of the axis values either side of ``value`` (one index on a one-point axis)."""
    if len(axis) == 1:
        return (0,)
    i = min(max(bisect.bisect_right(axis, value) - 1, 0), len(axis) - 2)
    return (i, i + 1)


def from_dict(doc: dict, where: str = "schedule") -> GainSchedule:
    """A GainSchedule from a parsed file; ValueError naming ``where`` and what is wrong."""
    try:
        if doc.get("format") != FORMAT:
            raise ValueError(f"format {doc.get('format')!r}, expected {FORMAT!r}")
        us, ws = tuple(map(float, doc["u"])), tuple(map(float, doc["w"]))
        if not us or not ws or list(us) != sorted(set(us)) or list(ws) != sorted(set(ws)):
            raise ValueError("the axes u and w must be ascending and not empty")
        pts = doc["points"]
        if len(pts) != len(us) * len(ws):
            raise ValueError(f"{len(pts)} points for a {len(us)} x {len(ws)} grid")
        shape = (len(us), len(ws))

        def table(fn, tail):
            a = np.array([fn(p) for p in pts], float).reshape(shape + tail)
            if not np.all(np.isfinite(a)):
                raise ValueError("a point has a value that is not a finite number")
            return a
        return GainSchedule(str(doc["vehicle"]), float(doc["altitude_m"]), bool(doc["free_theta"]),
                            tuple(map(float, doc["nominal"])), tuple(map(float, doc["scale_mps"])), us, ws,
                            table(lambda p: (p["theta"], p["u"], p["w"], 0.0), (4,)),
                            table(lambda p: (p["thrust_n"], p["delta_rad"]), (2,)),
                            table(lambda p: p["k"], (2, 4)), table(lambda p: p["k_x"], (2, 4)),
                            table(lambda p: p["k_i"], (2, 2)), table(lambda p: p["residual"], (3,)),
                            table(lambda p: p["r_c"], ()))
    except (KeyError, TypeError, IndexError) as exc:
        raise ValueError(f"{where}: not a gain schedule (missing or malformed {exc})") from None
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def load(path) -> GainSchedule:
    try:
        with open(path) as f:
            doc = json.load(f)
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    return from_dict(doc, str(path))
