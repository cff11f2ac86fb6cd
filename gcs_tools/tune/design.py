"""Steps 2, 3 and 5 of seed 004 (section 3.3): gains from the identified models.

Plants. ``H(s)`` is the identified rate-stabilised vehicle of Step 1 (mixer
input delta -> body rate, the mixer's rate feedback tau = delta - K_w omega
inside it). When K_w (``MIX_RATE_P/Q/R``) is given, the bare vehicle is
recovered as G = H / (1 - K_w H) (exact for H = G/(1 + K_w G)), so the loop
can also be broken at the motor input, where docs/control_design.md finds
the binding margin:

    angle loop (rate loop closed)   L = C_PID(s) H(s) / s
    at the motor input              L = (K_w + C_PID(s)/s) G(s)
    yaw rate                        L = C_PI(s) H(s),  L = (K_w + C_PI(s)) G(s)

Step 2, roll/pitch PID (Eq. 27): C_PID = K_P + K_I/(s + F_f) + K_D s/(s/w_c + 1),
F_f and w_c fixed (the FCC's ATT_*_FF, ATT_*_WC defaults), (K_P, K_I, K_D)
by seed 002 section 7.2: minimise the squared step-response error of the
angle closed loop with Complex-RF (complex_rf.py). The seed's objective is
``sumsqr(yout - 1)`` over a 100 s Simulink run of a ~1 s aircraft, in effect
the integral over all time; here it is that integral exactly, ISE =
int_0^inf e^2 dt from a Lyapunov equation (``horizon_s`` instead gives
sum_k e_k^2 dt of the zero-order-hold sampled response over a finite
horizon). Complex-RF runs with 3 restarts (an addition, see complex_rf.py:
one complex tends to collapse early on the margin constraint; restarted it
lands within ~1 % of Nelder-Mead and differential evolution, which the
``method`` argument runs for comparison, the constraints as a penalty).
Deviation: the seed optimises the error alone; here the project's design
rules are implicit constraints of the search (Box's method handles them):
closed loop stable, phase margin >= 45 deg and gain margin >= 6 dB at every
loop-breaking point, as python-control's ``stability_margins`` reports
them (the crossing nearest to 0 dB / 0 deg; ``fast_margins`` is the same
computation on polynomials, ~20x faster, for the inner loop).

Robust variant (seed 002 section 7.2, Table 7.2: "optimization with the
three systems (original, +10 %, -10 %) together"): the cost is the sum of
the ISEs over the nominal and perturbed models, the constraints hold on all.
The seed perturbs its most sensitive aerodynamic derivative (C_mq, C_lp);
an identified transfer function has no such coefficient, so the
perturbations are of the bare vehicle G (of H without K_w): ``gain`` G
(1 +/- 10 %) -- the control effectiveness, which moves with battery voltage
and C_thr -- and ``time``, every time constant +/- 10 % (G(s (1 +/- 10 %)):
motor lag, delay, damping). ``both`` (default) is the five models.

Step 3, yaw rate FF-PI (Eq. 28): delta_rud = K_FF r_cmd + (K_P + K_I/(s+F_f)) e_r.
K_FF = 1/H(0): the rate-stabilised vehicle's steady state is r = H(0) delta,
so the feed-forward alone gives the commanded rate (docs/control_design.md's
K_FF = K_w); (K_P, K_I) by the same constrained ISE optimisation of
r/r_cmd = H (K_FF + C_PI) / (1 + H C_PI). With the feed-forward exact, the
reference-step ISE has no use for the integral: K_I tends to its lower
bound (0 by default -- give ``ki_min`` (or ``bounds``) to keep one for
torque offsets, which a reference step does not see).

Step 5: Luenberger gains from the observer bandwidth (Eq. 30: e_dot = -(C + L) e,
L = w_obs - C); FL PI from the acceleration-loop bandwidth (Eq. 22: CL ~
K_P/(s + K_P), K_P = bandwidth, K_I and F_f small; Eq. 21 checked with
python-control); position PD from (zeta, w_n) (Eq. 34: K_P = w_n^2,
K_D = 2 zeta w_n -- the FCC takes POS_*_WN and POS_*_ZETA and computes them).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np
from scipy import linalg, optimize, signal

from gcs_tools.tune.complex_rf import complex_rf
from gcs_tools.tune.sysid import discretize_zoh
from vocab.params import fcc_table

__all__ = ["tf_poly", "pid_poly", "pid_tf", "fast_margins", "loop_margins", "step_metrics",
           "open_loop_from_rate_stabilised", "perturbed_models", "PIDDesign", "design_attitude_pid",
           "design_yaw_ffpi", "observer_gain", "fl_pi_gains", "fl_closed_loop", "fl_loop_report",
           "position_pd", "position_loop_report", "evaluate_design", "with_delay", "FCC_DT"]

FCC_DT = 0.004          # the FCC's 250 Hz attitude loop
S = ct.tf("s")


# --- polynomials and transfer functions ----------------------------------------------------

def _padd(a, b):
    """a + b for coefficient arrays of any lengths (descending powers; np.polyadd, faster)."""
    if len(a) < len(b):
        a, b = b, a
    out = np.array(a, dtype=np.result_type(a, b))
    out[len(a) - len(b):] += b
    return out


def _psub(a, b):
    return _padd(a, -np.asarray(b))


_pmul = np.convolve


def _trim(p):
    p = np.atleast_1d(np.asarray(p, dtype=float))
    nz = np.flatnonzero(p)
    return p[nz[0]:] if len(nz) else np.zeros(1)


def tf_poly(sys):
    """(num, den) coefficient arrays (descending powers of s) of a SISO model:
    a python-control TransferFunction, a (num, den) pair or a TFFit."""
    if hasattr(sys, "num") and hasattr(sys, "den") and not isinstance(sys, ct.TransferFunction):
        if getattr(sys, "delay", 0.0):
            sys = sys.to_control()
        else:
            return _trim(sys.num), _trim(sys.den)
    if isinstance(sys, ct.TransferFunction):
        num, den = ct.tfdata(sys)
        return _trim(num[0][0]), _trim(den[0][0])
    num, den = sys
    return _trim(num), _trim(den)


def pid_poly(kp, ki=0.0, ff=0.0, kd=0.0, wc=1.0):
    """Eq. 27 as one fraction: K_P + K_I/(s+F_f) + K_D s/(s/w_c+1) = num/den,
    den = (s + F_f)(s/w_c + 1), the factor of a zero K_I or K_D left out (minimal)."""
    d1 = np.array([1.0, ff]) if ki else np.ones(1)
    d2 = np.array([1.0 / wc, 1.0]) if kd else np.ones(1)
    den = _pmul(d1, d2)
    num = kp * den
    if ki:
        num = _padd(num, ki * d2)
    if kd:
        num = _padd(num, kd * _pmul([1.0, 0.0], d1))
    return _trim(num), den


def pid_tf(kp, ki=0.0, ff=0.0, kd=0.0, wc=1.0):
    """Eq. 27 (with kd = 0: the PI of Eq. 20/28) as a python-control TransferFunction."""
    return ct.tf(*pid_poly(kp, ki, ff, kd, wc))


def with_delay(model, delay: float, order: int = 2):
    """(num, den) of ``model`` ((num, den), TF or TFFit) times an ``order`` Pade of ``delay`` s."""
    num, den = tf_poly(model)
    if not delay > 0:
        return num, den
    pn, pd = ct.pade(delay, order)
    return _pmul(num, pn), _pmul(den, pd)


def fast_margins(num, den):
    """(gm, pm_deg, w_gm, w_pm) of the loop num/den exactly as python-control's
    ``stability_margins`` (polynomial method) reports them: gm at the negative-real-axis
    crossing whose |log gm| is smallest, pm at the gain crossover with the
    smallest |pm|; inf when there is none."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    n_iw = (1j) ** np.arange(len(num) - 1, -1, -1) * num
    d_iw = (1j) ** np.arange(len(den) - 1, -1, -1) * den
    test = _psub(_pmul(n_iw.imag, d_iw.real), _pmul(n_iw.real, d_iw.imag))
    w = np.roots(test)
    w = np.real(w[np.isreal(w)])
    w180 = w[w >= 0.0]
    sq = lambda p: np.real(_pmul(p, p.conj()))   # noqa: E731
    w = np.roots(_psub(sq(n_iw), sq(d_iw)))
    w = np.real(w[np.isreal(w)])
    wc = w[w > 0.0]
    with np.errstate(all="ignore"):
        r180 = np.polyval(num, 1j * w180) / np.polyval(den, 1j * w180)
        keep = np.real(r180) <= 0.0
        w180, r180 = w180[keep], r180[keep]
        gm_all = 1.0 / np.abs(r180)
        rc = np.polyval(num, 1j * wc) / np.polyval(den, 1j * wc)
    pm_all = np.remainder(np.angle(rc, deg=True), 360.0) - 180.0
    if len(gm_all) and not np.isinf(gm_all).all():
        with np.errstate(all="ignore"):
            i = int(np.argmin(np.abs(np.log(gm_all))))
        gm, w_gm = float(gm_all[i]), float(w180[i])
    else:
        gm, w_gm = math.inf, math.nan
    if len(pm_all):
        i = int(np.argmin(np.abs(pm_all)))
        pm, w_pm = float(pm_all[i]), float(wc[i])
    else:
        pm, w_pm = math.inf, math.nan
    return gm, pm, w_gm, w_pm


