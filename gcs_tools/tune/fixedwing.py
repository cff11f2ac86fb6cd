"""``gcs tune``'s fixed-wing path (issue #15): seed 002's pitch and roll PID loops from an identification flight.

The flight (missions/flying_wing_identification.waypoints; tests/test_tune_fixedwing.py flies it): DO_SYSID
excitations on the roll and pitch axes (MAV_CMD_USER_1, axis 1 / 2, chirps or doublets) on long straight legs.
The FCC (fcc/fixedwing/pid_control.py) adds the excitation r to its PID's surface command while the loops keep
flying, and its log holds ActuatorControls.roll/pitch (the total command u, -1..1, positive = positive torque),
VehicleAttitude.roll/pitch, AttitudeSetpoint.roll/pitch (the loops' set points), SysIdStatus (r) and the
parameters flown. From there, per axis:

1. Span: ``pipeline.find_segments`` (SysIdStatus active on the axis, runs less than ``merge_gap_s`` apart
   joined, padded, clipped to the time in the air).

2. Units: u and r in rad of surface deflection, the command times the surface limit -- ``surface_max_deg``
   (default 20 deg, the flying wing's elevons: fcc/airframes/flying_wing.toml; the limit is the airframe
   file's, which the log does not hold). The FCC's FWP_* gains are rad of surface per rad and it
   divides its PID's output by the same limit, so the limit cancels in the loop: a wrong one scales the
   identified plant and the designed gains by the same factor -- the loop designed is right, the FWP_* values
   written are off by the ratio of the true limit to the assumed one.

3. Frequency response u -> angle (flight-test practice rather than the seed: Tischler & Remple, *Aircraft and
   Rotorcraft System Identification*, 2nd ed. 2012, ch. 7-9, as CIFER does it): Welch cross spectra with the
   excitation r as the instrument, H = S_ry / S_ru -- closed-loop data: the loop feeds the sensor noise back
   into u, which biases the direct S_uy / S_uu at the frequencies where the loop is tight, while r is
   independent of the noise -- and the coherence min(gamma_ru^2, gamma_ry^2). Several window lengths
   (``windows_s``, those up to half the span) are combined into one composite response on a logarithmic grid
   (``points_per_decade``): at each frequency the window of the highest coherence among those holding at least
   two periods of it (CIFER's composite windowing, simplified to a choice instead of a weighted mean).

4. Transfer-function fit (Tischler & Remple ch. 11, CIFER's NAVFIT cost): num(s)/den(s) e^{-s tau} (den monic)
   minimising J = 20/n sum W_gamma [(|H_m|_dB - |H|_dB)^2 + 0.01745 (angle H_m - angle H)_deg^2] over the
   points of coherence >= ``min_coherence`` (0.6, the book's) within ``band_hz``, W_gamma =
   [1.58 (1 - exp(-gamma^2))]^2; J <= 100 is the book's "acceptable", <= 50 "nearly an overlay". Start:
   Sanathanan-Koerner iterations (linear least squares on N - H D relative to H D_previous) for each delay of
   a grid over [0, ``max_delay_s``], each refined by ``scipy.optimize.least_squares``; the best one kept. The
   poles are free: the roll plant is unstable (the Dutch roll), which an output-error fit cannot simulate.
   Why not sysid.fit_tf's output error (the multirotor's Step 1)? On SITL flying-wing logs it fitted
   elevator -> pitch at 72-88 % with a DC gain 1.3-4 times the linear model's (the altitude and airspeed loops
   move the pitch at low frequency, and the output error follows them), and aileron -> roll at 11-58 % with
   no model near the linear one (simulated open loop over the span, the unstable Dutch roll of any model but
   the exact one diverges).

   ``band_hz`` (default 0.3-8 Hz): below ~0.25 Hz the pitch response is not the elevator's alone -- the airspeed
   loop's throttle answers the phugoid the excitation starts, an input correlated with r that a SISO estimate
   folds in (on the SITL log |H| at 0.12-0.25 Hz was 0.3-1.25 times the elevator-only linear model's, at
   0.31 Hz 10 % off, from 0.5 Hz to 4 Hz within 3 %). The loops' crossovers (2-3 Hz) and the roll's Dutch
   roll (0.66 Hz) are inside.

5. Order (seed 002 ch. 6: both transfer functions 4th order, 2 zeros): relative degree 2 (surface -> moment
   -> rate -> angle), orders 0/2, 1/3 and 2/4 fitted. A model on which the loop flown (6.) is unstable is not
   admissible: the aircraft flew that loop stably. Of the others the lowest order is kept unless a higher one
   lowers J ORDER_GAIN (1.5) times and by more than ORDER_MIN_DJ (1) (ours, as pipeline's yaw order rule). On
   the SITL log: pitch 1/3 (J 38 / 3.2 / 0.7 for 0/2, 1/3, 2/4, but the 2/4 puts the phugoid in the right half
   plane, where the flown loop goes unstable: it follows the airspeed loop's share below the band; the short
   period of the 1/3 is the linear model's within 6 %), roll 2/4 (J 401 / 90 / 3.8: the Dutch roll and its
   zero pair are in the band). On synthetic closed-loop data from the linear models (no airspeed loop) both
   axes take the 2/4 (tests/test_tune_fixedwing.py).

6. Fit quality in the time domain, the *closed-loop replay*: the identified G in the loop it was flown in,
   C(s) = K_P + K_I/s + K_D s/(s/w_c + 1) with the FWP_* values flown (the FCC's PID on the error, the derivative
   from the gyros), driven by the logged set point and excitation: angle = G C/(1 + G C) set point +
   G/(1 + G C) r. Its VAF = 1 - var(angle - replay)/var(angle) and MATLAB's fit % (sysid's) over the span
   (a constant offset removed). This is the check an open-loop simulation cannot give for an unstable plant,
   and it is the condition the new gains will fly in.

7. Design (seed 002 ch. 7, Appendix E): the PID of each loop by Complex-RF on the identified plant
   (``design``; the thesis' unit-step summed squared error over HORIZON_S, closed loop stable, phase margin
   >= ``pm_min`` and a gain margin of ``gm_min_db`` either way on every model; gains in [0, ``gain_max``]).
   Plant: the fitted model with its delay (a 2nd-order Pade) -- which already holds the zero-order hold of
   the FCC's output: a frequency response of held, sampled data has its half-sample lag (closed-loop data
   simulated without any delay fit 1.4-2.0 ms at 250 Hz), so ``extra_delay_s`` defaults to 0 here, where the
   multirotor path, whose time-domain fit models the hold exactly, adds the half sample -- plus
   ``servo_lag_s`` (default 0): the identified plant already holds whatever servo the aircraft has (the
   SITL's are rate-limited without lag, so nothing is added); sitl/experiments/flying_wing_gains.py's 50 ms
   lag is a model-based design's stand-in for that, which ``servo_lag_s = 0.05`` reproduces for a
   like-for-like comparison. Without a lag the step error's optimum has a 20-40 ms rise and the roll's K_I
   runs to the box's wall (a note says so); flown in SITL (missions/flying_wing_two_points.waypoints) such
   gains tracked the attitude set points better than the airframe's (roll error rms 1.22 against 1.95 deg,
   pitch 0.64 against 0.74 deg), with more surface activity (roll command std 0.22 against 0.14).
   Derivative filter w_c: the FWP_D_WC flown (not designed). Robust (Table 7.2's idea, "the three systems
   together"): the thesis perturbs C_mq / C_lp, which an identified transfer function does not have; as the
   multirotor path (design.perturbed_models) the identified plant's gain and its time scale (every pole, zero
   and the delay) are moved +/- ``frac`` (10 %), five models, the objectives summed, the constraints on all.
   Both the nominal and the robust set are designed; the robust one is written (the nominal with
   ``robust=False``).

Output (``tune_from_log`` -> :class:`FixedWingResult`, ``write_outputs``): FWP_PIT_P/I/D and FWP_ROL_P/I/D
(checked against the FCC's table: paramfile), PNGs of the frequency fits, the closed-loop replays, the designed
step responses and the log's time line, and summary.json. The gains are those of seed 002's PID loops, which
the FCC flies on an airframe with ``controller = "pid"`` (a back-stepping airframe, the A-37, ignores them).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, signal

from gcs_tools.tune import design as mr_design
from gcs_tools.tune import paramfile, pipeline
from gcs_tools.tune.complex_rf import complex_rf
from gcs_tools.tune.design import fast_margins, pid_poly
from gcs_tools.tune.pipeline import TuneError
from gcs_tools.tune.sysid import TFFit, _metrics, discretize_zoh, resample_uniform, simulate_tf

__all__ = ["W_C", "HORIZON_S", "DT", "PM_MIN", "GM_MIN_DB", "GAIN_MAX", "closed_loop", "step_error_cost",
           "feasible", "design", "step_figures", "FrequencyResponse", "frequency_response", "AngleFit",
           "fit_frequency_response", "identify", "replay", "is_fixed_wing", "angle_data", "FixedWingOptions",
           "FixedWingResult", "tune_from_log", "write_outputs", "options_from"]

# --- the loop design (seed 002 ch. 7), shared with sitl/experiments/flying_wing_gains.py -----------------

W_C = 50.0                               # rad/s: the derivative's filter (FWP_D_WC's default; the thesis' D is raw)
HORIZON_S, DT = 10.0, 0.01               # the step error's horizon and sampling
PM_MIN, GM_MIN_DB = 45.0, 6.0
GAIN_MAX = (5.0, 10.0, 1.0)              # K_P, K_I, K_D (rad of surface per rad, per rad s, per rad/s)


def closed_loop(gains, plant, wc: float = W_C):
    """((num, den) of the loop C G, (num, den) of the closed loop C G/(1 + C G)) for gains (K_P, K_I, K_D),
    C(s) = K_P + K_I/s + K_D s/(s/wc + 1), and the plant G = (num, den)."""
    cn, cd = pid_poly(gains[0], gains[1], 0.0, gains[2], wc)
    gn, gd = plant
    ln, ld = np.polymul(cn, gn), np.polymul(cd, gd)
    return (ln, ld), (ln, np.polyadd(ld, ln))


def _step_samples(num, den, dt: float, n: int):
    """Unit-step response at t = k dt, k = 0..n-1, of the strictly proper num/den. By partial fractions,
    y(t) = T(0) + sum_i r_i/p_i e^{p_i t}, in numpy without a BLAS call: scipy's expm (the zero-order-hold
    way) and even a complex matrix-vector product cost 100x more when OpenBLAS threads contend for the cores,
    as in a parallel test run (7.8 ms against 0.02 ms for a 7x7 expm here). Where the poles are so
    close that the fractions lose digits (y(0) = 0 not met to 1e-9), ``discretize_zoh`` (exact for a step)."""
    num, den = np.asarray(num, float) / den[0], np.asarray(den, float) / den[0]
    if len(num) < len(den) and den[-1] != 0.0:
        p = np.roots(den)
        with np.errstate(all="ignore"):
            c = np.polyval(num, p) / np.polyval(np.polyder(den), p) / p
        dc = num[-1] / den[-1]
        if np.all(np.isfinite(c)) and abs(dc + c.sum()) <= 1e-9 * (abs(dc) + np.abs(c).sum()):
            with np.errstate(all="ignore"):
                return dc + np.real((np.exp(np.outer(dt * np.arange(n), p)) * c).sum(axis=1))   # no BLAS call
    b, a, _ = discretize_zoh(num, den, dt)
    return signal.lfilter(b, a, np.ones(n))


def step_error_cost(cl, horizon_s: float = HORIZON_S, dt: float = DT) -> float:
    """The thesis' sumsqr(y - 1) of the closed loop's unit step: sum_k e_k^2 dt over ``horizon_s``, the
    response sampled exactly at ``dt``."""
    num, den = cl
    e = 1.0 - _step_samples(num, den, dt, int(round(horizon_s / dt)))
    cost = float(np.sum(e * e) * dt)
    return cost if math.isfinite(cost) else math.inf


def feasible(gains, models: dict, wc: float = W_C, pm_min: float = PM_MIN, gm_min_db: float = GM_MIN_DB) -> bool:
    """Closed loop stable, phase margin >= pm_min and |gain margin| >= gm_min_db on every model (an unstable
    plant's margin is the gain *reduction* that destabilises it: python-control's gm < 1)."""
    for plant in models.values():
        (ln, ld), (_, den) = closed_loop(gains, plant, wc)
        if np.any(np.real(np.roots(den)) >= 0.0):
            return False
        gm, pm, _, _ = fast_margins(ln, ld)
        if pm < pm_min or abs(20 * math.log10(gm)) < gm_min_db:
            return False
    return True


def design(models: dict, seed: int = 2, max_evals: int = 800, *, wc: float = W_C, pm_min: float = PM_MIN,
           gm_min_db: float = GM_MIN_DB, gain_max=GAIN_MAX) -> dict:
    """The gains (K_P, K_I, K_D) minimising the summed step error over ``models`` {label: (num, den)} within
    the constraints, by Complex-RF (3 restarts, seeded) from the first feasible point of a coarse grid."""
    def cost(x):
        return sum(step_error_cost(closed_loop(x, p, wc)[1]) for p in models.values())

    def ok(x):
        return feasible(x, models, wc, pm_min, gm_min_db)

    lo, hi = np.zeros(3), np.array(gain_max, float)
    start = next((x for x in _starts() if np.all(x <= hi) and ok(x)), None)
    if start is None:        # an open-loop unstable plant (the roll's): zero gains are no start
        raise ValueError("no stabilising gains with the required margins on the start grid")
    res = complex_rf(cost, lo, hi, feasible=ok, x0=start, rng=seed, max_evals=max_evals, restarts=3,
                     tol_func=1e-7, tol_x=1e-5)
    return {"kp": float(res.x[0]), "ki": float(res.x[1]), "kd": float(res.x[2]), "cost": float(res.fun),
            "evaluations": int(res.nfev)}


def _starts():
    """A coarse grid of gains, smallest first, to find a feasible first point for the search."""
    for kp in (0.05, 0.1, 0.2, 0.5, 1.0, 2.0):
        for kd in (0.0, 0.02, 0.05, 0.1, 0.2):
            for ki in (0.0, 0.1 * kp, kp):
                yield np.array([kp, ki, kd])


def step_figures(gains, plant, wc: float = W_C) -> dict:
    """Overshoot (%), 2 % settling and rise time (python-control), the step error and the margins."""
    import control as ct
    (ln, ld), cl = closed_loop(gains, plant, wc)
    info = ct.step_info(ct.tf(*cl), T=np.arange(0.0, 3 * HORIZON_S, DT), SettlingTimeThreshold=0.02)
    gm, pm, _, _ = fast_margins(ln, ld)
    return {"overshoot_pct": float(info["Overshoot"]), "settling_s": float(info["SettlingTime"]),
            "rise_s": float(info["RiseTime"]), "sse": step_error_cost(cl), "pm_deg": pm,
            "gm_db": 20 * math.log10(gm) if math.isfinite(gm) else math.inf}


# --- identification: frequency response and transfer-function fit ----------------------------------------

PHASE_WEIGHT = 0.01745                   # CIFER's W_p: 1 dB of magnitude error weighs as 7.6 deg of phase
ORDERS = ((0, 2), (1, 3), (2, 4))        # (zeros, poles): relative degree 2
ORDER_GAIN, ORDER_MIN_DJ = 1.5, 1.0      # a higher order must lower J 1.5 times, and by more than 1


@dataclass
class FrequencyResponse:
    """A composite frequency-response estimate: H (complex, output per input) and coherence at f_hz."""

    f_hz: np.ndarray
    h: np.ndarray
    coherence: np.ndarray
    window_s: np.ndarray                 # the window length each point comes from

    @property
    def w(self) -> np.ndarray:
        return 2.0 * math.pi * self.f_hz


def frequency_response(t, r, u, y, *, windows_s=(32.0, 16.0, 8.0, 4.0, 2.0), f_max_hz: float = 8.0,
                       points_per_decade: int = 20) -> FrequencyResponse:
    """H = S_ry/S_ru (r the excitation, the instrument) and coherence min(gamma_ru^2, gamma_ry^2) on a
    logarithmic grid up to ``f_max_hz``, composite over the Welch windows of ``windows_s`` up to half the
    record (75 % overlap, linear detrend), each used from two periods per window up."""
    t, (r, u), y, step = _uniform(t, (r, u), y)
    fs = 1.0 / step
    span = t[-1] - t[0]
    lengths = [w for w in windows_s if w <= 0.5 * span] or [0.5 * span]
    est = []
    for w in lengths:
        n = int(round(w * fs))
        kw = dict(fs=fs, nperseg=n, noverlap=3 * n // 4, detrend="linear")
        f, s_ru = signal.csd(r, u, **kw)
        _, s_ry = signal.csd(r, y, **kw)
        _, s_rr = signal.welch(r, **kw)
        _, s_uu = signal.welch(u, **kw)
        _, s_yy = signal.welch(y, **kw)
        with np.errstate(all="ignore"):
            h = s_ry / s_ru
            coh = np.minimum(np.abs(s_ru) ** 2 / (s_rr * s_uu), np.abs(s_ry) ** 2 / (s_rr * s_yy))
        est.append((w, 2.0 / w, f, h, np.nan_to_num(coh)))
    f_lo, f_hi = est[0][1], min(f_max_hz, 0.4 * fs)
    if not f_hi > f_lo:
        raise ValueError(f"the span ({span:.1f} s) or the sample rate ({fs:.0f} Hz) leaves no frequency band")
    grid = np.logspace(math.log10(f_lo), math.log10(f_hi), int(points_per_decade * math.log10(f_hi / f_lo)) + 1)
    h_c, coh_c, win = np.full(len(grid), np.nan + 0j), np.zeros(len(grid)), np.full(len(grid), np.nan)
    for w, f_min, f, h, coh in est:
        ci = np.interp(grid, f, coh)
        better = (grid >= f_min) & (ci > coh_c)
        h_c[better] = np.interp(grid, f, h.real)[better] + 1j * np.interp(grid, f, h.imag)[better]
        coh_c[better], win[better] = ci[better], w
    return FrequencyResponse(grid, h_c, coh_c, win)


def _poly_response(num, den, delay, w):
    s = 1j * np.asarray(w)
    return np.polyval(num, s) / np.polyval(den, s) * np.exp(-s * delay)


def _split(theta, nz, npl):
    return theta[:nz + 1], np.concatenate(([1.0], theta[nz + 1:nz + 1 + npl])), theta[-1]


def _residual(theta, w, h, sw, nz, npl):
    """sqrt(W_gamma) [dB error, sqrt(W_p) phase error in deg] of the model theta = (b, a[1:], tau)."""
    b, a, tau = _split(theta, nz, npl)
    with np.errstate(all="ignore"):
        z = np.log(_poly_response(b, a, tau, w) / h)
    r = np.concatenate((sw * (20.0 / math.log(10.0)) * z.real, sw * math.sqrt(PHASE_WEIGHT) * np.degrees(z.imag)))
    return np.where(np.isfinite(r), r, 1e6)


def _sanathanan_koerner(w, h, sw, nz, npl, delay, iterations: int = 20):
    """Linear least squares on (N - H e^{s tau} D)/(H D_previous): a start for the nonlinear fit."""
    s = 1j * w
    hd = h * np.exp(s * delay)
    d_prev = np.ones_like(s)
    theta = None
    for _ in range(iterations):
        scale = sw / np.abs(d_prev * hd)
        cols = [s ** k for k in range(nz, -1, -1)] + [-hd * s ** k for k in range(npl - 1, -1, -1)]
        m = np.column_stack(cols) * scale[:, None]
        rhs = hd * s ** npl * scale
        theta, *_ = np.linalg.lstsq(np.vstack((m.real, m.imag)), np.concatenate((rhs.real, rhs.imag)), rcond=None)
        d_prev = np.polyval(np.concatenate(([1.0], theta[nz + 1:])), s)
    return theta


@dataclass(eq=False)
class AngleFit(TFFit):
    """An identified surface -> angle model num(s)/den(s) e^{-s delay} (rad per rad; den monic): sysid's TFFit
    (its poles, DC gain, text and Pade) with the frequency fit -- ``cost`` its J, ``order``, ``candidates``
    (J of every order tried), ``rejected``, ``response`` and the points ``used``. Its time-domain attributes
    (t, u, y, y_fit, mse, fit_percent, dt) and ``vaf`` are the closed-loop replay's (module docstring, 6): u the
    excitation (rad), y the angle measured, y_fit the replay (NaN where there is none)."""

    axis: str = ""
    cost: float = math.nan
    order: tuple = ()
    candidates: dict = field(default_factory=dict)
    rejected: list = field(default_factory=list)       # orders on which the loop flown is unstable
    response: FrequencyResponse | None = None
    used: np.ndarray | None = None                     # the response's points fitted
    vaf: float = math.nan
    flown: tuple = ()                                  # (K_P, K_I, K_D, w_c) of the replay's loop

    @property
    def zeros(self) -> np.ndarray:
        return np.roots(self.num) if len(self.num) > 1 else np.zeros(0)

    @property
    def band_hz(self) -> tuple:
        f = self.response.f_hz[self.used]
        return float(f.min()), float(f.max())

    def frequency(self, w):
        """The model's H(jw), the delay included."""
        return _poly_response(self.num, self.den, self.delay, w)


