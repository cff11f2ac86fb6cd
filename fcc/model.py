"""The FCC's model of the vehicle's translational dynamics (seed 004, Eq. 1-4).

    a_lon  = -C_thr*u_thr*cos(phi)*sin(theta) - C_lon*v_lon,air        (2)
    a_lat  =  C_thr*u_thr*sin(phi)            - C_lat*v_lat,air        (3)
    a_down = -C_thr*u_thr*cos(phi)*cos(theta) + g - C_down*v_down      (4)

in the lon/lat/down frame (NED rotated by yaw). The constants are what the
FCC *believes* (identified, Appendix B), not the simulator's truth: they are
parameters. ``u_thr`` is the collective throttle after the mixer's thrust
linearisation, so total thrust is proportional to it (assumption b).
"""
from __future__ import annotations

import math

from vocab.params import Param

G = 9.80665

PARAMS = (
    Param("MDL_C_THR", 18.85, 1.0, 100.0,
          "Thrust constant C_thr (m/s^2 per unit throttle); C_thr = g/u_thr,hover (App. B). "
          "Default: 4 x 7.07 N / 1.5 kg for the Iris-like quad."),
    Param("MDL_C_LON", 0.2313, 0.0, 5.0, "Longitudinal drag constant C_lon (1/s), Table 8"),
    Param("MDL_C_LAT", 0.2313, 0.0, 5.0, "Lateral drag constant C_lat (1/s), Table 8 (symmetry: = C_lon)"),
    Param("MDL_C_DOWN", 0.1166, 0.0, 5.0, "Vertical drag constant C_down (1/s), Table 8"),
)


def thrust_accel(c_thr: float, u_thr: float, roll: float, pitch: float):
    """Thrust part of Eq. 2-4: (lon, lat, down) specific thrust in m/s^2."""
    t = c_thr * u_thr
    cr = math.cos(roll)
    return (-t * cr * math.sin(pitch), t * math.sin(roll), -t * cr * math.cos(pitch))


def ned_to_lld(x: float, y: float, yaw: float):
    """Rotate a horizontal NED vector into the lon/lat frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * x + s * y, -s * x + c * y)


def lld_to_ned(lon: float, lat: float, yaw: float):
    """Rotate a horizontal lon/lat vector into NED."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * lon - s * lat, s * lon + c * lat)
