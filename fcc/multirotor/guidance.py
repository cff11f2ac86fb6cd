"""Guidance reference: a speed- and acceleration-limited path to the target.

The navigator gives a target; jumping the position setpoint there would ask
the PD loop (Eq. 33-34) for huge accelerations. Instead a reference point
moves towards it. Horizontally: a desired speed ``min(v_max, sqrt(v_end^2 +
2 a_b d), v_end + k_lin d)`` (distance ``d`` still to go, ``v_end`` the speed
allowed on arrival, 0 unless a corner is taken without stopping; braking
a_b = 0.6 a_max and k_lin = GDN_VEL_K/4 leave room for what follows), which
the reference velocity follows with gain GDN_VEL_K under the acceleration
limit a_max and the jerk limit GDN_JERK_H -- a jerk-limited profile, so the
FL loop (bandwidth ~3 rad/s) can keep up; the reference's velocity and
acceleration are fed forward to the PD loop. GDN_VEL_K = 1/s and the
feed-forward lead (POS_FF_LEAD) were chosen from SITL flights of the bundled
missions at 5 m/s: max cross-track 0.7 m with VEL_K 2.5 and no extra lead,
0.33 m with these. Vertically the profile is
trapezoidal. Horizontal motion
is limited as a vector. When the target names the start of its leg, the
desired velocity runs along the leg with a cross-track correction
(GDN_XT_GAIN), so the reference stays on the leg line -- and a corner
becomes an arc of radius v^2/a_max between two legs. An axis whose target
position is NaN is flown by velocity (e.g. landing).

Totality (fcc/finite.py): dt is clamped into [DT_MIN, DT_MAX]. A step is
computed in full before the reference changes, and refused with
NonFiniteInput (reference unchanged) when a target speed is NaN or inf, or
when the new reference is not finite: its velocity, acceleration and jerk,
and its position on the axes flown by position (NaN, by design, on those
flown by velocity). That covers a NaN or inf target position, velocity,
leg start or vehicle position wherever it is read, and finite inputs so
large that the arithmetic overflows. Otherwise |a_h| <= GDN_ACC_H and
|a_down| <= GDN_ACC_V. The target is only read (a degenerate leg is
treated as none each step, not cleared in it).
"""
from __future__ import annotations

import math

from fcc.control.pid import clamp
from fcc.finite import DT_MAX, DT_MIN, NonFiniteInput, clamp_dt
from vocab.params import Param

