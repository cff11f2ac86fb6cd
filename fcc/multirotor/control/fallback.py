"""Fallback control: what flies the vehicle once a control task has failed.

Two tasks of the task table stand by until the TaskFault topic
(fcc/task_faults.py) asks for them; until then each returns at once.

``descent`` (reaction DESCEND or worse), in place of guidance and the
acceleration loop, ahead of the attitude loop: a level descent at
NAV_LAND_SPEED, holding the point where it took over while the position
estimate is valid (level without it).

    a_down = K_V (v_land - v_z)
    u_thr  = u_hover (1 - a_down / g) / (cos(phi) cos(theta))       (Eq. 4, no drag)
    a_h    = -W^2 (p_h - p_0) - 2 W v_h  ->  theta = -a_lon / g,  phi = a_lat / g
                                             (small angles, within TILT_MAX)

u_hover is the acceleration loop's last thrust before the fault, tilt-
compensated (its integrator had found the real hover throttle), kept within
[0.5, 1.5] x the model's g / C_thr. On touchdown (its own land detector, the
commander's rules) the motors go to idle: the commander, if alive, then
disarms. The detector is fed only once the descent is under way (|v_z| has
reached DESCENDING x v_land): while the vehicle speeds up from a hover its
speed is as low as on the ground, under a reference that already descends. It also publishes the descent's TrajectorySetpoint (the land
detector reads its vertical speed) and an idle SysIdStatus, so nothing of a
failed task above it reaches the attitude loop.

``leveller`` (reaction LEVEL or worse), in place of the attitude loop,
ahead of the mixer: a P law on the estimated roll and pitch,

    delta_ail = ATT_R_KP (phi_sp - phi),  delta_ele = ATT_P_KP (theta_sp - theta),  delta_rud = 0

on the mixer's angular-rate feedback tau = delta - K_w omega, which acts as
its D term and damps the yaw rate (seed 004's rate-stabilised vehicle). It
is deliberately not the attitude controller's code, which is what failed.

Not in seed 004 (its emergency mode covers battery and link, which the
commander handles): K_V, W and TILT_MAX are our choices, set low for a
calm, slow landing rather than for tracking; W is the position loop's
default natural frequency (POS_H_WN), critically damped. Velocity damping
alone left the vehicle drifting at (tilt trim error x g) / K (1.96 m over a
10 m descent in SITL); the position term bounds that to trim error x g / W^2.
"""
from __future__ import annotations

import math

from fcc.commander import ON_GROUND
from fcc.control.pid import clamp
from fcc.land_detector import LandDetector
from fcc.model import G, ned_to_lld
from fcc.task_faults import Reaction
from fcc.topics import (ActuatorControls, AttitudeSetpoint, FallbackState, SysIdStatus, TaskFault,
                        TrajectorySetpoint, VehicleAttitude, VehicleLocalPosition, VehicleStatus)

K_V = 1.5                    # 1/s, vertical speed loop
W = 0.7                      # rad/s, horizontal hold (critically damped PD)
TILT_MAX = math.radians(10.0)
DESCENDING = 0.8             # fraction of v_land that counts as descending
NAN = math.nan


class FallbackModule:
    def __init__(self, bus, p):
        self.bus = bus
        self.land = LandDetector(p)
        self.active = False
        self.landed = False
        self.descending = False
        self.u_hover = 0.0
        self.hold = (0.0, 0.0)
        self.configure(p)

    def configure(self, p) -> None:
        self.land.configure(p)
        self.v_land = p["NAV_LAND_SPEED"]
        self.u_model = G / p["MDL_C_THR"]
        self.thr_min, self.thr_max = p["FL_THR_MIN"], p["FL_THR_MAX"]
        self.kp_roll, self.kp_pitch = p["ATT_R_KP"], p["ATT_P_KP"]

    def _reaction(self) -> int:
        fault = self.bus.get(TaskFault)
        return fault.reaction if fault is not None else Reaction.NONE

    def descend(self, now_us: int) -> None:
        if self._reaction() < Reaction.DESCEND:
            return
        att, pos = self.bus.get(VehicleAttitude), self.bus.get(VehicleLocalPosition)
        if att is None or pos is None:
            return
        if not self.active:
            self._start()
        tilt = max(math.cos(att.roll) * math.cos(att.pitch), math.cos(2.0 * TILT_MAX))
        thrust = clamp(self.u_hover * (1.0 - K_V * (self.v_land - pos.vz) / G) / tilt, self.thr_min, self.thr_max)
        self.descending = self.descending or pos.vz >= DESCENDING * self.v_land
        if self.descending and not self.landed:
            self.landed = self.land.update(now_us, True, thrust, pos.vz, self.v_land)
        roll, pitch = self._hold(pos, att.yaw)
        self.bus.publish(AttitudeSetpoint(t_us=now_us, roll=roll, pitch=pitch, yaw=NAN, yaw_rate=0.0,
                                          thrust=self.thr_min if self.landed else thrust, active=not self.landed))
        self.bus.publish(TrajectorySetpoint(t_us=now_us, x=NAN, y=NAN, z=NAN, vx=0.0, vy=0.0, vz=self.v_land,
                                            ax=0.0, ay=0.0, az=0.0, yaw=NAN, yaw_rate=0.0, xtrack=0.0))
        self.bus.publish(SysIdStatus(t_us=now_us, axis=0, signal=0, active=False, value=0.0))
        self.bus.publish(FallbackState(t_us=now_us, landed=self.landed))

    def _start(self) -> None:
        """The hover throttle from the acceleration loop's last setpoint; landed
        if the commander last said so (a fault on the ground never lifts off)."""
        sp, att, st, pos = (self.bus.get(t) for t in (AttitudeSetpoint, VehicleAttitude, VehicleStatus,
                                                      VehicleLocalPosition))
        self.hold = (pos.x, pos.y)
        u = sp.thrust * math.cos(att.roll) * math.cos(att.pitch) if sp is not None and sp.active else self.u_model
        self.u_hover = clamp(u, 0.5 * self.u_model, 1.5 * self.u_model) if math.isfinite(u) else self.u_model
        self.land.reset()
        self.landed = st is None or not st.armed or st.landed_state == ON_GROUND
        self.active = True

    def _hold(self, pos, yaw: float):
        """Roll and pitch that hold the take-over point (level without a valid position)."""
        if not pos.xy_valid:
            return 0.0, 0.0
        kp, kd = W * W, 2.0 * W
        a_lon, a_lat = ned_to_lld(-kp * (pos.x - self.hold[0]) - kd * pos.vx,
                                  -kp * (pos.y - self.hold[1]) - kd * pos.vy, yaw)
        return clamp(a_lat / G, -TILT_MAX, TILT_MAX), clamp(-a_lon / G, -TILT_MAX, TILT_MAX)

    def level(self, now_us: int) -> None:
        if self._reaction() < Reaction.LEVEL:
            return
        sp, att = self.bus.get(AttitudeSetpoint), self.bus.get(VehicleAttitude)
        if sp is None or att is None:
            return
        roll = clamp(self.kp_roll * (sp.roll - att.roll), -1.0, 1.0) if sp.active else 0.0
        pitch = clamp(self.kp_pitch * (sp.pitch - att.pitch), -1.0, 1.0) if sp.active else 0.0
        self.bus.publish(ActuatorControls(t_us=now_us, roll=roll, pitch=pitch, yaw=0.0, thrust=sp.thrust))
