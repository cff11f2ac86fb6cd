"""What the property tests (tests/test_properties_*.py) share: the inputs the
control chain must survive, parameter stores drawn within their bounds, and a
snapshot of a piece's state to prove a refusal left it untouched."""
from __future__ import annotations

import math

from hypothesis import strategies as st

from fcc.finite import SAFE_MAGNITUDE
from fcc.params import ParamStore
from vocab.params import collect

NAN, INF = math.nan, math.inf
# finite of any magnitude: 0, -0, subnormals, 1e300, the largest float
FINITE = st.floats(allow_nan=False, allow_infinity=False)
# what the pieces must take without refusing anything: 90 orders of magnitude past anything physical
MODERATE = st.floats(-1e100, 1e100)
BAD = st.sampled_from((NAN, INF, -INF))
# any time step: 0, negative, 1e-12, 1e6, inf, NaN as well as the nominal ones
DT = st.one_of(st.sampled_from((0.004, 0.008, 0.02, 0.0, -0.004, 1e-12, 1e6, INF, NAN)), st.floats())
REFUSE_ABOVE = SAFE_MAGNITUDE   # finite inputs up to this are never refused


@st.composite
def param_values(draw, *groups):
    """A value for every parameter of ``groups``, anywhere within its bounds."""
    values = {}
    for p in collect(groups).values():
        v = draw(st.floats(p.min, p.max))
        values[p.name] = float(round(v)) if p.integer else v
    return values


def store(groups, values=(), base=()):
    """A ParamStore of ``groups``: defaults, then ``base`` (an airframe's), then ``values``."""
    table = collect(groups)
    return ParamStore(table, {**{k: v for k, v in dict(base).items() if k in table}, **dict(values)})


def _slots(obj):
    return [name for cls in type(obj).__mro__ for name in getattr(cls, "__slots__", ())]


# discrete coefficients cached for the last time step (PID, observer): a cache, not state
CACHES = frozenset(("_dt_in", "_dt", "_ai", "_bi", "_bd", "_f", "_k"))


def snapshot(obj, skip=()):
    """The state of ``obj`` as nested tuples of its attributes (slots and
    __dict__, recursing into member objects, tuples, lists; CACHES and the
    top-level names in ``skip`` left out); compare with same_state, so NaN
    equals NaN."""
    if isinstance(obj, (list, tuple)):
        return tuple(snapshot(v) for v in obj)
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    names = [n for n in _slots(obj) + sorted(getattr(obj, "__dict__", {})) if n not in CACHES and n not in skip]
    return tuple((n, snapshot(getattr(obj, n))) for n in names if hasattr(obj, n))


def same_state(a, b) -> bool:
    return repr(a) == repr(b)


def numbers(state, skip=()):
    """Every float in a snapshot, but those of attributes named in ``skip`` (at any depth)."""
    if isinstance(state, float):
        yield state
    elif isinstance(state, tuple):
        if len(state) == 2 and isinstance(state[0], str):
            if state[0] not in skip:
                yield from numbers(state[1], skip)
            return
        for v in state:
            yield from numbers(v, skip)


def all_finite(obj, skip=()) -> bool:
    """Every float of ``obj``'s state finite, except attributes named in ``skip``."""
    return all(map(math.isfinite, numbers(snapshot(obj), skip)))


def huge(*values) -> bool:
    """Some value beyond REFUSE_ABOVE: only then may a finite input be refused."""
    return any(abs(v) > REFUSE_ABOVE for v in values)


class Huge:
    """``seen(*inputs)``: whether these or any inputs before them were huge. A
    piece's state can be as large as what it took, so after one huge input
    even a small one may overflow (and be refused, state unchanged)."""

    def __init__(self):
        self.seen = False

    def __call__(self, *values) -> bool:
        self.seen = self.seen or huge(*values)
        return self.seen
