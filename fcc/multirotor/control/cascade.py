"""The seed-004 control cascade as four scheduler modules (Fig. 1).

    NavTarget --PositionModule--> AccelSetpoint --AccelModule--> AttitudeSetpoint
      --AttitudeModule--> ActuatorControls --MixerModule--> motor outputs

- PositionModule (50 Hz): guidance reference (fcc.multirotor.guidance) tracked by the
  position PD of Eq. 33-34; acceleration command rotated into lon/lat/down.
- AccelModule (125 Hz): the FL controller (section 2.2) or, with
  ACC_CTRL = 1, the FF-PID baseline of section 4.1, on the Luenberger-
  observed acceleration.
- AttitudeModule (250 Hz): roll/pitch PID and heading hold + yaw-rate FF-PI.
- MixerModule (250 Hz): allocation with angular-rate feedback.

Ground handling, like PX4's spool-up: disarmed -> motors off; armed on the
ground (not taking off) -> motors at idle with every integrator held in
reset; take-off starts the acceleration loop from ACC_TKO_FRAC of hover
throttle, and until the vehicle is airborne the horizontal command equals
the observed acceleration, so no tilt winds up against ground friction.
"""
from __future__ import annotations

import math

from fcc.commander import ON_GROUND
from fcc.multirotor.control import attitude, ffpid_accel, fl_accel, mixer, position
from fcc.multirotor.control.attitude import AttitudeController
from fcc.multirotor.control.ffpid_accel import FFPIDAccelController
from fcc.multirotor.control.fl_accel import FLAccelController
from fcc.multirotor.control.mixer import Mixer
from fcc.multirotor.control.position import PositionController
from fcc.multirotor.guidance import Reference, cross_track
from fcc.model import G, ned_to_lld
from fcc.topics import (AccelEstimate, AccelSetpoint, ActuatorControls, ActuatorOutputs, AttitudeSetpoint,
                        NavTarget, OffboardSetpoint, SensorImu, SysIdStatus, TrajectorySetpoint, VehicleAttitude,
                        VehicleLocalPosition, VehicleStatus)
from vocab.params import Param
from vocab import modes

DRAG_V_TAU = 0.5      # s, low-pass of the drag-measured air velocity (accelerometer noise / C is large)
DRAG_OFFSET_TAU = 10.0  # s, learning the drag velocity's offset (accelerometer bias, wind) while GPS is good
DRAG_V_GAIN = 2.0     # 1/s, velocity damping without GPS

PARAMS = (
    Param("ACC_CTRL", 0, 0, 1, "Acceleration controller: 0 = feedback linearisation, 1 = FF-PID (sec. 4.1)",
          integer=True),
    Param("ACC_TKO_FRAC", 0.8, 0.0, 1.0, "Throttle at take-off start, fraction of hover throttle"),
    Param("POS_FF_LEAD", 0.3, 0.0, 1.0,
          "Extra lead of the acceleration feed-forward for the attitude loop's lag (s), added to 1/FL_H_KP"),
)
PARAM_GROUPS = (PARAMS, attitude.PARAMS, ffpid_accel.PARAMS, fl_accel.PARAMS, mixer.PARAMS, position.PARAMS)


def _flying(status, target) -> bool:
    """Armed and either airborne or taking off: the loops are live."""
    if status is None or not status.armed:
        return False
    return status.landed_state != ON_GROUND or (target is not None and target.takeoff)


def _dt(module, now_us: int, default: float) -> float:
    last, module._last_us = module._last_us, now_us
    if last is None or now_us <= last:
        return default
    return (now_us - last) * 1e-6


