"""Fault injection: timed faults that the simulation applies as it steps.

A fault is a small table (TOML ``[[faults]]`` in a scenario, a JSON object
on the command line or the run-time UDP port)::

    kind = "sensor_stop"      one of KINDS below
    at_s = 30.0               sim time it starts (run time: omitted = now)
    duration_s = 5.0          optional; omitted = for good

Kinds, their fields and exact effects (motors numbered from 1, PX4 output order):

    sensor_stop    target = gps|mag|baro|imu   the sensor's data is no longer sent: no HIL_GPS
                                               (gps), or HIL_SENSOR with that group's fields_updated
                                               bits cleared (mag 0x1C0, baro 0x1A00, imu 0x3F).
                                               HIL_SENSOR itself still goes out every step, so
                                               lockstep goes on; its values are left as computed.
    sensor_freeze  target = gps|mag|baro|imu   the sensor keeps reporting, flags as usual, but with
                                               the values of the first sample of the freeze
                                               (HIL_GPS: every field but time_usec repeated)
    gps_degrade    noise_m = 0 (m, >= 0)       extra white noise of that sigma on north, east and
                                               down; eph/epv grow to match
                   fix_loss = false            true: fix_type 1 (no fix), 0 satellites, lat, lon,
                                               alt and velocities 0, eph/epv/cog unknown (65535)
    motor_failure  motor = 1..n                that rotor's thrust (and so its yaw torque and its
                   thrust_factor = 0 (0..1)    power draw) times the factor: 0 = dead, 0.5 = half
    wind           speed (m/s, >= 0)           the mean wind steps to this speed and direction
                   dir_deg = 0 (blowing from)  (gust and turbulence go on); back at the end
    battery_drain  soc_drop (0..1]             at at_s the state of charge falls by soc_drop
                                               (capacity lost, e.g. a failing cell); instant, so
                                               no duration_s
    gcs_link       (no fields)                 the ground-station link is down. The simulator does
                                               not carry that link: it only keeps the fault in its
                                               schedule; the launcher, which owns the GCS link,
                                               asks :meth:`FaultSchedule.active_gcs_link_drop`.

Several active faults combine: stopped/frozen sensors are sets, noise sigmas
add in quadrature, thrust factors on one motor multiply, and of several
wind faults the latest started wins.

Timing: a fault is active for start_us <= t < end_us (integer microseconds
of sim time, start_us = round(at_s 1e6)); the simulation applies it at the
first step whose time is at or after an event. Between events nothing is
looked at: the simulation compares the step time with one precomputed
next-event time, so a schedule costs nothing while no event is due.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field, replace

from sim_bridge.sensors import FLAGS_BARO, FLAGS_IMU, FLAGS_MAG, GpsSample, NormalStream, SensorSample
from sim_bridge.table import REQUIRED, Table
from vocab.geodesy import EARTH_RADIUS

TARGETS = ("gps", "mag", "baro", "imu")
KINDS = {                                  # kind -> its own fields, in order
    "sensor_stop": ("target",),
    "sensor_freeze": ("target",),
    "gps_degrade": ("noise_m", "fix_loss"),
    "motor_failure": ("motor", "thrust_factor"),
    "wind": ("speed", "dir_deg"),
    "battery_drain": ("soc_drop",),
    "gcs_link": (),
}
_READ = {                                  # field -> how to read it from a Table
    "target": lambda t: t.string("target", choices=TARGETS),
    "noise_m": lambda t: t.number("noise_m", positive=False, default=0.0),
    "fix_loss": lambda t: t.boolean("fix_loss", default=False),
    "motor": lambda t: t.integer("motor", minimum=1),
    "thrust_factor": lambda t: t.number("thrust_factor", positive=False, default=0.0, maximum=1.0),
    "speed": lambda t: t.number("speed", positive=False),
    "dir_deg": lambda t: t.number("dir_deg", signed=True, default=0.0),
    "soc_drop": lambda t: t.number("soc_drop", maximum=1.0),
}
HIL_FLAGS = {"imu": FLAGS_IMU, "mag": FLAGS_MAG, "baro": FLAGS_BARO}
HIL_FIELDS = {"imu": ("xacc", "yacc", "zacc", "xgyro", "ygyro", "zgyro"),
              "mag": ("xmag", "ymag", "zmag"),
              "baro": ("abs_pressure", "pressure_alt", "temperature")}
GPS_NO_FIX = 1                             # GPS_FIX_TYPE_NO_FIX
UNKNOWN_U16 = 65535


@dataclass(frozen=True)
class Fault:
    """One timed fault; only the fields of its kind (KINDS) are meaningful."""

    kind: str
    at_s: float
    duration_s: float | None = None
    target: str | None = None
    noise_m: float = 0.0
    fix_loss: bool = False
    motor: int = 0
    thrust_factor: float = 0.0
    speed: float = 0.0
    dir_deg: float = 0.0
    soc_drop: float = 0.0

    @property
    def start_us(self) -> int:
        return round(self.at_s * 1e6)

    @property
    def end_us(self) -> float:
        return math.inf if self.duration_s is None else round((self.at_s + self.duration_s) * 1e6)

    def active(self, t_us: int) -> bool:
        return self.start_us <= t_us < self.end_us

    def as_dict(self) -> dict:
        """The fault as it would be written (kind, its fields, at_s, duration_s if any)."""
        out = {"kind": self.kind, "at_s": self.at_s}
        if self.duration_s is not None:
            out["duration_s"] = self.duration_s
        out.update((name, getattr(self, name)) for name in KINDS[self.kind])
        return out


def parse_fault(raw, where: str = "", source="fault", n_motors: int | None = None,
                now_s: float | None = None) -> Fault:
    """A Fault from a table; ValueError names source, where and the key. ``now_s``: default for at_s."""
    if not isinstance(raw, dict):
        raise ValueError(f"{source}: {where}expected a table, got {raw!r}")
    t = Table(raw, where, source)
    kind = t.string("kind", choices=tuple(KINDS))
    at_s = t.number("at_s", positive=False, default=REQUIRED if now_s is None else now_s)
    duration = t.number("duration_s", default=None)
    fault = Fault(kind, at_s, duration, **{name: _READ[name](t) for name in KINDS[kind]})
    t.done()
    if kind == "gps_degrade" and not (fault.noise_m > 0 or fault.fix_loss):
        t.fail("noise_m", "gps_degrade needs noise_m > 0 or fix_loss = true")
    if kind == "battery_drain" and duration is not None:
        t.fail("duration_s", "battery_drain is instantaneous: leave duration_s out")
    check_motor(fault, n_motors, t)
    return fault


def check_motor(fault: Fault, n_motors: int | None, t: Table) -> None:
    """A motor_failure's motor must exist (when the motor count is known)."""
    if fault.kind == "motor_failure" and n_motors is not None and fault.motor > n_motors:
        t.fail("motor", f"{fault.motor} but the vehicle has {n_motors} motors")


