"""The ``--speed`` every program takes: how simulated time is paced against the wall clock."""
from __future__ import annotations

import argparse


def parse_speed(text: str) -> float:
    """'max' (free-running) -> 0, otherwise a positive real-time factor."""
    if text == "max":
        return 0.0
    value = float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError("speed must be > 0 or 'max'")
    return value
