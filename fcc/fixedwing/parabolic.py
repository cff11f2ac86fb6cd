"""Seed 003's controller: a parabolic (microgravity) flight by dynamic feedback linearisation.

D'Antonio and Monaco (1993), Sec. 2-3. The outputs are the wind-axes speed and angles of the
mixed-axes model (its Eq. 2.1): y = (V, Theta, Psi, Phi) -- the airspeed, the flight-path angle
(climb positive), the course and the wind-axis bank -- and the inputs are the throttle and the
aileron, elevator and rudder. The throttle enters V' and Theta' at once, the surfaces only
through the rates: the decoupling matrix of the static feedback is singular. With two
integrators on the throttle (the state gains delta_p and delta_p'; the new input is delta_p'')
the relative degrees are 3, 3, 3, 2, their sum 11, the dimension of the extended state (the 9 of
the mixed-axes model, V alpha beta p q r Theta Psi Phi, and the two integrators): the system is
fully linearised, with no zero dynamics -- the paper's result (Sec. 3b; its scan garbles which
input got which integrator; two on the throttle is what makes the count come out, and what
:func:`relative_degrees` finds). With the deflections held, y^(r) = b(z) + A(z) u,
u = (delta_p'', delta_a, delta_e, delta_r), and the law (Eq. 3.3-3.6)

    u = A(z)^-1 (v - b(z)),   v_i = y_d,i^(r_i) - sum_j k_ij (y_i^(j) - y_d,i^(j))

puts each error on e^(r) + k_i,r-1 e^(r-1) + ... + k_i,0 e = 0, a Butterworth polynomial as in
the paper (s^3 + 2 w s^2 + 2 w^2 s + w^3; s^2 + sqrt(2) w s + w^2 for Phi).

The derivatives are computed by automatic differentiation, not by hand or symbolically: the
model below is written once and evaluated on truncated Taylor series (fcc/control/taylor.py) --
the expansion of the trajectory with the inputs held gives y^(k) for k < r and, at the relative
degree, b (inputs 0) and A's columns (a unit input less b; y^(r) is affine in u). The model is
the simulator's (vocab/aero.py's stability-axis coefficients, seed 001's force model) in body
axes with Euler angles; the outputs are the mixed-axes model's wind-axes variables computed from
that state -- the same dynamics in other coordinates, so its Lie derivatives are the paper's.

The engines (ours; the paper's model has none): the throttle integrators' state delta_p is the
engines' thrust over its maximum -- the measured or modelled thrust at each step, not a pure
integral, so a lag and a saturation cannot wind it up -- and the command sent is
delta_p + tau delta_p', the first-order lag tau inverted, clamped to 0..1. Without that, an entry
at full thrust (the pull-up's) spooling down over 0.5 s drove the integral to -0.6 while the
engines sat at idle, and the ballistic phase flew at 0.02 g on the drag.

The reference (Sec. 2b): the motion of a body under gravity alone, from the entry at t_in --
V_x constant (horizontal, along the entry course), V_y = 0, V_z(t) = G (t - t_in) + V_z(t_in)
(down positive) -- as outputs V_d = |V|, Theta_d = atan2(-V_z, V_x), Psi_d the entry course,
Phi_d = 0, with their derivatives by the same Taylor arithmetic.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fcc.control import taylor as T
from fcc.control.taylor import Jet
from fcc.fixedwing.phases import BALLISTIC
from fcc.topics import ActuatorControls, AirData, BallisticCommand, FlightPathSetpoint, VehicleAttitude, \
    VehicleLocalPosition
from vocab.aero import coefficient_sums
from vocab.atmosphere import gravity

ORDERS = (3, 3, 3, 2)                       # relative degrees of V, Theta, Psi, Phi
N_STATE = 11                                # vn ve vd, phi theta psi, p q r, delta_p, delta_p'


@dataclass(frozen=True)
class Model:
    """What the controller knows: vocab.aero coefficients, geometry, mass, inertia, the engines' thrust."""
    coefficients: dict
    span: float
    chord: float
    area: float
    mass: float
    inertia: tuple            # Ixx, Iyy, Izz, Ixz
    max_thrust: float
    thrust_tau: float = 0.0   # the engines' first-order lag (s)

    @classmethod
    def of(cls, airframe) -> "Model":
        """From the FCC's airframe model (fcc/fixedwing/backstepping.Airframe)."""
        g = airframe.geometry
        return cls(airframe.coefficients, g.span, g.chord, g.area, airframe.mass, airframe.inertia,
                   airframe.max_thrust, airframe.thrust_tau)