def loop_margins(loop) -> dict:
    """python-control margins of an open loop: gain margin (linear, dB), phase
    margin (deg), their frequencies (rad/s), and closed-loop stability."""
    gm, pm, _, w_gm, w_pm, _ = ct.stability_margins(loop)
    stable = bool(np.all(np.real(ct.feedback(loop, 1).poles()) < 0))
    return dict(gm=float(gm), gm_db=float(20 * np.log10(gm)) if gm > 0 else -math.inf, pm_deg=float(pm),
                w_gm=float(w_gm), w_pm=float(w_pm), stable=stable)


def step_metrics(closed_loop, t_end=None) -> dict:
    """python-control step_info (rise time, settling time, overshoot %, ...) and -3 dB bandwidth."""
    info = ct.step_info(closed_loop, T=t_end)
    info = {k: float(v) for k, v in info.items()}
    try:
        info["Bandwidth"] = float(ct.bandwidth(closed_loop))
    except Exception:   # noqa: BLE001 -- a closed loop without a DC gain has no bandwidth
        info["Bandwidth"] = math.nan
    return info


def open_loop_from_rate_stabilised(h, kw: float):
    """G = H/(1 - K_w H): the vehicle without the mixer's rate feedback (H = G/(1 + K_w G))."""
    num, den = tf_poly(h)
    return num, _trim(_psub(den, kw * num))


