"""Six-degree-of-freedom multirotor rigid body with first-order motors and ground contact.

Frames and state: NED world (z down, ground plane z = 0, the CG rests at z = 0),
FRD body; ``p`` position and ``v`` velocity in NED (m, m/s), ``q = (w, x, y, z)``
the unit quaternion rotating body vectors into NED, ``omega = (p, q, r)`` the
body rate (rad/s), ``w`` the normalised rotor speeds in [0, 1].

Motors (per rotor i, command u_i clamped to [0, 1], NaN -> 0)::

    dw_i/dt = (u_i - w_i) / tau,   tau = tau_up if u_i > w_i else tau_down
    T_i = k_i * T_max * w_i^2,     Q_i = k_m * T_i * spin_i   (spin +1 CCW, -1 CW)

k_i = 1 except for a failed motor (``set_thrust_factors``: 0 dead, 0.5 half thrust).

The command is held over the step (zero-order hold), so the lag is integrated
*exactly*: ``w(t) = u + (w0 - u) * exp(-t/tau)``; the solution never crosses u, so
the up/down choice is fixed for the whole step. The rotor speeds only drive the
rigid body (one-way coupling), so the RK4 stages use the exact rotor speeds at
t, t + dt/2 and t + dt.

Rigid body (seed 004 Eq. 1-4 for the forces; Euler's equation for the rotation)::

    dv/dt = R(q) [0, 0, -sum T_i]/m + [0, 0, g] + a_drag
    a_drag = -R_psi diag(C_lon, C_lat, C_down) R_psi^T (v - v_wind)
    dq/dt = q * (0, omega) / 2
    I domega/dt = tau - c omega - omega x (I omega)
    tau = sum r_i x [0, 0, -T_i] + [0, 0, sum Q_i]  = (sum -y_i T_i, sum x_i T_i, sum Q_i)

R_psi is the rotation by yaw only (the seed's lon/lat/down frame); with
C_lon = C_lat the horizontal drag is simply -C_lon * v_air. Seed 004 applies the
vertical drag to the inertial vertical velocity, assuming no vertical wind
(assumption d); here it acts on the vertical air velocity, which is the same
thing in that case and stays physical when a gust has a vertical part.

Integration: one classical RK4 step per call (dt = 1/250 s in the simulation),
quaternion renormalised after it. Accuracy against dt/8 is measured in
tests/test_sim_dynamics.py and docs/sim_bridge.md.

Contact: the vehicle is a point (its CG) that rests on a *surface*: a
height z and the horizontal motion under it (:class:`Surface`). The
ground is z = 0, at rest (``GROUND``). A ``terrain`` (sim_bridge/world.py: a
moving platform's deck) may add surfaces; ``terrain.under(t, n, e)`` returns
the highest surface under the CG point and ``terrain.top_z`` bounds them, so
a flight step above every surface never asks. While resting on a surface
and the free vertical acceleration points down, the vehicle stays at the
surface's z with v_down = 0; roll and pitch decay to level with
``level_tau`` (the landing gear), the body yaws with the surface (gyro r =
its yaw rate; roll and pitch rates zero), and the velocity *relative to the
surface* sees Coulomb friction ``mu * N`` plus viscous friction, stepped
semi-implicitly so that a vehicle at rest on it stays at rest on it, riding
a moving deck (``accel_ned`` is then the velocity change per step, so the
accelerometer feels the deck's acceleration; the position step takes the
surface's acceleration into account, so the CG stays on its point of the
deck, and the yaw uses the end-of-step rate). It lifts off as soon as the
thrust's upward acceleration exceeds gravity, and it falls when the surface
under the CG drops away (it slid or was driven off a deck's edge). A flight
step that ends at or below the surface under it is clamped to that surface
(no tunnelling) and recorded in ``touchdowns`` with its vertical speed.
Our simplifications: no side collisions -- a deck that drives under a
vehicle lower than its top lifts it onto the deck -- and surfaces have no
vertical velocity. ``clearance`` (``set_clearance``) puts the contact point
below the CG: the resting CG is that far above the surface. It is 0 (the CG
point) unless the vehicle has a gripper: then the magnet face, ``offset_m``
below the CG, is where it stands, and a held payload's base while it hangs
there (sim_bridge/world.py).
"""
from __future__ import annotations

import math

from sim_bridge.dynamics.contact import GROUND, Surface, Touchdown
from vocab.frames import G, ned_to_body, quat_from_euler, quat_to_euler, yawed
from sim_bridge.vehicle import VehicleDef