def fit_frequency_response(fr: FrequencyResponse, n_zeros: int, n_poles: int, *, band_hz=(0.3, 8.0),
                           min_coherence: float = 0.6, max_delay_s: float = 0.05, axis: str = "") -> AngleFit:
    """The CIFER-cost fit of num/den e^{-s tau} (module docstring, 4) to the points of ``fr`` with coherence
    >= ``min_coherence`` in ``band_hz``. ValueError when too few points are left."""
    used = (fr.coherence >= min_coherence) & (fr.f_hz >= band_hz[0]) & (fr.f_hz <= band_hz[1]) & np.isfinite(fr.h)
    n_par = n_zeros + n_poles + 2
    if used.sum() < n_par + 2:
        raise ValueError(f"only {int(used.sum())} frequency points with coherence >= {min_coherence:g} in "
                         f"{band_hz[0]:g}-{band_hz[1]:g} Hz (a {n_zeros}/{n_poles} model needs {n_par + 2})")
    w, h = fr.w[used], fr.h[used]
    sw = 1.58 * (1.0 - np.exp(-fr.coherence[used]))
    lo = np.full(n_par, -np.inf)
    hi = np.full(n_par, np.inf)
    lo[-1], hi[-1] = 0.0, max_delay_s
    best = None
    for delay in np.arange(0.0, max_delay_s + 1e-9, 0.004):
        with np.errstate(all="ignore"):          # a start far off overflows on its way (its residual: 1e6)
            x0 = np.concatenate((_sanathanan_koerner(w, h, sw, n_zeros, n_poles, delay),
                                 [min(max(delay, 1e-6), max_delay_s - 1e-6)]))
            res = optimize.least_squares(_residual, x0, args=(w, h, sw, n_zeros, n_poles), bounds=(lo, hi),
                                         x_scale="jac")
        if best is None or res.cost < best.cost:
            best = res
    b, a, tau = _split(best.x, n_zeros, n_poles)
    cost = 20.0 / len(w) * float(np.sum(best.fun ** 2))
    empty = np.zeros(0)
    return AngleFit(num=b, den=a, delay=float(tau), offset=0.0, mse=math.nan, fit_percent=math.nan, dt=math.nan,
                    t=empty, u=empty, y=empty, y_fit=empty, axis=axis, cost=cost, order=(n_zeros, n_poles),
                    response=fr, used=used)


