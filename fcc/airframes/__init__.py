"""FCC airframe definitions (``fcc/airframes/<name>.toml``), the counterpart of
PX4's airframe scripts: the vehicle class, MAVLink vehicle type, what the
class's controllers know of the vehicle, and per-airframe parameter default
overrides. The airframe picks the class (fcc/app.py builds that class's
modules).

File format::

    name = "quad_x"
    class = "multirotor"           # default; or "fixedwing"
    mav_type = 2                   # MAV_TYPE
    rotors = [[x, y, yaw_dir], ...] # multirotor: FRD metres; yaw_dir +1 = CCW prop
    [aircraft]                     # fixedwing: fcc/fixedwing/airframe.py
    [params]
    MDL_C_THR = 18.85              # name = number

Parameter names are checked against the parameter table by the ParamStore
the overrides are given to, not here.
"""
from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field

from fcc.fixedwing.airframe import parse_aircraft

FOLDER = os.path.dirname(os.path.abspath(__file__))


CLASSES = ("multirotor", "fixedwing")


class AirframeError(ValueError):
    """An airframe file is missing or malformed."""


@dataclass(frozen=True)
class Airframe:
    name: str
    mav_type: int
    rotors: tuple            # ((x, y, yaw_dir), ...); () for a fixed-wing
    params: dict = field(default_factory=dict)
    vehicle_class: str = "multirotor"
    aircraft: object = None  # fixedwing: fcc.fixedwing.airframe.Aircraft


def _path(name: str) -> str:
    if name.endswith(".toml") or os.sep in name:
        return name
    return os.path.join(FOLDER, f"{name}.toml")


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def load_airframe(name: str) -> Airframe:
    """Load ``fcc/airframes/<name>.toml``, or a .toml file given by path."""
    path = _path(name)
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except FileNotFoundError:
        known = sorted(n[:-5] for n in os.listdir(FOLDER) if n.endswith(".toml"))
        raise AirframeError(f"airframe {name!r} not found ({path}); known: {', '.join(known)}") from None
    except tomllib.TOMLDecodeError as e:
        raise AirframeError(f"{path}: {e}") from None

    def fail(msg: str):
        raise AirframeError(f"{path}: {msg}")

    mav_type = doc.get("mav_type")
    if not isinstance(mav_type, int) or isinstance(mav_type, bool) or mav_type < 0:
        fail("mav_type must be a non-negative integer (MAV_TYPE)")
    vehicle_class = doc.get("class", "multirotor")
    if vehicle_class not in CLASSES:
        fail(f"class must be one of {', '.join(CLASSES)}, got {vehicle_class!r}")
    rotors, aircraft = (), None
    if vehicle_class == "multirotor":
        rotors = _rotors(doc.get("rotors"), fail)
    else:
        aircraft = parse_aircraft(doc.get("aircraft"), fail, os.path.dirname(os.path.abspath(path)))
    params = doc.get("params", {})
    if not isinstance(params, dict):
        fail("[params] must be a table of NAME = number")
    for key, value in params.items():
        if not _number(value):
            fail(f"params.{key}: expected a number, got {value!r}")
    return Airframe(name=doc.get("name", os.path.basename(path)[:-5]), mav_type=mav_type, rotors=rotors,
                    params={k: float(v) for k, v in params.items()}, vehicle_class=vehicle_class,
                    aircraft=aircraft)


def _rotors(rotors, fail) -> tuple:
    if not isinstance(rotors, list) or not rotors:
        fail("rotors must be a list of [x, y, yaw_dir]")
    for i, rotor in enumerate(rotors, 1):
        if not (isinstance(rotor, list) and len(rotor) == 3 and all(map(_number, rotor))):
            fail(f"rotor {i}: expected [x, y, yaw_dir] numbers, got {rotor!r}")
        if rotor[2] not in (1, -1):
            fail(f"rotor {i}: yaw_dir must be +1 (CCW) or -1 (CW), got {rotor[2]!r}")
    return tuple((float(x), float(y), int(d)) for x, y, d in rotors)
