"""Taylor-mode automatic differentiation: truncated power series in time, for Lie derivatives.

A :class:`Jet` is x(t) = x_0 + x_1 t + ... + x_n t^n (the coefficients, x_k = x^(k)(0) / k!).
Arithmetic and the elementary functions below act on the series exactly up to order n (the
standard recurrences, Griewank & Walther, "Evaluating Derivatives", 2nd ed., ch. 13), so a model
written once with these operations gives, evaluated on jets, the time derivatives of everything
it computes along a trajectory -- with no hand-derived derivative.

:func:`ode_taylor` expands the solution of z' = F(z) about z(0) = z0 to order n (z_{k+1} =
F(z)_k / (k + 1), one evaluation of F per order). The k-th time derivative of an output h(z(t))
is then k! h(z(t))_k: for a control-affine system with the inputs held, that is the Lie
derivative L_f^k h plus, at the relative degree, L_g L_f^(k-1) h u -- what feedback
linearisation needs (fcc/fixedwing/parabolic.py).

Plain floats mix with jets (a float is a constant series). The series are Python lists of
coefficients; a coefficient may be a numpy array, which runs several expansions at once (the same
model with different inputs, elementwise: fcc/fixedwing/parabolic.py's decoupling matrix).
"""
from __future__ import annotations

import math

import numpy as np


class Jet:
    """A truncated Taylor series; ``c[k]`` the k-th coefficient."""

    __slots__ = ("c",)

    def __init__(self, c):
        self.c = list(c)

    @staticmethod
    def variable(x0: float, order: int, rate: float = 1.0) -> "Jet":
        """x0 + rate t, to ``order``."""
        return Jet([float(x0), float(rate)] + [0.0] * (order - 1))

    @property
    def order(self) -> int:
        return len(self.c) - 1

    def derivative(self, k: int) -> float:
        """d^k x / dt^k at t = 0."""
        return self.c[k] * math.factorial(k)

    def _other(self, y):
        return y.c if isinstance(y, Jet) else [y] + [0.0] * (len(self.c) - 1)

    def __add__(self, y):
        return Jet([a + b for a, b in zip(self.c, self._other(y))])

    __radd__ = __add__

    def __sub__(self, y):
        return Jet([a - b for a, b in zip(self.c, self._other(y))])

    def __rsub__(self, y):
        return Jet([b - a for a, b in zip(self.c, self._other(y))])

    def __neg__(self):
        return Jet([-a for a in self.c])

    def __mul__(self, y):
        if not isinstance(y, Jet):
            return Jet([a * y for a in self.c])
        a, b = self.c, y.c
        return Jet([sum(a[i] * b[k - i] for i in range(k + 1)) for k in range(len(a))])

    __rmul__ = __mul__

    def __truediv__(self, y):
        if not isinstance(y, Jet):
            return Jet([a / y for a in self.c])
        a, b = self.c, y.c
        q = []
        for k in range(len(a)):
            q.append((a[k] - sum(q[i] * b[k - i] for i in range(k))) / b[0])
        return Jet(q)

    def __rtruediv__(self, y):
        return Jet(self._other(y)) / self

    def __pow__(self, n: int):
        if n != 2:
            raise ValueError("only squares")
        return self * self


def _unary(x, f0, build):
    """A function of a jet by its recurrence ``build``; of a float by ``f0``."""
    return build(x.c) if isinstance(x, Jet) else f0(x)


def _sin_cos(a):
    s, c = [np.sin(a[0])], [np.cos(a[0])]
    for k in range(1, len(a)):
        s.append(sum(i * a[i] * c[k - i] for i in range(1, k + 1)) / k)
        c.append(-sum(i * a[i] * s[k - i] for i in range(1, k + 1)) / k)
    return s, c


def sin(x):
    return _unary(x, np.sin, lambda a: Jet(_sin_cos(a)[0]))


def cos(x):
    return _unary(x, np.cos, lambda a: Jet(_sin_cos(a)[1]))


def sqrt(x):
    def build(a):
        r = [np.sqrt(a[0])]
        for k in range(1, len(a)):
            r.append((a[k] - sum(r[i] * r[k - i] for i in range(1, k))) / (2.0 * r[0]))
        return Jet(r)
    return _unary(x, np.sqrt, build)


def _integrate_derivative(a, f0: float, dfdx):
    """f(x) from f(x_0) and the series of f'(x) (dfdx): f_k = sum_i i x_i (f')_{k-i} / k."""
    d = dfdx.c if isinstance(dfdx, Jet) else [dfdx] + [0.0] * (len(a) - 1)
    out = [f0]
    for k in range(1, len(a)):
        out.append(sum(i * a[i] * d[k - i] for i in range(1, k + 1)) / k)
    return Jet(out)


def atan(x):
    return _unary(x, np.arctan, lambda a: _integrate_derivative(a, np.arctan(a[0]), 1.0 / (1.0 + Jet(a) * Jet(a))))


def asin(x):
    return _unary(x, np.arcsin,
                  lambda a: _integrate_derivative(a, np.arcsin(a[0]), 1.0 / sqrt(1.0 - Jet(a) * Jet(a))))


def atan2(y, x):
    """The angle of (x, y), continuous along the series (its derivative (x y' - y x') / (x^2 + y^2))."""
    if not isinstance(y, Jet) and not isinstance(x, Jet):
        return np.arctan2(y, x)
    n = (y if isinstance(y, Jet) else x).order
    y, x = (v if isinstance(v, Jet) else Jet([v] + [0.0] * n) for v in (y, x))
    return _angle(y, x)


def _angle(y: Jet, x: Jet) -> Jet:
    r2 = x * x + y * y
    dy, dx = _d(y), _d(x)                    # series of y', x'
    rate = (x * dy - y * dx) / r2           # the angle's rate, as a series
    out = [np.arctan2(y.c[0], x.c[0])]
    for k in range(1, len(y.c)):
        out.append(rate.c[k - 1] / k)
    return Jet(out)


def _d(x: Jet) -> Jet:
    """The series of x' (its last coefficient unknown: 0)."""
    return Jet([k * x.c[k] for k in range(1, len(x.c))] + [0.0])


def ode_taylor(f, z0, order: int):
    """The solution of z' = f(z) (``f`` maps a list of jets to a list of jets or floats) about z0, as jets."""
    z = [Jet([v] + [0.0] * order) for v in z0]
    for k in range(order):
        dz = f(z)
        for zi, di in zip(z, dz):
            zi.c[k + 1] = (di.c[k] if isinstance(di, Jet) else (di if k == 0 else 0.0)) / (k + 1)
    return z
