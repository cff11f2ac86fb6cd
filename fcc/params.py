"""Parameter definitions and the parameter store.

Every gain, rate, threshold and failsafe setting of the FCC is a named
parameter (MAVLink limits names to 16 characters). Each module declares its
parameters next to the code that uses them, as a module-level ``PARAMS``
tuple of vocab.params.Param; vocab.params.collect gathers them into one
table, which ground tools read from vocab/fcc_parameters.json.

Airframe files (``fcc/airframes/*.toml``) override defaults per vehicle, the
way PX4 airframe scripts do; a per-instance file on disk overrides both.
"""
from __future__ import annotations

import json
import os
import sys
import tempfile
from typing import Mapping

from vocab.params import Param


class ParamStore(Mapping[str, float]):
    """Current parameter values, validated against their definitions.

    Reads are plain dict lookups (cheap enough for configure-time use; hot
    paths copy the values they need into attributes in ``configure``).
    ``path`` is the per-instance file the values persist to (atomically:
    temp file + rename, so a kill never leaves half a file). Only values a
    ground station stored (``set(..., persist=True)``) and those loaded from
    the file are written back: airframe defaults and per-run overrides stay
    out of it, so a later airframe change is not masked by a stale copy.
    """

    def __init__(self, table: Mapping[str, Param], overrides: Mapping[str, float] | None = None,
                 path: str | None = None):
        self.table = dict(sorted(table.items()))
        self._values = {name: p.default for name, p in self.table.items()}
        self._stored: dict[str, float] = {}
        self.path = path
        self._listeners = []
        for name, value in (overrides or {}).items():
            self._values[name] = self._definition(name).check(value)
        if path and os.path.exists(path):
            self._load(path)

    def _definition(self, name: str) -> Param:
        try:
            return self.table[name]
        except KeyError:
            raise KeyError(f"unknown parameter {name!r}") from None

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def __iter__(self):
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def index(self, name: str) -> int:
        return list(self._values).index(name)

    def on_change(self, callback) -> None:
        """Register ``callback(store, name)`` run after each accepted set."""
        self._listeners.append(callback)

    def set(self, name: str, value: float, persist: bool = True) -> float:
        """Validate, apply and (with ``persist``) store a value.

        Raises KeyError/ValueError when refused -- also when a listener
        (a module's ``configure``) rejects the value, which is then rolled
        back so the modules keep a consistent configuration. Raises OSError
        when the value is applied but could not be written to disk."""
        value = self._definition(name).check(value)
        old = self._values[name]
        self._values[name] = value
        try:
            self._notify(name)
        except (ValueError, ArithmeticError) as exc:
            self._values[name] = old
            self._notify(name)
            raise ValueError(f"{name}={value:g} rejected: {exc}") from exc
        if persist and self.path:
            self._stored[name] = value
            self.save()
        return value

    def _notify(self, name: str) -> None:
        for callback in self._listeners:
            callback(self, name)

    def save(self) -> None:
        folder = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".params-", suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as f:
                json.dump(self._stored, f, indent=1, sort_keys=True)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            os.unlink(tmp)  # e.g. disk full: no stray temp files next to the real one
            raise

    def _load(self, path: str) -> None:
        """Apply the stored values; a damaged file or entry never stops the FCC.

        The file is written by the FCC, but it may be truncated by a full
        disk, edited by hand, or left by a build with other parameters or
        bounds: each bad entry is skipped (that parameter keeps its default)
        with a warning on stderr, which lands in the run's fcc.log. A file
        that cannot be read at all is renamed to ``.bad`` so that the next
        save does not destroy what it held."""
        try:
            with open(path) as f:
                stored = json.load(f)
            if not isinstance(stored, dict):
                raise ValueError(f"a JSON {type(stored).__name__}, not an object of NAME: value")
        except (OSError, ValueError, RecursionError) as exc:  # ValueError: bad JSON or UTF-8
            _warn(f"{path}: unreadable ({exc}); every parameter keeps its default{_set_aside(path)}")
            return
        for name, value in stored.items():
            try:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ValueError(f"{value!r} is not a number")
                self._values[name] = self._stored[name] = self._definition(name).check(value)
            except (KeyError, ValueError, OverflowError) as exc:
                _warn(f"{path}: entry {name!r} skipped: {exc.args[0]}")


def _set_aside(path: str) -> str:
    """Keep a damaged file for inspection (the next save would overwrite it)."""
    try:
        os.replace(path, path + ".bad")
    except OSError:
        return ""
    return f"; kept as {path}.bad"


def _warn(text: str) -> None:
    print(f"fcc: warning: {text}", file=sys.stderr, flush=True)
