"""Parameter declarations, and the FCC's parameter table as ground tools read it.

A :class:`Param` is one named parameter with its default, bounds, type and
meaning; the FCC's modules declare theirs (``PARAMS`` tuples) and
:func:`collect` joins them. The same table is shipped as JSON,
vocab/fcc_parameters.json -- written by ``python -m fcc --param-metadata``,
checked against the code by tests/test_param_metadata.py -- so tools that
write or check parameter files know the FCC's parameters without importing
it, as QGroundControl reads PX4's parameters.json. The JSON follows PX4's
parameter metadata layout: ``{"version": 1, "parameters": [{"name",
"type" ("INT32" or "FLOAT"), "default", "min", "max", "shortDesc"}]}``.
"""
from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from importlib import resources
from types import MappingProxyType
from typing import Iterable, Mapping

METADATA_VERSION = 1
FCC_TABLE = "fcc_parameters.json"


@dataclass(frozen=True)
class Param:
    """One parameter: name (<= 16 chars), default, bounds, type and meaning."""

    name: str
    default: float
    min: float
    max: float
    doc: str
    integer: bool = False

    def __post_init__(self):
        if len(self.name) > 16:
            raise ValueError(f"parameter name {self.name!r} longer than 16 characters")
        if not (self.min <= self.default <= self.max):
            raise ValueError(f"default of {self.name} outside [{self.min}, {self.max}]")

    def check(self, value: float) -> float:
        """Return ``value`` coerced to this parameter's type, or raise ValueError."""
        value = float(value)
        if math.isnan(value) or not (self.min <= value <= self.max):
            raise ValueError(f"{self.name}={value:g} outside [{self.min:g}, {self.max:g}]")
        return float(round(value)) if self.integer else value


def collect(groups: Iterable[Iterable[Param]]) -> dict[str, Param]:
    """Merge per-module PARAMS tuples into one table; a name may be declared once."""
    table: dict[str, Param] = {}
    for group in groups:
        for p in group:
            if p.name in table:
                raise ValueError(f"parameter {p.name} declared twice")
            table[p.name] = p
    return table


def metadata(table: dict[str, Param]) -> dict:
    """The table in the JSON metadata layout (see the module docstring), names sorted."""
    return {"version": METADATA_VERSION, "parameters": [
        {"name": p.name, "type": "INT32" if p.integer else "FLOAT", "default": p.default, "min": p.min,
         "max": p.max, "shortDesc": p.doc} for _, p in sorted(table.items())]}


def from_metadata(data: dict) -> dict[str, Param]:
    """The table back from its JSON metadata; ValueError on another layout or version."""
    if not isinstance(data, dict) or data.get("version") != METADATA_VERSION:
        raise ValueError(f"parameter metadata: expected version {METADATA_VERSION}")
    return {e["name"]: Param(e["name"], e["default"], e["min"], e["max"], e["shortDesc"], e["type"] == "INT32")
            for e in data["parameters"]}


@functools.cache
def fcc_table() -> Mapping[str, Param]:
    """The FCC's parameter table, from the JSON shipped beside this module (read once, read-only)."""
    return MappingProxyType(from_metadata(json.loads(resources.files("vocab").joinpath(FCC_TABLE).read_text())))
