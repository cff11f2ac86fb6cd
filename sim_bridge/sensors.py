"""IMU, magnetometer, barometer and GPS models with seeded noise.

``Sensors(cfg, seed, home, imu_rate_hz)`` turns ground truth into one
HIL_SENSOR's worth (:meth:`Sensors.hil_sensor`, every IMU sample) and one
HIL_GPS's worth (:meth:`Sensors.hil_gps`, when due). cfg keys (all optional)::

    noise        True      False: every output is the exact truth, biases 0
    noise_scale  1.0       multiplies every noise, bias and drift sigma
    imu_bias_scale 1.0     multiplies the IMU's biases alone (turn-on and Gauss-Markov, accel and
                           gyro): 1 the MEMS grade of a small drone (PX4's Gazebo Iris values); an
                           aircraft's tactical-grade IMU is ~0.1 -- in straight flight the accel
                           bias and the tilt are one unobservable error (tilt ~ b / g), so the grade
                           sets how well any filter knows the pitch of an airliner in a climb
    gps_rate_hz  10        mag_rate_hz 100        baro_rate_hz 50
    gps_delay_s  0.1       GPS reports the truth of t - delay (ring buffer of truth)
    gps_noise_m  0.05      GPS horizontal white position noise (m; vertical stays 0.15 m)

A sensor with rate f is due at the first IMU sample in each 1/f interval
(t = 0 included), so rates that do not divide the IMU rate keep their mean.
Random streams are one per sensor, seeded from ``f"{seed}/<sensor>"`` (a
:class:`NormalStream` for the fast ones, ``random.Random`` for GPS), so one
sensor's settings never shift another's noise.

Models (sigmas are before noise_scale; dt = 1/imu_rate_hz)::

    accel = f_body + b_on + b_a + n,   n ~ N(0, N_a^2 / dt),   gyro likewise
    b_on ~ N(0, s_on^2) drawn once (turn-on bias)
    b_{k+1} = phi b_k + sqrt(1 - phi^2) sigma_b n_k,  phi = exp(-dt/tau_b),
    sigma_b = K sqrt(tau_b / 2)     (Gauss-Markov bias with random walk K, PX4 Gazebo IMU plugin)
    mag  = R(q)^T B_ned + n,                 n ~ N(0, 0.005^2) gauss
    baro:  h = h_true + d + n, n ~ N(0, 0.10^2) m, d Gauss-Markov (0.05 m, 300 s);
           abs_pressure = ISA p(h), pressure_alt = h, temperature = ISA T(h_true)
    GPS:   pos = truth(t - delay) + e + n, e Gauss-Markov started at 0 (gps_wander_m
           horizontal = 0.10 m, 1.5x that vertical, tau gps_wander_tau_s = 1800 s),
           n white (gps_noise_m = 0.05 m horizontal, 0.15 m vertical);
           vel = truth(t - delay) + N(0, 0.05^2) m/s

The slow GPS error e starts at zero (a receiver's error relative to the fix
the FCC takes as home) and wanders with std 0.1 m * sqrt(1 - exp(-2 t/tau)).
The default is RTK-grade, a choice: seed 004's centimetre-level pick and
place implies an RTK receiver, and a hover test 30 s after arming then sees
~0.02 m of drift (tau 1800 s). A plain GNSS receiver wanders metres: set
gps_wander_m ~1.5 and gps_wander_tau_s ~300 to fly with one.

Position <-> lat/lon: spherical earth, R = 6378137 m, linearised at home so
the map is exactly invertible (the FCC uses the inverse)::

    lat = lat0 + degrees(n / R),   lon = lon0 + degrees(e / (R cos lat0)),   alt = alt0 - d
"""
from __future__ import annotations

import hashlib
import math
import random
from collections import deque
from dataclasses import dataclass

import numpy as np

from vocab.frames import ned_to_body
from vocab.atmosphere import air
from vocab.geodesy import DEFAULT_HOME, ned_to_geodetic

