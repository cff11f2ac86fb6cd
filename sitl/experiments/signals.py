"""Signals the experiments share, computed from the simulator's ground truth."""
from __future__ import annotations

import numpy as np

from gcs_tools.tune.dragfit import ned_to_lld

AXES = ("lon", "lat", "down")


def true_accel_lld(truth: dict) -> tuple[np.ndarray, np.ndarray]:
    """(t, accel (n, 3) in lon/lat/down) from the truth log's velocity and heading."""
    t = truth["t"]
    return t, ned_to_lld(np.gradient(truth["vel"], t, axis=0), truth["euler"][:, 2])


def in_windows(t: np.ndarray, windows) -> np.ndarray:
    """Mask of the samples inside any (start, end) window."""
    mask = np.zeros(len(t), dtype=bool)
    for start, end in windows:
        mask |= (t >= start) & (t < end)
    return mask