PARAMS = (
    Param("GDN_ACC_H", 2.0, 0.2, 10.0, "Horizontal acceleration limit of the reference (m/s^2)"),
    Param("GDN_ACC_V", 1.5, 0.2, 10.0, "Vertical acceleration limit of the reference (m/s^2)"),
    Param("GDN_XT_GAIN", 1.0, 0.0, 10.0, "Cross-track correction of the reference towards the leg line (1/s)"),
    Param("GDN_JERK_H", 5.0, 0.5, 50.0, "Horizontal jerk limit of the reference (m/s^3)"),
    Param("GDN_VEL_K", 1.0, 0.5, 20.0, "Gain of the reference velocity towards the profile speed (1/s)"),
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
        self.jerk_h = p["GDN_JERK_H"]
        self.vel_k = p["GDN_VEL_K"]
        # braking leaves room for the jerk ramp and the velocity follower's lag;
        # the linear zone (gain vel_k/4) makes the final approach overdamped
        self.brake_h = 0.6 * self.acc_h
        self.lin_k = 0.25 * self.vel_k

    def reset(self, x: float, y: float, z: float, vx: float = 0.0, vy: float = 0.0, vz: float = 0.0) -> None:
        self.x, self.y, self.z = x, y, z
        self.vx, self.vy, self.vz = vx, vy, vz
        self.ax = self.ay = self.az = 0.0
        self.jx = self.jy = 0.0

    def update(self, target, pos, dt: float) -> None:
        """Advance the reference one step towards ``target`` (a NavTarget)."""
        t = target
        if not math.isfinite(t.speed_h + t.speed_up + t.speed_down + t.speed_end):
            raise NonFiniteInput(f"guidance: target speeds ({t.speed_h!r}, {t.speed_up!r}, {t.speed_down!r}, "
                                 f"{t.speed_end!r})")
        if not DT_MIN <= dt <= DT_MAX:
            dt = clamp_dt(dt)
        horizontal = self._horizontal(t, pos, dt)
        vertical = self._vertical(t, pos, dt)
        x, y, vx, vy, ax, ay, jx, jy = horizontal
        z, vz, az = vertical
        new = vx + vy + ax + ay + jx + jy + vz + az
        if not (math.isnan(t.x) or math.isnan(t.y)):
            new += x + y
        if not math.isnan(t.z):
            new += z
        if not math.isfinite(new):
            raise NonFiniteInput(f"guidance: the reference towards {t!r} from {pos!r} is not finite")
        self.x, self.y, self.vx, self.vy, self.ax, self.ay, self.jx, self.jy = horizontal
        self.z, self.vz, self.az = vertical

    def _horizontal(self, t, pos, dt: float):
        """The next horizontal (x, y, vx, vy, ax, ay, jx, jy)."""
        if math.isnan(t.x) or math.isnan(t.y):
            wx, wy = t.vx, t.vy
            x = y = math.nan
        else:
            x, y = (pos.x, pos.y) if math.isnan(self.x) else (self.x, self.y)
            wx, wy = self._desired_velocity(t, x, y)
        k = self.vel_k
        ax, ay = self._limited_change(k * (wx - self.vx), k * (wy - self.vy), t, self.acc_h)
        jx, jy = ax - self.ax, ay - self.ay
        j, j_max = math.hypot(jx, jy), self.jerk_h * dt
        if j > j_max:
            jx, jy = jx * j_max / j, jy * j_max / j
        ax, ay = self.ax + jx, self.ay + jy
        vx, vy = self.vx + ax * dt, self.vy + ay * dt
        return x + vx * dt, y + vy * dt, vx, vy, ax, ay, jx / dt, jy / dt

    @staticmethod
    def _leg(t):
        """Unit vector along the leg being flown; None without one (or one under 1 mm)."""
        if math.isnan(t.x) or math.isnan(t.from_x):
            return None
        ux, uy = t.x - t.from_x, t.y - t.from_y
        length = math.hypot(ux, uy)
        return (ux / length, uy / length) if length >= 1e-3 else None

    def _limited_change(self, ex: float, ey: float, t, step: float):
        """An acceleration within the limit ``step``. On a leg, the part
        across the leg (turning onto it, holding the line) gets the
        acceleration first and speeding up along it what is left -- as a
        pilot banks before opening the throttle -- so a corner is flown at
        the corner speed instead of being widened by the next leg's
        acceleration."""
        e = math.hypot(ex, ey)
        if e <= step:
            return ex, ey
        leg = self._leg(t)
        if leg is None:
            return ex * step / e, ey * step / e
        ux, uy = leg
        across = clamp(-ex * uy + ey * ux, -step, step)
        room = math.sqrt(max(step * step - across * across, 0.0))
        along = clamp(ex * ux + ey * uy, -room, room)
        return along * ux - across * uy, along * uy + across * ux

    def _desired_velocity(self, t, x: float, y: float):
        """From the reference at (x, y): along the leg (with cross-track
        correction) or straight at the target."""
        leg = self._leg(t)
        if leg is None:
            dx, dy = t.x - x, t.y - y
            d = math.hypot(dx, dy)
            speed = self._speed(d, t.speed_h, t.speed_end) if d > 1e-4 else 0.0
            return (speed * dx / d, speed * dy / d) if speed else (0.0, 0.0)
        ux, uy = leg
        xt, to_go = cross_track(x, y, t.from_x, t.from_y, t.x, t.y)
        if to_go >= 0.0:
            speed = self._speed(to_go, t.speed_h, t.speed_end)
        else:                                   # overshot: come back and stop on the target
            speed = -self._speed(-to_go, t.speed_h, 0.0)
        k = self.xt_gain
        return speed * ux - k * xt * uy, speed * uy + k * xt * ux

    def _speed(self, to_go: float, v_max: float, v_end: float) -> float:
        """Profile speed with ``to_go`` left: braking curve, then a linear zone."""
        return min(_profile_speed(to_go, v_max, self.brake_h, v_end), v_end + self.lin_k * to_go)

    def _vertical(self, t, pos, dt: float):
        """The next vertical (z, vz, az)."""
        if math.isnan(t.z):
            want, z = t.vz, math.nan
        else:
            z = pos.z if math.isnan(self.z) else self.z
            d = t.z - z
            v_max = t.speed_down if d > 0 else t.speed_up
            want = math.copysign(_profile_speed(abs(d), v_max, self.acc_v), d) if abs(d) > 1e-4 else 0.0
        step = self.acc_v * dt
        e = clamp(want - self.vz, -step, step)
        vz = self.vz + e
        return z + vz * dt, vz, e / dt
