"""What the control chain does with numbers it cannot use.

Every piece of the control chain (mixer, PID, FL and FF-PID acceleration
controllers, attitude, position PD, guidance, estimators, observer) is
*total*: for any input it either returns finite outputs in its range, or
refuses the input *before touching its state*, so one bad sample never
poisons an integrator or a filter. A controller refuses by raising
:class:`NonFiniteInput`; an estimator rejects the sample instead (its
state unchanged, its ``rejected`` counter one up) and keeps its last
estimate. Refused are NaN and inf wherever they mean nothing (NaN set-point
components that mean "not controlled" are kept), and finite inputs so large
that the piece's arithmetic would overflow: a piece that has only ever been
given inputs up to SAFE_MAGNITUDE never refuses a finite one (after a larger
one its state may be as large, and a small input then overflow it). Which
check each piece makes is said in its docstring
("Totality"); the property tests (tests/test_properties_*.py) hold them to
it. To stay off the per-tick cost, a piece checks a few results (new state,
outputs) with one ``math.isfinite`` before it commits them rather than
every input; the controllers made of several PIDs, which must refuse before
the first of them moves, check the sum of squares of their inputs instead.

A raised NonFiniteInput is a task fault like any other: the scheduler
counts it and the FCC reacts (fcc/task_faults.py).

Time steps: each piece clamps ``dt`` into [DT_MIN, DT_MAX] itself, so it
is total whoever calls it (the scheduler modules pass their raw stamp
differences; a piece that caches coefficients per dt clamps only when it
recomputes them). A step longer
than DT_MAX is a gap in the loop (the IMU timeout is 0.1 s by default):
integrating across it as if the last input had held would wind integrators
up and throw filters far off, so it counts as DT_MAX (+inf too). Zero, negative and
NaN steps count as DT_MIN.
"""
from __future__ import annotations

import math

DT_MIN = 1e-6      # s
DT_MAX = 0.5       # s
SAFE_MAGNITUDE = 1e150  # finite inputs up to this are never refused (90 orders above anything physical)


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
