"""Scripted flights: what ``sitl fly`` does, phase by phase, on the sim clock.

The script is an ordinary ground station (gcs_tools.simgcs) talking MAVLink
to the FCC: arm, take off, hover, land, wait for the disarm. It records the
sim time of each phase; the accuracy figures come afterwards from the
simulator's ground truth (sitl.summary).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from gcs_tools.simgcs import GcsTimeout, SimClockGcs
from sitl.processes import SitlConfig, SitlProcesses
from sitl.summary import summarise


@dataclass
class HoverPlan:
    takeoff_alt: float = 10.0
    hover_s: float = 20.0
    arm_timeout_s: float = 60.0
    climb_timeout_s: float = 60.0
    land_timeout_s: float = 120.0


@dataclass
class FlightRecord:
    phases: dict = field(default_factory=dict)       # phase -> sim time (s)
    phase_wall: dict = field(default_factory=dict)   # phase -> wall time since start (s)
    events: list = field(default_factory=list)
    reached: list = field(default_factory=list)       # (sim time, seq) of MISSION_ITEM_REACHED
    error: str | None = None
    sys_status: dict | None = None                    # the last SYS_STATUS: present / health bits
    wall_s: float = 0.0
    wall0: float = field(default_factory=time.monotonic)

    def mark(self, phase: str, gcs: SimClockGcs) -> None:
        self.phases[phase] = gcs.sim_s
        self.phase_wall[phase] = time.monotonic() - self.wall0


def fly_hover(gcs: SimClockGcs, plan: HoverPlan, rec: FlightRecord) -> None:
    gcs.wait_heartbeat()
    gcs.arm(plan.arm_timeout_s)
    rec.mark("armed", gcs)
    rec.mark("takeoff", gcs)
    gcs.take_off(plan.takeoff_alt, plan.climb_timeout_s)
    rec.mark("hover_start", gcs)
    gcs.hold(plan.hover_s)
    rec.mark("hover_end", gcs)
    gcs.command_ok(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, float("nan"))
    gcs.wait(lambda: not gcs.armed, plan.land_timeout_s, "landed and disarmed")
    rec.mark("disarmed", gcs)


@dataclass
class TakeoffPlan:
    """Arm and take off (NAV_TAKEOFF): for a fixed-wing, the runway take-off and climb-out; the
    flight ends when the vehicle reports the take-off done (LOITER, in the air). VFR_HUD airspeeds
    are kept in the record (``airspeeds``: (sim s, airspeed, groundspeed))."""
    takeoff_alt: float = 150.0
    arm_timeout_s: float = 60.0
    climb_timeout_s: float = 120.0


def fly_takeoff(gcs: SimClockGcs, plan: TakeoffPlan, rec: FlightRecord) -> None:
    gcs.wait_heartbeat()
    rec.heartbeat_type = gcs.latest["HEARTBEAT"].type
    gcs.arm(plan.arm_timeout_s)
    rec.mark("armed", gcs)
    rec.airspeeds = []
    gcs.on_message = lambda msg: msg.get_type() == "VFR_HUD" and rec.airspeeds.append(
        (gcs.sim_s, msg.airspeed, msg.groundspeed))
    gcs.take_off(plan.takeoff_alt, plan.climb_timeout_s)
    rec.mark("takeoff_done", gcs)


@dataclass
class MissionPlan:
    """Fly a mission file: upload, arm, start, follow to the end."""
    path: str
    items: list
    arm_timeout_s: float = 60.0
    mission_timeout_s: float = 1800.0
    land_timeout_s: float = 120.0


def start_mission(gcs: SimClockGcs, plan: MissionPlan, rec: FlightRecord) -> None:
    """Upload the plan's mission, arm and start it (phases 'armed', 'mission_start')."""
    gcs.wait_heartbeat()
    result = gcs.upload_mission(plan.items)
    if result != mavlink.MAV_MISSION_ACCEPTED:
        raise RuntimeError(f"mission refused: {mavlink.enums['MAV_MISSION_RESULT'][result].name}")
    gcs.arm(plan.arm_timeout_s)
    rec.mark("armed", gcs)
    result = gcs.command_ok(mavlink.MAV_CMD_MISSION_START, 0, 0)
    if result != mavlink.MAV_RESULT_ACCEPTED:
        raise RuntimeError(f"mission start refused (MAV_RESULT {result})")
    rec.mark("mission_start", gcs)


def fly_mission(gcs: SimClockGcs, plan: MissionPlan, rec: FlightRecord) -> None:
    start_mission(gcs, plan, rec)
    last = len(plan.items) - 1
    gcs.wait(lambda: any(seq == last for _, seq in gcs.reached) or not gcs.armed, plan.mission_timeout_s,
             "mission complete")
    rec.mark("mission_end", gcs)
    if gcs.armed and gcs.landed_state != 1:
        gcs.command_ok(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, float("nan"))
    gcs.wait(lambda: not gcs.armed, plan.land_timeout_s, "landed and disarmed")
    rec.mark("disarmed", gcs)
    rec.reached = list(gcs.reached)


def run_flight(cfg: SitlConfig, plan, script=fly_hover, link_down=None) -> dict:
    """Start SITL, fly ``script``, stop everything, return the summary dict.
    ``link_down(sim_s)``: while true the ground station's heartbeat is off."""
    cfg.gcs_on_sim_clock = True
    cfg.speed = 0.0
    rec = FlightRecord()
    gcs = SimClockGcs(cfg.instance, vehicle=cfg.sysid)
    if link_down is not None:
        gcs.link_down = link_down
    procs = SitlProcesses(cfg)
    try:
        with procs:
            script(gcs, plan, rec)
    except (GcsTimeout, RuntimeError) as exc:
        rec.error = str(exc)
    finally:
        rec.wall_s = time.monotonic() - rec.wall0
        rec.events = gcs.statustexts
        status = gcs.latest.get("SYS_STATUS")
        if status is not None:
            rec.sys_status = {"present": status.onboard_control_sensors_present,
                              "health": status.onboard_control_sensors_health}
        gcs.close()
    summary = summarise(procs, plan, rec)
    if rec.error:
        summary["error"] = rec.error
        summary["fcc_log_tail"] = procs.log_tail("fcc.log")
        summary["sim_log_tail"] = procs.log_tail("sim_bridge.log")
    return summary
