"""Box's complex method with randomisation and forgetting (Complex-RF), seed 002 Appendix E.

A port of the thesis' ``complexrf.m`` (Box 1965; Krus & Andersson 2003),
line by line where the text survives:

- k = 2 n points (3 for n = 1), uniformly random within [x_lower, x_upper];
- forgetting: each iteration every stored value is raised by
  (max f - min f) kf, kf = 1 - (alpha/2)^(gamma/k), so old values count as
  worse than a fresh evaluation of a (possibly noisy, time-varying) objective;
- the worst point is reflected through the centroid of the others,
  x_new = x_c + alpha (x_c - x_worst), plus the random term
  Rfak (x_upper - x_lower) max_i(spread_i / range_i) (rand - 0.5), clamped
  to the bounds;
- while the new point is still the worst (at most IterMax times), it is
  moved half way towards a point sliding from the centroid to the best
  point, a1 = 1 - exp(-iter/b):
  x_new = ((x_c (1 - a1) + x_best a1) + x_new)/2 + the random term;
- stop when the relative spread of the values <= TolFunc, the largest
  normalised spread of the points <= TolX, or after MaxEvals evaluations.

Defaults as the thesis: MaxEvals 500, alpha 1.3, Rfak 0.3, gamma 0.3,
IterMax 30, b 4. TolFunc and TolX lost their values in the extracted text;
1e-4 is chosen here (a parameter).

The prose of Appendix E says the *best* point is reflected and that the
randomisation acts on the objective; its code reflects the *worst* point and
adds the noise to the new point -- the code is followed.

Additions (documented deviations):
- an optional implicit constraint ``feasible(x) -> bool`` handled as in
  Box's original method: an infeasible point is moved half way towards the
  centroid until feasible (at most ``max_halvings`` times; a point still
  infeasible then is evaluated and, being the worst, moved again by the
  loop above); infeasible random starting points are re-drawn
  (an optional ``x0`` joins the initial complex and can supply a feasible one);
- a seeded ``numpy.random.Generator`` (reproducible runs);
- the result is the best point *evaluated* with its true value (the
  MATLAB returns the best point of the final complex with its forgotten
  value), plus the history of every evaluation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["ComplexResult", "complex_rf", "complex_rf_once"]


@dataclass
class ComplexResult:
    x: np.ndarray               # best point evaluated
    fun: float                  # its objective value
    nfev: int
    nit: int
    exitflag: int               # 0: max evaluations, 1: converged in x, 2: converged in f
    message: str
    complex_x: np.ndarray       # the final complex (k x n)
    complex_f: np.ndarray       # its (forgotten) values
    history_x: np.ndarray = field(repr=False, default=None)   # every evaluated point
    history_f: np.ndarray = field(repr=False, default=None)
    restarts: int = 0

    @property
    def success(self) -> bool:
        return self.exitflag > 0


def complex_rf(fun, x_lower, x_upper, *, restarts: int = 0, **kw) -> ComplexResult:
    """Minimise ``fun(x)`` over the box [x_lower, x_upper] (arrays of n) by Complex-RF.

    ``restarts`` (an addition, 0 = the seed's algorithm): after each convergence
    start a new random complex that contains the best point so far, while
    evaluations are left (``max_evals`` counts them all). A complex tends to
    collapse early along a constraint boundary or a flat valley; a restart
    spreads it out again. Other options: :func:`complex_rf_once`."""
    rng = kw.pop("rng", None)
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    max_evals = kw.pop("max_evals", 500)
    x0 = kw.pop("x0", None)
    best, used, runs = None, 0, 0
    hx, hf = [], []
    while used < max_evals and runs <= restarts:
        r = complex_rf_once(fun, x_lower, x_upper, rng=rng, max_evals=max_evals - used,
                            x0=x0 if best is None else best.x, **kw)
        used += r.nfev
        runs += 1
        hx.append(r.history_x)
        hf.append(r.history_f)
        if best is None or r.fun < best.fun:
            best = r
        else:
            best.complex_x, best.complex_f, best.exitflag, best.message = \
                r.complex_x, r.complex_f, r.exitflag, r.message
    best.nfev = used
    best.history_x, best.history_f = np.concatenate(hx), np.concatenate(hf)
    best.restarts = runs - 1
    return best


def complex_rf_once(fun, x_lower, x_upper, *, k: int | None = None, alpha: float = 1.3, rfak: float = 0.3,
               gamma: float = 0.3, max_evals: int = 500, tol_func: float = 1e-4, tol_x: float = 1e-4,
               iter_max: int = 30, b: float = 4.0, feasible=None, x0=None, rng=None,
               max_init_tries: int = 200, max_halvings: int = 10) -> ComplexResult:
    """One Complex-RF run (seed 002, Appendix E); ``rng``: a numpy Generator or a
    seed. See the module docstring for the options."""
    lo = np.asarray(x_lower, dtype=float)
    hi = np.asarray(x_upper, dtype=float)
    if lo.shape != hi.shape or lo.ndim != 1:
        raise ValueError("upper and lower limits must have the same number of arguments")
    if not np.all(hi > lo):
        raise ValueError("the upper limits must be larger than the lower limits")
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    n = len(lo)
    k = k or (3 if n == 1 else 2 * n)
    span = hi - lo
    kf = 1.0 - (alpha / 2.0) ** (gamma / k)
    hist_x, hist_f = [], []
    best = [None, math.inf]

    def evaluate(x):
        f = float(fun(x))
        if not math.isfinite(f):
            f = 1e300
        hist_x.append(x.copy())
        hist_f.append(f)
        if f < best[1]:
            best[0], best[1] = x.copy(), f
        return f

    ok = (lambda x: True) if feasible is None else feasible

    # initial complex
    x = np.empty((k, n))
    start = 0
    if x0 is not None:
        x[0] = np.clip(np.asarray(x0, dtype=float), lo, hi)
        start = 1
    for i in range(start, k):
        for _ in range(max_init_tries):
            x[i] = lo + span * rng.random(n)
            if ok(x[i]):
                break
        else:
            feas = [j for j in range(i) if ok(x[j])]
            if not feas:
                raise ValueError("no feasible starting point found: give a feasible x0 or wider limits")
            xc = x[feas].mean(axis=0)
            for _ in range(iter_max):          # Box: half way towards the feasible centroid
                x[i] = (x[i] + xc) / 2.0
                if ok(x[i]):
                    break
    f = np.array([evaluate(x[i]) for i in range(k)])
    nfev, nit, exitflag = k, 0, 0

    def spread_x():
        return float(np.max((x.max(axis=0) - x.min(axis=0)) / span))

    def noise():
        return rfak * span * spread_x() * (rng.random(n) - 0.5)

    def constrain(xn, xc):
        xn = np.minimum(np.maximum(xn, lo), hi)
        for _ in range(max_halvings):
            if ok(xn):
                break
            xn = (xn + xc) / 2.0
        return xn

    while nfev < max_evals:
        fmin, fmax = f.min(), f.max()
        if fmin == 0.0:
            if abs(fmax - fmin) <= tol_func:
                exitflag = 2
                break
        elif abs(fmax - fmin) / abs(fmin) <= tol_func:
            exitflag = 2
            break
        if spread_x() <= tol_x:
            exitflag = 1
            break
        f = f + (f.max() - f.min()) * kf                 # forgetting
        jmin, jmax = int(np.argmin(f)), int(np.argmax(f))
        xc = (x.sum(axis=0) - x[jmax]) / (k - 1)
        xnew = constrain(xc + (xc - x[jmax]) * alpha + noise(), xc)
        x[jmax] = xnew
        f[jmax] = evaluate(xnew)
        nfev += 1
        jnew = int(np.argmax(f))
        it = 0
        while jnew == jmax and it < iter_max and nfev < max_evals:
            a1 = 1.0 - math.exp(-it / b)
            xnew = constrain(((xc * (1.0 - a1) + x[jmin] * a1) + xnew) / 2.0 + noise(), xc)
            x[jmax] = xnew
            f[jmax] = evaluate(xnew)
            jnew = int(np.argmax(f))
            it += 1
            nfev += 1
        nit += 1
    message = {0: "maximum number of evaluations reached", 1: "convergence in parameter values",
               2: "convergence in function values"}[exitflag]
    return ComplexResult(x=best[0], fun=best[1], nfev=nfev, nit=nit, exitflag=exitflag, message=message,
                         complex_x=x.copy(), complex_f=f.copy(), history_x=np.array(hist_x),
                         history_f=np.array(hist_f))
