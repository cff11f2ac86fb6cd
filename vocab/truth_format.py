"""The simulator's streamed truth log (sim_bridge/truth_log.py writes it, gcs_tools/flight_log.py
reads it): ULog topic ``truth``'s fields, grouped as truth.npz's arrays are."""
from __future__ import annotations

TOPIC = "truth"
GROUPS = {"pos": ("n", "e", "d"), "vel": ("vn", "ve", "vd"), "quat": ("qw", "qx", "qy", "qz"),
          "wind": ("wn", "we", "wd"), "accel": ("an", "ae", "ad")}
SCALARS = ("on_ground", "battery_v", "battery_a", "battery_soc", "airspeed")
FIELDS = GROUPS["pos"] + GROUPS["vel"] + GROUPS["quat"] + SCALARS + GROUPS["wind"] + GROUPS["accel"]
