"""DO_SYSID (MAV_CMD_USER_1, ours): how its parameters name the axis and the signal (fcc/control/sysid.py)."""
from __future__ import annotations

AXES = {1: "roll", 2: "pitch", 3: "yaw", 4: "thrust"}       # param1 (0: stop)
SIGNALS = {0: "chirp", 1: "doublets", 2: "3-2-1-1"}         # param2
