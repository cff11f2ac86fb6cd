"""Scenario files: one whole SITL run described as data (``missions/scenarios/*.toml``).

Format (every key optional except as noted; unknown keys are errors)::

    description = "..."                     one line of text
    vehicle = "quad_x"                      sim_bridge vehicle name or .toml path (default quad_x)
    airframe = "x8"                         the FCC's airframe (fcc/airframes) when it is not the
                                            vehicle's name: a vehicle the FCC was not told about
    seed = 0                                seed of every noise source
    mission = "missions/square.waypoints"   .waypoints/.plan; relative to the scenario file, else
                                            to the repository root
    [env]        Environment cfg: wind_speed, wind_dir_deg, [env.shear], [env.gust], [env.turbulence]
    [sensors]    Sensors cfg: noise, noise_scale, rates, ...
    [battery]    fields of the vehicle's [battery] to override (initial_soc, capacity_ah, ...)
    [params]     FCC parameters, NAME = number; the launcher passes each as --param NAME=VALUE
    [[task_faults]] software faults in the FCC (fcc/task_faults.py): task = "position" (a row
                 of the FCC's task table), kind = "raise" (every run from at_s on raises; the
                 default) or "slow" (every run takes ``us`` microseconds longer); the launcher
                 passes them as --task-fault TASK@AT_S / --task-slow TASK=US
    [[faults]]   fault tables as in sim_bridge/faults.py (kind, at_s, duration_s, ...)
    [world]      world objects as in sim_bridge/world.py: [world.platform] (a moving landing
                 deck), [world.camera] (its marker detections), [[world.objects]] (things
                 for the vehicle's gripper); ``python -m sim_bridge --world`` gets it as JSON
    [experiment] one of seed 004's experiments instead of (or with) a mission:
                 kind = "accel_steps" | "moving_platform" | "pick_and_place" | "tune" | "parabola" | "track",
                 and that
                 experiment's fields (sitl/experiments: checked there, before flying)
    [expect]     pass criteria for whoever runs the scenario; free-form, but these keys have
                 a meaning and are type-checked:
                   outcome = "mission_complete" | "rtl" | "land_in_place" | "critical_failure"
                               (critical_failure: HEARTBEAT system_status CRITICAL, EMERGENCY or
                               FLIGHT_TERMINATION and a STATUSTEXT of severity CRITICAL or worse)
                   touchdown_from_home_max_m   final touchdown within this horizontal distance of
                                               the first take-off position (truth)
                   touchdown_from_fault_max_m  ... of the truth position at the first fault's at_s
                   touchdown_speed_max         the last touchdown's vertical speed (m/s, truth)
                   land_error_max_m            the mission's touchdown within this horizontal
                                               distance of its land item (m, truth)
                   unhealthy = ["MOTOR_OUTPUTS"]  SYS_STATUS bits (MAV_SYS_STATUS_[SENSOR_] names) the
                                               ground station last saw present but not healthy
                   disarmed = true             disarmed at the end
                   statustext = "low battery"  a STATUSTEXT containing this (any case) reaches the GCS
                   max_sim_s = 180             all of it within this much sim time
                   fl_ss_error_max             accel_steps: FL's largest steady-state error
                                               on a held step (m/s^2, truth)
                   ss_ratio_min                accel_steps: FF-PID's mean steady-state error
                                               over FL's, at least this
                   touchdown_from_marker_max_m moving_platform: first deck touchdown this
                                               close to the marker centre (m)
                   touchdown_rel_speed_max     moving_platform: horizontal speed relative to
                                               the deck at touchdown (m/s)
                   object_from_target_max_m    pick_and_place: the placed object's distance
                                               from the target (m)
                   drag_error_max_pct          tune: identified C_lon/C_lat/C_down against the
                                               simulator's, largest error (%)
                   c_thr_error_max_pct         tune: identified C_thr's error (%)
                   hover_rms_max_m             tune: hover horizontal RMS with the tuned gains
                   cross_track_max_m           tune: the validation mission's max cross-track
                                               error with the tuned gains
                   micro_g_min_s               parabola: the longest stretch below 0.01 g at the
                                               CG in the ballistic phase (s, truth)
                   accel_g_rms_max             parabola: the RMS residual acceleration there (g)
                   track_theta_steady_max      track: |steady-state pitch error| at the end (rad, truth)
                   track_u_steady_max          track: |steady-state u error| (m/s)
                   track_w_steady_max          track: |steady-state w error| (m/s)

``load_scenario(path)`` checks everything it can without flying: the
vehicle loads, env/sensors/battery/world are accepted by their models (objects
need a vehicle with a [gripper]), each fault parses (motor numbers against
the vehicle), the mission file exists, param
names are MAVLink parameter ids. A ValueError names the file and the key.

Who applies what: :meth:`Scenario.sim_args` sets up ``python -m
sim_bridge`` (vehicle, seed, env, sensors, battery, faults, world); the launcher
(sitl/scenario_run.py) sets the first four through its SitlConfig and passes
:meth:`Scenario.extra_sim_args` for the rest, adds instance, speed and logs, passes :meth:`Scenario.param_args` to the
FCC, uploads and flies the mission, cuts its ground-station link while
``FaultSchedule(scenario.faults).active_gcs_link_drop(t)``, and judges
``expect``.
"""
from __future__ import annotations

