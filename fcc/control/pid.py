"""PID with forgetting-factor integral and first-order differentiator (seed 004).

    C_PID(s) = K_P + K_I/(s + F_f) + K_D*s/(s/w_c + 1)          (Eq. 27, rebuilt)

The forgetting factor F_f is the seed's anti-windup: the integral is a leaky
integrator, bounded by |e|max/F_f under a sustained error and forgetting it
with time constant 1/F_f once the error goes. The differentiator is the
first-order approximation with cut-off w_c.

Discretisation (not Tustin): the leaky integral and the differentiator's
low-pass are discretised exactly (step-invariant) for each input sample held
over the interval that ends at it, so the output reacts to the current
sample without a delay; the differentiator's s is a backward difference:

    integral    i_k = alpha*i_{k-1} + (1 - alpha)/F_f * e_k,   alpha = exp(-F_f*dt)
                (i_k = i_{k-1} + dt*e_k when F_f = 0)
    derivative  v_k = (x_k - x_{k-1})/dt                        (backward difference)
                d_k = beta*d_{k-1} + (1 - beta)*v_k,            beta  = exp(-w_c*dt)

A constant error gives the continuous integral exactly at every sample; d
is the low-pass w_c/(s + w_c) of the difference quotient, i.e.
s/(s/w_c + 1) applied to x.
x is the error, or -meas with ``d_on_meas`` (no kick on set-point steps).
When the caller measures the rate of ``meas`` (a gyro), ``meas_rate``
replaces the differenced part: v_k = (sp_k - sp_{k-1})/dt - meas_rate_k
(derivative of the error), or -meas_rate_k with ``d_on_meas``.

The coefficients are computed in the form exact for every F_f*dt and
w_c*dt: 1 - alpha = -expm1(-F_f dt), so a small forgetting factor
integrates (the textbook 1 - exp(x) gave 0 below F_f dt ~ 1e-17 and lost
digits well above it).

Totality (fcc/finite.py): dt is clamped into [DT_MIN, DT_MAX] (when the
coefficients are recomputed, i.e. only for a new dt). An update whose
output is not finite -- a NaN or inf set point or measurement, a NaN or inf
measured rate when K_D != 0 (it is read by the D term only), or finite
inputs so large that the error, the difference quotient or the integral
overflows (far beyond SAFE_MAGNITUDE) -- raises NonFiniteInput before the
state changes. A finite output means every new state value is finite (each
enters the output with a gain, and 0*inf is NaN), so the one check of the
output covers them. Otherwise the output is in [out_min, out_max].

These are generic helpers with explicit gains; the control modules own the
parameters and call :meth:`PID.set_gains` from their ``configure``.
"""
from __future__ import annotations

import math

from fcc.finite import NonFiniteInput, clamp_dt

INF = math.inf


def clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


class PID:
    """Seed-004 PID: ``update(sp, meas, dt[, meas_rate]) -> output`` clamped to
    [out_min, out_max]. ``d_on_meas`` differentiates -meas instead of the error
    (no derivative kick on set-point steps)."""

    __slots__ = ("kp", "ki", "ff", "kd", "wc", "out_min", "out_max", "d_on_meas",
                 "i", "x", "d", "_dt_in", "_dt", "_ai", "_bi", "_bd")

    def __init__(self, kp: float, ki: float = 0.0, ff: float = 0.0, kd: float = 0.0,
                 wc: float = 50.0, out_min: float = -INF, out_max: float = INF,
                 d_on_meas: bool = False):
        self.out_min, self.out_max, self.d_on_meas = out_min, out_max, d_on_meas
        self.set_gains(kp, ki, ff, kd, wc)
        self.reset()

    def set_gains(self, kp: float, ki: float = 0.0, ff: float = 0.0, kd: float = 0.0,
                  wc: float = 50.0) -> None:
        """Change gains keeping the state (parameter changes in flight)."""
        if ff < 0.0 or wc <= 0.0:
            raise ValueError("forgetting factor must be >= 0 and cut-off > 0")
        self.kp, self.ki, self.ff, self.kd, self.wc = kp, ki, ff, kd, wc
        self._dt_in = None  # no dt equals it: the discrete coefficients are recomputed

    def reset(self) -> None:
        self.i = 0.0    # integral state (error through 1/(s + F_f))
        self.x = None   # last differenced input; None: the first sample has no kick
        self.d = None   # filtered derivative

    def _coefficients(self, dt_in: float) -> None:
        """Coefficients for the step ``dt_in``, clamped into [DT_MIN, DT_MAX]."""
        dt = clamp_dt(dt_in)
        x = self.ff * dt
        self._ai = math.exp(-x)
        self._bi = dt * (-math.expm1(-x) / x) if x > 0.0 else dt     # (1 - alpha)/F_f
        self._bd = -math.expm1(-self.wc * dt)
        self._dt_in, self._dt = dt_in, dt

    def _step(self, sp: float, meas: float, dt: float, meas_rate, out: float) -> float:
        """``out`` plus the PID terms, clamped; the state advances only if that is finite."""
        if dt != self._dt_in:
            self._coefficients(dt)
        e = sp - meas
        i = self._ai * self.i + self._bi * e
        out += self.kp * e + self.ki * i
        if self.kd:
            x, d = self._derivative(sp, e, meas, meas_rate)
            out += self.kd * d
        if not math.isfinite(out):
            raise NonFiniteInput(f"PID: set point {sp!r}, measurement {meas!r}, rate {meas_rate!r}: "
                                 f"output {out!r}")
        self.i = i
        if self.kd:
            self.x, self.d = x, d
        return clamp(out, self.out_min, self.out_max)

    def _derivative(self, sp: float, e: float, meas: float, meas_rate):
        """The next differenced input x and filtered derivative d."""
        if meas_rate is None:
            x, v = (-meas if self.d_on_meas else e), 0.0
        else:
            x, v = (0.0 if self.d_on_meas else sp), -meas_rate
        if self.x is not None:
            v += (x - self.x) / self._dt
        d = self.d
        return x, (v if d is None else d + self._bd * (v - d))

    def update(self, sp: float, meas: float, dt: float, meas_rate=None) -> float:
        return self._step(sp, meas, dt, meas_rate, 0.0)


class FFPI(PID):
    """Feed-forward PI(D): out = K_FF*sp + C_PID(s)*(sp - meas), clamped.

    For the yaw rate (seed 004, Eq. 28, no D term):
        delta_rud = K_FF*r_cmd + (K_P + K_I/(s + F_f))*e_r
    With ``kd`` it is also the seed's FF-PID acceleration baseline (section 4.1).
    """

    __slots__ = ("kff",)

    def __init__(self, kff: float, kp: float, ki: float = 0.0, ff: float = 0.0,
                 kd: float = 0.0, wc: float = 50.0, out_min: float = -INF,
                 out_max: float = INF):
        self.kff = kff
        super().__init__(kp, ki, ff, kd, wc, out_min, out_max)

    def update(self, sp: float, meas: float, dt: float, meas_rate=None) -> float:
        return self._step(sp, meas, dt, meas_rate, self.kff * sp)
