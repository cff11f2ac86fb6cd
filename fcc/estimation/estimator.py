"""Estimator module: sensor topics in, attitude / position / acceleration out.

One task at IMU rate. Each tick it runs the attitude filter on the IMU
sample (with the position filter's NED acceleration removed from the
gravity reference), predicts the position filter with the IMU acceleration
rotated to NED, applies the magnetometer, baro and GPS samples that arrived
since the last tick, and runs the Luenberger acceleration observer with the
throttle and attitude the controllers actually commanded. Sensors only:
ground truth never enters here.

Dead reckoning on air data (a flying fixed-wing whose position has no GPS fix, the AirData topic
fresh): the attitude filter's manoeuvre acceleration is then the centripetal one of the air
velocity v_b = (u, 0, u tan alpha) in body axes, R (omega x v_b), as ArduPilot's DCM
takes it from the airspeed without GPS (dv_b/dt, the airspeed's own change, is left out, as
there); and the position filter's horizontal velocity is corrected towards R v_b plus the wind
learnt while GPS was good (PositionEstimator.update_air_velocity). The sideslip is taken as
zero (coordinated flight, as DCM takes it): the synthetic one, from the small side force
C_Ybeta beta, swung +-13 deg in a turn and put 20 m/s of sideways velocity in. Without either, a turn on the
high-passed a_pos is read as tilt within seconds (the A-37 in a 45 deg bank: roll 5-10 deg and
ground velocity 20 m/s off after 10 s, then lost).

Totality (fcc/finite.py): the filters reject bad samples and clamp dt
themselves (each counts its rejections in ``rejected``), so the module
passes every sample on, and the IMU stamp difference as it is. Its own
filter, the manoeuvre correction fed to the attitude filter, takes a GPS
fix only if its velocity is finite and the updated correction is: one NaN
fix used to leave the correction NaN for the rest of the flight, and the
attitude filter's tilt correction off with it.
"""
from __future__ import annotations

import math
from collections import deque

from fcc.estimation import accel_observer, attitude, position
from fcc.estimation.accel_observer import AccelObserver
from fcc.estimation.attitude import AttitudeEstimator
from fcc.estimation.position import PositionEstimator
from fcc.model import G, ned_to_lld
from fcc.topics import (AccelEstimate, ActuatorControls, AirData, SensorAirspeed, SensorBaro, SensorGps,
                        SensorImu, SensorMag, VehicleAttitude, VehicleLocalPosition)
from vocab.params import Param

PARAMS = (
    Param("EKF_MAN_TAU", 3.0, 0.1, 60.0,
          "Crossover (s) of the attitude filter's manoeuvre acceleration: the position "
          "filter's acceleration above it, GPS-velocity differences below it"),
)
GPS_ACCEL_MAX_GAP_S = 0.5     # fixes further apart than this give no acceleration
GPS_ACCEL_BASELINE_S = 0.5    # velocity differences over this long (chosen: 5 fixes at 10 Hz)
ACCEL_HIST_LEN = 300          # ticks of a_pos integral kept: > GPS delay + baseline + a gap, 250 Hz
PARAM_GROUPS = (PARAMS, attitude.PARAMS, position.PARAMS, accel_observer.PARAMS)
DEFAULT_DT = 0.004