def identify(fr: FrequencyResponse, orders=ORDERS, admissible=None, **kw) -> AngleFit:
    """The fit of ``orders`` chosen by the module docstring's rule 5: of the admissible ones (``admissible(fit)``
    true, e.g. the flown loop stable on it; all without), the lowest order unless a higher one lowers J by
    ORDER_GAIN times and by more than ORDER_MIN_DJ. ``candidates`` holds every order's J ("zeros/poles": J),
    ``rejected`` the inadmissible orders. ValueError when none is left."""
    fits, problems = [], []
    for nz, npl in orders:
        try:
            fits.append(fit_frequency_response(fr, nz, npl, **kw))
        except ValueError as exc:
            problems.append(str(exc))
    ok = [f for f in fits if admissible is None or admissible(f)]
    if not ok:
        raise ValueError("; ".join(problems) or "no model order on which the loop flown is stable")
    chosen = ok[0]
    for f in ok[1:]:
        if chosen.cost > ORDER_GAIN * f.cost and chosen.cost - f.cost > ORDER_MIN_DJ:
            chosen = f
    kept = {id(f) for f in ok}
    chosen.candidates = {f"{f.order[0]}/{f.order[1]}": f.cost for f in fits}
    chosen.rejected = [f"{f.order[0]}/{f.order[1]}" for f in fits if id(f) not in kept]
    return chosen


