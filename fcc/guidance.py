"""Guidance reference: a speed- and acceleration-limited path to the target.

The navigator gives a target; jumping the position setpoint there would ask
the PD loop (Eq. 33-34) for huge accelerations. Instead a reference point
moves towards it with a trapezoidal speed profile: desired speed
``min(v_max, sqrt(2 a_max d))`` along the straight line to the target
(distance ``d``), reached under the acceleration limit ``a_max``; the
reference's velocity and acceleration are fed forward to the PD loop.
Horizontal motion is limited as a vector, so legs stay straight. An axis
whose target position is NaN is flown by velocity (e.g. landing).
"""
from __future__ import annotations

import math

from fcc.params import Param

PARAMS = (
    Param("GDN_ACC_H", 2.0, 0.2, 10.0, "Horizontal acceleration limit of the reference (m/s^2)"),
    Param("GDN_ACC_V", 1.5, 0.2, 10.0, "Vertical acceleration limit of the reference (m/s^2)"),
)


def _profile_speed(distance: float, v_max: float, a_max: float) -> float:
    """Trapezoid: cruise at v_max, brake so as to stop at the target."""
    return min(v_max, math.sqrt(2.0 * a_max * distance))


class Reference:
    """Reference position/velocity/acceleration (local NED)."""

    def __init__(self, p):
        self.configure(p)
        self.reset(0.0, 0.0, 0.0)

    def configure(self, p) -> None:
        self.acc_h = p["GDN_ACC_H"]
        self.acc_v = p["GDN_ACC_V"]

    def reset(self, x: float, y: float, z: float, vx: float = 0.0, vy: float = 0.0, vz: float = 0.0) -> None:
        self.x, self.y, self.z = x, y, z
        self.vx, self.vy, self.vz = vx, vy, vz
        self.ax = self.ay = self.az = 0.0

    def update(self, target, pos, dt: float) -> None:
        """Advance the reference one step towards ``target`` (a NavTarget)."""
        self._horizontal(target, pos, dt)
        self._vertical(target, pos, dt)

    def _horizontal(self, t, pos, dt: float) -> None:
        if math.isnan(t.x) or math.isnan(t.y):
            wx, wy = t.vx, t.vy
            self.x = self.y = math.nan
        else:
            if math.isnan(self.x):
                self.x, self.y = pos.x, pos.y
            dx, dy = t.x - self.x, t.y - self.y
            d = math.hypot(dx, dy)
            speed = _profile_speed(d, t.speed_h, self.acc_h) if d > 1e-4 else 0.0
            wx, wy = (speed * dx / d, speed * dy / d) if speed else (0.0, 0.0)
        ex, ey = wx - self.vx, wy - self.vy
        e = math.hypot(ex, ey)
        step = self.acc_h * dt
        if e > step:
            ex, ey = ex * step / e, ey * step / e
        self.ax, self.ay = ex / dt, ey / dt
        self.vx += ex
        self.vy += ey
        if not math.isnan(self.x):
            self.x += self.vx * dt
            self.y += self.vy * dt

    def _vertical(self, t, pos, dt: float) -> None:
        if math.isnan(t.z):
            want = t.vz
            self.z = math.nan
        else:
            if math.isnan(self.z):
                self.z = pos.z
            d = t.z - self.z
            v_max = t.speed_down if d > 0 else t.speed_up
            want = math.copysign(_profile_speed(abs(d), v_max, self.acc_v), d) if abs(d) > 1e-4 else 0.0
        step = self.acc_v * dt
        e = min(step, max(-step, want - self.vz))
        self.az = e / dt
        self.vz += e
        if not math.isnan(self.z):
            self.z += self.vz * dt
