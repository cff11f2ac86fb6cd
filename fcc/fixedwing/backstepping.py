"""Back-stepping flight control of a fixed-wing aircraft (seed 001, Sec. V): V, gamma, chi -> thrust and surfaces.

The cascade of seed 001, each level steering the next one's desired state:

1. speed (Sec. V-A): the thrust makes m dV/dt = F_T cos(alpha) cos(beta) - D - m g sin(gamma)
   follow dV/dt = dV_d/dt + k_v (V_d - V) + k_v w_c int(V_d - V) dt -- the seed's PI
   F_Tc(s) = m k_v (s + w_c)/s on the speed error, with its model terms cancelled; then
   F_T = sat(F_Tp, 0, F_max), the integral held while F_T is saturated and the error would
   push it further (the seed's anti-windup, Sec. VI-B). The text of Eq. 19 is partly lost:
   this is our reading of it, and w_c is our choice.
2. flight path (Sec. V-B), x1 = (chi, gamma): with the lift linear in alpha,
       mV cos(gamma) dchi/dt = L sin(mu) + Y cos(mu),
       mV dgamma/dt = L cos(mu) - Y sin(mu) - m g cos(gamma),   L = L0 + (qbar S C_Lalpha + F_T) alpha,
   give the desired bank mu_d and angle of attack alpha_d that make x1 follow
   dx1_d/dt - k1 (x1 - x1_d); G1 = diag(L/(mV cos gamma), (qbar S C_Lalpha + F_T)/(mV)) is the
   gain of (mu, alpha) on x1's rates (the seed's, without its small-angle cos(mu) = 1).
3. aerodynamic angles (Sec. V-C), x2 = (mu, alpha, beta -> 0): their rates are
   F2(x) + G2 w_s in the stability-axis rates w_s, G2 = diag(1/cos(beta), 1 - rho S c C_Lq/(4m),
   -1 + rho S b C_Yr/(4m)) as the seed has it, F2 the wind-axis kinematics' other terms
   (Stevens and Lewis' equations for dmu/dt, dalpha/dt, dbeta/dt, rebuilt here because the
   scan lost Eqs. 15-17's brackets): w_s,d = G2^-1 (-F2 - k2 (x2 - x2_d) + dx2_d/dt - G1^T x1~).
4. body rates (Sec. V-D): I dw/dt = Gamma - w x I w, so the torque is
   Gamma_c = I (dw_d/dt - k3 (w - w_d)) + w x I w - I R_bs G2^T x2~, and the surfaces solve
   Gamma_aero(state, surfaces 0) + B delta = Gamma_c (B: vocab.aero.control_moments).

The ``- G^T x~`` cross terms are Theorem 1's (they make the error dynamics skew-symmetric);
Theorem 2 drops them (stable for large enough gains); the filtered law (Sec. VI-B) passes them
through a first-order low-pass of BS_XF_TAU s. ``law`` picks one (BS_LAW 0, 1, 2). The rates
of the desired states are taken through the seed's derivative filter N s/(s + N), N = 10. The
seed set one derivative term to zero in its simulations ("cascading three derivative terms ...
was too aggressive", Sec. VI; which one the scan lost). BS_INNER_D = 0 drops the inner ones
(of mu_d, alpha_d and w_d): with the seed's k = 1 the cascade then oscillates and diverges in a
30 deg heading change (tests/test_fixedwing_backstepping.py), so the default keeps them.

The side force in F1 and F2 is the sideslip's alone: with the rudder's (C_Ydr dr, dr the last
command) in it the outer loops feed the inner loops' output back within one sample -- an
algebraic loop that made mu_d chatter between +-40 deg from one 4 ms step to the next (our
finding; the seed does not say). The surfaces' side force is a disturbance the loops reject.

The aerodynamics are vocab.aero's with the FCC's own coefficients (its airframe's, which may
differ from the simulator's truth). The air data come from the velocity less the wind the state
carries: zero by default, as the seed's derivation assumes. That is fine in calm air and not in
the seed's gust: a 5 m/s vertical gust at 110 m/s puts a 2.6 deg error into alpha, the lift the
cascade believes in doubles, and the loops pitch the aircraft up to 20 deg and beyond (measured;
tests/test_fixedwing_backstepping.py) -- so for the gust the controller is given the wind, as
an air-data system (vanes and pitot) or a wind estimator would. The thrust is the FCC's model of
its own command through the engine lag.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from vocab.aero import Geometry, air_angles, control_moments, forces_and_moments
from vocab.atmosphere import air, gravity
from vocab.frames import ned_to_body, quat_to_euler
from vocab.params import Param

PARAMS = (
    Param("BS_K_V", 0.5, 0.01, 10.0, "Back-stepping speed gain k_v (1/s), seed 001"),
    Param("BS_W_C", 0.1, 0.0, 5.0, "Back-stepping speed integral corner w_c (rad/s), ours"),
    Param("BS_K1", 1.0, 0.01, 20.0, "Back-stepping flight-path gain k1 (1/s), seed 001"),
    Param("BS_K2", 1.0, 0.01, 50.0, "Back-stepping aerodynamic-angle gain k2 (1/s), seed 001"),
    Param("BS_K3", 1.0, 0.01, 100.0, "Back-stepping body-rate gain k3 (1/s), seed 001"),
    Param("BS_K3_LAT", 0.0, 0.0, 100.0, "Back-stepping body-rate gain of the roll and yaw axes (1/s); 0 = BS_K3 "
          "(the seed's one k3), ours"),
    Param("BS_LAW", 0, 0, 2, "Back-stepping law: 0 Theorem 1, 1 Theorem 2 (no cross term), 2 filtered cross term",
          integer=True),
    Param("BS_XF_TAU", 1.0, 0.01, 20.0, "Time constant (s) of the filtered law's cross-term low-pass, ours"),
    Param("BS_N", 10.0, 1.0, 100.0, "Derivative filter N of N s/(s + N) on the desired states, seed 001"),
    Param("BS_INNER_D", 1, 0, 1, "Use the rates of the inner desired states (mu_d, alpha_d, w_d): 1 yes, 0 no "
          "(see fcc/fixedwing/backstepping.py)", integer=True),
    Param("BS_MU_MAX", 60.0, 5.0, 85.0, "Bank limit of the flight-path loop (deg), ours"),
    Param("BS_ALPHA_MAX", 12.0, 2.0, 20.0, "Angle-of-attack limit of the flight-path loop (deg), ours"),
    Param("BS_W_MAX", 60.0, 5.0, 360.0, "Limit of the desired body rates (deg/s), ours", integer=False),
)
THEOREM_1, THEOREM_2, FILTERED = 0, 1, 2


@dataclass(frozen=True)
class Airframe:
    """What the controller knows of the aircraft: vocab.aero coefficients, mass, inertia, engine, surfaces."""
    coefficients: dict
    geometry: Geometry
    mass: float
    inertia: tuple[float, float, float, float]     # Ixx, Iyy, Izz, Ixz
    max_thrust: float
    thrust_tau: float
    surface_max: tuple[float, float, float]          # rad, aileron elevator rudder


@dataclass
class AircraftState:
    """What the estimator gives: NED velocity (m/s), attitude quaternion (body -> NED), body rates, altitude AMSL,
    and the wind (NED m/s) as far as it is known -- zero, as the seed assumes, without an air-data estimate."""
    v_ned: tuple
    q: tuple
    omega: tuple
    altitude: float
    wind_ned: tuple = (0.0, 0.0, 0.0)


@dataclass
class Output:
    thrust: float                  # N, commanded
    surfaces: tuple                # rad (aileron, elevator, rudder), positive trailing edge down
    desired: dict = field(default_factory=dict)   # the cascade's desired states, for logs and tests


class _Derivative:
    """The seed's N s/(s + N) on a vector, exact for a signal held over each step."""

    def __init__(self, n: float):
        self.n, self.x = n, None

    def __call__(self, u, dt: float):
        if self.x is None:
            self.x = list(u)
        k = 1.0 - math.exp(-self.n * dt)
        out = [self.n * (a - b) for a, b in zip(u, self.x)]
        self.x = [b + k * (a - b) for a, b in zip(u, self.x)]
        return out