@dataclass(frozen=True)
class Effects:
    """What the active faults do at one instant, combined (see the module docstring)."""

    stopped: frozenset = frozenset()
    frozen: frozenset = frozenset()
    gps_noise_m: float = 0.0
    gps_fix_loss: bool = False
    thrust_factors: dict = field(default_factory=dict)     # motor index from 0 -> factor
    wind: tuple | None = None                               # (speed, dir_deg) or None

    @classmethod
    def of(cls, faults) -> "Effects":
        by_kind: dict[str, list[Fault]] = {}
        for f in faults:
            by_kind.setdefault(f.kind, []).append(f)
        factors: dict[int, float] = {}
        for f in by_kind.get("motor_failure", ()):
            factors[f.motor - 1] = factors.get(f.motor - 1, 1.0) * f.thrust_factor
        gps = by_kind.get("gps_degrade", ())
        winds = sorted(by_kind.get("wind", ()), key=lambda f: f.at_s)
        return cls(stopped=frozenset(f.target for f in by_kind.get("sensor_stop", ())),
                   frozen=frozenset(f.target for f in by_kind.get("sensor_freeze", ())),
                   gps_noise_m=math.sqrt(sum(f.noise_m ** 2 for f in gps)),
                   gps_fix_loss=any(f.fix_loss for f in gps),
                   thrust_factors=factors,
                   wind=(winds[-1].speed, winds[-1].dir_deg) if winds else None)


