"""Seed 000's controller (Rademakers et al., Sec. 4): a longitudinal gain-scheduled LQR on the fighter's
thrust and nozzle pitch, for an airframe with ``controller = "gainsched"`` (fcc/fixedwing/airframe.py).

Longitudinal, on the schedule the airframe names (vocab/gain_schedule.py, ``gcs design gainsched``):
x = (theta, u, w, q) -- the pitch, the body-axes forward and downward airspeeds (the air data's:
u the pitot's, which reads the airspeed along the body x axis, and w = u tan(alpha), fcc/fixedwing/
air_data.py) and the pitch rate -- is fed back about the desired state x_des = (theta_d, u_d, w_d, 0) with the gains
and trim inputs blended at the measured gamma = (u, w) (Eq. 33-34):

    (T, p_n) = U_gamma - K_gamma (x - x_des)

T the engines' thrust (N; the throttle T / max_thrust, both engines alike) and p_n both nozzles'
pitch angle (rad). Where the trim inputs are read (FWG_U_SCHED): 0 at the measured gamma, as Eq. 33-34
write it; 1 (ours, the default) at the desired point (u_d, w_d), the gains still at the measured one.
Read at the measured gamma, the trims' slope over the grid dU/dgamma is a feedback the LQR was not
designed with (the hidden coupling of gain scheduling, the paper's ref. [10]): on the fighter the
paper's law then swings in a slow oscillation (w +-0.3 m/s, about 100 s) that never settles; read at
the reference it settles to the paper's steady-state error, the value the residuals predict
(sitl/experiments/gain_scheduled.py). theta_d is the schedule's trim pitch at (u_d, w_d): with the paper's schedule
(FWG_TRIMS 0) one pitch for every point, that of the nominal trim, so the points are not
equilibria and the residual accelerations (the paper's Table 1) act as a constant disturbance --
the steady-state error the paper reports. With FWG_TRIMS 1 the schedule's points are true trims
(pitch free) and with FWG_INT 1 the law has integral action (ours):

    (T, p_n) = U_gamma - K_x,gamma (x - x_des) - K_I,gamma xi,   xi' = (theta - theta_d, u - u_d)

the LQR of the state augmented with xi (the integrator held while an input saturates; why theta and
u, not the scheduling variables: gcs_tools/design/gainsched.py). Both remove the error: the first
the disturbance itself, the second what the schedule's model does not know (the density changing
with height, which the design holds fixed, the engines' lag, the estimate's bias).

(u_d, w_d): in TRACK the manoeuvre's reference (fcc/fixedwing/track.py) from the phase's start; in
any other flying phase the schedule's nominal point (ours: the fighter has no other longitudinal
controller -- it holds its nominal speed and angle of attack, not a height).

Lateral-directional hold (ours; the paper's study is longitudinal, v = p = r = 0): wings level and the
course the navigator asks for, by a small bank, phi_d = FWG_CRS_P wrap(chi_d - chi) within
+-FWG_BANK_MAX; the elevons' roll command -(FWG_ROL_P (phi - phi_d) + FWG_ROL_D p); the nozzles' yaw
command FWG_YAW_B beta - FWG_YAW_R (r - g tan(phi) / V) -- a tailless airframe has no weathercock
stability (C_nbeta 0), so the yaw vectoring keeps the sideslip at zero and damps the yaw rate
about a coordinated turn's. Gains for the fighter's 3e4 and 1.45e5 kg m^2 at 150 m/s: the roll loop
about 2.9 rad/s with damping 1.1, the sideslip loop about 0.8 rad/s with damping 0.6.
"""
from __future__ import annotations

import math

import numpy as np

from fcc.fixedwing.control import controller_inputs, step_dt
from fcc.fixedwing.phases import FLY, TRACK
from fcc.fixedwing.track import MANOEUVRE, reference
from fcc.topics import ActuatorControls, AttitudeSetpoint
from vocab.atmosphere import G0
from vocab.params import Param

PARAMS = (
    Param("FWG_TRIMS", 0, 0, 1, "Gain schedule: 0 the paper's (pitch held), 1 true trim points", integer=True),
    Param("FWG_INT", 0, 0, 1, "Gain schedule: integral action on the theta and u errors (1 on)", integer=True),
    Param("FWG_U_SCHED", 1, 0, 1, "Gain schedule: trim inputs at 0 the measured (u, w), 1 the desired (u, w)",
          integer=True),
    Param("FWG_CRS_P", 1.0, 0.0, 5.0, "Gain schedule, lateral: bank rad per rad of course error"),
    Param("FWG_BANK_MAX", 10.0, 0.0, 45.0, "Gain schedule, lateral: bank limit (deg)"),
    Param("FWG_ROL_P", 1.0, 0.0, 20.0, "Gain schedule, lateral: roll command per rad of bank error"),
    Param("FWG_ROL_D", 0.5, 0.0, 20.0, "Gain schedule, lateral: roll command per rad/s of roll rate"),
    Param("FWG_YAW_B", 2.0, 0.0, 20.0, "Gain schedule, lateral: nozzle yaw command per rad of sideslip"),
    Param("FWG_YAW_R", 3.0, 0.0, 20.0, "Gain schedule, lateral: nozzle yaw command per rad/s of yaw rate"),
)
FLYING = (FLY, TRACK)
SEV_INFO = 6
TRACK_STARTED = "Track: manoeuvre started"        # the reference's t = 0 (a ground station reads it)


