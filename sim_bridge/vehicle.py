"""Vehicle definitions: the physical constants of one multirotor, read from TOML.

A definition lives in ``sim_bridge/vehicles/<name>.toml`` (or any path) and is
pure data; every number in those files carries a comment with its source.
Layout (all keys required, SI units, FRD body axes, metres)::

    name = "quad_x"
    mav_type = 2                    # MAV_TYPE sent in HEARTBEAT by the FCC side
    mass_kg = 1.5
    inertia_kg_m2 = [Ixx, Iyy, Izz] # principal axes = body axes (X frames are symmetric)

    [motor]                         # identical motors
    max_thrust_n = 7.07             # thrust at w = 1;  T = max_thrust_n * w^2
    moment_constant_m = 0.06        # yaw reaction torque = k_m * T * spin
    tau_up_s = 0.0125               # rotor-speed lag when accelerating
    tau_down_s = 0.025              # ... when decelerating

    [[rotor]]                       # one table per motor, in output order
    position_m = [x, y, z]
    spin = "ccw"                    # seen from above; ccw -> reaction torque about +z (nose right)

    [drag]                          # seed 004 Eq. 2-4, accelerations per unit air velocity
    c_lon = 0.2313
    c_lat = 0.2313
    c_down = 0.1166
    rot_damping_nms = 0.002         # torque = -rot_damping_nms * omega

    [ground]
    friction_mu = 0.5               # Coulomb coefficient of the landing gear
    friction_viscous_per_s = 1.0    # viscous part, deceleration per unit speed
    level_tau_s = 0.05              # time constant with which the gear levels roll/pitch

Two tables are optional, and so is each of their keys; a missing one takes
the default shown (the Iris-like quad's values; see sim_bridge/battery.py
for the power model that uses them)::

    [propulsion]
    prop_diameter_m = 0.254         # rotor disk A = pi D^2 / 4
    figure_of_merit = 0.55          # ideal (momentum-theory) / actual shaft power in hover
    drive_efficiency = 0.80         # shaft power / electrical power (motor x ESC)

    [battery]
    cells = 3                       # LiPo cells in series, 1..14
    capacity_ah = 5.1
    r_cell_ohm = 0.010              # internal resistance per cell (pack: cells x r_cell)
    initial_soc = 1.0               # state of charge at t = 0, 0..1
    avionics_w = 5.0                # constant load besides the motors

One more optional table, a magnetic gripper (only a vehicle that has one
can pick up world objects, see sim_bridge/world.py); all four keys required::

    [gripper]
    channel = 8                     # HIL_ACTUATOR_CONTROLS index, n_motors..15 (the FCC puts it at
                                    # n_motors, the first after the motors); > 0.5 = magnet on
    offset_m = 0.20                 # magnet face below the CG along body z (FRD +z), m; the
                                    # vehicle's lowest point (it rests with its CG this high)
    reach_horizontal_m = 0.06       # an object's top within this horizontal distance ...
    reach_vertical_m = 0.05         # ... and this vertical distance of the magnet attaches

A variant of another vehicle names it as ``base`` and gives only what
differs; tables merge key by key, ``[[rotor]]`` lists replace the base's::

    base = "x8"                     # a vehicle name or a path (relative to this file)
    name = "x8_payload"
    mass_kg = 7.1
    [drag]
    c_lon = 0.30
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from sim_bridge.table import Table

VEHICLES_DIR = Path(__file__).with_name("vehicles")
SPIN = {"ccw": 1, "cw": -1}


@dataclass(frozen=True)
class Rotor:
    """One rotor: position in FRD body axes (m) and spin sign (+1 CCW, -1 CW seen from above)."""

    position: tuple[float, float, float]
    spin: int


@dataclass(frozen=True)
class GripperDef:
    """The ``[gripper]`` table (see the module docstring for meanings)."""

    channel: int
    offset_m: float
    reach_horizontal_m: float
    reach_vertical_m: float


@dataclass(frozen=True)
class BatteryDef:
    """The ``[battery]`` table (see the module docstring for meanings)."""

    cells: int = 3
    capacity_ah: float = 5.1
    r_cell_ohm: float = 0.010
    initial_soc: float = 1.0
    avionics_w: float = 5.0


HIL_CONTROLS = 16            # HIL_ACTUATOR_CONTROLS carries 16 channels
MAX_CELLS = 14               # BATTERY_STATUS carries 14 cell voltages (voltages + voltages_ext)
PROPULSION_DEFAULTS = {"prop_diameter_m": 0.254, "figure_of_merit": 0.55, "drive_efficiency": 0.80}


@dataclass(frozen=True)
class VehicleDef:
    """Physical constants of one multirotor (see the module docstring for meanings)."""

    name: str
    mav_type: int
    mass: float
    inertia: tuple[float, float, float]
    rotors: tuple[Rotor, ...]
    max_thrust: float
    moment_constant: float
    tau_up: float
    tau_down: float
    drag: tuple[float, float, float]
    rot_damping: float
    friction_mu: float
    friction_viscous: float
    level_tau: float
    prop_diameter: float = PROPULSION_DEFAULTS["prop_diameter_m"]
    figure_of_merit: float = PROPULSION_DEFAULTS["figure_of_merit"]
    drive_efficiency: float = PROPULSION_DEFAULTS["drive_efficiency"]
    battery: BatteryDef = BatteryDef()
    gripper: GripperDef | None = None

    @property
    def n_motors(self) -> int:
        return len(self.rotors)

    def rotor_power_coefficient(self, air_density: float) -> float:
        """k of one rotor's electrical power k T^1.5 (W, T in N): momentum theory over the figure of merit
        and the drive efficiency (sim_bridge/battery.py)."""
        disk = math.pi * self.prop_diameter ** 2 / 4.0
        return 1.0 / (self.figure_of_merit * self.drive_efficiency * math.sqrt(2.0 * air_density * disk))

    @property
    def thrust_to_weight(self) -> float:
        """Total maximum thrust over weight (g = 9.80665 m/s^2)."""
        return self.n_motors * self.max_thrust / (self.mass * 9.80665)


def _rotor(raw, index: int, path: Path) -> Rotor:
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: [[rotor]] {index + 1}: expected a table")
    t = Table(raw, f"[[rotor]] {index + 1} ", path)
    position = t.vector("position_m")
    spin = t.get("spin")
    if spin not in SPIN:
        t.fail("spin", f"expected 'ccw' or 'cw', got {spin!r}")
    t.done()
    return Rotor(position, SPIN[spin])


def _battery(t: Table, base: BatteryDef) -> BatteryDef:
    """Read a [battery] table; keys it lacks keep ``base``'s values."""
    b = BatteryDef(cells=t.integer("cells", default=base.cells, minimum=1, maximum=MAX_CELLS),
                   capacity_ah=t.number("capacity_ah", default=base.capacity_ah),
                   r_cell_ohm=t.number("r_cell_ohm", positive=False, default=base.r_cell_ohm),
                   initial_soc=t.number("initial_soc", positive=False, default=base.initial_soc, maximum=1.0),
                   avionics_w=t.number("avionics_w", positive=False, default=base.avionics_w))
    t.done()
    return b


