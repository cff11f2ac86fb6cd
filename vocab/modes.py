"""Flight modes in the PX4 custom_mode encoding (DESIGN.md compatibility rules).

MAVSDK decodes the modes of a MAV_AUTOPILOT_GENERIC autopilot as PX4 modes,
``custom_mode = main << 16 | sub << 24``, so we use PX4's numbers.
"""
from __future__ import annotations

MAIN_MANUAL = 1
MAIN_POSCTL = 3
MAIN_AUTO = 4
MAIN_OFFBOARD = 6

SUB_NONE = 0
SUB_TAKEOFF = 2
SUB_LOITER = 3
SUB_MISSION = 4
SUB_RTL = 5
SUB_LAND = 6
SUB_PARABOLA = 20              # ours (PX4 has no such AUTO sub-mode): seed 003's parabolic flight
SUB_TRACK = 21                 # ours: seed 000's gain-scheduled tracking manoeuvre

NAMES = {
    (MAIN_MANUAL, SUB_NONE): "MANUAL",
    (MAIN_POSCTL, SUB_NONE): "POSCTL",
    (MAIN_AUTO, SUB_TAKEOFF): "TAKEOFF",
    (MAIN_AUTO, SUB_LOITER): "LOITER",
    (MAIN_AUTO, SUB_MISSION): "MISSION",
    (MAIN_AUTO, SUB_RTL): "RTL",
    (MAIN_AUTO, SUB_LAND): "LAND",
    (MAIN_OFFBOARD, SUB_NONE): "OFFBOARD",
    (MAIN_AUTO, SUB_PARABOLA): "PARABOLA",
    (MAIN_AUTO, SUB_TRACK): "TRACK",
}

TAKEOFF = (MAIN_AUTO, SUB_TAKEOFF)
LOITER = (MAIN_AUTO, SUB_LOITER)
LAND = (MAIN_AUTO, SUB_LAND)
RTL = (MAIN_AUTO, SUB_RTL)
MISSION = (MAIN_AUTO, SUB_MISSION)
OFFBOARD = (MAIN_OFFBOARD, SUB_NONE)
PARABOLA = (MAIN_AUTO, SUB_PARABOLA)      # custom_mode = 4 << 16 | 20 << 24 = 0x14040000
TRACK = (MAIN_AUTO, SUB_TRACK)            # custom_mode = 0x15040000


def encode(main: int, sub: int) -> int:
    return (main << 16) | (sub << 24)


def decode(custom_mode: int) -> tuple[int, int]:
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def name(main: int, sub: int) -> str:
    return NAMES.get((main, sub), f"MODE({main}.{sub})")