def _body_to_ned(phi, theta, psi):
    cf, sf, ct, st, cp, sp = T.cos(phi), T.sin(phi), T.cos(theta), T.sin(theta), T.cos(psi), T.sin(psi)
    return ((ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp),
            (ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp),
            (-st, sf * ct, cf * ct))


def _air(z, wind):
    """(R body->NED, u v w body air velocity, V, alpha, beta)."""
    vn, ve, vd, phi, theta, psi = z[:6]
    r = _body_to_ned(phi, theta, psi)
    a = (vn - wind[0], ve - wind[1], vd - wind[2])
    u, v, w = (sum(r[i][j] * a[i] for i in range(3)) for j in range(3))
    speed = T.sqrt(u * u + v * v + w * w)
    return r, (u, v, w), speed, T.atan2(w, u), T.asin(v / speed)


def dynamics(m: Model, z, controls, rho: float, g: float, wind=(0.0, 0.0, 0.0)):
    """dz/dt for the extended state ``z`` and ``controls`` = (delta_p'', delta_a, delta_e, delta_r)."""
    r, _, speed, alpha, beta = _air(z, wind)
    p, q, rr, dp, dp_dot = z[6:11]
    w1, da, de, dr = controls
    ph, qh, rh = p * (m.span / 2.0) / speed, q * (m.chord / 2.0) / speed, rr * (m.span / 2.0) / speed
    cd, cy, cl, cll, cm, cn = coefficient_sums(m.coefficients, alpha, beta, ph, qh, rh, da, de, dr)   # no floor: smooth
    qs = 0.5 * rho * m.area * speed * speed
    ca, sa = T.cos(alpha), T.sin(alpha)
    fsx, fsz = -qs * cd, -qs * cl
    fb = (ca * fsx - sa * fsz + m.max_thrust * dp, qs * cy, sa * fsx + ca * fsz)
    acc = [sum(r[i][j] * fb[j] for j in range(3)) / m.mass for i in range(3)]
    acc[2] = acc[2] + g
    phi, theta = z[3], z[4]
    sf, cf, tt = T.sin(phi), T.cos(phi), T.sin(theta) / T.cos(theta)
    euler = (p + tt * (q * sf + rr * cf), q * cf - rr * sf, (q * sf + rr * cf) / T.cos(theta))
    ixx, iyy, izz, ixz = m.inertia
    mx, my, mz = qs * m.span * cll, qs * m.chord * cm, qs * m.span * cn
    hx, hy, hz = ixx * p - ixz * rr, iyy * q, izz * rr - ixz * p
    tx, ty, tz = mx - (q * hz - rr * hy), my - (rr * hx - p * hz), mz - (p * hy - q * hx)
    det = ixx * izz - ixz * ixz
    rates = ((izz * tx + ixz * tz) / det, ty / iyy, (ixz * tx + ixx * tz) / det)
    return [*acc, *euler, *rates, dp_dot, w1]


