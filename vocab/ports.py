"""The UDP/TCP ports of a SITL instance: base + instance, PX4's scheme.

PX4 SITL's own numbers (ROMFS init.d-posix/px4-rc.mavlink and the simulator
API), so that QGroundControl, MAVSDK and MAVProxy find us where they find
PX4. One exception to PX4: it sends ground-station traffic to 14550 for
every instance; we send instance N's to 14550 + N.
"""
from __future__ import annotations

SIM_TCP = 4560            # the PX4 simulator API: the FCC is the TCP client of the simulator
GCS = 14550               # where ground-station traffic goes (QGroundControl listens here)
API = 14540               # where the offboard/API link goes (MAVSDK's default)
LOCAL_GCS = 18570         # the FCC's own end of the ground-station link
LOCAL_API = 14580         # the FCC's own end of the API link
SIM_CONTROL = 4660        # the simulator's fault-injection and scenario control (JSON over UDP)
SIM_VISION = 4760         # the simulator's camera output to the vision computer (MAVLink)
