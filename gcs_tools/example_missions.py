"""The bundled example missions (``missions/*.waypoints`` and ``*.plan``), built from their geometry.

The files are committed data; this module is their source, so the shapes
stay readable and a test checks the files are up to date. Regenerate with
``python -m gcs_tools.example_missions``.

All fly near the simulator's default home (PX4's, Zurich: 47.397742 N,
8.545594 E, 488 m AMSL), positions as north/east offsets from it on the
simulator's spherical earth, NAV items in GLOBAL_RELATIVE_ALT (frame 3,
metres above home), DO_/CONDITION_ items and RTL in frame MISSION (2, as
QGC writes them), yaw NaN (keep the heading), cruise 5 m/s set by
DO_CHANGE_SPEED after takeoff. Takeoff and land items carry their
position, as QGC writes them (lat = lon = 0 would mean 'where the vehicle
is', PX4's convention, but QGC would draw it in the Gulf of Guinea).
"""
from __future__ import annotations

import math
import os
from dataclasses import replace

from gcs_tools import missionfile
from vocab.geodesy import DEFAULT_HOME, ned_to_geodetic
from vocab.mission_items import FRAME_GLOBAL_REL, FRAME_MISSION, MissionItem, mavlink as C

HOME = missionfile.Home(round(DEFAULT_HOME[0] * 1e7), round(DEFAULT_HOME[1] * 1e7), DEFAULT_HOME[2])
CRUISE_M_S = 5.0
SPEED_TYPE_GROUND = 1.0
GRIPPER_ID = 1.0              # MAV_CMD_DO_GRIPPER param1: the autopilot's first gripper
FOLDER = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "missions")
EXTENSIONS = (".waypoints", ".plan")


# -- items --

def takeoff(alt: float) -> MissionItem:
    """Straight up from home (QGC puts the launch point on a takeoff item)."""
    x, y = _position(0.0, 0.0)
    return MissionItem(0, FRAME_GLOBAL_REL, C.MAV_CMD_NAV_TAKEOFF, param4=math.nan, x=x, y=y, z=alt)


def waypoint(north: float, east: float, alt: float) -> MissionItem:
    x, y = _position(north, east)
    return MissionItem(0, FRAME_GLOBAL_REL, C.MAV_CMD_NAV_WAYPOINT, param4=math.nan, x=x, y=y, z=alt)


def loiter(north: float, east: float, alt: float, seconds: float) -> MissionItem:
    x, y = _position(north, east)
    return MissionItem(0, FRAME_GLOBAL_REL, C.MAV_CMD_NAV_LOITER_TIME, param1=seconds, param4=math.nan,
                       x=x, y=y, z=alt)


def loiter_turns(north: float, east: float, alt: float, turns: float, radius: float) -> MissionItem:
    """``turns`` circles of ``radius`` m (clockwise; negative radius: counter-clockwise)."""
    x, y = _position(north, east)
    return MissionItem(0, FRAME_GLOBAL_REL, C.MAV_CMD_NAV_LOITER_TURNS, param1=turns, param3=radius,
                       param4=math.nan, x=x, y=y, z=alt)


def land_start() -> MissionItem:
    """DO_LAND_START: the landing sequence begins here (RTL and LAND jump to it)."""
    return MissionItem(0, FRAME_MISSION, C.MAV_CMD_DO_LAND_START)


def land(north: float, east: float) -> MissionItem:
    x, y = _position(north, east)
    return MissionItem(0, FRAME_GLOBAL_REL, C.MAV_CMD_NAV_LAND, param4=math.nan, x=x, y=y)


def rtl() -> MissionItem:
    return MissionItem(0, FRAME_MISSION, C.MAV_CMD_NAV_RETURN_TO_LAUNCH)


def change_speed(speed: float = CRUISE_M_S) -> MissionItem:
    return MissionItem(0, FRAME_MISSION, C.MAV_CMD_DO_CHANGE_SPEED, param1=SPEED_TYPE_GROUND, param2=speed,
                       param3=-1.0)


def jump(target: int, repeat: int) -> MissionItem:
    return MissionItem(0, FRAME_MISSION, C.MAV_CMD_DO_JUMP, param1=float(target), param2=float(repeat))


def gripper(action: int) -> MissionItem:
    return MissionItem(0, FRAME_MISSION, C.MAV_CMD_DO_GRIPPER, param1=GRIPPER_ID, param2=float(action))


def sysid(axis: int, signal: int, amplitude: float, seconds: float) -> MissionItem:
    """DO_SYSID (MAV_CMD_USER_1, fcc/control/sysid.py): excite one axis at the mixer input."""
    return MissionItem(0, FRAME_MISSION, C.MAV_CMD_USER_1, param1=float(axis), param2=float(signal), param3=amplitude,
                       param4=seconds)


def delay(seconds: float) -> MissionItem:
    return MissionItem(0, FRAME_MISSION, C.MAV_CMD_CONDITION_DELAY, param1=seconds)


def _position(north: float, east: float) -> tuple[int, int]:
    lat, lon, _ = ned_to_geodetic(DEFAULT_HOME, north, east, 0.0)
    return round(lat * 1e7), round(lon * 1e7)


def _numbered(items) -> list:
    return [replace(item, seq=seq) for seq, item in enumerate(items)]


# -- missions --

def square(side: float = 30.0, alt: float = 10.0, offset: float = 10.0) -> list:
    """Take off, fly the four corners of a square (its first corner ``offset``
    m north and east of home), back to the first corner, land there."""
    corners = [(0, 0), (side, 0), (side, side), (0, side)]
    legs = [waypoint(offset + n, offset + e, alt) for n, e in corners + corners[:1]]
    return _numbered([takeoff(alt), change_speed(), *legs, land(offset, offset)])


