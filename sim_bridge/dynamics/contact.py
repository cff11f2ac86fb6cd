"""Ground contact terms every vehicle class shares (see sim_bridge/dynamics/multirotor.py for the model)."""
from __future__ import annotations

from collections import namedtuple

Touchdown = namedtuple("Touchdown", "time_s v_down")
# A contact surface under the CG point: the NED z the resting CG takes, the horizontal velocity
# (m/s) and acceleration (m/s^2) of the surface at that point, its yaw rate (rad/s, about NED down).
Surface = namedtuple("Surface", "z vn ve an ae yaw_rate")
GROUND = Surface(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
