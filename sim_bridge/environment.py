"""Wind: steady mean wind, a discrete 1-cosine gust and Dryden turbulence (MIL-F-8785C).

``Environment(cfg, seed).wind_ned(t, pos_ned, airspeed=None)`` returns the wind
velocity (m/s, NED, the velocity *of the air*) at time t. All parts add up.
cfg keys (all optional; an empty cfg is calm air)::

    wind_speed    mean wind speed, m/s (constant with height, or at 20 ft with a shear)
    wind_dir_deg  direction the wind blows FROM, meteorological, 0 = from north, 90 = from east
    shear         {z0_m: surface roughness length, m}: the mean wind grows with height (below)
    gust          {amplitude: [n, e, d] m/s, length_m: L (default 10), start_s: t0 (default 0),
                   convected_by: "wind" (default) or "airspeed"}
    turbulence    {w20: wind speed at 20 ft, m/s}  (MIL-F-8785C: light 7.7, moderate 15.4, severe 23.1),
                  optionally probability: the exceedance probability of the intensity above 2000 ft
                  ("2e-1" ... "1e-6"; default: light 1e-2, moderate 1e-3 or severe 1e-5, the w20 nearest)

Shear (seed 001 flies its gust in a "steady wind shear"; its source is not
in the text, so MIL-F-8785C para. 3.7.3's logarithmic profile is used): at
height h above ground the mean wind is wind_speed ln(h/z0) / ln(20 ft/z0),
0 below z0 (MIL-F-8785C: z0 = 0.15 ft for a runway approach, 2 ft
elsewhere). Direction and turbulence axes do not change with height.

Gust (seed 001 uses a [5, 5, 5] m/s 1-cosine gust; shape of MIL-F-8785C
para. 3.7.5 / CS-25.341)::

    v_gust(x) = A/2 * (1 - cos(pi x / L))   for 0 <= x <= 2L, else 0

a full pulse: rises over L to the peak A, falls back to 0 at 2L. (MIL-F-8785C's
own discrete gust is the rising half, then held at A; the full pulse is used
so the disturbance ends.) x = U_c (t - t0) is the distance the frozen gust has
been convected past the vehicle, U_c = max(wind_speed, GUST_MIN_CONVECTION)
so the gust also passes in calm air (chosen: 2 m/s, so a 10 m gust lasts 10 s).
With ``convected_by = "airspeed"`` x is instead the distance the vehicle has
flown through the air since t0 (the sum of airspeed x dt, one step per call)
-- a frozen gust an aircraft flies into, as seed 001's, 10 wing spans long.
The amplitude is given directly in NED.

Dryden turbulence, MIL-F-8785C. Low altitude (h <= 1000 ft), h = altitude above
ground in ft, clipped below at 10 ft::

    sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
    L_w = h,             L_u = L_v = h / (0.177 + 0.000823 h)^1.2          (ft)
    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + T_u s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s)^2,   T = L / V  (same for w)

Medium and high altitude (h >= 2000 ft): isotropic, L_u = L_v = L_w = 1750 ft, and
sigma_u = sigma_v = sigma_w read off MIL-F-8785C's Fig. 11 (intensity against altitude, one curve
per probability of exceedance; the standard's values, as tabulated e.g. by JSBSim's FGWinds),
interpolated linearly in altitude. Between 1000 and 2000 ft the sigmas and scale lengths are
interpolated linearly between the two models' values there, as MIL-HDBK-1797 does.

V is the speed at which the frozen field passes the vehicle: the vehicle's
airspeed, or the mean wind speed if none is given, at least
TURB_MIN_SPEED (chosen: 1 m/s, so the field still evolves in hover in calm air).
Discrete form, driven by seeded unit white noise n_k once per call with
dt = t - t_prev: u is a first-order Gauss-Markov process, sampled exactly,

    x_{k+1} = phi x_k + sqrt(1 - phi^2) n_k,   phi = exp(-dt/T),   u = sigma_u x

and v, w use the partial fractions (1 + sqrt3 T s)/(1 + T s)^2 =
sqrt3/(1 + T s) + (1 - sqrt3)/(1 + T s)^2: x1 as above, x2 = x1 through one more
lag (trapezoidal input, error O((dt/T)^2)), and y = sigma (sqrt3 x1 + (1 - sqrt3) x2)/sqrt2,
whose variance is sigma^2 (var x1 = 1, var x2 = cov(x1, x2) = 1/2). The states
start from their stationary distribution. Turbulence axes: u along the mean
wind (the direction it blows towards, from wind_dir_deg even in calm air), v
horizontal to its right, w down.

Calling ``wind_ned`` again at the same t returns the same value; each call at a
later t advances the filters once, so the sequence is a function of the seed
and of the call times (one call per physics step).
"""
from __future__ import annotations