def replay(fit: AngleFit, t, setpoint, r, y, gains) -> None:
    """The closed-loop replay (module docstring, 6) of ``fit`` with the flown ``gains`` (K_P, K_I, K_D, w_c),
    stored in the fit (t, u = r, y, y_fit, mse, fit_percent, vaf); y_fit stays NaN when the flown loop is
    unstable on the model."""
    t, (setpoint, r), y, dt = _uniform(t, (setpoint, r), y)
    fit.t, fit.u, fit.y, fit.dt, fit.flown = t, r, y, dt, tuple(float(g) for g in gains)
    fit.y_fit, fit.mse, fit.fit_percent, fit.vaf = np.full(len(t), np.nan), math.nan, math.nan, math.nan
    gn, gd = mr_design.with_delay((fit.num, fit.den), fit.delay)
    cn, cd = pid_poly(gains[0], gains[1], 0.0, gains[2], gains[3])
    den = np.polyadd(np.polymul(cd, gd), np.polymul(cn, gn))           # 1 + C G, over cd gd
    if np.any(np.real(np.roots(den)) >= 0.0):
        return
    with np.errstate(all="ignore"):
        try:
            y_fit = (simulate_tf(np.polymul(cn, gn) / den[0], den / den[0], dt, setpoint)   # G C/(1 + G C) set point
                     + simulate_tf(np.polymul(cd, gn) / den[0], den / den[0], dt, r))      # G/(1 + G C) r
        except (ValueError, np.linalg.LinAlgError):   # a model too stiff to sample (a pole far beyond 1/dt)
            return
        y_fit = y_fit + np.mean(y - y_fit)
        mse, fit_percent = _metrics(y, y_fit)
        vaf = float(1.0 - np.var(y - y_fit) / np.var(y)) if np.var(y) > 0 else math.nan
    if np.all(np.isfinite(y_fit)) and math.isfinite(mse):    # else a replay that ran away: no replay
        fit.y_fit, fit.mse, fit.fit_percent, fit.vaf = y_fit, mse, fit_percent, vaf


