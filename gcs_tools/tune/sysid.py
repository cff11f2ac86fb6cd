"""Step 1 of seed 004 (section 3.3, Appendix A): identify the rate-stabilised vehicle.

The paper fits, with MATLAB's System Identification Toolbox, transfer
functions from the mixer inputs (normalised elevator / aileron / rudder
commands, the FCC's ``ActuatorControls``) to the body rates of the vehicle
flying with the mixer's angular-rate feedback (Table 7):

    pitch (and roll, by symmetry):  q/delta_ele = (b1 s + b0) / (s^2 + a1 s + a0)
                                    (22.19 s + 949.3)/(s^2 + 10.36 s + 362.4), MSE 0.06239
    yaw:                            r/delta_rud = b0 / (s + a0)
                                    69.94/(s + 12.87), MSE 0.0713

Here, for any numerator/denominator order (``fit_tf``; ``fit_pitch_roll``
and ``fit_yaw`` are the Table 7 structures), optionally with a pure delay:

1. Resampling (only when the time stamps are not uniform): onto the median
   sample interval, the input held (zero-order hold, as the FCC holds its
   commands) and the output interpolated linearly.
2. Initial guess by equation error with a state-variable filter (Young's
   SVF): the data pass through F(s) = lam^n/(s + lam)^n and its derivatives
   s^i F(s), and y^(n) = -sum a_i y^(i) + sum b_j u^(j) (+ a constant for
   an input offset) is solved by linear least squares. Several filter
   bandwidths lam are tried; the one whose model simulates best is kept.
   (Chosen instead of ARX + d2c: it estimates the continuous coefficients
   directly and cannot produce a discrete pole without a continuous log.)
3. Output error: ``scipy.optimize.least_squares`` on y - y_model, the model
   simulated exactly for the held input (zero-order-hold discretisation,
   fractional delays included, ``simulate_tf``), denominators bounded
   positive (stable for the orders used here). This is the maximum-likelihood
   fit for white measurement noise on the rate, as tfest's default.

Input convention: u[k] is applied from t[k] until t[k+1] and y[k] is the
rate measured at t[k] -- a command cannot affect the rate sampled with it
(it enters y[k+1] onward), as in the FCC loop. The simulation starts in
steady state with the first input; ``offset=True`` fits a constant input
offset u0 (the trim torque that holds the vehicle level), the model seeing
u - u0.

MSE is the mean of the squared output error, in (rad/s)^2 -- Table 7's
column is headed "MSE [rad/sec]" -- and ``fit_percent`` is MATLAB's
``compare`` figure 100 (1 - |y - y_fit| / |y - mean(y)|).

Also here: the excitation signals of flight-test practice, a 3-2-1-1
multistep and a chirp (frequency sweep), for the manoeuvres.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, signal
from scipy.linalg import expm

__all__ = ["TFFit", "fit_tf", "fit_pitch_roll", "fit_yaw", "simulate_tf", "discretize_zoh",
           "resample_uniform", "multistep_3211", "chirp", "tf_text"]


# --- model simulation ---------------------------------------------------------------------

def discretize_zoh(num, den, dt: float, delay: float = 0.0):
    """Exact discretisation of num(s)/den(s) e^{-s delay} for an input held over each
    sample (zero-order hold), as an lfilter pair (b, a) acting on u shifted by
    ``int(delay // dt)`` samples. Returns (b, a, shift).

    With delay = (d + eps) dt the held input reaching the plant over
    [k dt, (k+1) dt) is u[k-d-1] for the first eps dt and u[k-d] after, so
    x[k+1] = Phi x[k] + G0 u[k-d] + G1 u[k-d-1], G0 = int_0^{(1-eps)dt} e^{As} ds B,
    G1 = e^{A(1-eps)dt} int_0^{eps dt} e^{As} ds B, y[k] = C x[k]."""
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    if len(num) >= len(den):
        raise ValueError("the model must be strictly proper (more poles than zeros)")
    if delay < 0.0:
        raise ValueError("delay must be >= 0")
    a, b, c, _ = signal.tf2ss(num, den)
    n = a.shape[0]
    d = int(math.floor(delay / dt + 1e-12))
    eps = delay / dt - d
    if eps < 1e-12:
        eps = 0.0

    def block(h):
        m = np.zeros((n + 1, n + 1))
        m[:n, :n], m[:n, n:] = a * h, b * h
        e = expm(m)
        return e[:n, :n], e[:n, n:]

    phi0, g0 = block((1.0 - eps) * dt)
    if eps:
        phi1, g1 = block(eps * dt)
        phi, g1 = phi0 @ phi1, phi0 @ g1
    else:
        phi, g1 = phi0, np.zeros_like(g0)
    # y(z) = C (zI - Phi)^-1 (G0 + G1 z^-1) z^-d u(z); in powers of z^-1 over den(z) z^-n
    b0, a_z = signal.ss2tf(phi, g0, c, np.zeros((1, 1)))
    b1, _ = signal.ss2tf(phi, g1, c, np.zeros((1, 1)))
    bz = np.concatenate((b0[0], [0.0])) + np.concatenate(([0.0], b1[0]))
    return bz, a_z, d


def simulate_tf(num, den, dt: float, u, delay: float = 0.0, steady_start: bool = True):
    """Output samples y[k] of num/den e^{-s delay} driven by u held over each sample
    (``discretize_zoh``); starts in steady state with u[0] (``steady_start``) or at rest."""
    u = np.asarray(u, dtype=float)
    bz, az, d = discretize_zoh(num, den, dt, delay)
    if d:
        u = np.concatenate((np.full(d, u[0] if steady_start else 0.0), u[:-d] if d < len(u) else u[:0]))[:len(u)]
    if steady_start and u[0] != 0.0:
        zi = signal.lfilter_zi(bz, az) * u[0]
        return signal.lfilter(bz, az, u, zi=zi)[0]
    return signal.lfilter(bz, az, u)


# --- data handling --------------------------------------------------------------------------

def resample_uniform(t, u, y, dt: float | None = None, rtol: float = 1e-3):
    """(t, u, y) on a uniform grid of step ``dt`` (default: the median interval).
    Uniform input (within ``rtol``) is returned as is. The input is held (previous
    sample, zero-order hold), the output interpolated linearly."""
    t, u, y = (np.asarray(v, dtype=float) for v in (t, u, y))
    if not (t.shape == u.shape == y.shape) or t.ndim != 1 or len(t) < 10:
        raise ValueError("t, u, y must be 1-D arrays of the same length (>= 10 samples)")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError("time stamps must be finite and strictly increasing")
    steps = np.diff(t)
    step = float(np.median(steps)) if dt is None else float(dt)
    if dt is None and np.all(np.abs(steps - step) <= rtol * step):
        return t, u, y, step
    grid = t[0] + step * np.arange(int(math.floor((t[-1] - t[0]) / step + 1e-9)) + 1)
    idx = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 1)
    return grid, u[idx], np.interp(grid, t, y), step


# --- excitation signals ---------------------------------------------------------------------

def multistep_3211(t, unit_s: float, amplitude: float = 1.0, t0: float = 0.0):
    """3-2-1-1 multistep: +A for 3 units, -A for 2, +A for 1, -A for 1, then 0."""
    x = (np.asarray(t, dtype=float) - t0) / unit_s
    out = np.zeros_like(x)
    for lo, hi, sign in ((0, 3, 1), (3, 5, -1), (5, 6, 1), (6, 7, -1)):
        out[(x >= lo) & (x < hi)] = sign * amplitude
    return out


def chirp(t, f0_hz: float, f1_hz: float, duration_s: float, amplitude: float = 1.0, t0: float = 0.0,
          method: str = "logarithmic"):
    """Frequency sweep from f0 to f1 over ``duration_s`` starting at t0 (0 outside)."""
    t = np.asarray(t, dtype=float)
    x = t - t0
    inside = (x >= 0) & (x <= duration_s)
    out = np.zeros_like(t)
    out[inside] = amplitude * signal.chirp(x[inside], f0_hz, duration_s, f1_hz, method=method, phi=-90)
    return out


# --- results --------------------------------------------------------------------------------

def tf_text(num, den, var: str = "s", digits: int = 4) -> str:
    """'(22.19 s + 949.3) / (s^2 + 10.36 s + 362.4)'."""
    def poly(c):
        c = np.atleast_1d(c)
        n = len(c) - 1
        terms = []
        for i, v in enumerate(c):
            p = n - i
            mag = f"{abs(v):.{digits}g}"
            pw = "" if p == 0 else var if p == 1 else f"{var}^{p}"
            body = pw if (mag == "1" and pw) else f"{mag} {pw}".strip()
            terms.append(("-" if v < 0 else "+", body))
        text = ("-" if terms[0][0] == "-" else "") + terms[0][1]
        for sgn, body in terms[1:]:
            text += f" {sgn} {body}"
        return text if len(c) == 1 else f"({text})"
    return f"{poly(num)} / {poly(den)}"


@dataclass
class TFFit:
    """An identified continuous model num(s)/den(s) e^{-s delay} (den monic) and its fit."""

    num: np.ndarray
    den: np.ndarray
    delay: float
    offset: float                  # input offset u0 (model input u - u0)
    mse: float                     # mean squared output error ((rad/s)^2), Table 7
    fit_percent: float             # 100 (1 - |e| / |y - mean y|)
    dt: float
    t: np.ndarray                  # (uniform) time of the data fitted, s
    u: np.ndarray
    y: np.ndarray
    y_fit: np.ndarray
    initial: tuple = ()            # equation-error (SVF) estimate (num, den)
    success: bool = True
    nfev: int = 0
    message: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def rmse(self) -> float:
        return math.sqrt(self.mse)

    @property
    def residuals(self) -> np.ndarray:
        return self.y - self.y_fit

    @property
    def poles(self) -> np.ndarray:
        return np.roots(self.den)

    @property
    def dc_gain(self) -> float:
        return float(self.num[-1] / self.den[-1])

    @property
    def time_constant(self) -> float:
        """1/a0 (s) of a first-order model b0/(s + a0), e.g. the motor lag of the thrust model."""
        if len(self.den) != 2:
            raise ValueError("only a first-order model has one time constant")
        return 1.0 / float(self.den[-1])

    @property
    def wn_zeta(self) -> tuple[float, float]:
        """Natural frequency (rad/s) and damping of a second-order denominator
        (for first order: the pole magnitude and 1)."""
        if len(self.den) == 3:
            wn = math.sqrt(self.den[2])
            return wn, self.den[1] / (2.0 * wn)
        return float(abs(self.poles).min()), 1.0

    def text(self, digits: int = 4) -> str:
        s = tf_text(self.num, self.den, digits=digits)
        return s + (f" e^(-{self.delay:.4g} s)" if self.delay else "")

    def to_control(self, extra_delay: float = 0.0, pade_order: int = 2):
        """python-control TransferFunction, the delay (+ ``extra_delay``) as a Pade."""
        import control as ct
        g = ct.tf(self.num, self.den)
        delay = self.delay + extra_delay
        if delay > 0.0:
            g = g * ct.tf(*ct.pade(delay, pade_order))
        return g

    def simulate(self, u, dt: float | None = None):
        """Model output for another input (held samples of ``dt``, default the fit's)."""
        return simulate_tf(self.num, self.den, dt or self.dt, np.asarray(u, dtype=float) - self.offset,
                           self.delay)


# --- fitting --------------------------------------------------------------------------------

def _svf(u, y, dt, nb, na, lam, offset):
    """State-variable-filter equation error: LS for (b, a[1:], const)."""
    n = na
    cols = []
    fd = {}
    for i in range(n + 1):
        # s^i lam^n / (s + lam)^n, Tustin-discretised (the filtered derivatives)
        num = np.zeros(i + 1)
        num[0] = lam ** n
        den = np.poly(np.full(n, -lam))
        bz, az = signal.bilinear(num, den, fs=1.0 / dt)
        fd[("y", i)] = signal.lfilter(bz, az, y)
        if i <= nb:
            fd[("u", i)] = signal.lfilter(bz, az, u)
        if i == 0 and offset:
            fd[("1", 0)] = signal.lfilter(bz, az, np.ones_like(u))
    target = fd[("y", n)]
    for j in range(nb, -1, -1):
        cols.append(fd[("u", j)])
    for i in range(n - 1, -1, -1):
        cols.append(-fd[("y", i)])
    if offset:
        cols.append(fd[("1", 0)])
    skip = min(len(u) // 10, int(5.0 / (lam * dt)) + 1)     # the filter's start-up transient
    m = np.column_stack(cols)[skip:]
    theta, *_ = np.linalg.lstsq(m, target[skip:], rcond=None)
    b = theta[:nb + 1]
    a = np.concatenate(([1.0], theta[nb + 1:nb + 1 + n]))
    u0 = 0.0
    if offset and abs(b[-1]) > 1e-12:
        u0 = -theta[-1] / b[-1]
    return b, a, u0


def _metrics(y, y_fit):
    e = y - y_fit
    mse = float(np.mean(e * e))
    spread = np.linalg.norm(y - np.mean(y))
    fit = float(100.0 * (1.0 - np.linalg.norm(e) / spread)) if spread > 0 else float("nan")
    return mse, fit


def fit_tf(t, u, y, n_zeros: int, n_poles: int, *, delay: float | None = 0.0, max_delay: float = 0.05,
           offset: bool = False, lams=None, dt: float | None = None, init=None) -> TFFit:
    """Fit num(s)/den(s) e^{-s delay} (deg num = n_zeros < deg den = n_poles, den monic)
    to input u and output y sampled at times t (s).

    ``delay``: a fixed pure delay (s), or None to fit it within [0, ``max_delay``].
    ``offset``: also fit a constant input offset. ``lams``: SVF filter bandwidths
    tried for the initial guess (rad/s; default a log range up to a fifth of the
    Nyquist frequency). ``init``: (num, den) to start the output-error fit from
    instead. Returns a :class:`TFFit`."""
    if not 0 <= n_zeros < n_poles:
        raise ValueError("need 0 <= n_zeros < n_poles")
    t, u, y, step = resample_uniform(t, u, y, dt)
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
        raise ValueError("u and y must be finite (cut the log to a clean segment)")
    if np.ptp(u) == 0.0:
        raise ValueError("the input does not vary: nothing to identify")
    nb = n_zeros
    fit_delay = delay is None
    d_fixed = 0.0 if fit_delay else float(delay)

    def unpack(theta):
        b = theta[:nb + 1]
        a = np.concatenate(([1.0], theta[nb + 1:nb + 1 + n_poles]))
        k = nb + 1 + n_poles
        dl = theta[k] if fit_delay else d_fixed
        u0 = theta[k + fit_delay] if offset else 0.0
        return b, a, dl, u0

    def model(theta):
        b, a, dl, u0 = unpack(theta)
        return simulate_tf(b, a, step, u - u0, dl)

    def residual(theta):
        r = model(theta) - y
        return r if np.all(np.isfinite(r)) else np.full_like(y, 1e6)

    # initial guesses: SVF at several bandwidths (and integer delays when fitted)
    if lams is None:
        nyq = math.pi / step
        lams = [v for v in (2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0) if v <= 0.2 * nyq] or [0.2 * nyq]
    candidates = []
    if init is not None:
        candidates.append((np.asarray(init[0], float), np.asarray(init[1], float), d_fixed, 0.0))

    def svf_candidates(dl, lam_list):
        k = int(round(dl / step))
        u_shift = np.concatenate((np.full(k, u[0]), u[:len(u) - k])) if k else u
        for lam in lam_list:
            try:
                b, a, u0 = _svf(u_shift, y, step, nb, n_poles, lam, offset)
            except np.linalg.LinAlgError:
                continue
            a = np.concatenate(([1.0], np.maximum(a[1:], 1e-3 * lam ** np.arange(1, n_poles + 1))))
            yield b, a, dl, u0

    def theta_of(b, a, dl, u0):
        return np.concatenate((b, a[1:], [dl] if fit_delay else [], [u0] if offset else []))

    def cost_of(c):
        return float(np.mean(residual(theta_of(*c)) ** 2))

    candidates += list(svf_candidates(d_fixed, lams))
    if fit_delay:   # integer-sample delays with the best filter bandwidth found without delay
        lam_best = lams[int(np.argmin([cost_of(c) for c in candidates[-len(lams):]]))] if lams else None
        for k in range(1, int(max_delay / step) + 1):
            candidates += list(svf_candidates(k * step, [lam_best]))
    best, best_cost, svf = None, math.inf, ()
    for c in candidates:
        cost = cost_of(c)
        if cost < best_cost:
            best, best_cost, svf = theta_of(*c), cost, (c[0].copy(), c[1].copy())
    if best is None:
        raise ValueError("no initial model could be estimated from the data")

    lo = np.full(len(best), -np.inf)
    hi = np.full(len(best), np.inf)
    lo[nb + 1:nb + 1 + n_poles] = 0.0
    if fit_delay:
        lo[nb + 1 + n_poles], hi[nb + 1 + n_poles] = 0.0, max_delay
    best = np.clip(best, lo + 1e-9 * np.isfinite(lo), hi - 1e-9 * np.isfinite(hi))
    res = optimize.least_squares(residual, best, bounds=(lo, hi), x_scale="jac", method="trf",
                                 xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=400)
    b, a, dl, u0 = unpack(res.x)
    y_fit = model(res.x)
    mse, fit = _metrics(y, y_fit)
    return TFFit(num=b, den=a, delay=float(dl), offset=float(u0), mse=mse, fit_percent=fit, dt=step,
                 t=t, u=u, y=y, y_fit=y_fit, initial=svf, success=bool(res.success), nfev=int(res.nfev),
                 message=str(res.message))


def fit_pitch_roll(t, u, y, **kw) -> TFFit:
    """Table 7 pitch structure: (b1 s + b0)/(s^2 + a1 s + a0), elevator (aileron) -> q (p)."""
    return fit_tf(t, u, y, 1, 2, **kw)


def fit_yaw(t, u, y, **kw) -> TFFit:
    """Table 7 yaw structure: b0/(s + a0), rudder -> r."""
    return fit_tf(t, u, y, 0, 1, **kw)