def survey(passes: int = 5, length: float = 40.0, spacing: float = 8.0, alt: float = 15.0,
           start_north: float = 10.0) -> list:
    """A lawnmower: ``passes`` north-south passes ``spacing`` m apart, then RTL."""
    legs = []
    for i in range(passes):
        ends = (start_north, start_north + length)
        for north in (ends if i % 2 == 0 else ends[::-1]):
            legs.append(waypoint(north, i * spacing, alt))
    return _numbered([takeoff(alt), change_speed(), *legs, rtl()])


def jump_mission(alt: float = 10.0, repeat: int = 2) -> list:
    """A triangle flown 1 + ``repeat`` times: DO_JUMP back to its first waypoint, then land."""
    first = 2                                   # index of the first waypoint below
    corners = [(20.0, 0.0), (20.0, 20.0), (0.0, 20.0)]
    triangle = [waypoint(n, e, alt) for n, e in corners]
    return _numbered([takeoff(alt), change_speed(), *triangle, jump(first, repeat), land(*corners[-1])])


def pick_and_place(alt: float = 10.0, pick_low: float = 0.0625, place_low: float = 0.1875, pick=(15.0, 0.0),
                   distance: float = 20.0, settle_s: float = 3.0, grip_s: float = 1.0) -> list:
    """Seed 004 section 4.3: fly to the pick point, magnet on (DO_GRIPPER
    grab), descend to ``pick_low`` and settle (the object attaches as the
    magnet comes within reach), climb, fly ``distance`` m east, descend to
    ``place_low``, settle, release, climb, RTL. Altitudes are relative to
    home, where the X8 stood on its feet -- the magnet face, 0.20 m below its
    CG (sim_bridge/vehicles/x8.toml) -- so pick_low 0.0625 m puts the magnet
    just above the top of a 0.05 m object (within its reach); place_low
    0.1875 m leaves the object a 0.14 m fall (binary fractions, exact in the
    files)."""
    place = (pick[0], pick[1] + distance)
    grab = [waypoint(*pick, alt), gripper(C.GRIPPER_ACTION_GRAB), loiter(*pick, pick_low, settle_s),
            waypoint(*pick, alt)]
    release = [waypoint(*place, alt), loiter(*place, place_low, settle_s), gripper(C.GRIPPER_ACTION_RELEASE),
               delay(grip_s), waypoint(*place, alt)]
    return _numbered([takeoff(alt), change_speed(), *grab, *release, rtl()])


def identification(alt: float = 20.0, chirp_s: float = 25.0, rate_amp: float = 1 / 64, yaw_amp: float = 0.125,
                   thrust_amp: float = 1 / 32, leg: float = 40.0, speeds=(3.0, 6.0, 9.0)) -> list:
    """Seed 004 section 3.3 steps 1 and 4 as one flight: a chirp on roll,
    pitch, yaw rate and throttle in a hover (the frequencies are the FCC's
    SID_F0_HZ / SID_F1_HZ; the throttle's 1/32 is ~0.5 m/s^2 on the X8), then legs north-south and east-west at each speed with the
    heading held (lateral drag needs sideways flight), a climb to 3x the
    altitude and back (vertical drag: C_down needs v_down spread), RTL. Amplitudes small enough for the X8's rate loop
    (DC gain 1/K_w = 50 rad/s per unit: 1/64 is ~0.8 rad/s; binary fractions
    so that the files hold them exactly)."""
    hover = (0.0, 0.0)
    chirps = [item for axis, amp in ((1, rate_amp), (2, rate_amp), (3, yaw_amp), (4, thrust_amp))
              for item in (sysid(axis, 0, amp, chirp_s), loiter(*hover, alt, chirp_s + 2.0))]
    legs = [item for speed in speeds
            for item in (change_speed(speed), waypoint(leg, 0.0, alt), waypoint(*hover, alt),
                         waypoint(0.0, leg, alt), waypoint(*hover, alt))]
    vertical = [change_speed(), waypoint(*hover, 3 * alt), waypoint(*hover, alt)]
    return _numbered([takeoff(alt), loiter(*hover, alt, 3.0), *chirps, *legs, *vertical, rtl()])


def a37_circuit(alt: float = 250.0, side: float = 3000.0, final: float = 5000.0, radius: float = 1200.0) -> list:
    """The fixed-wing example (the A-37 of seed 001, ``--vehicle a37``): a runway take-off north from
    home to 150 m, four waypoints of a ``side`` m box east of the runway at ``alt``, one clockwise
    turn of ``radius`` m, then the landing sequence: DO_LAND_START, a waypoint ``final`` m south of
    home on the runway's line, and the landing at home (3 deg glide slope, flare, roll-out)."""
    box = [waypoint(side, 0.0, alt), waypoint(side, side, alt), waypoint(0.0, side, alt),
           waypoint(-side, side, alt)]
    return _numbered([takeoff(150.0), *box, loiter_turns(-side, side, alt, 1.0, radius), land_start(),
                      waypoint(-final, 0.0, alt), land(0.0, 0.0)])


MISSIONS = {"square": square, "survey": survey, "jump": jump_mission, "pick_and_place": pick_and_place,
            "identification": identification, "a37_circuit": a37_circuit}


def paths(name: str, folder: str = FOLDER) -> list:
    return [os.path.join(folder, name + ext) for ext in EXTENSIONS]


def write_all(folder: str = FOLDER) -> list:
    """Write every example in both formats; the paths written."""
    written = []
    for name, build in MISSIONS.items():
        for path in paths(name, folder):
            missionfile.write(path, build(), HOME)
            written.append(path)
    return written


if __name__ == "__main__":
    for written_path in write_all():
        print(written_path)