def _uniform(t, held, y):
    """(grid, held signals, y, dt) on a uniform grid (sysid.resample_uniform: held signals held, y interpolated)."""
    out = [resample_uniform(t, h, y) for h in held]
    return out[0][0], [o[1] for o in out], out[0][2], out[0][3]


# --- the log path: gcs tune LOG on a fixed-wing log -------------------------------------------------------

PARAM_PREFIX = {"pitch": "FWP_PIT", "roll": "FWP_ROL"}
SURFACE_MAX_DEG = 20.0                   # deg: the airframe's elevon limit, unless given (the log holds none)
MIN_RATE_HZ = 50.0                       # below: the log cannot resolve the short period (~2 Hz) and crossover
MIN_SEGMENT_S = 10.0                     # advised: a few periods of the lowest frequency fitted
REQUIRED = ("ActuatorControls.t_us", "ActuatorControls.roll", "ActuatorControls.pitch", "VehicleAttitude.t_us",
            "VehicleAttitude.roll", "VehicleAttitude.pitch")


def is_fixed_wing(log) -> bool:
    """A fixed-wing FCC's log: the fixed-wing navigator's FlightPathSetpoint, or seed 002's FWP_* parameters."""
    return "FlightPathSetpoint.t_us" in log or any(k.startswith("param.FWP_") for k in log)


