"""Guidance reference: a speed- and acceleration-limited path to the target.

The navigator gives a target; jumping the position setpoint there would ask
the PD loop (Eq. 33-34) for huge accelerations. Instead a reference point
moves towards it with a trapezoidal speed profile: desired speed
``min(v_max, sqrt(v_end^2 + 2 a_max d))`` (distance ``d`` still to go,
``v_end`` the speed allowed on arrival, 0 unless a corner is taken without
stopping), reached under the acceleration limit ``a_max``; the reference's
velocity and acceleration are fed forward to the PD loop. Horizontal motion
is limited as a vector. When the target names the start of its leg, the
desired velocity runs along the leg with a cross-track correction
(GDN_XT_GAIN), so the reference stays on the leg line -- and a corner
becomes an arc of radius v^2/a_max between two legs. An axis whose target
position is NaN is flown by velocity (e.g. landing).
"""
from __future__ import annotations

import math

from fcc.params import Param

PARAMS = (
    Param("GDN_ACC_H", 2.0, 0.2, 10.0, "Horizontal acceleration limit of the reference (m/s^2)"),
    Param("GDN_ACC_V", 1.5, 0.2, 10.0, "Vertical acceleration limit of the reference (m/s^2)"),
    Param("GDN_XT_GAIN", 1.0, 0.0, 10.0, "Cross-track correction of the reference towards the leg line (1/s)"),
)


def _profile_speed(distance: float, v_max: float, a_max: float, v_end: float = 0.0) -> float:
    """Trapezoid: cruise at v_max, brake so as to arrive at v_end."""
    return min(v_max, math.sqrt(v_end * v_end + 2.0 * a_max * distance))


def cross_track(px: float, py: float, ax: float, ay: float, bx: float, by: float):
    """Signed distance of P from the line A->B (left negative), and the along-track
    distance still to go to B; (0, |PB|) for a degenerate leg."""
    ux, uy = bx - ax, by - ay
    length = math.hypot(ux, uy)
    if length < 1e-6:
        return 0.0, math.hypot(bx - px, by - py)
    ux, uy = ux / length, uy / length
    dx, dy = px - ax, py - ay
    return dx * uy - dy * ux, length - (dx * ux + dy * uy)


class Reference:
    """Reference position/velocity/acceleration (local NED)."""

    def __init__(self, p):
        self.configure(p)
        self.reset(0.0, 0.0, 0.0)

    def configure(self, p) -> None:
        self.acc_h = p["GDN_ACC_H"]
        self.acc_v = p["GDN_ACC_V"]
        self.xt_gain = p["GDN_XT_GAIN"]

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
            wx, wy = self._desired_velocity(t)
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

    def _desired_velocity(self, t):
        """Along the leg (with cross-track correction) or straight at the target."""
        if math.isnan(t.from_x):
            dx, dy = t.x - self.x, t.y - self.y
            d = math.hypot(dx, dy)
            speed = _profile_speed(d, t.speed_h, self.acc_h, t.speed_end) if d > 1e-4 else 0.0
            return (speed * dx / d, speed * dy / d) if speed else (0.0, 0.0)
        ux, uy = t.x - t.from_x, t.y - t.from_y
        length = math.hypot(ux, uy)
        if length < 1e-3:
            t.from_x = math.nan
            return self._desired_velocity(t)
        ux, uy = ux / length, uy / length
        xt, to_go = cross_track(self.x, self.y, t.from_x, t.from_y, t.x, t.y)
        if to_go >= 0.0:
            speed = _profile_speed(to_go, t.speed_h, self.acc_h, t.speed_end)
        else:                                   # overshot: come back and stop on the target
            speed = -_profile_speed(-to_go, t.speed_h, self.acc_h)
        k = self.xt_gain
        return speed * ux - k * xt * uy, speed * uy + k * xt * ux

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