class GainScheduledLaw:
    """Eq. 34 (and its integral form) on one schedule: ``update`` -> (thrust N, nozzle pitch rad)."""

    def __init__(self, schedule, integral: bool, max_thrust: float, nozzle_max: float, trims_at_reference: bool):
        self.schedule, self.integral, self.trims_at_reference = schedule, integral, trims_at_reference
        self.limits = ((0.0, max_thrust), (-nozzle_max, nozzle_max))
        self.xi = np.zeros(2)

    def desired(self, u_d: float, w_d: float) -> np.ndarray:
        """x_des: (theta_d, u_d, w_d, 0), theta_d the schedule's trim pitch at (u_d, w_d)."""
        _, _, x_trim = self.schedule.blend((u_d, w_d))
        return np.array([x_trim[0], u_d, w_d, 0.0])

    def update(self, x, x_des, dt: float):
        k, inputs, _ = self.schedule.blend((x[1], x[2]), self.integral)
        if self.trims_at_reference:
            _, inputs, _ = self.schedule.blend((x_des[1], x_des[2]))
        dx = np.asarray(x, float) - x_des
        if self.integral:
            k_x, k_i = k
            out = inputs - k_x @ dx - k_i @ self.xi
        else:
            out = inputs - k @ dx
        clamped = [min(hi, max(lo, v)) for v, (lo, hi) in zip(out, self.limits)]
        if self.integral and clamped == list(out):          # conditional integration
            self.xi += dx[0:2] * dt
        return clamped[0], clamped[1]


class GainScheduledControlModule:
    def __init__(self, bus, params, aircraft):
        self.bus, self.aircraft = bus, aircraft
        self._last_us = self._phase = self._track_t0 = None
        self.law = None
        self.configure(params)

    def configure(self, p) -> None:
        self.p = {name: p[name] for name in (*(q.name for q in PARAMS), *MANOEUVRE)}
        self.law = None              # rebuilt at the next step with the schedule and form asked for

    def _new_law(self) -> GainScheduledLaw:
        a = self.aircraft
        schedule = a.schedules[int(self.p["FWG_TRIMS"])]
        return GainScheduledLaw(schedule, bool(self.p["FWG_INT"]), a.model.max_thrust, a.nozzles[0][0].max_rad,
                                bool(self.p["FWG_U_SCHED"]))

    def update(self, now_us: int) -> None:
        inputs = controller_inputs(self.bus)
        if inputs is None:
            return
        sp, att, pos, air, status = inputs
        dt, self._last_us = step_dt(self._last_us, now_us), now_us
        phase = sp.phase if status.armed and air.flying else None
        if phase != self._phase:
            self._phase, self.law = phase, None
            self._track_t0 = now_us * 1e-6 if phase == TRACK else None
            if phase == TRACK:
                self.bus.emit(SEV_INFO, TRACK_STARTED)
        if phase not in FLYING:
            self.bus.publish(ActuatorControls(t_us=now_us, roll=0.0, pitch=0.0, yaw=0.0, thrust=0.0, brake=0.0))
            return
        if self.law is None:
            self.law = self._new_law()
        x, x_des = self._longitudinal(now_us, att, air)
        thrust, p_n = self.law.update(x, x_des, dt)
        roll, yaw, phi_d = self._lateral(sp, att, pos, air)
        a = self.aircraft
        pitch = a.nozzles[0][0].command(p_n)
        self.bus.publish(ActuatorControls(t_us=now_us, roll=roll, pitch=pitch, yaw=yaw,
                                          thrust=thrust / a.model.max_thrust, brake=0.0))
        self.bus.publish(AttitudeSetpoint(t_us=now_us, roll=phi_d, pitch=float(x_des[0]), yaw=sp.chi, yaw_rate=0.0,
                                          thrust=thrust / a.model.max_thrust, active=True))

    def _longitudinal(self, now_us: int, att, air):
        """(x, x_des) now."""
        x = (att.pitch, air.tas, air.tas * math.tan(air.alpha), att.q)
        nominal = self.law.schedule.nominal
        if self._track_t0 is None:
            u_d, w_d = nominal
        else:
            u_d, w_d, _, _ = reference(now_us * 1e-6 - self._track_t0, nominal, self.p)
        return x, self.law.desired(u_d, w_d)

    def _lateral(self, sp, att, pos, air):
        """(roll command, nozzle yaw command, phi_d): the hold of the module docstring."""
        p = self.p
        chi = math.atan2(pos.vy, pos.vx) if math.hypot(pos.vx, pos.vy) > 1.0 else att.yaw
        bank = math.radians(p["FWG_BANK_MAX"])
        phi_d = max(-bank, min(bank, p["FWG_CRS_P"] * math.remainder(sp.chi - chi, math.tau)))
        roll = -(p["FWG_ROL_P"] * (att.roll - phi_d) + p["FWG_ROL_D"] * att.p)
        r_turn = G0 * math.tan(att.roll) / max(air.tas, 1.0)
        yaw = p["FWG_YAW_B"] * air.beta - p["FWG_YAW_R"] * (att.r - r_turn)
        return max(-1.0, min(1.0, roll)), max(-1.0, min(1.0, yaw)), phi_d