def outputs(z, wind=(0.0, 0.0, 0.0)):
    """(V, Theta, Psi, Phi): the airspeed and the wind axes' flight-path angle, course and bank."""
    r, _, speed, alpha, beta = _air(z, wind)
    ca, sa, cb, sb = T.cos(alpha), T.sin(alpha), T.cos(beta), T.sin(beta)
    cbw = ((ca * cb, -ca * sb, -sa), (sb, cb, 0.0), (sa * cb, -sa * sb, ca))     # wind -> body (Stevens)
    rw = [[sum(r[i][k] * cbw[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    return speed, T.asin(-rw[2][0]), T.atan2(rw[1][0], rw[0][0]), T.atan2(rw[2][1], rw[2][2])


def output_derivatives(m: Model, z0, controls, rho: float, g: float, order: int, wind=(0.0, 0.0, 0.0)):
    """[[y_i, y_i', ..., y_i^(order)] for each output] along the trajectory from z0 with ``controls`` held."""
    z = T.ode_taylor(lambda s: dynamics(m, s, controls, rho, g, wind), z0, order)
    return [[y.derivative(k) for k in range(order + 1)] for y in outputs(z, wind)]


def relative_degrees(m: Model, z0, rho: float, g: float, eps: float = 1e-3, max_order: int = 4) -> tuple:
    """The lowest derivative of each output that a unit change of some input moves (numerically)."""
    base = output_derivatives(m, z0, (0.0,) * 4, rho, g, max_order)
    found = [None] * 4
    for i in range(4):
        u = [0.0] * 4
        u[i] = eps
        moved = output_derivatives(m, z0, u, rho, g, max_order)
        for k in range(4):
            for d in range(max_order + 1):
                if abs(moved[k][d] - base[k][d]) > 1e-9 * max(1.0, abs(base[k][d])) and (
                        found[k] is None or d < found[k]):
                    found[k] = d
                    break
    return tuple(found)


UNIT_INPUTS = np.vstack([np.zeros(4), np.eye(4)]).T        # per input: 0, then 1 in its own column


def decoupling(m: Model, z0, rho: float, g: float, wind=(0.0, 0.0, 0.0)):
    """(derivatives below the relative degree, b, A): y^(r) = b + A u. Five expansions at once (inputs 0,
    then each unit input), as numpy arrays in the jets' coefficients."""
    d = output_derivatives(m, z0, tuple(UNIT_INPUTS), rho, g, 3, wind)
    top = np.array([d[i][r] for i, r in enumerate(ORDERS)])          # 4 x 5
    lower = [[float(np.asarray(x).flat[0]) for x in row[:r]] for row, r in zip(d, ORDERS)]
    return lower, top[:, 0], top[:, 1:] - top[:, :1]


def butterworth(order: int, w: float) -> tuple:
    """(k_0, ..., k_{r-1}) of the Butterworth polynomial of ``order`` with cut-off ``w``, lowest first."""
    if order == 3:
        return w ** 3, 2.0 * w * w, 2.0 * w
    if order == 2:
        return w * w, math.sqrt(2.0) * w
    raise ValueError(f"no Butterworth polynomial of order {order} here")


class Ballistic:
    """The reference: free fall from the entry velocity (north, east, down m/s) at ``t0``, gravity ``g``."""

    def __init__(self, t0: float, v_ned, g: float):
        self.t0, self.g = t0, g
        self.vh = math.hypot(v_ned[0], v_ned[1])
        self.vd0 = v_ned[2]
        self.course = math.atan2(v_ned[1], v_ned[0])

    def velocity(self, t: float):
        return (self.vh * math.cos(self.course), self.vh * math.sin(self.course), self.vd0 + self.g * (t - self.t0))

    def outputs(self, t: float, order: int = 3):
        """[[y_d, y_d', ...] for V, Theta, Psi, Phi] at t."""
        tau = Jet.variable(t - self.t0, order)
        vd = self.vd0 + self.g * tau
        speed = T.sqrt(self.vh * self.vh + vd * vd)
        theta = T.atan2(-1.0 * vd, Jet([self.vh] + [0.0] * order))
        return [[y.derivative(k) for k in range(order + 1)] for y in (speed, theta)] + [
            [self.course] + [0.0] * order, [0.0] * (order + 1)]


class ParabolicController:
    """The law of the module docstring at ``dt``; ``start`` fixes the reference, ``update`` gives the commands.

    ``w``: the Butterworth cut-offs (rad/s) of V, Theta, Psi and Phi's error dynamics (ours: the paper's r
    is lost; 1.5 rad/s on the speed and path, 3 on the bank, well inside the airliner's short period).

    ``inject`` instead of ``start`` begins a real entry (ours): for ``injection_s`` of push-over, and on
    until the throttle command has been off its limits ``settle_s`` (the engines, at full thrust for the
    pull-up, spooled down), the parabola is restarted from the state at every update -- only the 0 g
    motion is asked for -- and then fixed: ``t_in``. A parabola fixed at the pull-up's end left a
    1.8 m/s speed error that idle thrust took 14 s of 0.02 g of drag to remove."""

    def __init__(self, model: Model, w=(1.5, 1.5, 1.5, 3.0), injection_s: float = 2.0, settle_s: float = 0.5):
        self.model = model
        self.gains = [butterworth(r, wi) for r, wi in zip(ORDERS, w)]
        self.injection_s, self.settle_s = injection_s, settle_s
        self.ref = None
        self.dp = self.dp_dot = 0.0
        self.t_in = None              # when the parabola was fixed
        self._inject_until = None     # (end of the push-over, since when the throttle is off its limits)

    def start(self, t: float, v_ned, g: float, throttle: float) -> None:
        self.ref = Ballistic(t, v_ned, g)
        self.dp, self.dp_dot = throttle, 0.0
        self.t_in, self._inject_until = t, None

    def inject(self, t: float, v_ned, g: float, throttle: float) -> None:
        self.start(t, v_ned, g, throttle)
        self.t_in, self._inject_until = None, (t + self.injection_s, t)

    def _follow_entry(self, t: float, v_ned, g: float) -> None:
        if self._inject_until is None:
            return
        end, free_since = self._inject_until
        if t >= end and t - free_since >= self.settle_s:
            self.t_in, self._inject_until = t, None
        else:
            self.ref = Ballistic(t, v_ned, g)

    def update(self, t: float, dt: float, v_ned, euler, rates, rho: float, g: float, wind=(0.0, 0.0, 0.0),
               thrust: float | None = None):
        """(throttle 0..1, delta_a, delta_e, delta_r rad) for the state now (``thrust``: the engines' now, N);
        advances the throttle's integrators."""
        if thrust is not None:
            self.dp = thrust / self.model.max_thrust
        self._follow_entry(t, v_ned, g)
        z = (*v_ned, *euler, *rates, self.dp, self.dp_dot)
        lower, b, a = decoupling(self.model, z, rho, g, wind)
        ref = self.ref.outputs(t)
        v = np.empty(4)
        for i, (r, k) in enumerate(zip(ORDERS, self.gains)):
            err = [lower[i][j] - ref[i][j] for j in range(r)]
            if i >= 2:                          # angles: the error wrapped
                err[0] = math.remainder(err[0], math.tau)
            v[i] = ref[i][r] - sum(kj * ej for kj, ej in zip(k, err))
        w1, da, de, dr = np.linalg.solve(a, v - b)
        self.dp_dot += w1 * dt
        self.dp += self.dp_dot * dt
        throttle = self.dp + self.model.thrust_tau * self.dp_dot
        if not 0.0 <= throttle <= 1.0:          # saturated: the rate that keeps the command at its limit
            throttle = min(1.0, max(0.0, throttle))
            self.dp_dot = (throttle - self.dp) / self.model.thrust_tau if self.model.thrust_tau else 0.0
            if self._inject_until is not None:
                self._inject_until = (self._inject_until[0], t)
        return throttle, float(da), float(de), float(dr)


class ParabolicModule:
    """The law as an FCC task (fcc/fixedwing/vehicle.py, 50 Hz: ~6 ms of Taylor arithmetic per update): in
    the BALLISTIC phase, on the estimate, a BallisticCommand for the controller (fcc/fixedwing/control.py);
    entered with the push-over (ParabolicController.inject), announced once the parabola is fixed. The
    engines' thrust is its own model of them (the commands through thrust_tau, from the pull-up's last)."""

    def __init__(self, bus, aircraft):
        self.bus, self.aircraft = bus, aircraft
        self.law = None
        self._last_us = None

    def configure(self, p) -> None:
        pass

    def update(self, now_us: int) -> None:
        sp, att = self.bus.get(FlightPathSetpoint), self.bus.get(VehicleAttitude)
        pos, air = self.bus.get(VehicleLocalPosition), self.bus.get(AirData)
        if sp is None or sp.phase != BALLISTIC or att is None or pos is None or air is None:
            self.law = None
            return
        t, v, g = now_us * 1e-6, (pos.vx, pos.vy, pos.vz), gravity(pos.ref_alt - pos.z)
        model = self.aircraft.model
        if self.law is None:                    # the engines at the pull-up's last command, spooled
            ctl = self.bus.get(ActuatorControls)
            throttle = ctl.thrust if ctl is not None else 0.0
            self.law = ParabolicController(Model.of(model))
            self.law.inject(t, v, g, throttle)
            self._last_us, self._thrust = None, throttle * model.max_thrust
        dt = 0.02 if self._last_us is None else (now_us - self._last_us) * 1e-6
        self._last_us = now_us
        fixed = self.law.t_in is not None
        throttle, *surfaces = self.law.update(t, dt, v, (att.roll, att.pitch, att.yaw), (att.p, att.q, att.r),
                                              air.rho, g, thrust=self._thrust)
        self._thrust += (model.max_thrust * throttle - self._thrust) * -math.expm1(-dt / model.thrust_tau)
        if self.law.t_in is not None and not fixed:
            self.bus.emit(6, "Parabola: fixed")
        a, e, r = (max(-1.0, min(1.0, s.command(d))) for s, d in zip(self.aircraft.surfaces, surfaces))
        self.bus.publish(BallisticCommand(t_us=now_us, throttle=throttle, aileron=a, elevator=e, rudder=r,
                                          fixed=self.law.t_in is not None))
