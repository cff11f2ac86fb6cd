"""Landing on a moving platform: the vision computer's guidance (seed 004 section 4.2).

The companion computer receives camera detections of the marker
(LANDING_TARGET, relative position NED, from the simulator standing in for
camera + image processing), estimates the marker's position and velocity
(companion.marker_filter) and streams the FCC an acceleration command by
Eq. 32 as SET_POSITION_TARGET_LOCAL_NED (acceleration only) in OFFBOARD:

    V_cmd = V_mark + K_P r_mark|cur + K_D r_dot_mark|cur                (32)
    A_cmd = K_A (V_cmd - V_cur)

with r = marker - vehicle and r_dot = V_mark - V_cur. With the FL loop as 1,
r'' + K_A (1 + K_D) r' + K_A K_P r = a_mark: omega_n^2 = K_A K_P.

The vertical axis and the phases are our own (the seed shows the descent,
not its logic):

- track: the vertical part of Eq. 32 holds approach_height above the
  marker, ``K_pz (r_z - approach_height)`` limited to [-V_UP_MAX,
  descent_speed], until the horizontal error and relative speed stay below
  align_radius / align_speed for align_time;
- descend: V_cmd,z = V_mark,z + descent_speed: the vehicle sinks onto the
  deck at a constant speed relative to it and keeps pushing down after
  contact, so the FL integrator winds the throttle down and the FCC's land
  detector sees the landing; back to track if the error exceeds
  abort_radius;
- touchdown: once the FCC reports the vehicle landed (EXTENDED_SYS_STATE),
  or the companion sees it resting on the deck for a second (a controller
  whose throttle does not wind down there, the FF-PID baseline, never looks
  landed to the FCC), the companion disarms it (forced in the second case).

Two additions of ours, both documented choices: once within commit_height
of the deck the descent is no longer aborted (near the deck the estimate's
noise and a vehicle sliding on a turning deck would otherwise send it back
up); and ``k_ff`` (default 0: pure Eq. 32) adds k_ff * a_mark, the marker's
estimated acceleration, to A_cmd -- on a curve the centripetal acceleration
otherwise leaves a lag of a_mark / (K_A K_P). The horizontal command is
limited to ``a_max``. Yaw is held at 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

V_UP_MAX = 1.5      # m/s, climb limit of the vertical channel


@dataclass
class LandingGains:
    """Defaults chosen (the seed gives no numbers): with the FL loop as
    3/(s + 3) and 40 ms of telemetry + command delay, r's characteristic
    polynomial s^2 (s + 3) + 3 K_A ((1 + K_D) s + K_P) has its slowest
    complex pair at zeta 0.47, omega 2.0 rad/s (K_A 2, K_P 0.8, K_D 0: 0.39,
    a visible 3 s oscillation)."""
    k_a: float = 1.5
    k_p: float = 0.8
    k_d: float = 0.3
    k_pz: float = 0.8
    approach_height: float = 3.0
    descent_speed: float = 0.5
    align_radius: float = 0.25
    align_speed: float = 0.3
    align_time: float = 1.0
    abort_radius: float = 0.8
    commit_height: float = 0.5
    k_ff: float = 0.0
    a_max: float = 4.0


class LandingLaw:
    """Eq. 32 with the phase logic above; ``command`` once per control step."""

    def __init__(self, gains: LandingGains):
        self.g = gains
        self.phase = "track"
        self._aligned_since = None

    def command(self, t: float, r, v_mark, v_cur, a_mark=(0.0, 0.0, 0.0)):
        """(A_cmd, V_cmd), NED arrays, from the relative position r, the marker
        velocity and acceleration and the vehicle's velocity."""
        g = self.g
        r, v_mark, v_cur, a_mark = (np.asarray(x, dtype=float) for x in (r, v_mark, v_cur, a_mark))
        r_dot = v_mark - v_cur
        self._advance_phase(t, r, r_dot)
        v_cmd = v_mark + g.k_p * r + g.k_d * r_dot
        if self.phase == "track":
            v_cmd[2] = v_mark[2] + min(max(g.k_pz * (r[2] - g.approach_height), -V_UP_MAX), g.descent_speed)
        else:
            v_cmd[2] = v_mark[2] + g.descent_speed
        a_cmd = g.k_a * (v_cmd - v_cur) + g.k_ff * a_mark
        h = math.hypot(a_cmd[0], a_cmd[1])
        if h > g.a_max:
            a_cmd[:2] *= g.a_max / h
        return a_cmd, v_cmd

    def _advance_phase(self, t, r, r_dot) -> None:
        g = self.g
        err, speed = math.hypot(r[0], r[1]), math.hypot(r_dot[0], r_dot[1])
        if self.phase == "descend":
            if err > g.abort_radius and r[2] > g.commit_height:
                self.phase, self._aligned_since = "track", None
            return
        if err < g.align_radius and speed < g.align_speed:
            if self._aligned_since is None:
                self._aligned_since = t
            if t - self._aligned_since >= g.align_time:
                self.phase = "descend"
        else:
            self._aligned_since = None
