"""Signals the experiments share, computed from the simulator's ground truth."""
from __future__ import annotations

import numpy as np

AXES = ("lon", "lat", "down")


def true_accel_lld(truth: dict) -> tuple[np.ndarray, np.ndarray]:
    """(t, accel (n, 3) in lon/lat/down) from the truth log's velocity and heading."""
    t, vel, yaw = truth["t"], truth["vel"], truth["euler"][:, 2]
    a = np.gradient(vel, t, axis=0)
    c, s = np.cos(yaw), np.sin(yaw)
    return t, np.stack([c * a[:, 0] + s * a[:, 1], -s * a[:, 0] + c * a[:, 1], a[:, 2]], axis=1)


def in_windows(t: np.ndarray, windows) -> np.ndarray:
    """Mask of the samples inside any (start, end) window."""
    mask = np.zeros(len(t), dtype=bool)
    for start, end in windows:
        mask |= (t >= start) & (t < end)
    return mask
