"""Typed topic messages and the bus the FCC modules talk through.

In the spirit of PX4's uORB: each module publishes small typed messages and
reads the latest message of the topics it needs; no module reaches into
another. A topic is its message class. Messages are plain ``__slots__``
classes (cheap to build on the per-tick hot path), all in SI units, NED world
frame, FRD body frame; ``t_us`` is the FCC clock (simulated time in lockstep).

Frames used by the seed-004 control law: *lon/lat/down* is NED rotated by the
yaw angle only (seed 004, Eq. 1).
"""
from __future__ import annotations

from collections import deque

LOG_EVENTS_KEPT = 256


class Msg:
    """Base: keyword construction, readable repr, a dict for logs.

    Each subclass gets a generated ``__init__(self, *, field=0.0, ...)`` (the
    way dataclasses do it): a message is built every tick on the hot path,
    and a generic loop over the fields costs several times more.
    """

    __slots__ = ("t_us",)

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        args = ", ".join(f"{name}=0.0" for name in cls.__slots__)
        body = "".join(f"\n    self.{name} = {name}" for name in cls.__slots__)
        scope = {}
        exec(f"def __init__(self, *, {args}):{body}", scope)
        cls.__init__ = scope["__init__"]

    def as_dict(self) -> dict:
        return {name: getattr(self, name) for name in self.__slots__}

    def __repr__(self):
        body = ", ".join(f"{k}={v!r}" for k, v in self.as_dict().items())
        return f"{type(self).__name__}({body})"


class SensorImu(Msg):
    """Accelerometer specific force (m/s^2) and gyro rate (rad/s), FRD body."""
    __slots__ = ("t_us", "ax", "ay", "az", "gx", "gy", "gz")


class SensorMag(Msg):
    """Magnetic field, FRD body, gauss."""
    __slots__ = ("t_us", "x", "y", "z")


class SensorBaro(Msg):
    """Static pressure (hPa), pressure altitude (m AMSL), temperature (degC)."""
    __slots__ = ("t_us", "pressure_hpa", "alt_m", "temperature_c")


class SensorGps(Msg):
    """GNSS fix: degrees, metres AMSL, NED velocity m/s, eph/epv in metres."""
    __slots__ = ("t_us", "lat_deg", "lon_deg", "alt_m", "vn", "ve", "vd",
                 "fix_type", "satellites", "eph", "epv")


class SensorAirspeed(Msg):
    """Pitot: differential (dynamic) pressure (hPa) and the air temperature (degC) of the same sample."""
    __slots__ = ("t_us", "diff_pressure_hpa", "temperature_c")


class AirData(Msg):
    """A fixed-wing's air data (fcc/fixedwing/air_data.py): indicated and true airspeed (m/s), the
    estimated wind (NED m/s), angle of attack and sideslip (rad), air density (kg/m^3); ``valid``
    while the pitot is fresh; ``flying`` while the airspeed is high enough for the angles and the
    wind to be estimated."""
    __slots__ = ("t_us", "ias", "tas", "wind_n", "wind_e", "wind_d", "alpha", "beta", "rho", "valid", "flying")


class FlightPathSetpoint(Msg):
    """What a fixed-wing navigator asks its controller for: airspeed ``speed`` (m/s), flight-path
    angle ``gamma`` and course ``chi`` (rad), in the ``phase`` of a flight (fcc.fixedwing.phases:
    idle, take-off roll, flying, flare, roll-out, hand launch); on the runway the centreline through
    (``line_n``, ``line_e``) on course ``line_chi`` (rad) to steer along, ``brake`` 0..1; ``down``: the
    altitude (NED down, m) the path has where the aircraft is (NaN: none), for an altitude loop."""
    __slots__ = ("t_us", "speed", "gamma", "chi", "phase", "line_n", "line_e", "line_chi", "brake", "down")


class HealthStatus(Msg):
    """The health monitor's verdict (each flag already debounced and gated
    by its enable parameter); ``gcs_seen``: a ground station has been heard."""
    __slots__ = ("t_us", "battery_low", "battery_critical", "gcs_seen", "gcs_lost", "gps_lost", "imu_lost",
                 "fence_breach")


class SensorBattery(Msg):
    """Main battery: pack voltage (V), cell count, current (A), remaining
    fraction 0..1 (NaN unknown), charge used (mAh)."""
    __slots__ = ("t_us", "voltage", "cells", "current", "remaining", "consumed_mah")


class VehicleAttitude(Msg):
    """Estimated attitude: quaternion body->NED (w, x, y, z), Euler angles (rad),
    bias-corrected body rates p, q, r (rad/s)."""
    __slots__ = ("t_us", "qw", "qx", "qy", "qz", "roll", "pitch", "yaw", "p", "q", "r", "converged")


