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
from fcc.estimation.accel_observer import AccelObserver, measured_accel
from fcc.estimation.attitude import AttitudeEstimator
from fcc.estimation.position import PositionEstimator
from fcc.model import G
from fcc.topics import (AccelEstimate, ActuatorControls, SensorBaro, SensorGps, SensorImu, SensorMag,
                        VehicleAttitude, VehicleLocalPosition)

PARAM_GROUPS = (attitude.PARAMS, position.PARAMS, accel_observer.PARAMS)
DEFAULT_DT = 0.004


class EstimatorModule:
    def __init__(self, bus, params):
        self.bus = bus
        self.att = AttitudeEstimator(params)
        self.pos = PositionEstimator(params)
        self.obs = AccelObserver(params)
        self._last_t = None
        self._seen = {SensorMag: None, SensorBaro: None, SensorGps: None}

    def configure(self, p) -> None:
        for part in (self.att, self.pos, self.obs):
            part.configure(p)

    def _new(self, topic):
        """The topic's latest sample if it arrived since the last tick."""
        msg = self.bus.get(topic)
        if msg is None or msg is self._seen[topic]:
            return None
        self._seen[topic] = msg
        return msg

    def update(self, now_us: int) -> None:
        imu = self.bus.get(SensorImu)
        if imu is None:
            return
        dt = (imu.t_us - self._last_t) * 1e-6 if self._last_t is not None else DEFAULT_DT
        self._last_t = imu.t_us
        if dt <= 0.0:
            dt = DEFAULT_DT
        att, pos = self.att, self.pos
        mag = self._new(SensorMag)
        if mag is not None:
            att.update_mag(mag.x, mag.y, mag.z)
        att.update_imu(imu.gx, imu.gy, imu.gz, imu.ax, imu.ay, imu.az, dt, (pos.ax, pos.ay, pos.az))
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

    def _observe(self, imu, dt: float) -> None:
        att = self.att
        ctl = self.bus.get(ActuatorControls)
        u_thr = ctl.thrust if ctl is not None else 0.0
        m_lon, m_lat, m_down = measured_accel(att.roll, att.pitch, imu.ax, imu.ay, imu.az)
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