LEVEL_SNAP_RAD = 1e-7   # roll/pitch below this are set to exactly 0 while resting


def _axpy(s, k, h):
    return [a + h * b for a, b in zip(s, k)]


class Multirotor:
    """Rigid-body multirotor of a :class:`VehicleDef`; call :meth:`step` once per physics tick.

    ``terrain``: None (the ground only) or an object with ``top_z`` and
    ``under(t, n, e) -> Surface`` (see the module docstring).
    """

    def __init__(self, vdef: VehicleDef, terrain=None):
        self.vehicle = vdef
        self.terrain = terrain
        self.set_clearance(max(vdef.gripper.offset_m, 0.0) if vdef.gripper else 0.0)
        ixx, iyy, izz = vdef.inertia
        c = vdef.rot_damping
        # Euler's equation per axis: domega_x = tau_x/Ixx - c/Ixx*p - (Izz-Iyy)/Ixx*q*r, etc.
        self._rot = (1 / ixx, 1 / iyy, 1 / izz, c / ixx, c / iyy, c / izz,
                     (izz - iyy) / ixx, (ixx - izz) / iyy, (iyy - ixx) / izz)
        tm, km = vdef.max_thrust, vdef.moment_constant
        # Per rotor: (thrust, roll torque, pitch torque, yaw torque) per unit w^2.
        self._coef_nominal = tuple((tm, -r.position[1] * tm, r.position[0] * tm, km * r.spin * tm)
                                   for r in vdef.rotors)
        self._coef = self._coef_nominal
        self._drag = (vdef.drag[1], vdef.drag[0] - vdef.drag[1], vdef.drag[2])
        self._lag_dt = None
        self.touchdowns: list[Touchdown] = []
        self.t = 0.0
        self.set_mass(vdef.mass)
        self.reset()

    def set_mass(self, mass: float) -> None:
        """Change the mass (e.g. a gripped payload); inertia is kept."""
        if not mass > 0:
            raise ValueError(f"mass must be > 0, got {mass!r}")
        self.mass = float(mass)
        self._m_inv = 1.0 / self.mass

    def set_clearance(self, height: float) -> None:
        """The CG's height (m) above a surface it rests on (see the module docstring: 0, a gripper's
        magnet face, a held payload's base). Lowered while resting, the vehicle falls onto the surface."""
        if not height >= 0:
            raise ValueError(f"clearance must be >= 0, got {height!r}")
        self.clearance = float(height)
        self._top_z = (0.0 if self.terrain is None else min(0.0, self.terrain.top_z)) - self.clearance

    def set_thrust_factors(self, factors) -> None:
        """Scale each rotor's thrust (and with it its torques) by a factor, e.g. 0 for a dead motor."""
        if len(factors) != len(self._coef_nominal):
            raise ValueError(f"{len(factors)} thrust factors for {len(self._coef_nominal)} motors")
        self._coef = tuple(tuple(c * k for c in coef) for coef, k in zip(self._coef_nominal, factors))
        self._wrench0 = self._wrench(self.w)

    def rotor_thrusts(self) -> list[float]:
        """Thrust of each rotor now, N."""
        return [coef[0] * w * w for coef, w in zip(self._coef, self.w)]

    def reset(self, position=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0), q=(1.0, 0.0, 0.0, 0.0),
              omega=(0.0, 0.0, 0.0), rotor_speed: float = 0.0) -> None:
        """Set the state (only this way: it refreshes the cached thrust); z at or below the surface
        under the CG (z >= 0 for the ground) means resting on it."""
        n = math.sqrt(sum(c * c for c in q))
        self.q = tuple(c / n for c in q)
        self.p, self.v = tuple(map(float, position)), tuple(map(float, velocity))
        self.omega = tuple(map(float, omega))
        surface_z = self._surface(self.p[0], self.p[1]).z
        self.on_ground = self.p[2] >= surface_z
        if self.on_ground:
            self.p, self.v = (self.p[0], self.p[1], surface_z), (self.v[0], self.v[1], 0.0)
        self.w = [float(rotor_speed)] * self.vehicle.n_motors
        self._wrench0 = self._wrench(self.w)
        self.accel_ned = (0.0, 0.0, 0.0) if self.on_ground else self._lin_accel(
            *self.v, *self.q, self._wrench0[0], (0.0, 0.0, 0.0))

    # -- public per-tick interface -------------------------------------------------

    def step(self, dt: float, motor_cmds, wind_ned) -> None:
        """Advance by ``dt`` with motor commands (first n_motors used) held constant, in the given wind."""
        w_mid, w_end = self._spin_motors(dt, motor_cmds)
        wr_mid, wr_end = self._wrench(w_mid), self._wrench(w_end)
        self.t += dt
        surface = self._support(dt, wr_end[0], wind_ned) if self.on_ground else None
        if surface is None:
            self._fly(dt, self._wrench0, wr_mid, wr_end, wind_ned)
        else:
            self._rest(dt, wr_end[0], wind_ned, surface)
        self._wrench0 = wr_end

    def specific_force_body(self):
        """What an ideal accelerometer reads: R^T (a - g), m/s^2 FRD; (0, 0, -g) at rest, level."""
        an, ae, ad = self.accel_ned
        return ned_to_body(self.q, an, ae, ad - G)

    def euler(self):
        """(roll, pitch, yaw) in rad."""
        return quat_to_euler(self.q)

    # -- model -----------------------------------------------------------------------

    def _surface(self, n: float, e: float) -> Surface:
        """The surface under the point (n, e) now, as the z the resting CG takes (less ``clearance``)."""
        surface = GROUND if self.terrain is None else self.terrain.under(self.t, n, e)
        return surface._replace(z=surface.z - self.clearance) if self.clearance else surface

    def _support(self, dt, thrust, wind) -> Surface | None:
        """The surface a resting vehicle stays on this step; None if it lifts off or the surface dropped away.

        Asked at the point the CG is heading for (p + v dt): the new velocity is then the surface's where
        the CG ends up, not where it was (on a turning deck these differ by yaw rate x v dt)."""
        pn, pe, pd = self.p
        surface = self._surface(pn + self.v[0] * dt, pe + self.v[1] * dt)
        if surface.z > pd or self._lin_accel(*self.v, *self.q, thrust, wind)[2] < 0.0:
            return None
        return surface

    def _spin_motors(self, dt, cmds):
        """Exact first-order lag over dt; returns rotor speeds at dt/2 and dt, updates self.w."""
        if dt != self._lag_dt:
            veh = self.vehicle
            self._lag_dt = dt
            self._lag = (math.exp(-0.5 * dt / veh.tau_up), math.exp(-dt / veh.tau_up),
                         math.exp(-0.5 * dt / veh.tau_down), math.exp(-dt / veh.tau_down))
        up_half, up_full, down_half, down_full = self._lag
        w_mid = []
        w_end = []
        for u, w in zip(cmds, self.w):
            u = 0.0 if not u > 0.0 else (1.0 if u > 1.0 else u)   # NaN -> 0
            d = w - u
            if u > w:
                w_mid.append(u + d * up_half)
                w_end.append(u + d * up_full)
            else:
                w_mid.append(u + d * down_half)
                w_end.append(u + d * down_full)
        self.w = w_end
        return w_mid, w_end

    def _wrench(self, ws):
        """(total thrust N, roll, pitch, yaw torque N m) for rotor speeds ``ws``."""
        t = x = y = z = 0.0
        for (ct, cx, cy, cz), w in zip(self._coef, ws):
            f = w * w
            t += ct * f
            x += cx * f
            y += cy * f
            z += cz * f
        return t, x, y, z

    def _lin_accel(self, vn, ve, vd, qw, qx, qy, qz, thrust, wind):
        """NED acceleration: thrust along body -z, gravity, seed-004 linear drag on air velocity."""
        c_lat, c_diff, c_down = self._drag
        an, ae, ad = vn - wind[0], ve - wind[1], vd - wind[2]
        a = -thrust * self._m_inv
        dn = -c_lat * an
        de = -c_lat * ae
        if c_diff:   # C_lon != C_lat: extra drag along the heading (lon) axis
            hx, hy = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz)
            norm = math.hypot(hx, hy) or 1.0
            hx /= norm
            hy /= norm
            lon = c_diff * (hx * an + hy * ae)
            dn -= lon * hx
            de -= lon * hy
        return (a * 2 * (qx * qz + qw * qy) + dn,
                a * 2 * (qy * qz - qw * qx) + de,
                a * (1 - 2 * (qx * qx + qy * qy)) + G - c_down * ad)

    def _deriv(self, s, wrench, wind):
        """Time derivative of (v, q, omega) for the 10-state ``s``."""
        vn, ve, vd, qw, qx, qy, qz, p, q, r = s
        thrust, tx, ty, tz = wrench
        ixi, iyi, izi, cx, cy, cz, kx, ky, kz = self._rot
        an, ae, ad = self._lin_accel(vn, ve, vd, qw, qx, qy, qz, thrust, wind)
        return (an, ae, ad,
                -0.5 * (qx * p + qy * q + qz * r), 0.5 * (qw * p + qy * r - qz * q),
                0.5 * (qw * q + qz * p - qx * r), 0.5 * (qw * r + qx * q - qy * p),
                tx * ixi - cx * p - kx * q * r, ty * iyi - cy * q - ky * r * p,
                tz * izi - cz * r - kz * p * q)

    def _fly(self, h, wr0, wr_mid, wr_end, wind):
        """One RK4 step of (p, v, q, omega); p uses p += h v0 + h^2/6 (k1v + k2v + k3v)."""
        s = (*self.v, *self.q, *self.omega)
        k1 = self._deriv(s, wr0, wind)
        k2 = self._deriv(_axpy(s, k1, 0.5 * h), wr_mid, wind)
        k3 = self._deriv(_axpy(s, k2, 0.5 * h), wr_mid, wind)
        k4 = self._deriv(_axpy(s, k3, h), wr_end, wind)
        h6 = h / 6.0
        vn, ve, vd, qw, qx, qy, qz, p, q, r = [a + h6 * (b + 2.0 * (c + d) + e)
                                               for a, b, c, d, e in zip(s, k1, k2, k3, k4)]
        hh6 = h * h6
        pn, pe, pd = self.p
        v0n, v0e, v0d = self.v
        pn += h * v0n + hh6 * (k1[0] + k2[0] + k3[0])
        pe += h * v0e + hh6 * (k1[1] + k2[1] + k3[1])
        pd += h * v0d + hh6 * (k1[2] + k2[2] + k3[2])
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        self.q = (qw * n, qx * n, qy * n, qz * n)
        self.omega = (p, q, r)
        self.accel_ned = self._lin_accel(vn, ve, vd, *self.q, wr_end[0], wind)
        was_resting = self.on_ground
        if pd >= self._top_z:    # at or below the highest surface: look at the one under the CG
            surface = self._surface(pn, pe)
            self.on_ground = pd >= surface.z
        else:
            self.on_ground = False
        if self.on_ground:   # contact: clamp; a lift-off attempt that sank back is no touchdown
            if not was_resting:
                self.touchdowns.append(Touchdown(self.t, vd))
            pd, vd = surface.z, 0.0
            self.omega = (0.0, 0.0, 0.0)
            self.accel_ned = (self.accel_ned[0], self.accel_ned[1], 0.0)
        self.p = (pn, pe, pd)
        self.v = (vn, ve, vd)

    def _rest(self, dt, thrust, wind, surface):
        """Resting on a surface: friction-limited motion relative to it, yaw with it, gear levels roll/pitch."""
        z, sn, se, san, sae, yaw_rate = surface
        vn0, ve0, _ = self.v
        an, ae, normal = self._lin_accel(vn0, ve0, 0.0, *self.q, thrust, wind)
        veh = self.vehicle
        rn, re = vn0 + an * dt - sn, ve0 + ae * dt - se     # slip velocity without friction
        speed = math.hypot(rn, re)
        stop = veh.friction_mu * normal * dt
        k = 0.0 if speed <= stop else (1.0 - stop / speed) / (1.0 + veh.friction_viscous * dt)
        vn, ve = sn + rn * k, se + re * k
        self.v = (vn, ve, 0.0)
        # semi-implicit (p += v_new dt) less the surface's a dt^2 / 2: riding, the CG then follows the
        # surface point to O(dt^3) a step instead of drifting inwards on a turning deck
        h2 = 0.5 * dt * dt
        self.p = (self.p[0] + vn * dt - h2 * san, self.p[1] + ve * dt - h2 * sae, z)
        self.accel_ned = ((vn - vn0) / dt, (ve - ve0) / dt, 0.0)
        self.omega = (0.0, 0.0, yaw_rate)   # exact while level; roll/pitch levelling is the gear's
        if yaw_rate:
            self.q = yawed(self.q, yaw_rate * dt)
        if self.q[1] or self.q[2]:
            self.q = self._levelled(dt)

    def _levelled(self, dt):
        """Attitude after the landing gear has pulled roll and pitch towards 0 for dt."""
        roll, pitch, yaw = quat_to_euler(self.q)
        k = math.exp(-dt / self.vehicle.level_tau)
        roll, pitch = roll * k, pitch * k
        if abs(roll) < LEVEL_SNAP_RAD and abs(pitch) < LEVEL_SNAP_RAD:
            roll = pitch = 0.0
        return quat_from_euler(roll, pitch, yaw)
