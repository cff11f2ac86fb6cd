"""Seed 002's autopilot loops, as the Micropilot card flies them (Sec. 2.2, ch. 7): the navigator's
FlightPathSetpoint -> surfaces and throttle, for an airframe with ``controller = "pid"``.

Inner loops -- the two the thesis tunes (Fig. 7.2), on the surfaces:

    delta_pitch = C_pitch(s) (theta_d - theta),   delta_roll = C_roll(s) (phi_d - phi)
    C(s) = K_P + K_I / s + K_D s / (s / FWP_D_WC + 1)

deflections in rad of the (virtual) elevator and aileron, positive a positive torque -- the
form and units sitl/experiments/flying_wing_gains.py designs the gains in; the default gains
are its robust set (the thesis puts its robust set, Table 7.2, into the Micropilot). The
derivative is the error's, with the Euler rates from the gyros in place of a difference
quotient (theta' = q cos phi - r sin phi, phi' = p + (q sin phi + r cos phi) tan theta;
fcc/control/pid.py's ``meas_rate``). The integrators stop while their surface is saturated
(ours: anti-windup; the thesis' Simulink loops had none).

Outer loops (the thesis names them, "waypoint at a certain airspeed, bearing and altitude",
but does not tune them; the structure and the gains are ours, Micropilot-like):

- altitude -> pitch: theta_d = FWP_PIT_TRIM + K_P e_h + K_I int e_h, e_h = h_d - h clamped to
  +-FWP_ALT_ERR, theta_d within [-FWP_PIT_MIN, FWP_PIT_MAX]; h_d is the setpoint's altitude (the
  leg's, the climb-out's target, the glide path's below the aircraft on an approach);
- airspeed -> throttle: FWP_THR_TRIM + K_P e_V + K_I int e_V, clamped to 0..1;
- course -> roll: phi_d = FWP_HDG_FF atan(V chi_d' / g) + FWP_HDG_P wrap(chi_d - chi) within
  +-FWP_ROLL_MAX, chi the course over the ground (the navigator's vector field commands a course;
  the thesis' "bearing"); the first term is the coordinated turn's bank for the commanded course
  rate (chi_d' differenced and low-passed over FWP_HDG_TAU), so a loiter circle or a turn needs
  no standing course error to hold its bank (ours; the proportional loop alone flew the 25 m
  circle at 29-31 m). The course loop is slow beside the roll loop (K_P 0.5 rad/rad, a 2 s
  filter): with K_P 1 and 0.5 s the commanded course, which the vector field computes from the
  wobbling position, fed its wobble back and the loiter banked +-50-60 deg with the elevons
  hard over (measured; now a steady 23 deg on the 25 m circle, 22.2 deg the ideal). The bank
  command moves at most FWP_ROLL_SLEW (PX4's roll-rate limit FW_R_RMAX does the like): a 35 deg
  step into a turn overshot to 57 deg on the roll PID's large K_I.

Limits, as the back-stepping module has them (fcc/fixedwing/control.py) and ArduPlane's stall
prevention: the speed command within [FW_AIRSPD_MIN, FW_AIRSPD_MAX]; below FW_AIRSPD_STALL the
pitch command at most level (theta_d <= 0: the thrust's excess goes into speed) and the bank
limit scaled by (V / FW_AIRSPD_STALL)^2, the load factor the wing can still carry; below
FW_MIN_ALT above home (outside take-off and landing) the altitude error at least level.

Phases: FLY as above; LAUNCH (in the hand, fcc/fixedwing/launch.py) and FLARE fly wings level
at a held pitch (FWP_LAUN_PIT, FWP_FLARE_PIT) with the motor off, as ArduPlane holds its
LAND_PITCH_DEG in the flare; ROLLOUT (sliding on the belly) and IDLE centre the surfaces, motor
off. The wing has no rudder: yaw is 0.

Identification (DO_SYSID, fcc/control/sysid.py): in FLY a running excitation is added to its
axis's command -- roll or pitch (-1..1, the mixer's input, as the multirotor adds it) or the
throttle -- while the loops keep flying, so the log's ActuatorControls hold the total input
that ``gcs tune``'s fixed-wing path fits against the attitude.
"""
from __future__ import annotations

import math

from fcc.control.pid import PID
from fcc.fixedwing.control import controller_inputs, near_runway, step_dt
from fcc.fixedwing.phases import FLARE, FLY, LAUNCH
from fcc.topics import ActuatorControls, AttitudeSetpoint, SysIdStatus
from vocab.sysid import AXES
from vocab.atmosphere import G0
from vocab.params import Param