def _gripper(top: Table, n_motors: int) -> GripperDef | None:
    if not top.has("gripper"):
        return None
    t = top.table("gripper")
    g = GripperDef(channel=t.integer("channel", minimum=n_motors, maximum=HIL_CONTROLS - 1),
                   offset_m=t.number("offset_m", signed=True),
                   reach_horizontal_m=t.number("reach_horizontal_m"),
                   reach_vertical_m=t.number("reach_vertical_m"))
    t.done()
    return g


def override_battery(base: BatteryDef, overrides: dict | None, source: str = "battery") -> BatteryDef:
    """``base`` with some fields replaced (e.g. ``{"initial_soc": 0.3}``), checked like a vehicle file."""
    if not isinstance(overrides or {}, dict):
        raise ValueError(f"{source}: expected a table of [battery] fields, got {overrides!r}")
    return _battery(Table(overrides or {}, "[battery] ", source), base)


def parse_vehicle(data: dict, path: Path) -> VehicleDef:
    """Build a VehicleDef from parsed TOML; ValueError names ``path`` and the bad field."""
    top = Table(data, "", path)
    motor, drag, ground = top.table("motor"), top.table("drag"), top.table("ground")
    prop = top.table("propulsion", optional=True)
    rotors_raw = top.get("rotor")
    if not isinstance(rotors_raw, list) or not rotors_raw:
        top.fail("rotor", "expected one or more [[rotor]] tables")
    name = top.get("name")
    if not isinstance(name, str):
        top.fail("name", f"expected a string, got {name!r}")
    mav_type = top.get("mav_type")
    if isinstance(mav_type, bool) or not isinstance(mav_type, int):
        top.fail("mav_type", f"expected an integer MAV_TYPE, got {mav_type!r}")
    vdef = VehicleDef(
        name=name,
        mav_type=mav_type,
        mass=top.number("mass_kg"),
        inertia=top.vector("inertia_kg_m2", positive=True),
        rotors=tuple(_rotor(r, i, path) for i, r in enumerate(rotors_raw)),
        max_thrust=motor.number("max_thrust_n"),
        moment_constant=motor.number("moment_constant_m", positive=False),
        tau_up=motor.number("tau_up_s"),
        tau_down=motor.number("tau_down_s"),
        drag=(drag.number("c_lon", positive=False), drag.number("c_lat", positive=False),
              drag.number("c_down", positive=False)),
        rot_damping=drag.number("rot_damping_nms", positive=False),
        friction_mu=ground.number("friction_mu", positive=False),
        friction_viscous=ground.number("friction_viscous_per_s", positive=False),
        level_tau=ground.number("level_tau_s"),
        prop_diameter=prop.number("prop_diameter_m", default=PROPULSION_DEFAULTS["prop_diameter_m"]),
        figure_of_merit=prop.number("figure_of_merit", default=PROPULSION_DEFAULTS["figure_of_merit"],
                                    maximum=1.0),
        drive_efficiency=prop.number("drive_efficiency", default=PROPULSION_DEFAULTS["drive_efficiency"],
                                     maximum=1.0),
        battery=_battery(top.table("battery", optional=True), BatteryDef()),
        gripper=_gripper(top, len(rotors_raw)),
    )
    for t in (top, motor, drag, ground, prop):
        t.done()
    return vdef


