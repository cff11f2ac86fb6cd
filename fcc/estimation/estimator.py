"""Estimator module: sensor topics in, attitude / position / acceleration out.

One task at IMU rate. Each tick it runs the attitude filter on the IMU
sample (with the position filter's NED acceleration removed from the
gravity reference), predicts the position filter with the IMU acceleration
rotated to NED, applies the magnetometer, baro and GPS samples that arrived
since the last tick, and runs the Luenberger acceleration observer with the
throttle and attitude the controllers actually commanded. Sensors only:
ground truth never enters here.
"""
from __future__ import annotations

from fcc.estimation import accel_observer, attitude, position
from fcc.estimation.accel_observer import AccelObserver
from fcc.estimation.attitude import AttitudeEstimator
from fcc.estimation.position import PositionEstimator
from fcc.model import G, ned_to_lld
from fcc.params import Param
from fcc.topics import (AccelEstimate, ActuatorControls, SensorBaro, SensorGps, SensorImu, SensorMag,
                        VehicleAttitude, VehicleLocalPosition)

PARAMS = (
    Param("EKF_MAN_TAU", 3.0, 0.1, 60.0,
          "High-pass time constant of the manoeuvre acceleration fed to the attitude filter (s)"),
)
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
        self._seen = {SensorMag: None, SensorBaro: None, SensorGps: None}
        self._accel_lp = [0.0, 0.0, 0.0]
        self.configure(params)

    def configure(self, p) -> None:
        for part in (self.att, self.pos, self.obs):
            part.configure(p)
        self.man_tau = p["EKF_MAN_TAU"]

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
        att.update_imu(imu.gx, imu.gy, imu.gz, imu.ax, imu.ay, imu.az, dt, self._manoeuvre_accel(dt))
        if not att.initialised:
            return
        an, ae, ad = att.body_to_ned(imu.ax, imu.ay, imu.az)
        pos.predict(an, ae, ad + G, dt)
        baro = self._new(SensorBaro)
        if baro is not None:
            pos.update_baro(baro.t_us, baro.alt_m)
        gps = self._new(SensorGps)
        if gps is not None:
            pos.update_gps(gps.t_us, gps.lat_deg, gps.lon_deg, gps.alt_m, gps.vn, gps.ve, gps.vd, gps.fix_type)
        self._observe(imu, dt)
        self._publish(now_us)

    def _manoeuvre_accel(self, dt: float):
        """The position filter's NED acceleration, high-passed (time constant
        EKF_MAN_TAU), as the attitude filter's manoeuvre compensation.

        Fed unfiltered it closes a loop with a neutral mode: at rest a tilt
        error d and an accelerometer bias g*d look the same to the position
        filter, whose bias state then hands the tilted 'gravity' back to the
        attitude filter -- and the tilt random-walks (0.8 deg in 40 s seen).
        High-passed, gravity alone levels the estimate in steady flight while
        manoeuvres of a few seconds are still compensated."""
        pos, lp = self.pos, self._accel_lp
        k = dt / (self.man_tau + dt)
        lp[0] += k * (pos.ax - lp[0])
        lp[1] += k * (pos.ay - lp[1])
        lp[2] += k * (pos.az - lp[2])
        return pos.ax - lp[0], pos.ay - lp[1], pos.az - lp[2]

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