class PositionModule:
    def __init__(self, bus, p):
        self.bus = bus
        self.ref = Reference(p)
        self.pd = PositionController(p)
        self._last_us = None
        self._live = False
        self.hold_yaw = math.nan
        self.configure(p)

    def configure(self, p) -> None:
        self.ref.configure(p)
        self.pd.configure(p)
        self.lead_h = (1.0 / p["FL_H_KP"] if p["FL_H_KP"] > 0 else 0.0) + p["POS_FF_LEAD"]

    def update(self, now_us: int) -> None:
        dt = _dt(self, now_us, 0.02)
        target = self.bus.get(NavTarget)
        pos = self.bus.get(VehicleLocalPosition)
        att = self.bus.get(VehicleAttitude)
        status = self.bus.get(VehicleStatus)
        if target is None or pos is None or att is None:
            return
        live = _flying(status, target)
        if not live or not self._live:
            self.ref.reset(pos.x, pos.y, pos.z)
        self._live = live
        offboard = self.bus.get(OffboardSetpoint)
        if live and (status.main_mode, status.sub_mode) == modes.OFFBOARD and offboard is not None:
            self._offboard(now_us, offboard, pos, att)
            return
        if not pos.xy_valid:
            self._without_position(now_us, target, pos, att, dt)
            return
        ref = self.ref
        ref.update(target, pos, dt)
        # feed-forward through the acceleration loop's inverse: it responds as
        # K_P/(s + K_P) (Eq. 22), so a + j/K_P arrives as a on time
        lead = self.lead_h
        an, ae, ad = self.pd.update(pos.x, pos.y, pos.z, pos.vx, pos.vy, pos.vz, ref.x, ref.y, ref.z,
                                    ref.vx, ref.vy, ref.vz, ref.ax + lead * ref.jx, ref.ay + lead * ref.jy,
                                    ref.az)
        self.hold_yaw = target.yaw
        xtrack = 0.0 if math.isnan(target.from_x) else cross_track(
            pos.x, pos.y, target.from_x, target.from_y, target.x, target.y)[0]
        self.bus.publish(TrajectorySetpoint(t_us=now_us, x=ref.x, y=ref.y, z=ref.z, vx=ref.vx, vy=ref.vy,
                                            vz=ref.vz, ax=ref.ax, ay=ref.ay, az=ref.az, yaw=target.yaw,
                                            yaw_rate=0.0, xtrack=xtrack))
        self._publish_accel(now_us, an, ae, ad, att.yaw, target.yaw, 0.0)

    def _without_position(self, now_us, target, pos, att, dt) -> None:
        """No horizontal position (GPS lost): zero horizontal acceleration
        command -- the acceleration module holds the attitude level, attitude
        and baro only -- while the vertical axis follows the target (e.g.
        landing)."""
        ref = self.ref
        ref.update(target, pos, dt)
        _, _, ad = self.pd.update(pos.x, pos.y, pos.z, pos.vx, pos.vy, pos.vz, math.nan, math.nan, ref.z,
                                  0.0, 0.0, ref.vz, 0.0, 0.0, ref.az)
        self.ref.reset(pos.x, pos.y, ref.z, 0.0, 0.0, ref.vz)
        # the land detector reads the descent from here (a stale hover reference
        # kept the FF-PID baseline, which holds hover throttle, from ever landing)
        self.bus.publish(TrajectorySetpoint(t_us=now_us, x=math.nan, y=math.nan, z=ref.z, vx=0.0, vy=0.0,
                                            vz=ref.vz, ax=0.0, ay=0.0, az=ref.az, yaw=target.yaw, yaw_rate=0.0,
                                            xtrack=0.0))
        self._publish_accel(now_us, 0.0, 0.0, ad, att.yaw, target.yaw, 0.0)

    def _offboard(self, now_us, sp, pos, att) -> None:
        """Offboard: the PD on whatever position/velocity is commanded; an axis
        commanded by acceleration only takes it as A_cmd directly, and a pure
        acceleration setpoint skips the position loop's limits too (the FL
        controller's tilt and thrust limits still apply)."""
        accel, pure = [], True
        for p_sp, v_sp, a_sp, p, v, kp, kd in (
                (sp.x, sp.vx, sp.ax, pos.x, pos.vx, self.pd.kp_h, self.pd.kd_h),
                (sp.y, sp.vy, sp.ay, pos.y, pos.vy, self.pd.kp_h, self.pd.kd_h),
                (sp.z, sp.vz, sp.az, pos.z, pos.vz, self.pd.kp_v, self.pd.kd_v)):
            a_ff = 0.0 if math.isnan(a_sp) else a_sp
            if math.isnan(p_sp) and math.isnan(v_sp):
                accel.append(a_ff)
                continue
            pure = False
            a = kd * ((0.0 if math.isnan(v_sp) else v_sp) - v) + a_ff
            accel.append(a if math.isnan(p_sp) else a + kp * (p_sp - p))
        an, ae, ad = accel if pure else self.pd.limit(*accel)
        if not math.isnan(sp.yaw):
            self.hold_yaw = sp.yaw
        yaw, rate = (math.nan, sp.yaw_rate) if not math.isnan(sp.yaw_rate) else (self.hold_yaw, 0.0)
        if not math.isnan(sp.yaw_rate):
            self.hold_yaw = att.yaw
        self._publish_accel(now_us, an, ae, ad, att.yaw, yaw, rate)

    def _publish_accel(self, now_us, an, ae, ad, yaw_now, yaw_sp, yaw_rate) -> None:
        lon, lat = ned_to_lld(an, ae, yaw_now)
        self.bus.publish(AccelSetpoint(t_us=now_us, lon=lon, lat=lat, down=ad, yaw=yaw_sp, yaw_rate=yaw_rate))