class EstimatorModule:
    def __init__(self, bus, params):
        self.bus = bus
        self.att = AttitudeEstimator(params)
        self.pos = PositionEstimator(params)
        self.obs = AccelObserver(params)
        self._last_t = None
        self._last_imu = None
        self._seen = {SensorMag: None, SensorBaro: None, SensorGps: None, SensorAirspeed: None}
        self._accel_corr = [0.0, 0.0, 0.0]
        self._accel_int = [0.0, 0.0, 0.0]
        self._accel_hist = deque(maxlen=ACCEL_HIST_LEN)
        self._gps_accel_until = 0
        self._gps_fixes = deque()
        self.configure(params)

    def configure(self, p) -> None:
        for part in (self.att, self.pos, self.obs):
            part.configure(p)
        self.man_tau = p["EKF_MAN_TAU"]
        self._gps_delay_us = int(p["EKF_GPS_DELAY"] * 1e6)

    def _new(self, topic):
        """The topic's latest sample if it arrived since the last tick."""
        msg = self.bus.get(topic)
        if msg is None or msg is self._seen[topic]:
            return None
        self._seen[topic] = msg
        return msg

    def update(self, now_us: int) -> None:
        imu = self.bus.get(SensorImu)
        if imu is None or imu is self._last_imu:
            return            # no new IMU sample this tick (a failed IMU): nothing to integrate
        self._last_imu = imu
        dt = (imu.t_us - self._last_t) * 1e-6 if self._last_t is not None else DEFAULT_DT
        self._last_t = imu.t_us
        if dt <= 0.0:
            dt = DEFAULT_DT
        att, pos = self.att, self.pos
        mag = self._new(SensorMag)
        if mag is not None:
            att.update_mag(mag.x, mag.y, mag.z)
        air = self._dead_reckoning_air()
        manoeuvre = self._manoeuvre_accel(dt, imu.t_us)
        if air is not None:
            manoeuvre = att.body_to_ned(*_centripetal(imu, att, _air_velocity(air)))
        att.update_imu(imu.gx, imu.gy, imu.gz, imu.ax, imu.ay, imu.az, dt, manoeuvre)
        if not att.initialised:
            return
        an, ae, ad = att.body_to_ned(imu.ax, imu.ay, imu.az)
        pos.predict(an, ae, ad + G, dt)
        baro = self._new(SensorBaro)
        if baro is not None:
            pos.update_baro(baro.t_us, baro.alt_m)
        if self._new(SensorAirspeed) is not None and air is not None:
            vn, ve, _ = att.body_to_ned(*_air_velocity(air))
            pos.update_air_velocity(vn + air.wind_n, ve + air.wind_e)
        gps = self._new(SensorGps)
        if gps is not None:
            self._difference_gps(gps)
            pos.update_gps(gps.t_us, gps.lat_deg, gps.lon_deg, gps.alt_m, gps.vn, gps.ve, gps.vd, gps.fix_type)
        self._observe(imu, dt)
        self._publish(now_us)

    def _dead_reckoning_air(self):
        """The AirData to dead-reckon on (module docstring), or None: with a GPS fix, on the ground,
        or without air data (a multirotor)."""
        air = self.bus.get(AirData)
        if air is None or not (air.valid and air.flying) or self.pos.xy_valid or not self.att.initialised:
            return None
        return air

    def _manoeuvre_accel(self, dt: float, t_us: int):
        """The attitude filter's manoeuvre compensation: the position filter's
        NED acceleration a_pos plus a slow correction c, ``a_pos + c``.

        With GPS, c low-passes (time constant EKF_MAN_TAU) the difference
        between the acceleration of two GPS velocities GPS_ACCEL_BASELINE_S
        apart and the mean of a_pos over the same (delayed) interval: the low-frequency
        part of the result is the GPS acceleration, which does not depend on
        the attitude. Without fresh GPS, c relaxes to -LP(a_pos): a
        high-passed a_pos.

        a_pos alone closes a loop with a neutral mode: at rest a tilt error d
        and an accelerometer bias g*d look the same to the position filter,
        whose bias state then hands the tilted 'gravity' back to the attitude
        filter -- and the tilt random-walks (0.8 deg in 40 s seen). High-passed
        (what this was before the GPS term), a *sustained* acceleration was
        slowly read as tilt: held 3 s at 3 m/s^2 it left the FL loop's
        estimate 0.3-0.8 m/s^2 off. Comparing over the same interval matters:
        against the undelayed a_pos, the GPS's 0.15 s lag put a pulse of
        0.17 m/s^2 into c at every acceleration step (1 deg of tilt)."""
        pos, c, ia = self.pos, self._accel_corr, self._accel_int
        ia[0] += pos.ax * dt
        ia[1] += pos.ay * dt
        ia[2] += pos.az * dt
        self._accel_hist.append((t_us, ia[0], ia[1], ia[2]))
        if t_us > self._gps_accel_until:
            k = dt / (self.man_tau + dt)
            c[0] += k * (-pos.ax - c[0])
            c[1] += k * (-pos.ay - c[1])
            c[2] += k * (-pos.az - c[2])
        return pos.ax + c[0], pos.ay + c[1], pos.az + c[2]

    def _difference_gps(self, gps) -> None:
        """A GPS fix: update c from it and the 3D fix about GPS_ACCEL_BASELINE_S
        earlier (see _manoeuvre_accel). Over a baseline of several fixes the
        velocity-difference noise (0.05 m/s per fix) is that many times
        smaller than between consecutive fixes; each update still weighs only
        the time since the previous fix, as it carries that much new data."""
        fixes = self._gps_fixes
        if gps.fix_type < 3:
            fixes.clear()
            return
        if not math.isfinite(gps.vn + gps.ve + gps.vd):
            return                              # a rejected sample: neither used nor a baseline
        step_s = (gps.t_us - fixes[-1].t_us) * 1e-6 if fixes else 0.0
        fixes.append(gps)
        while (gps.t_us - fixes[0].t_us) * 1e-6 > GPS_ACCEL_BASELINE_S + 0.5 * step_s:
            fixes.popleft()
        base = fixes[0]
        gap_s = (gps.t_us - base.t_us) * 1e-6
        if not 0.0 < step_s <= GPS_ACCEL_MAX_GAP_S or gap_s <= 0.0:
            return
        i1 = self._accel_integral(gps.t_us - self._gps_delay_us)
        i0 = self._accel_integral(base.t_us - self._gps_delay_us)
        if i0 is None or i1 is None:
            return
        k = step_s / (self.man_tau + step_s)
        c = [cj + k * ((dv - (b - a)) / gap_s - cj) for cj, dv, a, b in
             zip(self._accel_corr, (gps.vn - base.vn, gps.ve - base.ve, gps.vd - base.vd), i0, i1)]
        if math.isfinite(c[0] + c[1] + c[2]):
            self._accel_corr = c
            self._gps_accel_until = gps.t_us + int(GPS_ACCEL_MAX_GAP_S * 1e6)

    def _accel_integral(self, t_us: int):
        """The running integral of a_pos at the latest tick <= t_us (None if too old)."""
        for t, x, y, z in reversed(self._accel_hist):
            if t <= t_us:
                return x, y, z
        return None

    def _observe(self, imu, dt: float) -> None:
        """The observer's measurement is the IMU acceleration in NED *with the
        position filter's bias estimate removed* (accelerometer bias and the
        tilt error seen in NED, both observable through GPS), rotated into
        lon/lat/down. With the raw specific force a 0.02 m/s^2 accelerometer
        bias would pass to the FL loop and leave a position offset of
        bias / omega_n^2 (0.1 m on the X8)."""
        att, pos = self.att, self.pos
        ctl = self.bus.get(ActuatorControls)
        u_thr = ctl.thrust if ctl is not None else 0.0
        m_lon, m_lat = ned_to_lld(pos.ax, pos.ay, att.yaw)
        m_down = pos.az
        lon, lat, down = self.obs.update(m_lon, m_lat, m_down, u_thr, att.roll, att.pitch, dt)
        self.bus.publish(AccelEstimate(t_us=imu.t_us, meas_lon=m_lon, meas_lat=m_lat, meas_down=m_down,
                                       lon=lon, lat=lat, down=down))

    def _publish(self, now_us: int) -> None:
        a, p = self.att, self.pos
        self.bus.publish(VehicleAttitude(
            t_us=now_us, qw=a.qw, qx=a.qx, qy=a.qy, qz=a.qz, roll=a.roll, pitch=a.pitch, yaw=a.yaw,
            p=a.p, q=a.q, r=a.r, converged=a.converged))
        self.bus.publish(VehicleLocalPosition(
            t_us=now_us, x=p.x, y=p.y, z=p.z, vx=p.vx, vy=p.vy, vz=p.vz, ax=p.ax, ay=p.ay, az=p.az,
            xy_valid=p.xy_valid, z_valid=p.z_valid, ref_lat=p.ref_lat, ref_lon=p.ref_lon, ref_alt=p.ref_alt))


def _air_velocity(air):
    """The air velocity in body axes (m/s): (u, 0, u tan alpha), u the true airspeed, in
    coordinated flight (module docstring)."""
    return air.tas, 0.0, air.tas * math.tan(air.alpha)


def _centripetal(imu, att, v):
    """omega x v (body axes, m/s^2) with the bias-corrected gyro."""
    p, q, r = imu.gx - att.bx, imu.gy - att.by, imu.gz - att.bz
    u, v, w = v
    return q * w - r * v, r * u - p * w, p * v - q * u