def air_velocity_body(state: AircraftState):
    """R(q)^T (v_ned - wind_ned): the air-relative velocity in body axes (u, v, w)."""
    return ned_to_body(state.q, *(a - w for a, w in zip(state.v_ned, state.wind_ned)))


def flight_angles(state: AircraftState):
    """(V, alpha, beta, gamma, chi, mu) of the air-relative velocity (v_ned - wind_ned): the wind-axis
    quantities the cascade's equations are written in."""
    vn, ve, vd = (a - w for a, w in zip(state.v_ned, state.wind_ned))
    speed, alpha, beta = air_angles(*air_velocity_body(state))
    gamma = math.asin(max(-1.0, min(1.0, -vd / speed))) if speed > 0 else 0.0
    chi = math.atan2(ve, vn)
    roll, pitch, _ = quat_to_euler(state.q)
    sa, ca, sb, cb = math.sin(alpha), math.cos(alpha), math.sin(beta), math.cos(beta)
    st, ct, sp, cp = math.sin(pitch), math.cos(pitch), math.sin(roll), math.cos(roll)
    # Stevens and Lewis: sin(mu) cos(gamma) and cos(mu) cos(gamma) from the Euler and aerodynamic angles
    mu = math.atan2(st * ca * sb + sp * ct * cb - sa * sb * cp * ct, st * sa + ca * cp * ct)
    return speed, alpha, beta, gamma, chi, mu