# Earth field at home, gauss NED: total 0.480 G, inclination 63.6 deg, declination +3.2 deg
# (WMM values for Zurich, 2020s, rounded) -> (F cosI cosD, F cosI sinD, F sinI).
MAG_FIELD_NED = (0.2131, 0.0119, 0.4299)

ACC_NOISE_DENSITY = 1.86e-3      # m/s^2/sqrt(Hz)   PX4 Gazebo IMU plugin (Iris) accelerometerNoiseDensity
GYRO_NOISE_DENSITY = 1.8665e-4   # rad/s/sqrt(Hz)   ... gyroscopeNoiseDensity
ACC_BIAS_WALK = 0.006            # m/s^2/sqrt(s)    ... accelerometerRandomWalk
ACC_BIAS_TAU = 300.0             # s                ... accelerometerBiasCorrelationTime
GYRO_BIAS_WALK = 3.8785e-5       # rad/s/sqrt(s)    ... gyroscopeRandomWalk
GYRO_BIAS_TAU = 1000.0           # s                ... gyroscopeBiasCorrelationTime
ACC_TURN_ON = 0.02               # m/s^2, chosen (Gazebo: 0.196; the FCC does no bias calibration)
GYRO_TURN_ON = 0.002             # rad/s, chosen (Gazebo: 0.0087)
MAG_NOISE = 0.005                # gauss, chosen (Gazebo mag plugin: 0.0004 G/sqrt(Hz) -> 0.004 at 100 Hz)
BARO_ALT_NOISE = 0.10            # m, chosen (>= 0.1 m, a typical MS5611 at 50 Hz)
BARO_DRIFT, BARO_DRIFT_TAU = 0.05, 300.0     # m, s, chosen
GPS_H_NOISE, GPS_V_NOISE = 0.05, 0.15        # m white, chosen (RTK-like, for cm-level tests)
GPS_V_WANDER_RATIO = 1.5                     # vertical / horizontal wander, chosen
GPS_VEL_NOISE = 0.05                         # m/s, chosen
GPS_FIX_3D = 3
COG_MIN_SPEED = 0.2              # m/s: below it the course over ground is reported unknown (65535)

FLAGS_IMU = 0x3F                 # HIL_SENSOR_UPDATED_FLAGS: accel 0x7 | gyro 0x38
FLAGS_MAG = 0x1C0
FLAGS_BARO = 0x200 | 0x800 | 0x1000   # abs_pressure | pressure_alt | temperature
FLAGS_DIFF = 0x400                     # diff_pressure: the pitot's, on vehicles that have one
PITOT_NOISE_PA = 0.5                   # Pa, chosen (an MS4525-class sensor's noise at 50 Hz is ~0.3-1 Pa)

_CFG_DEFAULTS = {"noise": True, "noise_scale": 1.0, "gps_rate_hz": 10.0, "gps_delay_s": 0.1,
                 "mag_rate_hz": 100.0, "baro_rate_hz": 50.0,
                 "gps_wander_m": 0.10, "gps_wander_tau_s": 1800.0,   # RTK-grade slow error, chosen
                 "gps_noise_m": GPS_H_NOISE, "imu_bias_scale": 1.0}


@dataclass(slots=True)
class SensorSample:
    """One HIL_SENSOR worth (SI: m/s^2 FRD specific force, rad/s, gauss, hPa, m, degC)."""

    time_usec: int
    xacc: float
    yacc: float
    zacc: float
    xgyro: float
    ygyro: float
    zgyro: float
    xmag: float
    ymag: float
    zmag: float
    abs_pressure: float
    pressure_alt: float
    temperature: float
    fields_updated: int
    diff_pressure: float = 0.0          # hPa, pitot dynamic pressure (FLAGS_DIFF)


@dataclass(slots=True)
class GpsSample:
    """One HIL_GPS worth, in MAVLink units (degE7, mm AMSL, cm, cm/s, cdeg)."""

    time_usec: int
    fix_type: int
    lat: int
    lon: int
    alt: int
    eph: int
    epv: int
    vel: int
    vn: int
    ve: int
    vd: int
    cog: int
    satellites_visible: int


