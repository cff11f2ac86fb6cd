"""Air data of a fixed-wing: airspeed from the pitot, the wind, and the aerodynamic angles.

- Air density from the barometer, rho = p / (R T) (dry air, R = 287.05 J/(kg K));
- true airspeed from the pitot's dynamic pressure, TAS = sqrt(2 q_c / rho) (a negative
  reading, noise at a standstill, is no airspeed); indicated IAS = sqrt(2 q_c / rho0);
- the angles of attack and sideslip the accelerometer implies ("synthetic" air data, ours):
  the lift and side force are what the specific force across the body says, so with the
  FCC's coefficients C_L = -m f_z / (qbar S) = C_L0 + C_Lalpha alpha + C_Lde de and
  C_Y = m f_y / (qbar S) = C_Ybeta beta (de the last elevator command -- none on a thrust-vectoring
  airframe, whose pitch command moves the nozzles; the thrust's and drag's share of f_z, of order
  alpha^2, left out), low-passed with FWA_ANG_TAU against the accelerometer's noise;
- the wind: the air-relative velocity is (u, u tan beta, u tan alpha) in body axes (u the
  pitot's), turned into NED; the ground velocity less it is one sample of the wind, low-passed
  with FWA_WIND_TAU. Only the horizontal wind is kept (ours; PX4's wind estimator assumes the
  same): a vertical one would be indistinguishable from the angle-of-attack model's error.
  Estimated only in flight (TAS above FWA_WIND_SPD), held on the ground, and held while the
  position has no GPS fix (the estimator then dead-reckons on this wind: it must not learn its
  own drift back as wind, fcc/estimation/estimator.py). An earlier version
  took alpha from the ground velocity less the wind estimate itself: that loop diverged in
  turns (16 m/s of wind in calm air in a 60 deg bank, the A-37 lost) -- the angles must come
  from a measurement that does not pass through the wind estimate.

The back-stepping controller can be given this wind (FWC_USE_WIND; its docstring says why it
needs one in a gust, fcc/fixedwing/control.py why it is off by default).
"""
from __future__ import annotations

import math

from fcc.topics import (ActuatorControls, AirData, SensorAirspeed, SensorBaro, SensorImu, VehicleAttitude,
                        VehicleLocalPosition)
from vocab.frames import body_to_ned
from vocab.params import Param

PARAMS = (
    Param("FWA_WIND_TAU", 5.0, 0.1, 100.0, "Wind estimate low-pass time constant (s)"),
    Param("FWA_WIND_SPD", 30.0, 1.0, 200.0, "Wind is estimated above this true airspeed (m/s)"),
    Param("FWA_ANG_TAU", 0.2, 0.0, 5.0, "Low-pass time constant (s) of the synthetic angle of attack and sideslip"),
    Param("FWA_TIMEOUT", 0.5, 0.05, 5.0, "Air data are invalid when the pitot is older than this (s)"),
)
R_AIR = 287.05
RHO0 = 1.225


class AirDataModule:
    def __init__(self, bus, params, aircraft):
        self.bus = bus
        self.aircraft = aircraft
        self.configure(params)
        self.wind = [0.0, 0.0]
        self.alpha = self.beta = 0.0
        self._last_us = None

    def configure(self, p) -> None:
        self.tau, self.min_speed = p["FWA_WIND_TAU"], p["FWA_WIND_SPD"]
        self.ang_tau = p["FWA_ANG_TAU"]
        self.timeout_us = int(p["FWA_TIMEOUT"] * 1e6)

    def _angles(self, qbar: float, dt: float) -> None:
        """The synthetic alpha and beta from the specific force (module docstring)."""
        imu, ctl = self.bus.get(SensorImu), self.bus.get(ActuatorControls)
        if imu is None:
            return
        model, elevator = self.aircraft.model, self.aircraft.surfaces[1]
        c, qs = model.coefficients, qbar * model.geometry.area
        pitch = ctl.pitch if ctl is not None and not self.aircraft.nozzles else 0.0
        de = elevator.sign * elevator.max_rad * pitch
        alpha = (-model.mass * imu.az / qs - c["C_L0"] - c["C_Lde"] * de) / c["C_Lalpha"]
        beta = model.mass * imu.ay / (qs * c["C_Ybeta"]) if c["C_Ybeta"] else 0.0
        k = 1.0 - math.exp(-dt / self.ang_tau) if self.ang_tau > 0.0 else 1.0
        self.alpha += k * (max(-0.5, min(0.5, alpha)) - self.alpha)
        self.beta += k * (max(-0.5, min(0.5, beta)) - self.beta)

    def update(self, now_us: int) -> None:
        pitot, baro = self.bus.get(SensorAirspeed), self.bus.get(SensorBaro)
        att, pos = self.bus.get(VehicleAttitude), self.bus.get(VehicleLocalPosition)
        if pitot is None or baro is None or att is None or pos is None:
            return
        q = (att.qw, att.qx, att.qy, att.qz)
        rho = baro.pressure_hpa * 100.0 / (R_AIR * (baro.temperature_c + 273.15))
        qc = max(0.0, pitot.diff_pressure_hpa * 100.0)
        tas = math.sqrt(2.0 * qc / rho)
        dt = 0.0 if self._last_us is None else (now_us - self._last_us) * 1e-6
        self._last_us = now_us
        flying = tas > self.min_speed
        if flying and 0.0 < dt < 1.0:
            self._angles(qc, dt)
            if pos.xy_valid:
                self._learn_wind(q, tas, pos, dt)
        self.bus.publish(AirData(t_us=now_us, ias=math.sqrt(2.0 * qc / RHO0), tas=tas, wind_n=self.wind[0],
                                 wind_e=self.wind[1], wind_d=0.0, alpha=self.alpha, beta=self.beta, rho=rho,
                                 valid=now_us - pitot.t_us <= self.timeout_us, flying=flying))

    def _learn_wind(self, q, tas: float, pos, dt: float) -> None:
        an, ae, _ = body_to_ned(q, tas, tas * math.tan(self.beta), tas * math.tan(self.alpha))
        k = 1.0 - math.exp(-dt / self.tau)
        self.wind[0] += k * (pos.vx - an - self.wind[0])
        self.wind[1] += k * (pos.vy - ae - self.wind[1])