class AccelModule:
    def __init__(self, bus, p):
        self.bus = bus
        self.fl = FLAccelController(p)
        self.ffpid = FFPIDAccelController(p)
        self.configure(p)
        self._last_us = None
        self._live = False
        self._drag_v = [0.0, 0.0]
        self._drag_offset = [0.0, 0.0]

    def configure(self, p) -> None:
        self.fl.configure(p)
        self.ffpid.configure(p)
        self.ctrl = self.ffpid if p["ACC_CTRL"] == 1 else self.fl
        self.u_hover = G / p["MDL_C_THR"]
        self.c_lon, self.c_lat = max(p["MDL_C_LON"], 1e-3), max(p["MDL_C_LAT"], 1e-3)
        self.u_takeoff = p["ACC_TKO_FRAC"] * self.u_hover
        self.u_idle = p["FL_THR_MIN"]

    def update(self, now_us: int) -> None:
        dt = _dt(self, now_us, 0.008)
        status = self.bus.get(VehicleStatus)
        sp = self.bus.get(AccelSetpoint)
        est = self.bus.get(AccelEstimate)
        att = self.bus.get(VehicleAttitude)
        live = _flying(status, self.bus.get(NavTarget)) and sp is not None and est is not None
        if not live:
            self._live = False
            self.bus.publish(AttitudeSetpoint(t_us=now_us, roll=0.0, pitch=0.0, yaw=math.nan, yaw_rate=0.0,
                                              thrust=self.u_idle if status and status.armed else 0.0,
                                              active=False))
            return
        if not self._live:
            self.ctrl.reset(self.u_takeoff if status.landed_state == ON_GROUND else self.u_hover)
            self._live = True
        pos = self.bus.get(VehicleLocalPosition)
        blind = pos is not None and not pos.xy_valid
        a_lon, a_lat = (est.lon, est.lat) if status.landed_state == ON_GROUND or blind else (sp.lon, sp.lat)
        roll, pitch, thrust = self.ctrl.update(a_lon, a_lat, sp.down, est.lon, est.lat, est.down,
                                               att.roll, att.pitch, att.r, dt)
        if blind:
            roll, pitch = self._drag_damped_attitude(att, dt)
        elif pos is not None:
            self._learn_drag_offset(pos, att, dt)
        self.bus.publish(AttitudeSetpoint(t_us=now_us, roll=roll, pitch=pitch, yaw=sp.yaw, yaw_rate=sp.yaw_rate,
                                          thrust=thrust, active=True))


    def _drag_velocity(self, dt):
        """Air velocity from drag: thrust is along body -z, so the body x/y
        specific force is the drag of Eq. 2-3, f = -C v_air, i.e. v = -f/C
        (small tilt: body ~ lon/lat axes), low-passed (accelerometer noise / C
        is large)."""
        imu = self.bus.get(SensorImu)
        k = dt / (DRAG_V_TAU + dt)
        v = self._drag_v
        v[0] += k * (-imu.ax / self.c_lon - v[0])
        v[1] += k * (-imu.ay / self.c_lat - v[1])
        return v

    def _learn_drag_offset(self, pos, att, dt):
        """With GPS: the drag velocity minus the estimated ground velocity is
        the accelerometer bias (as b/C) plus the wind; learnt slowly so that,
        without GPS, drag gives ground velocity."""
        v = self._drag_velocity(dt)
        g_lon, g_lat = ned_to_lld(pos.vx, pos.vy, att.yaw)
        k, off = dt / (DRAG_OFFSET_TAU + dt), self._drag_offset
        off[0] += k * (v[0] - g_lon - off[0])
        off[1] += k * (v[1] - g_lat - off[1])

    def _drag_damped_attitude(self, att, dt):
        """GPS lost: the accelerometer alone can't tell an acceleration from a
        tilt, but it does measure drag (:meth:`_drag_velocity`). Fly level
        with the ground velocity from drag damped to zero (thrust vector
        X = -a_lon, Y = a_lat for a = -K v), on attitude, accelerometer and
        baro only. Not in seed 004: drag-aided flight is how multirotor
        estimators survive a GPS outage; the drag model is the seed's."""
        v = self._drag_velocity(dt)
        v_lon, v_lat = v[0] - self._drag_offset[0], v[1] - self._drag_offset[1]
        self.ctrl.level()
        x, y = DRAG_V_GAIN * v_lon, -DRAG_V_GAIN * v_lat
        roll, pitch, _ = self.ctrl.attitude(*self.ctrl.limit(x, y, self.ctrl.z), att.roll, att.pitch)
        return roll, pitch


