"""Marker state from camera detections: geolocation plus a Kalman filter.

The vision computer of seed 004 section 4.2 "estimates a position vector
relative to the marker and marker velocity vector through a geolocation
algorithm and Kalman filter" (details in the seed's ref. [29], not in the
text). Our rebuild, per NED axis:

- geolocation: a detection r (marker minus vehicle, NED) taken at time t
  becomes an absolute marker position z = p_vehicle(t) + r, with the
  vehicle's own position estimate at the detection time;
- Kalman filter on x = (p, v, a) of the marker, constant acceleration with
  white jerk of density ``q`` (a platform on a curve has a slowly turning
  centripetal acceleration; on a straight line a stays ~0):

      F = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]],  H = [1, 0, 0]
      Q = q [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]]

  and measurement variance ``sigma^2`` per detection (the camera's range-
  dependent noise; see sim_bridge/world.py). The marker rides a ground
  vehicle on level ground (our assumption), so the down axis is a random
  walk of the position alone (density ``q_down``): extrapolating a noisy
  vertical velocity or acceleration through a gap in the detections (the
  last metre before touchdown, where the camera loses the marker) would send
  the vehicle the wrong way.

r_mark|cur = p_marker - p_vehicle(now) and V_mark = v_marker are what the
landing law (Eq. 32) needs; a_marker is for its optional feed-forward. Dropouts and the marker leaving the field of
view are only missing updates: the filter predicts through them.
"""
from __future__ import annotations

import numpy as np


class MarkerFilter:
    """Three independent Kalman filters: constant acceleration on N and E, a position random walk on D."""

    def __init__(self, q: float = 0.02, q_down: float = 0.01, sigma0: float = 0.02, sigma_range: float = 0.01):
        self.q, self.q_down = q, q_down
        self.sigma0, self.sigma_range = sigma0, sigma_range
        self.x = None                      # (3, 3): position, velocity, acceleration per axis
        self.P = None                      # (3, 3, 3)
        self.t = None
        self.updates = 0

    @property
    def ready(self) -> bool:
        return self.updates >= 3

    def predict(self, t: float) -> None:
        if self.x is None or t <= self.t:
            return
        dt = t - self.t
        F = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        Q = self.q * np.array([[dt ** 5 / 20, dt ** 4 / 8, dt ** 3 / 6],
                               [dt ** 4 / 8, dt ** 3 / 3, dt ** 2 / 2],
                               [dt ** 3 / 6, dt ** 2 / 2, dt]])
        self.x = self.x @ F.T
        self.P = F @ self.P @ F.T + Q
        self.x[2, 1:] = 0.0
        self.P[2] = np.diag([self.P[2, 0, 0] - Q[0, 0] + self.q_down * dt, 0.0, 0.0])
        self.t = t

    def update(self, t: float, marker_ned, range_m: float) -> None:
        """A geolocated detection (absolute marker position, NED) taken at ``t``
        from ``range_m`` away (sets its noise)."""
        z = np.asarray(marker_ned, dtype=float)
        if self.x is None:
            self.x = np.stack([z, np.zeros(3), np.zeros(3)], axis=1)
            self.P = np.tile(np.diag([0.1, 4.0, 1.0]), (3, 1, 1))
            self.P[2] = np.diag([0.1, 0.0, 0.0])
            self.t = t
            self.updates = 1
            return
        self.predict(t)
        r = (self.sigma0 + self.sigma_range * range_m) ** 2
        s = self.P[:, 0, 0] + r
        k = self.P[:, :, 0] / s[:, None]                   # (3, 3): gain per axis
        self.x = self.x + k * (z - self.x[:, 0])[:, None]
        self.P = self.P - k[:, :, None] * self.P[:, 0, :][:, None, :]
        self.updates += 1

    def state(self, t: float):
        """(position, velocity, acceleration) of the marker extrapolated to ``t`` (NED)."""
        dt = t - self.t
        p, v, a = self.x[:, 0], self.x[:, 1], self.x[:, 2]
        return p + dt * v + 0.5 * dt * dt * a, v + dt * a, a.copy()