def angle_dynamics(af: Airframe, rho, g, speed, alpha, beta, gamma, mu, thrust, lift, side, omega):
    """(F2, G2) of d(mu, alpha, beta)/dt = F2 + G2 w_s (w_s: stability-axis rates): Stevens and Lewis'
    wind-axis equations with the lift ``lift`` (linear in alpha, F_T alpha included) and side force ``side``
    taken without their rate terms, which G2 carries (the seed's C_Lq, C_Yr entries)."""
    m, c, geo = af.mass, af.coefficients, af.geometry
    mv = m * speed
    tg, tb, cb = math.tan(gamma), math.tan(beta), math.cos(beta)
    p_s = omega[0] * math.cos(alpha) + omega[2] * math.sin(alpha)
    ltot = lift + thrust * (math.sin(alpha) - alpha)                  # L + F_T sin(alpha)
    f2 = ((ltot * (tg * math.sin(mu) + tb) + side * tg * math.cos(mu)
           - m * g * math.cos(gamma) * math.cos(mu) * tb) / mv,
          (m * g * math.cos(gamma) * math.cos(mu) - ltot) / (mv * cb) - tb * p_s,
          (side + m * g * math.cos(gamma) * math.sin(mu) - thrust * math.cos(alpha) * math.sin(beta)) / mv)
    g2 = (1.0 / cb, 1.0 - rho * geo.area * geo.chord * c["C_Lq"] / (4 * m),
          -1.0 + rho * geo.area * geo.span * c["C_Yr"] / (4 * m))
    return f2, g2