PARAMS = (
    Param("FWP_PIT_P", 1.223, 0.0, 20.0, "Pitch loop K_P: elevator rad per rad (seed 002's robust Complex-RF set)"),
    Param("FWP_PIT_I", 3.486, 0.0, 50.0, "Pitch loop K_I: elevator rad per rad s"),
    Param("FWP_PIT_D", 0.187, 0.0, 5.0, "Pitch loop K_D: elevator rad per rad/s"),
    Param("FWP_ROL_P", 0.321, 0.0, 20.0, "Roll loop K_P: aileron rad per rad (seed 002's robust Complex-RF set)"),
    Param("FWP_ROL_I", 8.134, 0.0, 50.0, "Roll loop K_I: aileron rad per rad s"),
    Param("FWP_ROL_D", 0.342, 0.0, 5.0, "Roll loop K_D: aileron rad per rad/s"),
    Param("FWP_D_WC", 50.0, 1.0, 500.0, "Pitch and roll loops: derivative filter cut-off (rad/s)"),
    Param("FWP_ALT_P", 0.06, 0.0, 2.0, "Altitude loop: pitch rad per m of altitude error"),
    Param("FWP_ALT_I", 0.01, 0.0, 2.0, "Altitude loop: pitch rad per m s"),
    Param("FWP_ALT_ERR", 5.0, 0.5, 100.0, "Altitude loop: altitude error clamp (m)"),
    Param("FWP_PIT_TRIM", 6.8, -20.0, 30.0, "Pitch in level cruise (deg)"),
    Param("FWP_PIT_MAX", 20.0, 0.0, 45.0, "Pitch command limit nose up (deg)"),
    Param("FWP_PIT_MIN", 15.0, 0.0, 45.0, "Pitch command limit nose down (deg)"),
    Param("FWP_SPD_P", 0.1, 0.0, 5.0, "Airspeed loop: throttle per m/s of airspeed error"),
    Param("FWP_SPD_I", 0.05, 0.0, 5.0, "Airspeed loop: throttle per m/s s"),
    Param("FWP_THR_TRIM", 0.35, 0.0, 1.0, "Throttle in level cruise"),
    Param("FWP_HDG_P", 0.5, 0.0, 10.0, "Course loop: roll rad per rad of course error"),
    Param("FWP_HDG_FF", 1.0, 0.0, 2.0, "Course loop: share of the coordinated-turn bank for the course rate"),
    Param("FWP_HDG_TAU", 2.0, 0.0, 10.0, "Course loop: low-pass time constant of the commanded course rate (s)"),
    Param("FWP_ROLL_MAX", 35.0, 5.0, 70.0, "Roll command limit (deg)"),
    Param("FWP_ROLL_SLEW", 60.0, 0.0, 1000.0, "Roll command slew-rate limit (deg/s; 0: none)"),
    Param("FWP_LAUN_PIT", 10.0, -10.0, 30.0, "Pitch held in the hand before a hand launch (deg)"),
    Param("FWP_FLARE_PIT", 8.0, -10.0, 30.0, "Pitch held in the flare, motor off (deg)"),
)


def euler_rates(att):
    """(phi', theta') from the body rates."""
    sp, cp = math.sin(att.roll), math.cos(att.roll)
    return att.p + (att.q * sp + att.r * cp) * math.tan(att.pitch), att.q * cp - att.r * sp