import json
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from sim_bridge.environment import Environment
from sim_bridge.faults import Fault, parse_fault
from sim_bridge.sensors import Sensors
from sim_bridge.table import Table, is_number
from sim_bridge.vehicle import load_vehicle, override_battery
from sim_bridge.world import parse_world

REPO_ROOT = Path(__file__).resolve().parent.parent
SCENARIOS_DIR = REPO_ROOT / "missions" / "scenarios"
PARAM_ID = re.compile(r"[A-Z][A-Z0-9_]{0,15}")            # MAVLink param_id: at most 16 characters
OUTCOMES = ("mission_complete", "rtl", "land_in_place", "critical_failure")
SYS_STATUS_BITS = ("AHRS", "LOGGING", "GEOFENCE", "PREARM_CHECK", "SENSOR_BATTERY", "XY_POSITION_CONTROL",
                   "Z_ALTITUDE_CONTROL", "ATTITUDE_STABILIZATION", "YAW_POSITION", "MOTOR_OUTPUTS",
                   "ANGULAR_RATE_CONTROL")
EXPERIMENTS = ("accel_steps", "moving_platform", "pick_and_place", "tune", "parabola", "track")
# [expect] keys judged against an experiment's figures (sitl/scenario_run.py): key -> (figure, bound)
FIGURE_LIMITS = {"fl_ss_error_max": ("fl_ss_error_max", "max"),
                 "touchdown_from_marker_max_m": ("touchdown_from_marker_m", "max"),
                 "touchdown_rel_speed_max": ("touchdown_rel_speed_h", "max"),
                 "object_from_target_max_m": ("object_from_target_m", "max"),
                 "drag_error_max_pct": ("drag_error_max_pct", "max"), "c_thr_error_max_pct": ("c_thr_error_pct", "max"),
                 "hover_rms_max_m": ("tuned_hover_rms_horizontal_m", "max"),
                 "cross_track_max_m": ("tuned_max_cross_track_m", "max"), "ss_ratio_min": ("ss_ratio", "min"),
                 "micro_g_min_s": ("micro_g_s", "min"), "accel_g_rms_max": ("accel_g_rms", "max"),
                 **{f"track_{s}_steady_max": (f"e_{s}_steady_abs", "max") for s in ("theta", "u", "w")}}
_EXPECT_READ = {
    "outcome": lambda t: t.string("outcome", choices=OUTCOMES),
    "touchdown_from_home_max_m": lambda t: t.number("touchdown_from_home_max_m"),
    "touchdown_from_fault_max_m": lambda t: t.number("touchdown_from_fault_max_m"),
    "touchdown_speed_max": lambda t: t.number("touchdown_speed_max"),
    "land_error_max_m": lambda t: t.number("land_error_max_m"),
    "unhealthy": lambda t: t.strings("unhealthy", SYS_STATUS_BITS),
    "disarmed": lambda t: t.boolean("disarmed"),
    "statustext": lambda t: t.string("statustext"),
    "max_sim_s": lambda t: t.number("max_sim_s"),
    **{key: (lambda t, key=key: t.number(key)) for key in FIGURE_LIMITS},
}


@dataclass(frozen=True)
class Scenario:
    """A loaded, checked scenario (see the module docstring)."""

    path: Path
    description: str
    vehicle: str
    seed: int
    env: dict
    sensors: dict
    battery: dict
    mission: Path | None
    faults: tuple[Fault, ...]
    params: dict
    expect: dict
    world: dict = field(default_factory=dict)
    experiment: dict = field(default_factory=dict)
    airframe: str | None = None
    task_faults: tuple[dict, ...] = ()

    @property
    def name(self) -> str:
        return self.path.stem

    def sim_args(self) -> list[str]:
        """Arguments of ``python -m sim_bridge`` for this scenario."""
        return ["--vehicle", self.vehicle, "--seed", str(self.seed), "--env", json.dumps(self.env),
                "--sensors", json.dumps(self.sensors), *self.extra_sim_args()]

    def extra_sim_args(self) -> list[str]:
        """The part of :meth:`sim_args` the launcher's SitlConfig has no field for."""
        return ["--battery", json.dumps(self.battery), "--faults-json", json.dumps([f.as_dict() for f in self.faults]),
                *(["--world", json.dumps(self.world)] if self.world else [])]

    def param_args(self) -> list[str]:
        """``--param NAME=VALUE`` pairs for the FCC."""
        return [arg for name, value in self.params.items() for arg in ("--param", f"{name}={value}")]

    def fcc_args(self) -> list[str]:
        """Everything the FCC gets from the scenario: parameters and task faults."""
        faults = [("--task-fault", f"{f['task']}@{f['at_s']}") if f["kind"] == "raise"
                  else ("--task-slow", f"{f['task']}={f['us']}") for f in self.task_faults]
        return self.param_args() + [arg for pair in faults for arg in pair]


