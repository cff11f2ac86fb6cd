"""Navigator behaviours: one small class per thing the vehicle can be doing.

Like PX4's navigator mission blocks: each behaviour is entered with the
vehicle's state, then asked every navigator step for the NavTarget to fly
and whether it is done. The navigator picks the behaviour from the mode;
the mission runner strings them together item by item.

- Goto: fly to a point (trapezoidal guidance does the path), reached inside
  an acceptance radius, then hold for a time.
- Takeoff: climb straight up to an altitude ('takeoff' flag set, so the
  loops start while still on the ground).
- Land: hold the horizontal point, descend by velocity, fast above
  NAV_LAND_ALT; done when the commander reports the vehicle landed.
- Rtl: climb to NAV_RTL_ALT above home if lower, fly to the return point
  (home; the first take-off position in an emergency), land.
"""
from __future__ import annotations

import math

from fcc.commander import ON_GROUND
from fcc.topics import NavTarget

NAN = math.nan


class Limits:
    """Speeds and radii shared by the behaviours (from navigator params)."""

    def __init__(self, p):
        self.cruise = p["NAV_CRUISE"]
        self.v_up = p["NAV_VUP_MAX"]
        self.v_down = p["NAV_VDN_MAX"]
        self.tko_speed = p["NAV_TKO_SPEED"]
        self.land_speed = p["NAV_LAND_SPEED"]
        self.land_speed_hi = p["NAV_LAND_SPD_HI"]
        self.land_alt = p["NAV_LAND_ALT"]
        self.acc_rad_h = p["NAV_ACC_RAD"]
        self.acc_rad_v = p["NAV_ACC_RAD_V"]
        self.rtl_alt = p["NAV_RTL_ALT"]
        self.corner_dev = p["NAV_CORNER_DEV"]
        self.acc_h = p["GDN_ACC_H"]


def target(x, y, z, yaw, speed_h, lim: Limits, up=None, takeoff=False, landing=False) -> NavTarget:
    return NavTarget(x=x, y=y, z=z, vx=0.0, vy=0.0, vz=0.0, yaw=yaw, speed_h=speed_h,
                     speed_up=lim.v_up if up is None else up, speed_down=lim.v_down, reached=False,
                     takeoff=takeoff, landing=landing, from_x=NAN, from_y=NAN, speed_end=0.0)


def corner(prev, here, nxt, speed: float, lim: Limits) -> tuple[float, float]:
    """Speed at which to take the corner ``here`` (between legs prev->here and
    here->next) and how far before it to start turning.

    The turn is an arc of radius R = v^2/a_max tangent to both legs (a_max =
    GDN_ACC_H, the reference's own limit); it passes the corner at
    R (1/cos(t/2) - 1) for a direction change t. Keeping that within
    NAV_CORNER_DEV gives v; the arc starts R tan(t/2) before the corner.
    A straight continuation keeps full speed; a reversal stops."""
    ax, ay = here[0] - prev[0], here[1] - prev[1]
    bx, by = nxt[0] - here[0], nxt[1] - here[1]
    la, lb = math.hypot(ax, ay), math.hypot(bx, by)
    if la < 1e-3 or lb < 1e-3:
        return 0.0, 0.0
    cos_t = max(-1.0, min(1.0, (ax * bx + ay * by) / (la * lb)))
    half = math.acos(cos_t) / 2.0
    if half < 1e-3:
        return speed, 0.0
    if half > math.radians(80):
        return 0.0, 0.0
    radius = lim.corner_dev / (1.0 / math.cos(half) - 1.0)
    v = min(speed, math.sqrt(lim.acc_h * radius))
    r = v * v / lim.acc_h
    return v, min(r * math.tan(half), 0.5 * la, 0.5 * lb)


class Goto:
    """Fly to (x, y, z); done after ``hold_s`` inside the acceptance radius.

    With ``leg_from`` the path is the straight leg from that point; with
    ``corner`` = (speed, distance) the leg ends in a turn taken at that speed,
    started that far before the waypoint (see :func:`corner`)."""

    def __init__(self, x, y, z, yaw, lim: Limits, speed=None, hold_s=0.0, radius=None, forever=False,
                 leg_from=None, corner=(0.0, 0.0)):
        self.t = target(x, y, z, yaw, speed or lim.cruise, lim)
        if leg_from is not None:
            self.t.from_x, self.t.from_y = leg_from
        self.t.speed_end = corner[0]
        self.lim = lim
        self.hold_us = int(hold_s * 1e6)
        self.radius = max(radius if radius and radius > 0 else lim.acc_rad_h, corner[1])
        self.forever = forever
        self.reached = False
        self._since = None

    def step(self, now_us, pos, status) -> bool:
        t = self.t
        inside = (math.hypot(pos.x - t.x, pos.y - t.y) <= self.radius
                  and abs(pos.z - t.z) <= max(self.lim.acc_rad_v, 0.5 * self.radius))
        if inside and self._since is None:
            self._since = now_us
            self.reached = True
        t.reached = self.reached
        return self.reached and not self.forever and now_us - self._since >= self.hold_us


class Takeoff:
    """Climb from where the vehicle stands to ``z`` (local NED)."""

    def __init__(self, pos, z, yaw, lim: Limits, x=None, y=None):
        self.t = target(pos.x if x is None else x, pos.y if y is None else y, z, yaw, lim.cruise, lim,
                        up=lim.tko_speed, takeoff=True)
        self.lim = lim
        self.reached = False

    def step(self, now_us, pos, status) -> bool:
        self.reached = abs(pos.z - self.t.z) < self.lim.acc_rad_v
        self.t.reached = self.reached
        self.t.takeoff = status.landed_state == ON_GROUND and not self.reached
        return self.reached


class Land:
    """Descend at (x, y) by velocity until the commander reports landed."""

    def __init__(self, x, y, yaw, lim: Limits):
        self.t = target(x, y, NAN, yaw, lim.cruise, lim, landing=True)
        self.lim = lim
        self.reached = False

    def step(self, now_us, pos, status) -> bool:
        height = status.home_z - pos.z if status.home_valid else 0.0
        self.t.vz = self.lim.land_speed_hi if height > self.lim.land_alt else self.lim.land_speed
        self.reached = status.landed_state == ON_GROUND
        self.t.reached = self.reached
        return self.reached


class Rtl:
    """Return to launch: climb to the return altitude, fly home, land."""

    def __init__(self, pos, status, yaw, lim: Limits):
        self.lim = lim
        self.home = (status.return_x, status.return_y, status.home_z)
        z_return = min(pos.z, status.home_z - lim.rtl_alt)
        self.phases = [Goto(pos.x, pos.y, z_return, yaw, lim),
                       Goto(self.home[0], self.home[1], z_return, yaw, lim),
                       Land(self.home[0], self.home[1], yaw, lim)]
        self.reached = False

    @property
    def t(self):
        return self.phases[0].t

    def step(self, now_us, pos, status) -> bool:
        if self.phases[0].step(now_us, pos, status):
            if len(self.phases) == 1:
                self.reached = True
                return True
            self.phases.pop(0)
        return False
