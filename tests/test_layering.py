"""One direction of dependency between the programs (README, 'Where things are').

The FCC and the simulator talk to each other and to every tool through
MAVLink; what they must agree on is the small shared package ``vocab``.
So: ``vocab`` imports none of the programs; ``fcc`` and ``sim_bridge``
import only ``vocab`` of them; the ground-station tools and the vision
computer use the vehicle through MAVLink, never the FCC's or the
simulator's modules; nothing imports the launcher ``sitl``, which composes
the programs (its one-process mode runs their ``__main__``s) and so may
import any of them.

Inside the FCC, the vehicle classes (``fcc/multirotor``, ``fcc/fixedwing``, one folder per
class) sit over what every class shares: no shared module imports a class
folder except the FCC's wiring (fcc/app.py), which picks the class, and the
``CLASS_CROSSINGS`` named below (the multirotor's navigator in fcc/navigation
still builds that class's behaviours itself; the airframe loader parses the
fixed-wing class's ``[aircraft]`` section).

The ground tools' design code reads the FCC's parameter table from
vocab/fcc_parameters.json and the DO_SYSID encoding from vocab.sysid; the
comparison with the simulator's true vehicle is the launcher's
(sitl/tune_truth.py, ``sitl tune --truth``).
"""
from __future__ import annotations

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PROGRAMS = ("vocab", "fcc", "sim_bridge", "gcs_tools", "companion", "sitl")
ALLOWED = {
    "vocab": set(),
    "fcc": {"vocab"},
    "sim_bridge": {"vocab"},
    "gcs_tools": {"vocab"},
    "companion": {"vocab", "gcs_tools"},
    "sitl": set(PROGRAMS),
}

CLASS_FOLDERS = ("fcc.multirotor", "fcc.fixedwing")
CLASS_CROSSINGS = {
    ("fcc/navigation/navigator.py", "fcc.multirotor.behaviours"),
    ("fcc/navigation/mission.py", "fcc.multirotor.behaviours"),
    ("fcc/airframes/__init__.py", "fcc.fixedwing.airframe"),     # the airframe picks the class: its section
}


def imports(package: str):
    """(file, imported module) for every absolute import of another program in ``package``."""
    for file, name in module_imports(package):
        top = name.split(".")[0]
        if top in PROGRAMS and top != package:
            yield file, name


def module_imports(package: str):
    """(file, imported module) for every absolute import in ``package``."""
    for path in sorted((ROOT / package).rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                yield path.relative_to(ROOT).as_posix(), name


@pytest.mark.parametrize("package", PROGRAMS)
def test_imports_follow_the_layering(package):
    crossings = [(f, m) for f, m in imports(package)
                 if m.split(".")[0] not in ALLOWED[package]]
    assert crossings == [], f"{package} reaches into another program: {crossings}"


def test_shared_fcc_modules_do_not_reach_into_a_vehicle_class():
    folders = tuple(c.replace(".", "/") + "/" for c in CLASS_FOLDERS)
    shared = [(f, m) for f, m in module_imports("fcc") if not f.startswith(folders)]
    crossings = [(f, m) for f, m in shared if m.startswith(CLASS_FOLDERS) and f != "fcc/app.py"
                 and (f, m) not in CLASS_CROSSINGS]
    assert crossings == [], f"shared FCC modules import a vehicle class: {crossings}"
    assert CLASS_CROSSINGS <= set(shared), "a named crossing is gone: strike it off CLASS_CROSSINGS"