@dataclass
class FixedWingOptions:
    """What :func:`tune_from_log` does (module docstring); the span options are pipeline.find_segments'."""

    robust: bool = True                  # False: the nominal design only, and it is written
    frac: float = 0.1
    perturb: str = "both"                # design.perturbed_models: 'gain', 'time' or 'both'
    pm_min: float = PM_MIN
    gm_min_db: float = GM_MIN_DB
    gain_max: tuple = GAIN_MAX
    seed: int = 2
    max_evals: int = 800
    surface_max_deg: float | None = None  # None: SURFACE_MAX_DEG
    servo_lag_s: float = 0.0             # a first-order lag added to the identified plant for the design
    extra_delay_s: float = 0.0           # beyond the fitted delay (which holds the ZOH's half sample)
    band_hz: tuple = (0.3, 8.0)
    min_coherence: float = 0.6
    max_delay_s: float = 0.05
    orders: tuple = ORDERS
    pad_before_s: float = 0.5
    pad_after_s: float = 1.5
    merge_gap_s: float = 2.0


@dataclass
class FixedWingResult:
    """One fixed-wing log tuned: per axis the span, the fit and the designs; the FWP_* parameters; notes."""

    options: FixedWingOptions
    flown: dict                          # param.* of the log
    log_rate_hz: float
    duration_s: float
    surface_max_deg: float
    surface_source: str
    segments: dict = field(default_factory=dict)        # axis -> pipeline.Segment fitted
    fits: dict = field(default_factory=dict)            # axis -> AngleFit
    designs: dict = field(default_factory=dict)         # axis -> {"plants", "wc", "delay_s", "nominal", ...}
    params: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    timeline: dict = field(default_factory=dict)        # for pipeline.plot_timeline

    def changes(self) -> dict:
        return {n: (self.flown.get(n), v) for n, v in self.params.items()}

    def summary(self) -> dict:
        """Everything, JSON-ready (inf/nan as null)."""
        fits = {}
        for axis, f in self.fits.items():
            seg = self.segments[axis]
            fits[axis] = dict(
                tf=f.text(), num=list(f.num), den=list(f.den), delay_s=f.delay, order=f"{f.order[0]}/{f.order[1]}",
                cost_j=f.cost, candidates_j=f.candidates, rejected=f.rejected, band_hz=list(f.band_hz),
                points=int(f.used.sum()),
                poles=[[z.real, z.imag] for z in f.poles], zeros=[[z.real, z.imag] for z in f.zeros],
                dc_gain=f.dc_gain, replay=dict(vaf=f.vaf, fit_percent=f.fit_percent, mse=f.mse, gains=list(f.flown)),
                input=f"ActuatorControls.{axis} x {math.radians(self.surface_max_deg):.4g} rad",
                output=f"VehicleAttitude.{axis}",
                segment=dict(start_s=seg.start, end_s=seg.end, window_s=list(seg.window), signals=list(seg.signals),
                             amplitude=seg.amplitude, runs=seg.runs))
        designs = {axis: {k: v for k, v in d.items() if k != "plants"} for axis, d in self.designs.items()}
        out = dict(vehicle_class="fixedwing", log_rate_hz=self.log_rate_hz, duration_s=self.duration_s,
                   surface_max_deg=self.surface_max_deg, surface_source=self.surface_source, fits=fits,
                   designs=designs, params=self.params,
                   changes={n: dict(flown=a, new=b) for n, (a, b) in self.changes().items()}, notes=self.notes)
        return pipeline._jsonable(out)

    def text(self) -> str:
        """The human summary ``gcs tune`` prints."""
        lines = [f"log: {self.duration_s:.1f} s at {self.log_rate_hz:.0f} Hz, fixed wing (seed 002's PID loops), "
                 f"surface limit {self.surface_max_deg:g} deg ({self.surface_source})"]
        for axis in ("pitch", "roll"):
            if axis not in self.fits:
                continue
            f, seg = self.fits[axis], self.segments[axis]
            orders = ", ".join(f"{k}: {v:.3g}" + (" flown loop unstable on it" if k in f.rejected else "")
                               for k, v in f.candidates.items())
            lines.append(f"{axis:<5} {f.text()}  order {f.order[0]}/{f.order[1]} (J {orders}) over "
                         f"{f.band_hz[0]:.2f}-{f.band_hz[1]:.2f} Hz ({int(f.used.sum())} points); closed-loop "
                         f"replay VAF {100 * f.vaf:.1f} %, fit {f.fit_percent:.1f} %  "
                         f"[{seg.start:.1f}-{seg.end:.1f} s, {'+'.join(seg.signals)}, amplitude {seg.amplitude:.3g}]")
        for axis, d in self.designs.items():
            for name in ("nominal", "robust"):
                if name not in d:
                    continue
                g, figs = d[name], d[name]["models"].values()
                lines.append(f"gains {axis:<5} {name:<7} K_P {g['kp']:.4g}, K_I {g['ki']:.4g}, K_D {g['kd']:.4g}  "
                             f"(over {len(g['models'])} model(s): PM >= {min(x['pm_deg'] for x in figs):.0f} deg, "
                             f"|GM| >= {min(abs(x['gm_db']) for x in figs):.1f} dB, overshoot <= "
                             f"{max(x['overshoot_pct'] for x in figs):.0f} %)")
        if self.params:
            width = max(len(n) for n in self.params)
            lines.append("parameters:")
            for n, (old, new) in sorted(self.changes().items()):
                lines.append(f"  {n:<{width}}  {new:.6g}" + ("" if old is None else f"   (flown {old:.6g})"))
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def angle_data(log, axis: str, window, max_rad: float) -> dict:
    """The arrays of one axis in ``window`` (s) on the ActuatorControls time stamps: t, u (the total command, rad
    of surface), r (the excitation SysIdStatus.value while active on the axis, rad), y (VehicleAttitude.<axis>
    interpolated), setpoint (AttitudeSetpoint.<axis> held; NaN without the topic)."""
    tu, iu = pipeline._topic_time(log, "ActuatorControls")
    sel = (tu >= window[0]) & (tu <= window[1])
    t = tu[sel]
    u = pipeline._field(log, "ActuatorControls", axis, iu)[sel] * max_rad
    ty, iy = pipeline._topic_time(log, "VehicleAttitude")
    y = np.interp(t, ty, pipeline._field(log, "VehicleAttitude", axis, iy), left=np.nan, right=np.nan)
    ts, isd = pipeline._topic_time(log, "SysIdStatus")
    on = (pipeline._field(log, "SysIdStatus", "active", isd) > 0.5) & \
        (np.round(pipeline._field(log, "SysIdStatus", "axis", isd)) == {"roll": 1, "pitch": 2}[axis])
    r = np.nan_to_num(pipeline._hold(ts, np.where(on, pipeline._field(log, "SysIdStatus", "value", isd), 0.0), t))
    sp = np.full(len(t), np.nan)
    if f"AttitudeSetpoint.{axis}" in log:
        tsp, isp = pipeline._topic_time(log, "AttitudeSetpoint")
        sp = pipeline._hold(tsp, pipeline._field(log, "AttitudeSetpoint", axis, isp), t)
    ok = np.isfinite(u) & np.isfinite(y)
    return dict(t=t[ok], u=u[ok], r=r[ok] * max_rad, y=y[ok], setpoint=sp[ok])