def isa_pressure_pa(alt_m: float) -> float:
    """ISA troposphere: p = 101325 (1 - 0.0065 h / 288.15)^5.25588 Pa (seed 001's atmosphere constants)."""
    return 101325.0 * (1.0 - 0.0065 * alt_m / 288.15) ** 5.25588


def isa_altitude_m(pressure_pa: float) -> float:
    """Inverse of :func:`isa_pressure_pa`."""
    return 288.15 / 0.0065 * (1.0 - (pressure_pa / 101325.0) ** (1.0 / 5.25588))


def isa_temperature_c(alt_m: float) -> float:
    """ISA troposphere temperature: 15 degC - 6.5 K/km."""
    return 15.0 - 0.0065 * alt_m


class _Schedule:
    """Due once per 1/rate interval of the simulated clock (first at t = 0)."""

    __slots__ = ("rate_per_us", "last")

    def __init__(self, rate_hz: float):
        self.rate_per_us = rate_hz * 1e-6
        self.last = -1

    def due(self, time_usec: int) -> bool:
        k = int(time_usec * self.rate_per_us + 1e-6)
        if k > self.last:
            self.last = k
            return True
        return False


class NormalStream:
    """Seeded normal deviates, drawn from numpy in blocks.

    The hot path needs ~12 deviates per IMU sample; ``random.gauss`` costs
    ~0.35 us each, a value from a pre-drawn block ~0.05 us. Same interface
    as ``random.Random.gauss``; the sequence depends on the seed text only.
    """

    __slots__ = ("_rng", "_block", "_i")
    BLOCK = 4096

    def __init__(self, seed_text: str):
        digest = hashlib.sha256(seed_text.encode()).digest()
        self._rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
        self._block, self._i = [], 0

    def gauss(self, mu: float = 0.0, sigma: float = 1.0) -> float:
        i = self._i
        if i == len(self._block):
            self._block, i = self._rng.standard_normal(self.BLOCK).tolist(), 0
        self._i = i + 1
        return mu + sigma * self._block[i]


class _GaussMarkov:
    """First-order Gauss-Markov vector sampled every dt: x = phi x + sqrt(1 - phi^2) sigma n."""

    __slots__ = ("x", "phi", "kick", "rng")

    def __init__(self, sigmas, tau: float, dt: float, rng: NormalStream | random.Random):
        self.phi = math.exp(-dt / tau)
        self.kick = tuple(s * math.sqrt(1.0 - self.phi * self.phi) for s in sigmas)
        self.x = [0.0] * len(sigmas)
        self.rng = rng

    def advance(self):
        gauss, phi, x = self.rng.gauss, self.phi, self.x
        for i, k in enumerate(self.kick):
            x[i] = phi * x[i] + k * gauss()
        return x


def _cfg(cfg: dict | None) -> dict:
    cfg = {**_CFG_DEFAULTS, **(cfg or {})}
    unknown = set(cfg) - set(_CFG_DEFAULTS)
    if unknown:
        raise ValueError(f"sensors: unknown keys {sorted(unknown)} (known: {sorted(_CFG_DEFAULTS)})")
    for key in ("gps_rate_hz", "mag_rate_hz", "baro_rate_hz", "gps_wander_tau_s"):
        if not float(cfg[key]) > 0:
            raise ValueError(f"sensors: {key} must be > 0, got {cfg[key]!r}")
    keys = ("noise_scale", "gps_delay_s", "gps_wander_m", "gps_noise_m", "imu_bias_scale")
    if min(float(cfg[k]) for k in keys) < 0:
        raise ValueError(f"sensors: {', '.join(keys)} must be >= 0")
    return cfg