class AttitudeModule:
    def __init__(self, bus, p):
        self.bus = bus
        self.ctrl = AttitudeController(p)
        self._last_us = None
        self._live = False

    def configure(self, p) -> None:
        self.ctrl.configure(p)

    def update(self, now_us: int) -> None:
        dt = _dt(self, now_us, 0.004)
        sp = self.bus.get(AttitudeSetpoint)
        att = self.bus.get(VehicleAttitude)
        if sp is None or att is None:
            return
        if not sp.active:
            if self._live:
                self.ctrl.reset()
                self._live = False
            self.bus.publish(ActuatorControls(t_us=now_us, roll=0.0, pitch=0.0, yaw=0.0, thrust=sp.thrust))
            return
        self._live = True
        r_cmd = sp.yaw_rate if math.isnan(sp.yaw) else self.ctrl.heading_rate(sp.yaw, att.yaw, sp.yaw_rate)
        d = (*self.ctrl.update(sp.roll, sp.pitch, r_cmd, att.roll, att.pitch, att.p, att.q, att.r, dt), sp.thrust)
        sid = self.bus.get(SysIdStatus)
        if sid is not None and sid.active:       # identification: excitation added at the mixer input
            d = tuple(v + sid.value if i == sid.axis - 1 else v for i, v in enumerate(d))
        self.bus.publish(ActuatorControls(t_us=now_us, roll=d[0], pitch=d[1], yaw=d[2], thrust=d[3]))


class MixerModule:
    def __init__(self, bus, p, rotors):
        self.bus = bus
        self.mixer = Mixer(rotors, p)
        self.outputs = [0.0] * self.mixer.n

    def configure(self, p) -> None:
        self.mixer.configure(p)

    def update(self, now_us: int) -> None:
        status = self.bus.get(VehicleStatus)
        ctl = self.bus.get(ActuatorControls)
        att = self.bus.get(VehicleAttitude)
        n = self.mixer.n
        if status is None or not status.armed or ctl is None or att is None:
            self.outputs = [0.0] * n
        elif not self.bus.get(AttitudeSetpoint).active:
            self.outputs = [self.mixer.idle] * n
        else:
            self.outputs = self.mixer.update(ctl.thrust, ctl.roll, ctl.pitch, ctl.yaw, att.p, att.q, att.r)
        self.bus.publish(ActuatorOutputs(t_us=now_us, motors=self.outputs))