def _time_scale(p, lam):
    """p(s/lam): every root multiplied by lam."""
    k = np.arange(len(p) - 1, -1, -1)
    return p * lam ** (-k.astype(float))


def perturbed_models(h, kw: float | None = None, frac: float = 0.1, kind: str = "both"):
    """[(label, num, den)] of H: nominal first, then the +/- ``frac`` perturbations
    (``kind`` 'gain', 'time' or 'both'; see the module docstring), each as the
    rate-stabilised H' = G'/(1 + K_w G') when K_w is given, else of H itself."""
    num, den = tf_poly(h)
    base = open_loop_from_rate_stabilised((num, den), kw) if kw else (num, den)
    models = [("nominal", num, den)]
    variants = []
    if kind in ("gain", "both"):
        variants += [(f"gain {s:+.0%}", base[0] * (1 + s), base[1]) for s in (frac, -frac)]
    if kind in ("time", "both"):
        for s in (frac, -frac):
            lam = 1.0 / (1.0 + s)          # time constants x (1 + s): roots x 1/(1 + s)
            gn, gd = _time_scale(base[0], lam), _time_scale(base[1], lam)
            gn, gd = gn / gd[0], gd / gd[0]
            variants.append((f"time {s:+.0%}", gn, gd))
    if kind not in ("gain", "time", "both"):
        raise ValueError("kind must be 'gain', 'time' or 'both'")
    for label, gn, gd in variants:
        if kw:
            gn, gd = gn, _padd(gd, kw * gn)          # H' = G'/(1 + K_w G')
        models.append((label, _trim(gn), _trim(gd)))
    return models