def scenario_path(name_or_path: str | Path) -> Path:
    """``low_battery`` -> ``missions/scenarios/low_battery.toml``; anything with a suffix or a slash is a path."""
    p = Path(name_or_path)
    return p if p.suffix or len(p.parts) > 1 else SCENARIOS_DIR / f"{p}.toml"


def bundled() -> list[Path]:
    return sorted(SCENARIOS_DIR.glob("*.toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    path = scenario_path(name_or_path)
    if not path.is_file():
        known = ", ".join(p.stem for p in bundled())
        raise ValueError(f"{path}: no such scenario file (bundled: {known})")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: not valid TOML: {e}") from None
    return parse_scenario(data, path)


def parse_scenario(data: dict, path: Path) -> Scenario:
    """A Scenario from parsed TOML; ValueError names ``path`` and the key."""
    top = Table(data, "", path)
    vehicle = _vehicle_file(top.string("vehicle", default="quad_x"), path)
    try:
        vdef = load_vehicle(vehicle)
    except ValueError as exc:
        top.fail("vehicle", str(exc))
    seed = top.integer("seed", default=0)
    env, sensors = top.table("env", optional=True).data, top.table("sensors", optional=True).data
    _check_model(path, "[env]", lambda: Environment(env, seed))
    _check_model(path, "[sensors]", lambda: Sensors(sensors, seed))
    battery = top.table("battery", optional=True).data
    override_battery(vdef.battery, battery, path)
    world = top.get("world", {})
    parse_world(world, path, "world.", vdef)
    scenario = Scenario(
        path=path, description=top.string("description", default=""), vehicle=vehicle, seed=seed,
        env=env, sensors=sensors, battery=battery,
        mission=_mission(top, path),
        faults=_faults(top, path, vdef.n_motors),
        params=_params(top.table("params", optional=True)),
        expect=_expect(top.table("expect", optional=True)),
        world=world, experiment=_experiment(top.table("experiment", optional=True)),
        airframe=top.string("airframe", default=None), task_faults=_task_faults(top, path))
    top.done()
    return scenario


def _check_model(path: Path, where: str, build) -> None:
    try:
        build()
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{path}: {where} {exc}") from None


def _candidates(text: str, path: Path) -> list[Path]:
    """Where a file named in a scenario may be: as given if absolute, else
    relative to the scenario file, then to the repository root."""
    return [Path(text)] if Path(text).is_absolute() else [path.parent / text, REPO_ROOT / text]


def _vehicle_file(text: str, path: Path) -> str:
    """A vehicle name as is; a vehicle .toml path resolved like a mission file."""
    if not (Path(text).suffix or len(Path(text).parts) > 1):
        return text
    return str(next((c for c in _candidates(text, path) if c.is_file()), text))


def _mission(top: Table, path: Path) -> Path | None:
    text = top.string("mission", default=None)
    if text is None:
        return None
    tried = _candidates(text, path)
    for candidate in tried:
        if candidate.is_file():
            return candidate
    top.fail("mission", f"{text!r} not found (looked for {', '.join(map(str, tried))})")


def _faults(top: Table, path: Path, n_motors: int) -> tuple[Fault, ...]:
    raw = top.get("faults", [])
    if not isinstance(raw, list):
        top.fail("faults", "expected [[faults]] tables")
    return tuple(parse_fault(f, f"[[faults]] {i + 1} ", path, n_motors) for i, f in enumerate(raw))


def _task_faults(top: Table, path: Path) -> tuple[dict, ...]:
    """[[task_faults]]: names are checked by the FCC, which knows its task table."""
    raw = top.get("task_faults", [])
    if not isinstance(raw, list) or not all(isinstance(f, dict) for f in raw):
        top.fail("task_faults", "expected [[task_faults]] tables")
    out = []
    for i, data in enumerate(raw):
        t = Table(data, f"[[task_faults]] {i + 1} ", path)
        fault = {"task": t.string("task"), "kind": t.string("kind", default="raise", choices=("raise", "slow"))}
        if fault["kind"] == "raise":
            fault["at_s"] = t.number("at_s", positive=False)
        else:
            fault["us"] = t.number("us")
        t.done()
        out.append(fault)
    return tuple(out)


def _params(t: Table) -> dict:
    for name, value in t.data.items():
        if not PARAM_ID.fullmatch(name):
            t.fail(name, "not a parameter id (A-Z, 0-9, _, at most 16 characters, a letter first)")
        if not is_number(value):
            t.fail(name, f"expected a number, got {value!r}")
    return dict(t.data)


def _experiment(t: Table) -> dict:
    """Only ``kind`` is checked here; sitl.experiments checks the rest of its fields."""
    if t.data:
        t.string("kind", choices=EXPERIMENTS)
    return dict(t.data)


def _expect(t: Table) -> dict:
    for key, read in _EXPECT_READ.items():
        if t.has(key):
            read(t)
    return dict(t.data)