class PidControlModule:
    def __init__(self, bus, params, aircraft):
        self.bus = bus
        self.aircraft = aircraft
        ail, ele, _ = aircraft.surfaces
        self.max_roll_rad, self.max_pitch_rad = ail.max_rad, ele.max_rad
        self.pitch = PID(0.0)
        self.roll = PID(0.0)
        self.alt = PID(0.0)
        self.speed = PID(0.0)
        self.configure(params)
        self._last_us = None
        self._phase = None
        self._chi_d = None             # the last course command (rad) and its low-passed rate (rad/s)
        self._chi_rate = 0.0
        self._phi_d = None             # the last (slewed) bank command (rad)

    def configure(self, p) -> None:
        self.p = {q.name: p[q.name] for q in PARAMS}
        self.p.update({k: p[k] for k in ("FW_AIRSPD_MIN", "FW_AIRSPD_MAX", "FW_AIRSPD_STALL", "FW_MIN_ALT")})
        r = math.radians
        self.pitch.set_gains(p["FWP_PIT_P"], p["FWP_PIT_I"], kd=p["FWP_PIT_D"], wc=p["FWP_D_WC"])
        self.roll.set_gains(p["FWP_ROL_P"], p["FWP_ROL_I"], kd=p["FWP_ROL_D"], wc=p["FWP_D_WC"])
        self.alt.set_gains(p["FWP_ALT_P"], p["FWP_ALT_I"])
        self.speed.set_gains(p["FWP_SPD_P"], p["FWP_SPD_I"])
        self.theta_max, self.theta_min = r(p["FWP_PIT_MAX"]), -r(p["FWP_PIT_MIN"])
        self.phi_max, self.theta_trim = r(p["FWP_ROLL_MAX"]), r(p["FWP_PIT_TRIM"])
        self.launch_pitch, self.flare_pitch = r(p["FWP_LAUN_PIT"]), r(p["FWP_FLARE_PIT"])

    def update(self, now_us: int) -> None:
        inputs = controller_inputs(self.bus)
        if inputs is None:
            return
        sp, att, pos, air, status = inputs
        dt, self._last_us = step_dt(self._last_us, now_us), now_us
        phase = sp.phase if status.armed else None
        if phase != self._phase:
            self._phase = phase
            for loop in (self.pitch, self.roll, self.alt, self.speed):
                loop.reset()
            self._chi_d, self._chi_rate, self._phi_d = None, 0.0, None
        if phase == FLY:
            theta_d, phi_d, throttle = self._guide(dt, sp, att, pos, air, status)
        elif phase in (LAUNCH, FLARE):
            theta_d, phi_d, throttle = (self.launch_pitch if phase == LAUNCH else self.flare_pitch), 0.0, 0.0
        else:
            self.bus.publish(ActuatorControls(t_us=now_us, roll=0.0, pitch=0.0, yaw=0.0, thrust=0.0, brake=0.0))
            self.bus.publish(AttitudeSetpoint(t_us=now_us, roll=0.0, pitch=0.0, yaw=sp.chi, yaw_rate=0.0, thrust=0.0,
                                              active=False))
            return
        roll, pitch = self._attitude(dt, att, phi_d, theta_d)
        excitation = self.bus.get(SysIdStatus)
        if phase == FLY and excitation is not None and excitation.active:
            axis = AXES[excitation.axis]
            roll += excitation.value if axis == "roll" else 0.0
            pitch += excitation.value if axis == "pitch" else 0.0
            throttle = min(1.0, max(0.0, throttle + (excitation.value if axis == "thrust" else 0.0)))
        self.bus.publish(ActuatorControls(t_us=now_us, roll=roll, pitch=pitch, yaw=0.0, thrust=throttle, brake=0.0))
        self.bus.publish(AttitudeSetpoint(t_us=now_us, roll=phi_d, pitch=theta_d, yaw=sp.chi, yaw_rate=0.0,
                                          thrust=throttle, active=True))

    def _guide(self, dt, sp, att, pos, air, status):
        """The outer loops: (theta_d, phi_d, throttle), within the limits of the module docstring."""
        p = self.p
        e_h = 0.0 if math.isnan(sp.down) else max(-p["FWP_ALT_ERR"], min(p["FWP_ALT_ERR"], pos.z - sp.down))
        if status.home_valid and status.home_z - pos.z < p["FW_MIN_ALT"] and not near_runway(sp):
            e_h = max(e_h, 0.0)
        theta_d = self.theta_trim + _held(self.alt, e_h, 0.0, dt, self.theta_min - self.theta_trim,
                                          self.theta_max - self.theta_trim)
        speed = max(p["FW_AIRSPD_MIN"], min(p["FW_AIRSPD_MAX"], sp.speed))
        throttle = p["FWP_THR_TRIM"] + _held(self.speed, speed, air.tas, dt, -p["FWP_THR_TRIM"],
                                             1.0 - p["FWP_THR_TRIM"])
        chi = math.atan2(pos.vy, pos.vx) if math.hypot(pos.vx, pos.vy) > 1.0 else att.yaw
        turn = p["FWP_HDG_FF"] * math.atan(air.tas * self._course_rate(sp.chi, dt) / G0)
        phi_d = turn + p["FWP_HDG_P"] * math.remainder(sp.chi - chi, math.tau)
        phi_max = self.phi_max
        if air.tas < p["FW_AIRSPD_STALL"]:
            theta_d = min(theta_d, 0.0)
            phi_max *= (air.tas / p["FW_AIRSPD_STALL"]) ** 2
        return theta_d, self._slew(max(-phi_max, min(phi_max, phi_d)), dt), throttle

    def _slew(self, phi_d: float, dt: float) -> float:
        step = math.radians(self.p["FWP_ROLL_SLEW"]) * dt
        if self._phi_d is not None and step > 0.0:
            phi_d = max(self._phi_d - step, min(self._phi_d + step, phi_d))
        self._phi_d = phi_d
        return phi_d

    def _course_rate(self, chi_d: float, dt: float) -> float:
        """The commanded course's rate (rad/s), differenced and low-passed over FWP_HDG_TAU."""
        if self._chi_d is not None:
            rate = math.remainder(chi_d - self._chi_d, math.tau) / dt
            tau = self.p["FWP_HDG_TAU"]
            self._chi_rate += (1.0 - math.exp(-dt / tau) if tau > 0.0 else 1.0) * (rate - self._chi_rate)
        self._chi_d = chi_d
        return self._chi_rate

    def _attitude(self, dt, att, phi_d, theta_d):
        """The inner loops: (roll, pitch) commands -1..1."""
        phi_rate, theta_rate = euler_rates(att)
        a, e = self.max_roll_rad, self.max_pitch_rad
        d_roll = _held(self.roll, phi_d, att.roll, dt, -a, a, phi_rate)
        d_pitch = _held(self.pitch, theta_d, att.pitch, dt, -e, e, theta_rate)
        return d_roll / a, d_pitch / e


def _held(loop: PID, setpoint: float, measured: float, dt: float, lo: float, hi: float, rate=None) -> float:
    """``loop`` on ``setpoint - measured`` (``rate``: the measurement's, for the derivative), the output
    within [lo, hi]; the integral is kept where it was while the output saturates (conditional integration)."""
    i = loop.i
    out = loop.update(setpoint, measured, dt, rate)
    if not lo <= out <= hi:
        loop.i = i
        out = max(lo, min(hi, out))
    return out
