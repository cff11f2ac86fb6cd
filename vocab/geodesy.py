"""Geodetic positions and the local NED frame about a home: one model for every program.

A sphere of radius 6378137 m (WGS-84's equatorial radius) linearised at the
home point, as PX4 SITL's simulators place their vehicles: the simulator
turns its NED truth into GPS fixes with it, the FCC turns fixes and mission
items back into its local frame, and the tools place mission items in the
simulator's frame to judge a flight. Longitudes wrap at the date line; away
from it the values are not touched (bit for bit what the formula gives).
"""
from __future__ import annotations

import math

DEFAULT_HOME = (47.397742, 8.545594, 488.0)   # PX4 SITL default home (Zurich): lat, lon deg, alt m AMSL
EARTH_RADIUS = 6378137.0                      # m, WGS-84 equatorial radius used as a sphere


def wrap_lon(deg: float) -> float:
    """A longitude or longitude difference in [-180, 180) degrees."""
    return deg if -180.0 <= deg < 180.0 else (deg + 180.0) % 360.0 - 180.0


def ned_to_geodetic(home, n: float, e: float, d: float):
    """(lat_deg, lon_deg, alt_m) of a NED offset (m) from ``home`` (lat, lon, alt)."""
    lat0, lon0, alt0 = home
    return (lat0 + math.degrees(n / EARTH_RADIUS),
            wrap_lon(lon0 + math.degrees(e / (EARTH_RADIUS * math.cos(math.radians(lat0))))), alt0 - d)


def geodetic_to_ned(home, lat_deg: float, lon_deg: float, alt_m: float):
    """Inverse of :func:`ned_to_geodetic`: the NED offset (m) of a geodetic point from ``home``."""
    lat0, lon0, alt0 = home
    return (math.radians(lat_deg - lat0) * EARTH_RADIUS,
            math.radians(wrap_lon(lon_deg - lon0)) * EARTH_RADIUS * math.cos(math.radians(lat0)), alt0 - alt_m)
