"""A hand launch: the aircraft held at shoulder height, thrown, then flying on its own (ours; seed
002's wing "has no landing gears and takes off by means of a hand launch", Sec. 2.1).

A fixed-wing start ``{"launch": "hand", ...}`` (sim_bridge/simulation.py, ``--start``):

    speed       m/s the throw releases the aircraft at (along its nose)
    angle_deg   the throw's angle above the horizon, and the aircraft's pitch while held (10)
    height_m    the hand's height above the ground (1.8)
    heading_deg the throw's direction (0)
    delay_s     how long after the autopilot arms the throw comes (2): the thrower waits for
                the arming, as a pilot does; PX4's and ArduPlane's launch detectors keep the
                motor off until they see the throw
    throw_s     the throw's duration (0.25): a constant acceleration speed / throw_s along the
                throw, 40 m/s^2 for 10 m/s -- an overarm throw's 4 g, above PX4's launch
                detector threshold (FW_LAUN_AC_THLD 30 m/s^2)

Phases: HELD -- at rest at the hand, wings level, pitched to the throw's angle (the body's own
dynamics are computed and discarded: the hand holds it, so the accelerometer reads -g and the
motor's thrust goes into the arm); THROWN -- the hand's constant acceleration along the throw,
the attitude still held; then FREE, from the state at release. Armed is what the autopilot's
HIL_ACTUATOR_CONTROLS says (its mode's MAV_MODE_FLAG_SAFETY_ARMED).
"""
from __future__ import annotations

import math

from sim_bridge.table import Table
from vocab.frames import quat_from_euler

HELD, THROWN, FREE = "held", "thrown", "free"


class HandLaunch:
    def __init__(self, start: Table):
        self.speed = start.number("speed")
        self.angle = math.radians(start.number("angle_deg", signed=True, default=10.0, maximum=60.0))
        self.height = start.number("height_m", default=1.8)
        self.heading = math.radians(start.number("heading_deg", signed=True, default=0.0))
        self.delay = start.number("delay_s", positive=False, default=2.0)
        self.throw_s = start.number("throw_s", default=0.25)
        self.phase = HELD
        self.armed_at = None           # the body's time when the autopilot was first seen armed
        self.t0 = None                 # the throw's start
        c, s = math.cos(self.angle), math.sin(self.angle)
        self.direction = (c * math.cos(self.heading), c * math.sin(self.heading), -s)
        self.q = quat_from_euler(0.0, self.angle, self.heading)
        self.position = (0.0, 0.0, -self.height)

    def place(self, body) -> None:
        """Put ``body`` in the hand."""
        body.reset(position=self.position, q=self.q)

    def constrain(self, body, armed: bool) -> None:
        """After the body's step: hold it, or throw it, as the phase says (nothing once free)."""
        if self.phase == FREE:
            return
        t = body.t
        if self.phase == HELD:
            if armed and self.armed_at is None:
                self.armed_at = t
            if self.armed_at is None or t < self.armed_at + self.delay:
                self._hold(body, self.position, (0.0, 0.0, 0.0), 0.0)
                return
            self.phase, self.t0 = THROWN, t
        tau = min(t - self.t0, self.throw_s)
        accel = self.speed / self.throw_s
        d = self.direction
        p = tuple(p0 + 0.5 * accel * tau * tau * di for p0, di in zip(self.position, d))
        self._hold(body, p, tuple(accel * tau * di for di in d), accel if tau < self.throw_s else 0.0)
        if tau >= self.throw_s:
            self.phase = FREE

    def _hold(self, body, p, v, accel: float) -> None:
        body.p, body.v, body.q, body.omega = p, v, self.q, (0.0, 0.0, 0.0)
        body.accel_ned = tuple(accel * di for di in self.direction)
        body.on_ground = False


class AirHold:
    """An in-air start held in trimmed level flight until the autopilot has been armed ``delay`` s -- a
    pilot flying the aircraft until the autopilot takes over (ours, for a vehicle without a take-off of
    its own in SITL: seed 003's transport). While held the aircraft moves on at its trim velocity,
    attitude, thrust and surfaces (FixedWing.start_level's), whatever the channels say; then free."""

    def __init__(self, body, delay: float):
        self.delay = delay
        self.v, self.q, self.thrust = body.v, body.q, body.thrust
        self.surfaces, self.servos, self.nozzle = body.surfaces, body.servos, body.nozzle
        self.p0, self.t0 = body.p, body.t
        self.phase = HELD
        self.armed_at = None

    def constrain(self, body, armed: bool) -> None:
        if self.phase == FREE:
            return
        if armed and self.armed_at is None:
            self.armed_at = body.t
        dt = body.t - self.t0
        body.p = tuple(p + v * dt for p, v in zip(self.p0, self.v))
        body.v, body.q, body.omega = self.v, self.q, (0.0, 0.0, 0.0)
        body.thrust, body.surfaces, body.servos, body.nozzle = self.thrust, self.surfaces, self.servos, self.nozzle
        body.accel_ned = (0.0, 0.0, 0.0)
        if self.armed_at is not None and body.t >= self.armed_at + self.delay:
            self.phase = FREE