def tune_from_log(log: dict, options: FixedWingOptions | None = None) -> FixedWingResult:
    """Identification and design (module docstring) on the arrays of a fixed-wing FCC's log."""
    o = options or FixedWingOptions()
    if not is_fixed_wing(log):
        raise TuneError("not a fixed-wing log (no FlightPathSetpoint topic, no FWP_* parameters)")
    missing = [k for k in REQUIRED if k not in log]
    if missing:
        raise TuneError(f"the log lacks {', '.join(missing)}: not an FCC flight log, or logged without them")
    t_all, _ = pipeline._topic_time(log, "ActuatorControls")
    if len(t_all) < 10:
        raise TuneError("the log has no ActuatorControls samples (the aircraft never flew)")
    flown = {k[len("param."):]: float(np.asarray(v)) for k, v in log.items() if k.startswith("param.")}
    if o.surface_max_deg is not None:
        limit, source = float(o.surface_max_deg), "given"
    else:
        limit, source = SURFACE_MAX_DEG, "default: the flying wing's elevons"
    res = FixedWingResult(options=o, flown=flown, log_rate_hz=1.0 / float(np.median(np.diff(t_all))),
                          duration_s=float(t_all[-1] - t_all[0]), surface_max_deg=limit, surface_source=source)
    segs, notes = pipeline.find_segments(log, o)
    res.notes += notes
    res.timeline["segments"] = [s for lst in segs.values() for s in lst]
    for axis in segs:
        if axis not in PARAM_PREFIX:
            res.notes.append(f"{axis}: an excitation the fixed-wing path does not use (it tunes roll and pitch)")
    axes = [a for a in ("pitch", "roll") if a in segs]
    if not axes:
        raise TuneError("no roll or pitch excitation in the log (SysIdStatus never active on axis 1 or 2): fly "
                        "DO_SYSID chirps or doublets on straight legs (MAV_CMD_USER_1, param1 1 roll / 2 pitch)")
    if not res.log_rate_hz >= MIN_RATE_HZ:
        raise TuneError(f"the log is sampled at {res.log_rate_hz:.0f} Hz: too slow for the attitude dynamics "
                        f"(fly the identification with LOG_RATE_HZ 250, at least {MIN_RATE_HZ:g})")
    for axis in ("pitch", "roll"):
        if axis not in segs:
            res.notes.append(f"{axis}: no excitation in the log, not identified")
            continue
        fit = _identify_axis(log, axis, segs[axis][0], o, res)
        if fit is not None:
            res.fits[axis] = fit
            _design_axis(axis, fit, o, res)
    if not res.fits:
        raise TuneError("nothing could be identified from the log: " + "; ".join(res.notes))
    params = {f"{PARAM_PREFIX[a]}_{k}": d["robust" if "robust" in d else "nominal"][g]
              for a, d in res.designs.items() for k, g in (("P", "kp"), ("I", "ki"), ("D", "kd"))}
    res.params = _checked(params)
    return res


def _identify_axis(log, axis, seg, o: FixedWingOptions, res: FixedWingResult):
    d = angle_data(log, axis, seg.window, math.radians(res.surface_max_deg))
    if seg.duration < MIN_SEGMENT_S:
        res.notes.append(f"{axis}: the excitation ran only {seg.duration:.1f} s (>= {MIN_SEGMENT_S:g} s advised)")
    pre = PARAM_PREFIX[axis]
    gains = [res.flown.get(n) for n in (f"{pre}_P", f"{pre}_I", f"{pre}_D", "FWP_D_WC")]
    can_replay = None not in gains and len(d["t"]) > 0 and bool(np.all(np.isfinite(d["setpoint"])))

    def flown_loop_stable(fit):
        replay(fit, d["t"], d["setpoint"], d["r"], d["y"], gains)
        return bool(np.isfinite(fit.vaf))

    try:
        fr = frequency_response(d["t"], d["r"], d["u"], d["y"], f_max_hz=o.band_hz[1])
        fit = identify(fr, o.orders, admissible=flown_loop_stable if can_replay else None, band_hz=o.band_hz,
                       min_coherence=o.min_coherence, max_delay_s=o.max_delay_s, axis=axis)
    except ValueError as exc:
        res.notes.append(f"{axis}: identification failed: {exc}")
        return None
    res.segments[axis] = seg
    if not can_replay:
        res.notes.append(f"{axis}: no closed-loop replay (the log lacks the gains flown or AttitudeSetpoint): the "
                         "model order is chosen by J alone")
        fit.t, fit.u, fit.y = d["t"], d["r"], d["y"]
        fit.y_fit = np.full(len(d["t"]), np.nan)
    if fit.cost > 100.0:
        res.notes.append(f"{axis}: poor frequency fit (J {fit.cost:.0f} > 100): more excitation amplitude, a "
                         "longer span, or a calmer flight")
    return fit