class Sensors:
    """All sensors of one vehicle; see the module docstring for models and cfg keys."""

    def __init__(self, cfg: dict | None = None, seed: int = 0, home=DEFAULT_HOME, imu_rate_hz: float = 250.0):
        cfg = _cfg(cfg)
        self.home = tuple(float(h) for h in home)
        s = float(cfg["noise_scale"]) if cfg["noise"] else 0.0
        self.noisy = s > 0.0
        rng = {name: NormalStream(f"{seed}/{name}") for name in ("imu", "mag", "baro", "pitot")}
        rng["gps"] = random.Random(f"{seed}/gps")     # also draws uniforms (satellite count)
        self._rng = rng
        dt = 1.0 / imu_rate_hz
        self._acc_sigma = s * ACC_NOISE_DENSITY / math.sqrt(dt)
        self._gyro_sigma = s * GYRO_NOISE_DENSITY / math.sqrt(dt)
        sb = s * float(cfg["imu_bias_scale"])
        self._acc_bias = _GaussMarkov([sb * ACC_BIAS_WALK * math.sqrt(ACC_BIAS_TAU / 2)] * 3,
                                      ACC_BIAS_TAU, dt, rng["imu"])
        self._gyro_bias = _GaussMarkov([sb * GYRO_BIAS_WALK * math.sqrt(GYRO_BIAS_TAU / 2)] * 3,
                                       GYRO_BIAS_TAU, dt, rng["imu"])
        self.turn_on_bias = tuple(rng["imu"].gauss(0.0, sb * sigma) if s else 0.0
                                  for sigma in (ACC_TURN_ON,) * 3 + (GYRO_TURN_ON,) * 3)
        self._mag_sched = _Schedule(float(cfg["mag_rate_hz"]))
        self._baro_sched = _Schedule(float(cfg["baro_rate_hz"]))
        self._gps_sched = _Schedule(float(cfg["gps_rate_hz"]))
        self._mag_sigma, self._baro_sigma = s * MAG_NOISE, s * BARO_ALT_NOISE
        self._pitot_sigma = s * PITOT_NOISE_PA
        self._baro_drift = _GaussMarkov([s * BARO_DRIFT], BARO_DRIFT_TAU, 1.0 / float(cfg["baro_rate_hz"]),
                                        rng["baro"])
        gps_dt = 1.0 / float(cfg["gps_rate_hz"])
        wander = float(cfg["gps_wander_m"])
        self._gps_wander = _GaussMarkov([s * wander, s * wander, s * wander * GPS_V_WANDER_RATIO],
                                        float(cfg["gps_wander_tau_s"]), gps_dt, rng["gps"])
        h_noise = float(cfg["gps_noise_m"])
        self._gps_noise = (s * h_noise, s * h_noise, s * GPS_V_NOISE)
        self._gps_vel_sigma = s * GPS_VEL_NOISE
        self._gps_delay_us = round(float(cfg["gps_delay_s"]) * 1e6)
        self._history: deque = deque()
        # eph/epv: 1-sigma per-axis position accuracy in cm (PX4 reads them as m * 100), >= 1
        self.eph = max(1, round(100 * s * math.hypot(h_noise, wander)))
        self.epv = max(1, round(100 * s * math.hypot(GPS_V_NOISE, wander * GPS_V_WANDER_RATIO)))
        self._satellites = 11 if self.noisy else 12
        self.mag_field_ned = MAG_FIELD_NED
        self._mag = (0.0, 0.0, 0.0)
        self._baro = (isa_pressure_pa(self.home[2]) / 100.0, self.home[2], isa_temperature_c(self.home[2]))
        self._diff = 0.0

    # -- HIL_SENSOR ------------------------------------------------------------------

    def hil_sensor(self, time_usec: int, f_body, omega, q, alt_amsl: float, airspeed: float | None = None
                   ) -> SensorSample:
        """IMU every call; mag and baro when due (else their last values, flags cleared); with
        ``airspeed`` (m/s, true, along the pitot: a fixed-wing's), the pitot's dynamic pressure
        0.5 rho V^2 at the baro's rate."""
        ax, ay, az = f_body
        gx, gy, gz = omega
        if self.noisy:
            ax, ay, az, gx, gy, gz = self._imu_noise(ax, ay, az, gx, gy, gz)
        flags = FLAGS_IMU
        if self._mag_sched.due(time_usec):
            self._mag = self._magnetometer(q)
            flags |= FLAGS_MAG
        if self._baro_sched.due(time_usec):
            self._baro = self._barometer(alt_amsl)
            flags |= FLAGS_BARO
            if airspeed is not None:
                self._diff = self._pitot(airspeed, alt_amsl)
                flags |= FLAGS_DIFF
        mx, my, mz = self._mag
        pressure, palt, temp = self._baro
        return SensorSample(time_usec, ax, ay, az, gx, gy, gz, mx, my, mz, pressure, palt, temp, flags, self._diff)

    def _imu_noise(self, ax, ay, az, gx, gy, gz):
        gauss = self._rng["imu"].gauss
        sa, sg = self._acc_sigma, self._gyro_sigma
        ba, bg, on = self._acc_bias.advance(), self._gyro_bias.advance(), self.turn_on_bias
        return (ax + on[0] + ba[0] + sa * gauss(), ay + on[1] + ba[1] + sa * gauss(),
                az + on[2] + ba[2] + sa * gauss(), gx + on[3] + bg[0] + sg * gauss(),
                gy + on[4] + bg[1] + sg * gauss(), gz + on[5] + bg[2] + sg * gauss())

    def _magnetometer(self, q):
        mx, my, mz = ned_to_body(q, *self.mag_field_ned)
        if self.noisy:
            gauss, s = self._rng["mag"].gauss, self._mag_sigma
            mx, my, mz = mx + s * gauss(), my + s * gauss(), mz + s * gauss()
        return mx, my, mz

    def _pitot(self, airspeed: float, alt_amsl: float) -> float:
        """Dynamic pressure (hPa) of the true airspeed in the seed-001 atmosphere, with the sensor's noise."""
        q = 0.5 * air(alt_amsl).density * airspeed * airspeed
        if self.noisy:
            q += self._pitot_sigma * self._rng["pitot"].gauss()
        return q / 100.0

    def _barometer(self, alt_amsl: float):
        h = alt_amsl
        if self.noisy:
            h += self._baro_drift.advance()[0] + self._baro_sigma * self._rng["baro"].gauss()
        return isa_pressure_pa(h) / 100.0, h, isa_temperature_c(alt_amsl)

    # -- HIL_GPS ----------------------------------------------------------------------

    def hil_gps(self, time_usec: int, pos_ned, vel_ned) -> GpsSample | None:
        """Record the truth (call once per IMU sample); a GpsSample of truth(t - delay) if due."""
        history = self._history
        history.append((time_usec, pos_ned, vel_ned))
        if not self._gps_sched.due(time_usec):
            return None
        target = time_usec - self._gps_delay_us
        while len(history) > 1 and history[1][0] <= target:
            history.popleft()
        _, (n, e, d), (vn, ve, vd) = history[0]
        if self.noisy:
            (n, e, d), (vn, ve, vd) = self._gps_noise_on((n, e, d), (vn, ve, vd))
        lat, lon, alt = ned_to_geodetic(self.home, n, e, d)
        speed = math.hypot(vn, ve)
        cog = round(math.degrees(math.atan2(ve, vn)) * 100) % 36000 if speed >= COG_MIN_SPEED else 65535
        return GpsSample(time_usec, GPS_FIX_3D, round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
                         self.eph, self.epv, round(speed * 100), round(vn * 100), round(ve * 100),
                         round(vd * 100), cog, self._satellites)

    def _gps_noise_on(self, pos, vel):
        rng = self._rng["gps"]
        gauss, sv = rng.gauss, self._gps_vel_sigma
        wander = self._gps_wander.advance()
        pos = tuple(p + w + s * gauss() for p, w, s in zip(pos, wander, self._gps_noise))
        vel = tuple(v + sv * gauss() for v in vel)
        if rng.random() < 0.05:   # satellites visible wander in 10..12
            self._satellites = min(12, max(10, self._satellites + rng.choice((-1, 1))))
        return pos, vel
