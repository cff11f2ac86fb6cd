"""What the control chain does with numbers it cannot use.

Every piece of the control chain (mixer, PID, FL and FF-PID acceleration
controllers, attitude, position PD, guidance, estimators, observer) is
*total*: for any input it either returns finite outputs in its range, or
raises :class:`NonFiniteInput` *before touching its state*, so one bad
sample never poisons an integrator or a filter. Which inputs are refused,
and which are clamped instead, is said in each piece's docstring; the
property tests (tests/test_properties_*.py) hold them to it.

A raised NonFiniteInput is a task fault like any other: the scheduler
counts it and the FCC reacts (fcc/task_faults.py).

Time steps: a piece clamps ``dt`` into [DT_MIN, DT_MAX]. A step longer
than DT_MAX is a gap in the loop (the IMU timeout is 0.1 s by default):
integrating across it as if the last input had held would wind integrators
up and throw filters far off, so it counts as DT_MAX (+inf too). Zero, negative and
NaN steps count as DT_MIN.
"""
from __future__ import annotations

import math

DT_MIN = 1e-6      # s
DT_MAX = 0.5       # s


class NonFiniteInput(ValueError):
    """A piece of the control chain got NaN or inf (or overflowed) and refused it."""


def clamp_dt(dt: float) -> float:
    """``dt`` into [DT_MIN, DT_MAX]; NaN and non-positive give DT_MIN."""
    if dt > DT_MAX:
        return DT_MAX
    return dt if dt > DT_MIN else DT_MIN


def require_finite(where: str, *values: float) -> None:
    """Raise NonFiniteInput naming ``where`` unless every value is finite."""
    for v in values:
        if not math.isfinite(v):
            raise NonFiniteInput(f"{where}: non-finite value {v!r}")