# --- loop construction ----------------------------------------------------------------------

class _Loops:
    """Polynomials of one model's loops for gains x (PID: x = (kp, ki, kd); yaw: (kp, ki))."""

    def __init__(self, num, den, kw, kind, ff, wc, kff=None):
        self.num, self.den, self.kw, self.kind, self.ff, self.wc, self.kff = num, den, kw, kind, ff, wc, kff
        if kw:
            self.g = open_loop_from_rate_stabilised((num, den), kw)

    def controller(self, x):
        if self.kind == "pid":
            return pid_poly(x[0], x[1], self.ff, x[2], self.wc)
        return pid_poly(x[0], x[1], self.ff)

    def loops(self, x):
        """[(num, den)] of the loop-breaking points and the (num, den) of the closed loop."""
        cn, cd = self.controller(x)
        nh, dh = self.num, self.den
        if self.kind == "pid":
            ln, ld = _pmul(cn, nh), _pmul(_pmul(cd, dh), [1.0, 0.0])
            cl = (ln, _padd(ld, ln))
        else:
            ln, ld = _pmul(cn, nh), _pmul(cd, dh)
            cl = (_pmul(nh, _padd(self.kff * cd, cn)), _padd(ld, ln))
        out = [(ln, ld)]
        if self.kw:
            gn, gd = self.g
            if self.kind == "pid":   # (K_w + C/s) G = (K_w s cd + cn) G / (s cd)
                kn = _padd(self.kw * _pmul([1.0, 0.0], cd), cn)
                kd_ = _pmul([1.0, 0.0], cd)
            else:                    # (K_w + C) G
                kn, kd_ = _padd(self.kw * cd, cn), cd
            out.append((_pmul(kn, gn), _pmul(kd_, gd)))
        return out, cl

    def step_error(self, x):
        """(num, den) of E(s) = (1 - T(s))/s, the Laplace transform of the unit-step error,
        with the pole at 0 cancelled exactly (angle: the plant's 1/s; yaw: K_FF = 1/H(0))."""
        cn, cd = self.controller(x)
        nh, dh = self.num, self.den
        if self.kind == "pid":            # (1 - T)/s = cd dh / (s cd dh + cn nh)
            return _pmul(cd, dh), _padd(_pmul(_pmul(cd, dh), [1.0, 0.0]), _pmul(cn, nh))
        r = _psub(dh, self.kff * nh)      # (dh - K_FF nh) cd / (s (dh cd + nh cn))
        r[-1] = 0.0
        return _pmul(r[:-1], cd), _padd(_pmul(cd, dh), _pmul(cn, nh))


def _ise(m: "_Loops", x, horizon, dt):
    """Integrated squared unit-step error. ``horizon`` None: over [0, inf), exactly, as
    C X C^T with A X + X A^T + B B^T = 0 for a realisation (A, B, C) of E(s) (the
    seed's long simulation, without its time step); else sum_k e_k^2 dt over the
    horizon of the zero-order-hold sampled response."""
    if horizon is None:
        en, ed = m.step_error(x)
        a, b, c, _ = signal.tf2ss(en / ed[0], ed / ed[0])
        gram = linalg.solve_continuous_lyapunov(a, -b @ b.T)
        return float((c @ gram @ c.T).item())
    num, den = m.loops(x)[1]
    bz, az, _ = discretize_zoh(num / den[0], den / den[0], dt)
    n = int(round(horizon / dt))
    e = 1.0 - signal.lfilter(bz, az, np.ones(n))
    return float(np.sum(e * e) * dt)


def _feasible(loops, cl, pm_min, gm_min):
    """Closed loop stable, margins kept (a hair inside the limits, so that the
    python-control figures of the result never round below them)."""
    if np.any(np.real(np.roots(cl[1])) >= 0.0):
        return False
    for ln, ld in loops:
        gm, pm, _, _ = fast_margins(ln, ld)
        if pm < pm_min + 0.01 or gm < gm_min * 1.001:
            return False
    return True