class BacksteppingController:
    """One instance per aircraft; ``update`` once per control period."""

    def __init__(self, airframe: Airframe, params: dict | None = None):
        self.af = airframe
        p = {q.name: q.default for q in PARAMS} | dict(params or {})
        self.k_v, self.w_c = p["BS_K_V"], p["BS_W_C"]
        self.k1, self.k2 = p["BS_K1"], p["BS_K2"]
        k3_lat = p["BS_K3_LAT"] or p["BS_K3"]
        self.k3 = (k3_lat, p["BS_K3"], k3_lat)          # per body axis p, q, r
        self.law, self.xf_tau = int(p["BS_LAW"]), p["BS_XF_TAU"]
        self.mu_max, self.alpha_max = math.radians(p["BS_MU_MAX"]), math.radians(p["BS_ALPHA_MAX"])
        self.w_max = math.radians(p["BS_W_MAX"])
        self._d1, self._d2, self._d3, self._dv = (_Derivative(p["BS_N"]) for _ in range(4))
        self.inner_d = bool(p["BS_INNER_D"])
        self._v_int = 0.0
        self._chi_d = None
        self._cross = [0.0] * 6            # the filtered law's low-passed cross terms (x2 level, x3 level)
        self.thrust = None                 # the FCC's model of the engine's thrust (its lagged command)
        self.surfaces = (0.0, 0.0, 0.0)

    def update(self, dt: float, state: AircraftState, v_d: float, gamma_d: float, chi_d: float) -> Output:
        af, c = self.af, self.af.coefficients
        speed, alpha, beta, gamma, chi, mu = flight_angles(state)
        rho, g = air(state.altitude).density, gravity(state.altitude)
        m, qs = af.mass, 0.5 * rho * speed * speed * af.geometry.area
        if self.thrust is None:
            self.thrust = qs * max(0.0, c["C_D0"] + c["C_Dalpha"] * alpha) + m * g * math.sin(gamma)
        thrust = self.thrust
        de = self.surfaces[1]
        lift0 = qs * (c["C_L0"] + c["C_Lde"] * de)                         # lift without alpha and rate terms
        side = qs * c["C_Ybeta"] * beta     # the surfaces' side force is left out: see the module docstring
        mv = m * speed

        # 1. speed -> thrust
        dv_d = self._dv((v_d,), dt)[0]
        e_v = v_d - speed
        drag = qs * max(0.0, c["C_D0"] + c["C_Dalpha"] * alpha)
        f_tp = (drag + m * g * math.sin(gamma) + m * (dv_d + self.k_v * e_v + self.k_v * self.w_c * self._v_int)) \
            / max(0.2, math.cos(alpha) * math.cos(beta))
        f_t = min(max(f_tp, 0.0), af.max_thrust)
        if f_t == f_tp or (f_tp > af.max_thrust) != (e_v > 0.0):
            self._v_int += e_v * dt
        self.thrust = f_t + (thrust - f_t) * math.exp(-dt / af.thrust_tau)

        # 2. flight path -> (mu_d, alpha_d)
        e1 = (math.remainder(chi - chi_d, math.tau), gamma - gamma_d)
        # the course command unwrapped, so that crossing +-180 deg is no jump for the derivative filter
        if self._chi_d is None:
            self._chi_d = chi_d
        self._chi_d += math.remainder(chi_d - self._chi_d, math.tau)
        dchi_d, dgamma_d = self._d1((self._chi_d, gamma_d), dt)
        lift_slope = qs * c["C_Lalpha"] + thrust
        lift = lift0 + lift_slope * alpha
        g1 = (lift / (mv * math.cos(gamma)), lift_slope / mv)
        cmu = max(0.2, math.cos(mu))
        alpha_d = (mv * (dgamma_d - self.k1 * e1[1]) + m * g * math.cos(gamma) + side * math.sin(mu)
                   - lift0 * cmu) / (lift_slope * cmu)
        alpha_d = max(-self.alpha_max, min(self.alpha_max, alpha_d))
        s_mu = (mv * math.cos(gamma) * (dchi_d - self.k1 * e1[0]) - side * math.cos(mu)) / max(lift, 1.0)
        mu_d = max(-self.mu_max, min(self.mu_max, math.asin(max(-1.0, min(1.0, s_mu)))))

        # 3. aerodynamic angles -> stability-axis rates
        x2d = (mu_d, alpha_d, 0.0)
        e2 = (math.remainder(mu - mu_d, math.tau), alpha - alpha_d, beta)
        dx2d = self._d2(x2d, dt) if self.inner_d else (0.0, 0.0, 0.0)
        f2, g2 = angle_dynamics(af, rho, g, speed, alpha, beta, gamma, mu, thrust, lift, side, state.omega)
        cross2 = self._cross_term((g1[0] * e1[0], g1[1] * e1[1], 0.0), 0, dt)
        w_sd = [max(-self.w_max, min(self.w_max, (-f - self.k2 * e + d - x) / gg))
                for f, e, d, x, gg in zip(f2, e2, dx2d, cross2, g2)]

        # 4. body rates -> torque -> surfaces
        ca, sa = math.cos(alpha), math.sin(alpha)
        w_d = (w_sd[0] * ca - w_sd[2] * sa, w_sd[1], w_sd[0] * sa + w_sd[2] * ca)
        dw_d = self._d3(w_d, dt) if self.inner_d else (0.0, 0.0, 0.0)
        x3 = [gg * e for gg, e in zip(g2, e2)]                        # G2^T x2~ in stability axes
        cross3 = self._cross_term((x3[0] * ca - x3[2] * sa, x3[1], x3[0] * sa + x3[2] * ca), 3, dt)
        surfaces = self._surfaces(state, speed, rho, w_d, dw_d, cross3)
        self.surfaces = surfaces
        return Output(f_t, surfaces, dict(alpha_d=alpha_d, mu_d=mu_d, w_d=w_d, gamma=gamma, chi=chi, mu=mu,
                                          alpha=alpha, beta=beta, speed=speed))

    def _cross_term(self, term, at: int, dt: float):
        """Theorem 1's -G^T x~ term as the law wants it: whole, none, or low-passed."""
        if self.law == THEOREM_2:
            return (0.0, 0.0, 0.0)
        if self.law == THEOREM_1:
            return term
        k = 1.0 - math.exp(-dt / self.xf_tau)
        for i, t in enumerate(term):
            self._cross[at + i] += k * (t - self._cross[at + i])
        return tuple(self._cross[at:at + 3])

    def _surfaces(self, state, speed, rho, w_d, dw_d, cross):
        af = self.af
        ixx, iyy, izz, ixz = af.inertia
        p, q, r = state.omega
        e3 = (p - w_d[0], q - w_d[1], r - w_d[2])
        a = [dw - k * e - x for dw, e, x, k in zip(dw_d, e3, cross, self.k3)]   # the wanted angular acceleration
        hx, hy, hz = ixx * p - ixz * r, iyy * q, izz * r - ixz * p
        torque = (ixx * a[0] - ixz * a[2] + q * hz - r * hy, iyy * a[1] + r * hx - p * hz,
                  izz * a[2] - ixz * a[0] + p * hy - q * hx)
        base = forces_and_moments(af.coefficients, af.geometry, air_velocity_body(state), state.omega,
                                  (0.0, 0.0, 0.0), rho)[3:]
        b = control_moments(af.coefficients, af.geometry, speed, rho)
        need = [t - t0 for t, t0 in zip(torque, base)]
        de = need[1] / b[1][1]
        det = b[0][0] * b[2][2] - b[0][2] * b[2][0]
        da = (need[0] * b[2][2] - b[0][2] * need[2]) / det
        dr = (b[0][0] * need[2] - b[2][0] * need[0]) / det
        return tuple(max(-lim, min(lim, d)) for d, lim in zip((da, de, dr), af.surface_max))