class VehicleLocalPosition(Msg):
    """Estimated position (m), velocity (m/s) and acceleration (m/s^2, from the
    IMU rotated to NED, gravity removed), local NED about the reference point
    ``ref_lat``/``ref_lon``/``ref_alt`` (deg, deg, m AMSL)."""
    __slots__ = ("t_us", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az",
                 "xy_valid", "z_valid", "ref_lat", "ref_lon", "ref_alt")


class AccelEstimate(Msg):
    """Linear acceleration in the lon/lat/down frame: measured (IMU) and
    Luenberger-observed (seed 004, Table 2)."""
    __slots__ = ("t_us", "meas_lon", "meas_lat", "meas_down", "lon", "lat", "down")


class NavTarget(Msg):
    """What the navigator asks guidance for, local NED: a position to reach
    (NaN component = fly that axis by velocity ``vx``/``vy``/``vz`` instead),
    a heading, and the speeds to approach it with. ``takeoff``: climbing
    away from the ground (the loops go live while still landed);
    ``landing``: descending to touch down (landed then means disarm).
    ``from_x``/``from_y``: start of the leg being flown (NaN: fly straight to
    the target from wherever the reference is); ``speed_end``: the speed the
    path may still have on arrival (a corner taken without stopping)."""
    __slots__ = ("t_us", "x", "y", "z", "vx", "vy", "vz", "yaw", "speed_h", "speed_up", "speed_down", "reached",
                 "takeoff", "landing", "from_x", "from_y", "speed_end")


class TrajectorySetpoint(Msg):
    """Guidance reference, local NED. NaN position/velocity components mean
    'not controlled'; acceleration is feed-forward (0 when unused).
    ``xtrack``: the vehicle's (estimated) distance from the leg line, m."""
    __slots__ = ("t_us", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "yaw", "yaw_rate", "xtrack")


class AccelSetpoint(Msg):
    """Linear-acceleration command A_cmd in the lon/lat/down frame (m/s^2),
    heading set point (rad; NaN = rate only) and yaw-rate feed-forward
    (rad/s): the interface between guidance and the FL controller (seed
    004, Fig. 1)."""
    __slots__ = ("t_us", "lon", "lat", "down", "yaw", "yaw_rate")


class AttitudeSetpoint(Msg):
    """Roll/pitch commands (rad) and collective throttle u_thr (0..1) from the
    acceleration controller; heading set point (rad, NaN = none) and yaw-rate
    feed-forward (rad/s) passed through from guidance. ``active`` is False
    while the vehicle idles on the ground (attitude loops held in reset)."""
    __slots__ = ("t_us", "roll", "pitch", "yaw", "yaw_rate", "thrust", "active")


class ActuatorControls(Msg):
    """Mixer inputs: aileron, elevator, rudder (normalised torque commands,
    -1..1) and collective throttle (0..1) -- the paper's delta_ail/ele/rud/thr;
    ``brake``: wheel brakes 0..1 (fixed-wing; 0 elsewhere)."""
    __slots__ = ("t_us", "roll", "pitch", "yaw", "thrust", "brake")


class ActuatorOutputs(Msg):
    """Motor commands 0..1 in output order (PX4 order for the quad)."""
    __slots__ = ("t_us", "motors")


class VehicleStatus(Msg):
    """Commander state: armed flag, PX4 main/sub mode, landed state
    (MAV_LANDED_STATE), home, where RTL returns to (``return_*``: home, or
    the first take-off position in an emergency), the active failsafe's
    cause ('' none) and the MAV_STATE to report (0 = derive from armed)."""
    __slots__ = ("t_us", "armed", "main_mode", "sub_mode", "landed_state", "ground_contact",
                 "home_x", "home_y", "home_z", "home_yaw", "home_valid", "takeoff_alt", "prearm_ok",
                 "return_x", "return_y", "return_z", "battery_ok", "failsafe", "system_status")


class NavRequest(Msg):
    """A ground-station request for the navigator, from the command service:
    ``kind`` 'reposition' (x, y, z local NED, NaN = keep; yaw NaN = keep),
    'speed' (speed m/s, <= 0 = default). ``serial`` increases per request."""
    __slots__ = ("t_us", "kind", "x", "y", "z", "yaw", "speed", "serial")


class OffboardSetpoint(Msg):
    """A companion computer's setpoint (SET_POSITION_TARGET_LOCAL_NED),
    local NED; NaN = not commanded. Acceleration goes straight to the FL
    controller, as the seed's vision computer does. ``valid`` is False once
    the stream has timed out (in the sender's clock)."""
    __slots__ = ("t_us", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "yaw", "yaw_rate", "valid")