class FaultSchedule:
    """The faults of one run, kept in start order; see the module docstring."""

    def __init__(self, faults=(), n_motors: int | None = None, source="faults"):
        self.n_motors = n_motors
        self.faults: list[Fault] = []
        self._started = 0                  # faults[:_started] have been returned by start()
        for i, f in enumerate(faults):
            self.add(f, where=f"[{i}] ", source=source)

    def add(self, fault, now_us: int = 0, where: str = "", source="fault") -> Fault:
        """Schedule a Fault or a fault table (at_s defaults to now); returns the Fault."""
        if isinstance(fault, Fault):
            check_motor(fault, self.n_motors, Table({}, where, source))
        else:
            fault = parse_fault(fault, where, source, self.n_motors, now_s=now_us / 1e6)
        starts = [f.start_us for f in self.faults]
        i = max(bisect.bisect_right(starts, fault.start_us), self._started)
        self.faults.insert(i, fault)
        return fault

    def start(self, now_us: int) -> list[Fault]:
        """Faults that have started by now and were not returned before (for instant effects)."""
        first = self._started
        while self._started < len(self.faults) and self.faults[self._started].start_us <= now_us:
            self._started += 1
        return self.faults[first:self._started]

    def active(self, now_us: int) -> list[Fault]:
        return [f for f in self.faults if f.active(now_us)]

    def effects(self, now_us: int) -> Effects:
        return Effects.of(self.active(now_us))

    def next_event_us(self, now_us: int) -> float:
        """Earliest start or end after now_us (inf when none)."""
        times = [t for f in self.faults for t in (f.start_us, f.end_us) if t > now_us]
        return min(times, default=math.inf)

    def active_gcs_link_drop(self, t_s: float) -> bool:
        """Is a gcs_link fault active at sim time t_s? (The launcher cuts the GCS link while it is.)"""
        t_us = round(t_s * 1e6)
        return any(f.kind == "gcs_link" and f.active(t_us) for f in self.faults)


class SensorFaults:
    """Applies the sensor part of :class:`Effects` to HIL_SENSOR and HIL_GPS samples."""

    def __init__(self, seed: int, home):
        self._rng = NormalStream(f"{seed}/gps_fault")
        # metres -> degE7 of latitude / longitude at home (the sensors' spherical earth)
        self._deg7_per_m = (math.degrees(1.0 / EARTH_RADIUS) * 1e7,
                            math.degrees(1.0 / (EARTH_RADIUS * math.cos(math.radians(home[0])))) * 1e7)
        self._held: dict = {}
        self.set(Effects())

    def set(self, effects: Effects) -> bool:
        """Take the effects now active; True if any touches a sensor. A freeze that goes on keeps its values."""
        self.stopped, self.frozen = effects.stopped, effects.frozen
        self.noise_m, self.fix_loss = effects.gps_noise_m, effects.gps_fix_loss
        self._held = {k: v for k, v in self._held.items() if k in self.frozen}
        self._clear = ~sum(HIL_FLAGS[t] for t in self.stopped if t in HIL_FLAGS)
        self._frozen_hil = [t for t in self.frozen if t in HIL_FIELDS]
        return bool(self.stopped or self.frozen or self.noise_m or self.fix_loss)

    def hil_sensor(self, s: SensorSample) -> SensorSample:
        for target in self._frozen_hil:
            names = HIL_FIELDS[target]
            held = self._held.get(target)
            if held is None:
                self._held[target] = tuple(getattr(s, n) for n in names)
            else:
                for n, v in zip(names, held):
                    setattr(s, n, v)
        s.fields_updated &= self._clear
        return s

    def hil_gps(self, g: GpsSample | None) -> GpsSample | None:
        if g is None or "gps" in self.stopped:
            return None
        if "gps" in self.frozen:
            held = self._held.setdefault("gps", g)
            g = replace(held, time_usec=g.time_usec)
        if self.fix_loss:
            return replace(g, fix_type=GPS_NO_FIX, lat=0, lon=0, alt=0, eph=UNKNOWN_U16, epv=UNKNOWN_U16,
                           vel=0, vn=0, ve=0, vd=0, cog=UNKNOWN_U16, satellites_visible=0)
        if self.noise_m:
            g = self._noisy(g)
        return g

    def _noisy(self, g: GpsSample) -> GpsSample:
        gauss, s = self._rng.gauss, self.noise_m
        lat7, lon7 = self._deg7_per_m
        return replace(g, lat=g.lat + round(lat7 * s * gauss()), lon=g.lon + round(lon7 * s * gauss()),
                       alt=g.alt + round(1000.0 * s * gauss()), eph=_with_noise(g.eph, s), epv=_with_noise(g.epv, s))


def _with_noise(accuracy_cm: int, sigma_m: float) -> int:
    """An eph/epv (cm) with extra white noise sigma_m added in quadrature."""
    return min(UNKNOWN_U16 - 1, round(math.hypot(accuracy_cm, 100.0 * sigma_m)))