import math
import random

GUST_MIN_CONVECTION = 2.0   # m/s, chosen (see module docstring)
TURB_MIN_SPEED = 1.0        # m/s, chosen (see module docstring)
FT = 0.3048
SQRT3 = math.sqrt(3.0)
_KEYS = {"wind_speed", "wind_dir_deg", "shear", "gust", "turbulence"}
SHEAR_REF_M = 20 * 0.3048   # MIL-F-8785C's reference height, 20 ft


def _floats(cfg: dict, key: str, n: int):
    value = cfg[key]
    if not (isinstance(value, (list, tuple)) and len(value) == n):
        raise ValueError(f"environment: {key} must be a list of {n} numbers, got {value!r}")
    return tuple(float(v) for v in value)


def gust_profile(x: float, length: float) -> float:
    """Normalised 1-cosine gust at distance x into it: (1 - cos(pi x/L))/2 on [0, 2L], else 0."""
    return 0.5 * (1.0 - math.cos(math.pi * x / length)) if 0.0 <= x <= 2.0 * length else 0.0


HIGH_ALTITUDES_FT = (500, 1750, 3750, 7500, 15000, 25000, 35000, 45000, 55000, 65000, 75000, 80000)
HIGH_SIGMA_FT_S = {            # MIL-F-8785C Fig. 11: sigma (ft/s) at HIGH_ALTITUDES_FT, per exceedance probability
    "2e-1": (3.2, 2.2, 1.5, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    "1e-1": (4.2, 3.6, 3.3, 1.6, 0, 0, 0, 0, 0, 0, 0, 0),
    "1e-2": (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0, 0, 0, 0, 0),
    "1e-3": (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0, 0, 0),
    "1e-4": (11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1),
    "1e-5": (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
    "1e-6": (18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2),
}
SEVERITY_W20 = ((7.7, "1e-2"), (15.4, "1e-3"), (23.1, "1e-5"))    # light, moderate, severe (15, 30, 45 kt)
HIGH_L_FT = 1750.0


def default_probability(w20: float) -> str:
    """The exceedance probability of the severity whose w20 is nearest (light, moderate, severe)."""
    return min(SEVERITY_W20, key=lambda pair: abs(pair[0] - w20))[1]


def dryden(w20: float, alt_m: float, probability: str | None = None):
    """MIL-F-8785C Dryden (sigma_u, sigma_w in m/s; L_u, L_w in m) at alt_m above ground (module docstring)."""
    h = alt_m / FT
    if h <= 1000.0:
        return dryden_low_altitude(w20, alt_m)
    table = HIGH_SIGMA_FT_S[probability or default_probability(w20)]
    sigma = _interp(max(h, 2000.0), HIGH_ALTITUDES_FT, table) * FT
    high = (sigma, sigma, HIGH_L_FT * FT, HIGH_L_FT * FT)
    if h >= 2000.0:
        return high
    k = (h - 1000.0) / 1000.0              # between the low model at 1000 ft and the high one at 2000 ft
    return tuple(lo + k * (hi - lo) for lo, hi in zip(dryden_low_altitude(w20, 1000.0 * FT), high))


def _interp(x: float, xs, ys) -> float:
    if x <= xs[0]:
        return ys[0]
    for x0, x1, y0, y1 in zip(xs, xs[1:], ys, ys[1:]):
        if x <= x1:
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    return ys[-1]


def dryden_low_altitude(w20: float, alt_m: float):
    """MIL-F-8785C low-altitude Dryden (sigma_u, sigma_w in m/s; L_u, L_w in m) at alt_m above ground."""
    h = min(max(alt_m / FT, 10.0), 1000.0)
    a = 0.177 + 0.000823 * h
    sigma_w = 0.1 * w20
    return sigma_w / a ** 0.4, sigma_w, h / a ** 1.2 * FT, h * FT


class _Lag:
    """Unit-variance first-order Gauss-Markov state x1 and its second lag x2 (see module docstring)."""

    __slots__ = ("x1", "x2")

    def __init__(self, rng: random.Random):
        self.x1 = rng.gauss(0.0, 1.0)
        self.x2 = 0.5 * self.x1 + 0.5 * rng.gauss(0.0, 1.0)   # var 1/2, cov(x1, x2) = 1/2

    def advance(self, phi: float, noise: float) -> None:
        x1 = phi * self.x1 + math.sqrt(1.0 - phi * phi) * noise
        self.x2 = phi * self.x2 + (1.0 - phi) * 0.5 * (self.x1 + x1)
        self.x1 = x1

    def dryden_v(self) -> float:
        """Unit-variance Dryden v/w output."""
        return (SQRT3 * self.x1 + (1.0 - SQRT3) * self.x2) / math.sqrt(2.0)


class Environment:
    """Wind field of one run; see the module docstring for models and cfg keys."""

    def __init__(self, cfg: dict | None = None, seed: int = 0):
        cfg = dict(cfg or {})
        unknown = set(cfg) - _KEYS
        if unknown:
            raise ValueError(f"environment: unknown keys {sorted(unknown)} (known: {sorted(_KEYS)})")
        self.set_mean_wind(float(cfg.get("wind_speed", 0.0)), float(cfg.get("wind_dir_deg", 0.0)))
        self.z0 = self._parse_shear(cfg.get("shear"))
        self.gust = self._parse_gust(cfg.get("gust"))
        self._gust_x, self._gust_t = 0.0, None
        self.w20, self.probability = self._parse_turbulence(cfg.get("turbulence"))
        self._rng = rng = random.Random(f"{seed}/turbulence")
        self._u, self._v, self._w = _Lag(rng), _Lag(rng), _Lag(rng)
        self._t = None
        self._turb = (0.0, 0.0, 0.0)

    def set_mean_wind(self, speed: float, dir_deg: float) -> None:
        """Set the steady wind (m/s, blowing FROM dir_deg); turbulence axes follow it."""
        if speed < 0:
            raise ValueError(f"environment: wind_speed must be >= 0, got {speed}")
        self.wind_speed, self.wind_dir_deg = speed, dir_deg
        frm = math.radians(dir_deg)
        # Blowing FROM direction frm means the air moves towards frm + 180 deg.
        self._axis = (-math.cos(frm), -math.sin(frm))
        self.mean = (speed * self._axis[0], speed * self._axis[1], 0.0)

    @staticmethod
    def _parse_shear(shear) -> float | None:
        if not shear:
            return None
        if set(shear) != {"z0_m"} or not 0.0 < float(shear["z0_m"]) < SHEAR_REF_M:
            raise ValueError(f"environment: shear must be {{z0_m: 0 < length < {SHEAR_REF_M:.3f} m}}, got {shear!r}")
        return float(shear["z0_m"])

    @staticmethod
    def _parse_gust(gust):
        if not gust:
            return None
        unknown = set(gust) - {"amplitude", "length_m", "start_s", "convected_by"}
        if unknown:
            raise ValueError(f"environment: gust: unknown keys {sorted(unknown)}")
        amp = _floats(gust, "amplitude", 3)
        length = float(gust.get("length_m", 10.0))
        if length <= 0:
            raise ValueError(f"environment: gust length_m must be > 0, got {length}")
        by = gust.get("convected_by", "wind")
        if by not in ("wind", "airspeed"):
            raise ValueError(f"environment: gust convected_by must be 'wind' or 'airspeed', got {by!r}")
        return amp, length, float(gust.get("start_s", 0.0)), by == "airspeed"

    @staticmethod
    def _parse_turbulence(turb) -> tuple[float, str | None]:
        if not turb:
            return 0.0, None
        probability = turb.get("probability")
        if not {"w20"} <= set(turb) <= {"w20", "probability"} or float(turb["w20"]) < 0 or (
                probability is not None and probability not in HIGH_SIGMA_FT_S):
            raise ValueError(f"environment: turbulence must be {{w20: speed >= 0[, probability: one of "
                             f"{', '.join(HIGH_SIGMA_FT_S)}]}}, got {turb!r}")
        return float(turb["w20"]), probability

    def gust_ned(self, t: float, airspeed: float | None = None):
        """The 1-cosine gust velocity at time t (NED, m/s)."""
        if self.gust is None:
            return (0.0, 0.0, 0.0)
        amp, length, start, by_airspeed = self.gust
        if by_airspeed:
            last = self._gust_t
            if last is None or t > last:              # once per later call: the distance flown since t0
                if last is not None and t > start:
                    self._gust_x += (airspeed or 0.0) * (t - max(last, start))
                self._gust_t = t
            x = self._gust_x if t >= start else -1.0
        else:
            x = max(self.wind_speed, GUST_MIN_CONVECTION) * (t - start)
        k = gust_profile(x, length)
        return (amp[0] * k, amp[1] * k, amp[2] * k)

    def mean_ned(self, height_m: float):
        """The steady wind at ``height_m`` above ground (NED, m/s): constant, or the shear's profile."""
        if self.z0 is None:
            return self.mean
        k = math.log(height_m / self.z0) / math.log(SHEAR_REF_M / self.z0) if height_m > self.z0 else 0.0
        return (self.mean[0] * k, self.mean[1] * k, 0.0)

    def turbulence_ned(self, t: float, alt_m: float, airspeed: float | None = None):
        """Dryden turbulence at time t, NED m/s; a call at a later t than the last advances the filters."""
        if not self.w20:
            return (0.0, 0.0, 0.0)
        if self._t is None or t > self._t:
            su, sw, lu, lw = dryden(self.w20, alt_m, self.probability)
            if self._t is not None:
                speed = max(self.wind_speed if airspeed is None else airspeed, TURB_MIN_SPEED)
                dx = (t - self._t) * speed
                phi_uv = math.exp(-dx / lu)
                gauss = self._rng.gauss
                self._u.advance(phi_uv, gauss(0.0, 1.0))
                self._v.advance(phi_uv, gauss(0.0, 1.0))
                self._w.advance(math.exp(-dx / lw), gauss(0.0, 1.0))
            self._t = t
            # u along the mean wind, v horizontal to its right, w down -> NED
            u, v = su * self._u.x1, su * self._v.dryden_v()
            cn, ce = self._axis
            self._turb = (cn * u - ce * v, ce * u + cn * v, sw * self._w.dryden_v())
        return self._turb

    def wind_ned(self, t: float, pos_ned, airspeed: float | None = None):
        """Total wind (mean + gust + turbulence) at time t and position pos_ned, NED m/s."""
        if self.gust is None and not self.w20 and self.z0 is None:
            return self.mean
        gn, ge, gd = self.gust_ned(t, airspeed)
        tn, te, td = self.turbulence_ned(t, -pos_ned[2], airspeed)
        mn, me, md = self.mean_ned(-pos_ned[2])
        return (mn + gn + tn, me + ge + te, md + gd + td)