@dataclass
class PIDDesign:
    """A designed attitude PID (Eq. 27) or yaw FF-PI (Eq. 28, kd = 0)."""

    kind: str                      # 'pid' or 'ffpi'
    kp: float
    ki: float
    ff: float
    kd: float = 0.0
    wc: float = 80.0
    kff: float = 0.0
    cost: float = math.nan         # optimised objective (sum of ISE over the models)
    ise: dict = field(default_factory=dict)            # per model label
    reports: dict = field(default_factory=dict)        # per model: margins, step metrics
    optimizer: object = None
    method: str = ""
    robust: bool = False

    @property
    def x(self):
        return np.array([self.kp, self.ki, self.kd] if self.kind == "pid" else [self.kp, self.ki])

    def controller(self):
        return pid_tf(self.kp, self.ki, self.ff, self.kd, self.wc) if self.kind == "pid" else \
            pid_tf(self.kp, self.ki, self.ff)


def _default_box(h, kind):
    num, den = tf_poly(h)
    g0 = abs(num[-1] / den[-1])
    if not g0 > 0:
        raise ValueError("the rate model has no DC gain: cannot scale the gain search")
    wb = float(ct.bandwidth(ct.tf(num, den)))
    if not math.isfinite(wb):
        wb = float(np.min(np.abs(np.roots(den))))
    fcc_max = {q.name: q.max for q in fcc_table().values()}
    if kind == "pid":
        hi = np.array([2.0 * wb / g0, 2.0 * wb / g0, 2.0 / g0])
        x0 = np.array([0.25, 0.05, 0.25]) * hi
        cap = [fcc_max["ATT_P_KP"], fcc_max["ATT_P_KI"], fcc_max["ATT_P_KD"]]
    else:
        hi = np.array([4.0 / g0, 4.0 * wb / g0])
        x0 = np.array([0.5 / g0, 0.05 * wb / g0])
        cap = [fcc_max["YAW_R_KP"], fcc_max["YAW_R_KI"]]
    hi = np.minimum(hi, cap)                 # within what the FCC's parameters accept
    return np.zeros_like(hi), hi, np.minimum(x0, 0.5 * hi), g0