class HomeRequest(Msg):
    """A mission's DO_SET_HOME for the commander: local NED point (NaN x =
    'where the vehicle is'); ``serial`` increases per request."""
    __slots__ = ("t_us", "x", "y", "z", "serial")


class SysIdRequest(Msg):
    """Start (axis 1-4) or stop (axis 0) an identification excitation
    (fcc/control/sysid.py, DO_SYSID); 0 amplitude/duration/f0/f1 = the SID_*
    parameters; ``serial`` increases per request."""
    __slots__ = ("t_us", "axis", "signal", "amp", "duration", "f0", "f1", "serial")


class BallisticCommand(Msg):
    """Seed 003's law's output in a parabola's BALLISTIC phase (fcc/fixedwing/parabolic.py): throttle 0..1
    and aileron, elevator, rudder commands -1..1; ``fixed``: the parabola is fixed (t_in passed)."""
    __slots__ = ("t_us", "throttle", "aileron", "elevator", "rudder", "fixed")


class SysIdStatus(Msg):
    """The running excitation: axis (1 roll, 2 pitch, 3 yaw, 4 thrust),
    signal (0 chirp, 1 doublets, 2 3-2-1-1), active, and the value added to
    that axis's mixer input now."""
    __slots__ = ("t_us", "axis", "signal", "active", "value")


class GripperCommand(Msg):
    """DO_GRIPPER for the payload actuator: ``action`` 0 release, 1 grab;
    ``serial`` increases per command."""
    __slots__ = ("t_us", "instance", "action", "serial")


class TaskFault(Msg):
    """Tasks that raised (fcc/task_faults.py), latched until reboot: ``failed``
    a bitmask by task-table row, ``reaction`` the worst fcc.task_faults.Reaction
    in force, ``errors`` exceptions counted so far, ``unhealthy`` the SYS_STATUS
    onboard_control_sensors bits those tasks provide, ``task`` the name of the
    first task that failed."""
    __slots__ = ("t_us", "failed", "reaction", "errors", "unhealthy", "task")


class FallbackState(Msg):
    """The fallback descent (fcc/multirotor/control/fallback.py) while it flies: ``landed``,
    its own land detector's verdict -- fed only once the vehicle descends, so
    the braking at the take-over is no touchdown. The commander's landed state
    and disarm follow it then."""
    __slots__ = ("t_us", "landed")


class Mission(Msg):
    """The stored mission (mission_type 0): ``items`` is a tuple of
    vocab.mission_items.MissionItem, seq 0 first; ``version`` changes whenever
    a new mission is accepted or the mission is cleared."""
    __slots__ = ("t_us", "items", "version")


class MissionSetCurrent(Msg):
    """Request to make item ``seq`` current (MISSION_SET_CURRENT /
    DO_SET_MISSION_CURRENT); ``serial`` increases with each request."""
    __slots__ = ("t_us", "seq", "serial")


class MissionStatus(Msg):
    """Navigator's mission progress: current item, the last item reached
    (-1 none), a counter that increases on every reach with the most recent
    reached items (``reached_log``, oldest first, at most 64), and whether
    the mission has finished."""
    __slots__ = ("t_us", "current", "reached", "reached_count", "reached_log", "count", "finished", "version")


class Bus:
    """Latest-value store keyed by message class, plus an event queue.

    ``publish`` replaces the topic's latest message; ``get`` returns it (or
    None before the first publication). Deliberately minimal: the scheduler
    orders the publishers before the readers each tick. Events (things a
    ground station must not miss, even two in one tick) are queued instead.
    """

    __slots__ = ("_latest", "_events", "_log_events")

    def __init__(self):
        self._latest: dict[type, Msg] = {}
        self._events: list[tuple[int, str]] = []
        self._log_events: deque = deque(maxlen=LOG_EVENTS_KEPT)

    def publish(self, msg: Msg) -> None:
        self._latest[type(msg)] = msg

    def get(self, topic: type):
        return self._latest.get(topic)

    def emit(self, severity: int, text: str) -> None:
        """Queue an event for the ground station (MAV_SEVERITY, text), and for the flight log."""
        self._events.append((severity, text))
        self._log_events.append((severity, text))

    def drain_events(self) -> list[tuple[int, str]]:
        events, self._events = self._events, []
        return events

    def drain_log_events(self) -> list[tuple[int, str]]:
        """The events since the logger's last call (the newest LOG_EVENTS_KEPT while it does not run)."""
        events = list(self._log_events)
        self._log_events.clear()
        return events