def vehicle_path(name_or_path: str | Path) -> Path:
    """``quad_x`` -> ``sim_bridge/vehicles/quad_x.toml``; anything with a suffix or a slash is a path."""
    p = Path(name_or_path)
    return p if p.suffix or len(p.parts) > 1 else VEHICLES_DIR / f"{p}.toml"


def load_vehicle(name_or_path: str | Path) -> VehicleDef:
    """Load a vehicle by name (``sim_bridge/vehicles/<name>.toml``) or from a TOML path."""
    path = vehicle_path(name_or_path)
    if not path.is_file():
        known = ", ".join(sorted(f.stem for f in VEHICLES_DIR.glob("*.toml")))
        raise ValueError(f"{path}: no such vehicle file (known vehicles: {known})")
    data = _read_with_base(path, ())
    kind = data.get("class", "multirotor")
    if kind == "fixedwing":
        from sim_bridge.dynamics.fixedwing import parse_fixedwing     # it reads [battery] with this module
        return parse_fixedwing(data, path)
    if kind != "multirotor":
        raise ValueError(f"{path}: class: {kind!r} is not one of multirotor, fixedwing")
    data.pop("class", None)
    return parse_vehicle(data, path)


def _read_with_base(path: Path, seen: tuple) -> dict:
    """The file's table, merged over its ``base`` vehicle's (recursively)."""
    if path in seen:
        raise ValueError(f"{path}: base vehicles form a loop")
    if not path.is_file():
        raise ValueError(f"{seen[-1]}: base vehicle {path} not found")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: not valid TOML: {e}") from None
    base = data.pop("base", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ValueError(f"{path}: base: expected a vehicle name or path, got {base!r}")
    base_path = vehicle_path(base)
    if len(Path(base).parts) > 1 and not base_path.is_absolute():
        base_path = path.parent / base_path
    merged = _read_with_base(base_path, (*seen, path))
    for key, value in data.items():
        merged[key] = {**merged[key], **value} if isinstance(value, dict) and isinstance(merged.get(key), dict) \
            else value
    return merged
