"""Typed, checked access to one table of configuration (parsed TOML or JSON).

Vehicle files, battery overrides, fault lists and scenario files all read
their tables through :class:`Table`, so every error has one shape::

    <source>: <where><key>: <why>        e.g.  quad_x.toml: [motor] tau_up_s: -1 must be > 0

``source`` is the file (or another name for where the data came from),
``where`` the table's place in it (``"[battery] "``, ``"[[faults]] 2 "``).
A key read with a ``default`` is optional; without one it is required.
:meth:`Table.done` rejects keys nobody read (typos).
"""
from __future__ import annotations

import math

REQUIRED = object()


def is_number(value) -> bool:
    """A finite int or float (bool excluded)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


class Table:
    """One table; each accessor checks a key's type and range and records it as used."""

    def __init__(self, data: dict, where: str, source):
        self.data, self.where, self.source = data, where, source
        self.used: set[str] = set()

    def fail(self, key: str, why: str):
        raise ValueError(f"{self.source}: {self.where}{key}: {why}")

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, default=REQUIRED):
        self.used.add(key)
        if key in self.data:
            return self.data[key]
        if default is REQUIRED:
            self.fail(key, "missing")
        return default

    def _absent(self, key: str, default) -> bool:
        """True when an optional key is not given (the caller then returns ``default`` unchecked)."""
        self.used.add(key)
        return key not in self.data and default is not REQUIRED

    def number(self, key: str, positive: bool = True, *, default=REQUIRED, maximum: float | None = None,
               signed: bool = False) -> float:
        """A finite number: > 0 (``positive``), >= 0, or any sign (``signed``); at most ``maximum``."""
        if self._absent(key, default):
            return default
        value = self.get(key)
        if not is_number(value):
            self.fail(key, f"expected a finite number, got {value!r}")
        if not signed and (value < 0 or (positive and value == 0)):
            self.fail(key, f"{value!r} must be {'> 0' if positive else '>= 0'}")
        if maximum is not None and value > maximum:
            self.fail(key, f"{value!r} must be <= {maximum}")
        return float(value)

    def integer(self, key: str, *, default=REQUIRED, minimum: int | None = None,
                maximum: int | None = None) -> int:
        if self._absent(key, default):
            return default
        value = self.get(key)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"expected an integer, got {value!r}")
        if minimum is not None and value < minimum:
            self.fail(key, f"{value!r} must be >= {minimum}")
        if maximum is not None and value > maximum:
            self.fail(key, f"{value!r} must be <= {maximum}")
        return value

    def boolean(self, key: str, *, default=REQUIRED) -> bool:
        if self._absent(key, default):
            return default
        value = self.get(key)
        if not isinstance(value, bool):
            self.fail(key, f"expected true or false, got {value!r}")
        return value

    def string(self, key: str, *, default=REQUIRED, choices=None) -> str:
        if self._absent(key, default):
            return default
        value = self.get(key)
        if not isinstance(value, str):
            self.fail(key, f"expected a string, got {value!r}")
        if choices is not None and value not in choices:
            self.fail(key, f"{value!r} is not one of {', '.join(choices)}")
        return value

    def vector(self, key: str, n: int = 3, positive: bool = False) -> tuple[float, ...]:
        value = self.get(key)
        ok = isinstance(value, list) and len(value) == n and all(is_number(v) for v in value)
        if not ok or (positive and min(value) <= 0):
            self.fail(key, f"expected {n} {'positive ' if positive else ''}numbers, got {value!r}")
        return tuple(float(v) for v in value)

    def numbers(self, key: str, *, default=REQUIRED) -> tuple[float, ...]:
        """A non-empty list of positive finite numbers, any length."""
        if self._absent(key, default):
            return default
        value = self.get(key)
        if not (isinstance(value, list) and value and all(is_number(v) and v > 0 for v in value)):
            self.fail(key, f"expected a list of positive numbers, got {value!r}")
        return tuple(float(v) for v in value)

    def strings(self, key: str, choices, *, default=REQUIRED) -> tuple[str, ...]:
        """A non-empty list of distinct strings, each one of ``choices``."""
        if self._absent(key, default):
            return default
        value = self.get(key)
        if not (isinstance(value, list) and value and len(set(value)) == len(value)
                and all(v in choices for v in value)):
            self.fail(key, f"expected a list of distinct values from {', '.join(choices)}, got {value!r}")
        return tuple(value)

    def table(self, key: str, optional: bool = False) -> "Table":
        """A sub-table; with ``optional`` a missing one reads as empty."""
        value = self.get(key, {} if optional else REQUIRED)
        if not isinstance(value, dict):
            self.fail(key, "expected a table")
        return Table(value, f"[{key}] ", self.source)

    def done(self):
        extra = sorted(set(self.data) - self.used)
        if extra:
            self.fail(extra[0], "unknown field")