def _design_axis(axis, fit: AngleFit, o: FixedWingOptions, res: FixedWingResult) -> None:
    plant = mr_design.with_delay((fit.num, fit.den), fit.delay + o.extra_delay_s)
    if o.servo_lag_s > 0.0:
        plant = (plant[0], np.polymul(plant[1], [o.servo_lag_s, 1.0]))
    models = {label: (n, d) for label, n, d in mr_design.perturbed_models(plant, None, o.frac, o.perturb)} \
        if o.robust else {"nominal": plant}
    wc = res.flown.get("FWP_D_WC", W_C)
    kw = dict(seed=o.seed, max_evals=o.max_evals, wc=wc, pm_min=o.pm_min, gm_min_db=o.gm_min_db,
              gain_max=o.gain_max)
    out = {"plants": models, "wc": wc, "servo_lag_s": o.servo_lag_s,
           "delay_s": fit.delay + o.extra_delay_s}
    sets = (("nominal", {"nominal": plant}), ("robust", models)) if o.robust else (("nominal", models),)
    for name, design_models in sets:
        try:
            g = design(design_models, **kw)
        except ValueError as exc:
            res.notes.append(f"{axis}: no {name} gains designed: {exc}")
            continue
        x = (g["kp"], g["ki"], g["kd"])
        g["models"] = {label: step_figures(x, p, wc) for label, p in models.items()}
        walls = [k for k, v, top in zip(("K_P", "K_I", "K_D"), x, o.gain_max) if v >= 0.95 * top]
        if walls:
            res.notes.append(f"{axis} {name}: {', '.join(walls)} on the search box's wall (gain_max "
                             f"{tuple(o.gain_max)}): the step error wants more than the box allows -- no servo "
                             "lag in the data? (servo_lag_s)")
        out[name] = g
    if "nominal" in out or "robust" in out:
        res.designs[axis] = out


def _checked(params: dict) -> dict:
    """The parameters checked against the FCC's table as the ground tools ship it (paramfile)."""
    unknown = [n for n in params if n not in paramfile.fcc_param_table()]
    if unknown:
        raise TuneError(f"{', '.join(unknown)} unknown to the FCC's parameter table as shipped (vocab/"
                        "fcc_parameters.json stale? python -m fcc --param-metadata > vocab/fcc_parameters.json)")
    try:
        return paramfile.check_params(params)
    except ValueError as exc:
        raise TuneError(f"the tuned parameters are out of the FCC's bounds: {exc}") from None


def write_outputs(res: FixedWingResult, out, report_dir, log: dict | None = None, fmt: str | None = None) -> dict:
    """The parameter file ``out`` (paramfile: QGC unless .json/.toml), and in ``report_dir`` the PNGs (per axis
    the frequency fit and the closed-loop replay; the designed step responses; the log's time line) and
    ``summary.json``. Returns {what: path}."""
    from gcs_tools.tune import report
    os.makedirs(report_dir, exist_ok=True)
    files = {}
    if res.params:
        os.makedirs(os.path.dirname(os.path.abspath(str(out))), exist_ok=True)
        paramfile.write_param_file(out, res.params, fmt=fmt, comment="gcs tune: fixed-wing path (gcs_tools/tune/"
                                   "fixedwing.py), seed 002's PID loops")
        files["params"] = str(out)
    for axis, fit in res.fits.items():
        seg = res.segments[axis]
        what = f"{axis} ({'+'.join(seg.signals)}, {seg.start:.1f}-{seg.end:.1f} s)"
        files[f"frequency_{axis}"] = str(report.plot_frequency_fit(
            fit, os.path.join(report_dir, f"frequency_{axis}.png"), f"{axis}: surface (rad) -> {axis} (rad), {what}"))
        if np.all(np.isfinite(fit.y_fit)) and len(fit.t):
            files[f"replay_{axis}"] = str(report.plot_tf_fit(
                fit, os.path.join(report_dir, f"replay_{axis}.png"),
                f"closed-loop replay with the gains flown, VAF {100 * fit.vaf:.1f} %, {what}",
                "excitation (rad)", f"{axis} (rad)", "rad^2"))
    if res.designs:
        files["designs"] = str(report.plot_step_responses(_step_panels(res), os.path.join(report_dir, "designs.png")))
    return pipeline.finish_outputs(res, files, report_dir, log)


def _step_panels(res: FixedWingResult) -> dict:
    """{panel title: [(label, t, y, dashed)]}: each design's unit steps on the models it was checked on."""
    import control as ct
    t = np.arange(0.0, HORIZON_S, DT)
    panels = {}
    for axis, d in res.designs.items():
        for name in ("nominal", "robust"):
            if name not in d:
                continue
            g = d[name]
            curves = []
            for i, (label, plant) in enumerate(d["plants"].items()):
                _, y = ct.step_response(ct.tf(*closed_loop((g["kp"], g["ki"], g["kd"]), plant, d["wc"])[1]), t)
                f = g["models"][label]
                curves.append((f"{label}: overshoot {f['overshoot_pct']:.0f} %, PM {f['pm_deg']:.0f} deg, "
                               f"GM {f['gm_db']:.1f} dB", t, y, i > 0))
            panels[f"{axis} {name}: K_P {g['kp']:.3g}, K_I {g['ki']:.3g}, K_D {g['kd']:.3g}"] = curves
    return panels


def options_from(**kw) -> FixedWingOptions:
    """FixedWingOptions from keyword arguments, those that are None left at their defaults (the CLI's way)."""
    return pipeline.options_from(FixedWingOptions, **kw)
