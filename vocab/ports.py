"""The UDP/TCP ports of a SITL instance N: PX4's numbers where a client looks for them.

PX4 SITL's own numbers (ROMFS init.d-posix/px4-rc.mavlink and the simulator
API) where QGroundControl, MAVSDK and MAVProxy look for them: the simulator
on TCP 4560 + N, MAVSDK's API link on UDP 14540 + N, and every vehicle's
ground-station traffic on UDP 14550, where one QGroundControl sees the
whole fleet.

PX4 shifts the API port by N for N 0..9 only: 14540 + 10 is 14550, the
shared ground-station port, and every further shift lands on another
instance's port (the clash reported on #3: instance N's API port was
instance N+10's ground-station port). Here each kind of port owns a block
of 1000 numbers, so **every port of every instance 0..999 is distinct**
(tests/test_instances.py checks all of them):

=========== ===== ================= ===================================================
port         proto N 0..9          N 10..999
=========== ===== ================= ===================================================
sim          TCP   4560 + N          4560 + N      the PX4 simulator API (FCC is the client)
sim_control  UDP   4660 + N          4660 + N      fault injection, scenario control (JSON)
sim_vision   UDP   5760 + N          5760 + N      the camera's MAVLink to the vision computer
api          UDP   14540 + N (PX4)   13540 + N     where the FCC sends the API link (MAVSDK)
gcs          UDP   15550 + N         15550 + N     where the FCC sends this vehicle's GCS link
gcs_shared   UDP   14550             14550         where every vehicle of a fleet also sends it
local_api    UDP   17570 + N         17570 + N     the FCC's own end of the API link
local_gcs    UDP   18570 + N (PX4)   18570 + N     the FCC's own end of the ground-station link
=========== ===== ================= ===================================================

``gcs(N)`` is a vehicle's own ground-station port, for a tool that talks to
that vehicle alone (``gcs --instance N``); 14550 is the fleet's (``sitl
run`` and ``sitl run --count`` send there too, as PX4 does). PX4's own
local API port, 14580 + N, sits inside the API block from instance 40 on,
so ours is 17570 + N (no client needs it: they answer the source address).
"""
from __future__ import annotations

GCS_SHARED = 14550        # every vehicle's ground-station traffic (QGroundControl listens here)
SIM_TCP = 4560            # the PX4 simulator API: the FCC is the TCP client of the simulator
SIM_CONTROL = 4660        # the simulator's fault-injection and scenario control (JSON over UDP)
SIM_VISION = 5760         # the simulator's camera output to the vision computer (MAVLink)
API = 14540               # the API link, N 0..9 (MAVSDK's default, PX4's)
API_FROM_10 = 13540       # the API link, N 10..999
GCS = 15550               # a vehicle's own ground-station port
LOCAL_API = 17570         # the FCC's own end of the API link
LOCAL_GCS = 18570         # the FCC's own end of the ground-station link
MAX_INSTANCE = 999


def _check(instance: int) -> int:
    if not 0 <= instance <= MAX_INSTANCE:
        raise ValueError(f"instance {instance}: the port scheme covers 0..{MAX_INSTANCE}")
    return instance


def api(instance: int) -> int:
    """Where the FCC of ``instance`` sends its API link (MAVSDK's udpin port)."""
    return (API if _check(instance) < 10 else API_FROM_10) + instance


def gcs(instance: int) -> int:
    """Where the FCC of ``instance`` sends its own ground-station link."""
    return GCS + _check(instance)


def sim(instance: int) -> int:
    return SIM_TCP + _check(instance)


def sim_control(instance: int) -> int:
    return SIM_CONTROL + _check(instance)


def sim_vision(instance: int) -> int:
    return SIM_VISION + _check(instance)


def local_api(instance: int) -> int:
    return LOCAL_API + _check(instance)


def local_gcs(instance: int) -> int:
    return LOCAL_GCS + _check(instance)


def udp_ports(instance: int) -> tuple[int, ...]:
    """Every UDP port instance ``instance`` binds or sends to, but the shared one."""
    return (sim_control(instance), sim_vision(instance), api(instance), gcs(instance), local_api(instance),
            local_gcs(instance))