def _design(kind, h, kw, *, robust, frac, perturb, ff, wc, horizon_s, dt, pm_min, gm_min_db, bounds, x0,
            method, seed, max_evals, delay, restarts, ki_min=0.0):
    num, den = with_delay(h, delay)
    models = perturbed_models((num, den), kw, frac, perturb) if robust else [("nominal", num, den)]
    lo, hi, x_start, g0 = _default_box((num, den), kind)
    kff = 1.0 / (num[-1] / den[-1]) if kind == "ffpi" else None
    if bounds is not None:
        lo, hi = (np.asarray(b, float) for b in bounds)
    if ki_min > 0:                           # a floor above the box fixes K_I there
        lo, hi = lo.copy(), hi.copy()
        lo[1] = max(lo[1], ki_min)
        hi[1] = max(hi[1], lo[1])
    x_start = np.clip(np.asarray(x0, float) if x0 is not None else x_start, lo, hi)
    loops = [(label, _Loops(n, d, kw, kind, ff, wc, kff)) for label, n, d in models]
    gm_min = 10 ** (gm_min_db / 20)

    cache = {}

    def evaluate(x):
        key = tuple(np.asarray(x, float))
        if key not in cache:
            if len(cache) > 4096:
                cache.clear()
            cache[key] = _evaluate(x)
        return cache[key]

    def _evaluate(x):
        for label, m in loops:
            if not _feasible(*m.loops(x), pm_min, gm_min):
                return math.inf, False, {}
        per = {label: _ise(m, x, horizon_s, dt) for label, m in loops}
        return sum(per.values()), True, per

    def feasible(x):
        return evaluate(x)[1]

    def cost(x):
        return evaluate(x)[0] if feasible(x) else 1e6

    # a feasible start: shrink the default/given gains until they are
    for _ in range(40):
        if feasible(x_start):
            break
        x_start = lo + (x_start - lo) * 0.5
    else:
        raise ValueError("no stabilising gains with the required margins found near zero "
                         "(is the rate loop itself within the margins?)")

    if method == "complex_rf":
        res = complex_rf(lambda x: evaluate(x)[0], lo, hi, feasible=feasible, x0=x_start, rng=seed,
                         max_evals=max_evals, tol_func=1e-7, tol_x=1e-5, restarts=restarts)
        x_best = res.x
    elif method == "nelder-mead":
        res = optimize.minimize(cost, x_start, method="Nelder-Mead", bounds=list(zip(lo, hi)),
                                options=dict(maxfev=max_evals, xatol=1e-6, fatol=1e-9))
        x_best = res.x
    elif method == "differential_evolution":
        res = optimize.differential_evolution(cost, list(zip(lo, hi)), seed=seed, x0=x_start, tol=1e-6,
                                              maxiter=max(max_evals // (15 * len(lo)), 1), polish=False)
        x_best = res.x
    else:
        raise ValueError("method must be 'complex_rf', 'nelder-mead' or 'differential_evolution'")
    total, ok, per = evaluate(x_best)
    if not ok:
        raise ValueError(f"{method} ended on gains that break the margin constraints")
    x_best = np.asarray(x_best, float)
    d = PIDDesign(kind=kind, kp=float(x_best[0]), ki=float(x_best[1]), ff=ff,
                  kd=float(x_best[2]) if kind == "pid" else 0.0, wc=wc, kff=float(kff or 0.0), cost=total,
                  ise=per, optimizer=res, method=method, robust=robust)
    d.reports = {label: _report(m, d) for label, m in loops}
    d.reports["_models"] = {label: (m.num, m.den) for label, m in loops}
    return d


def _report(m: _Loops, d: PIDDesign) -> dict:
    lp, cl = m.loops(d.x)
    names = ["angle loop" if d.kind == "pid" else "rate loop"] + (["motor input"] if m.kw else [])
    out = {name: loop_margins(ct.tf(*p)) for name, p in zip(names, lp)}
    out["step"] = step_metrics(ct.tf(*cl))
    return out


def design_attitude_pid(h, kw: float | None = None, *, robust: bool = False, frac: float = 0.1,
                        perturb: str = "both", ff: float = 0.1, wc: float = 80.0, horizon_s: float | None = None,
                        dt: float = FCC_DT, pm_min: float = 45.0, gm_min_db: float = 6.0, bounds=None,
                        x0=None, method: str = "complex_rf", seed=0, max_evals: int = 1500,
                        delay: float = 0.0, restarts: int = 3) -> PIDDesign:
    """Roll/pitch angle PID (Eq. 27) for the identified rate model ``h`` (TF, (num, den)
    or TFFit; ``delay`` s more as a Pade), ``kw`` the mixer's rate gain for the
    motor-input margins. ``robust``: over the nominal and +/- ``frac`` models
    (``perturb``). ``bounds``: ((kp, ki, kd) lower, upper); default from the model's
    DC gain g0 and bandwidth w_b: K_P, K_I <= 2 w_b/g0, K_D <= 2/g0 (and within the
    ATT_* parameter bounds); ``x0`` a start (default a quarter of the box, shrunk
    until it keeps the margins). ``method``:
    'complex_rf' (seed 002) or a scipy optimiser to compare ('nelder-mead',
    'differential_evolution', the constraints as a penalty)."""
    return _design("pid", h, kw, robust=robust, frac=frac, perturb=perturb, ff=ff, wc=wc, horizon_s=horizon_s,
                   dt=dt, pm_min=pm_min, gm_min_db=gm_min_db, bounds=bounds, x0=x0, method=method, seed=seed,
                   max_evals=max_evals, delay=delay, restarts=restarts)


def design_yaw_ffpi(h, kw: float | None = None, *, robust: bool = False, frac: float = 0.1,
                    perturb: str = "both", ff: float = 0.1, horizon_s: float | None = None, dt: float = FCC_DT,
                    pm_min: float = 45.0, gm_min_db: float = 6.0, bounds=None, x0=None,
                    method: str = "complex_rf", seed=0, max_evals: int = 1000, delay: float = 0.0,
                    restarts: int = 3, ki_min: float = 0.0) -> PIDDesign:
    """Yaw-rate FF-PI (Eq. 28): K_FF = 1/H(0), (K_P, K_I) by the constrained ISE
    optimisation of r/r_cmd. Default box K_P <= 4/g0, 0 (or ``ki_min``) <= K_I <=
    4 w_b/g0. Options as :func:`design_attitude_pid`."""
    return _design("ffpi", h, kw, robust=robust, frac=frac, perturb=perturb, ff=ff, wc=1.0, horizon_s=horizon_s,
                   dt=dt, pm_min=pm_min, gm_min_db=gm_min_db, bounds=bounds, x0=x0, method=method, seed=seed,
                   max_evals=max_evals, delay=delay, restarts=restarts, ki_min=ki_min)


def evaluate_design(d: PIDDesign, h, kw: float | None = None, horizon_s: float | None = None,
                    dt: float = FCC_DT) -> dict:
    """ISE, margins (python-control) and step metrics of designed gains on another model ``h``."""
    num, den = tf_poly(h)
    m = _Loops(num, den, kw, d.kind, d.ff, d.wc, d.kff if d.kind == "ffpi" else None)
    out = _report(m, d)
    out["ise"] = _ise(m, d.x, horizon_s, dt)
    return out


# --- step 5: observer, FL PI, position PD --------------------------------------------------

def observer_gain(c: float, w_obs: float) -> float:
    """Eq. 30: e_dot = -(C + L) e, so L = w_obs - C for the error bandwidth w_obs (rad/s)."""
    if w_obs <= c:
        raise ValueError(f"observer bandwidth {w_obs:g} rad/s must exceed the drag constant {c:g} 1/s")
    return float(w_obs - c)


def fl_closed_loop(kp: float, ki: float, ff: float):
    """Eq. 21: (K_P s + K_P F_f + K_I) / (s^2 + (K_P + F_f) s + K_P F_f + K_I)."""
    return ct.feedback(pid_tf(kp, ki, ff) / S, 1)


def fl_pi_gains(bandwidth: float, ki_ratio: float = 0.0, ff: float = 0.1, exact: bool = False):
    """Eq. 22: CL ~ K_P/(s + K_P), so K_P = bandwidth (rad/s); K_I = ki_ratio K_P,
    F_f = ff. The seed wants K_I and F_f "well below" K_P; the FCC's defaults
    (fcc/multirotor/control/fl_accel.py) are K_I = 0, F_f = 0.1/s -- the leaky integral's slow
    tail showed as a steady-state error in SITL -- and with K_I = 0 Eq. 21 is
    exactly K_P/(s + K_P). ``exact``: K_P solved so that Eq. 21's -3 dB bandwidth
    is the target (differs from K_P only when K_I > 0). Returns (K_P, K_I, F_f)."""
    if bandwidth <= 0:
        raise ValueError("bandwidth must be > 0")
    kp = bandwidth
    if exact:
        f = lambda k: float(ct.bandwidth(fl_closed_loop(k, ki_ratio * k, ff))) - bandwidth   # noqa: E731
        kp = optimize.brentq(f, 0.2 * bandwidth, 2.0 * bandwidth, xtol=1e-9 * bandwidth)
    return float(kp), float(ki_ratio * kp), float(ff)


def fl_loop_report(kp: float, ki: float, ff: float, inner_cl=None) -> dict:
    """Margins of the FL loop C_PI/s (x the inner closed loop: attitude for the
    horizontal axes, motor lag for the vertical) and step metrics of its closed loop."""
    loop = pid_tf(kp, ki, ff) / S * (inner_cl if inner_cl is not None else 1)
    return dict(loop_margins(loop), **{"step": step_metrics(ct.feedback(loop, 1))})


def position_pd(wn: float, zeta: float):
    """Eq. 34: K_P = w_n^2, K_D = 2 zeta w_n of CL_pos = (K_D s + K_P)/(s^2 + K_D s + K_P)."""
    return float(wn * wn), float(2.0 * zeta * wn)


def position_loop_report(wn: float, zeta: float, accel_cl=None) -> dict:
    """Margins of the PD (K_D s + K_P)/s^2 around the acceleration closed loop (Eq. 33
    when that is 1) and step metrics of the closed loop."""
    kp, kd = position_pd(wn, zeta)
    loop = (kd * S + kp) / S ** 2 * (accel_cl if accel_cl is not None else 1)
    return dict(loop_margins(loop), **{"step": step_metrics(ct.feedback(loop, 1))})
