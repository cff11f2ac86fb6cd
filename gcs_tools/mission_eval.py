"""How well a mission was flown, from ground truth.

The planned path is the mission's NAV items placed in the simulator's NED
frame (its home and spherical model). For every truth sample between the
mission start and its end, the horizontal cross-track error is the distance
to the path near the vehicle: the leg being flown (from the last item
reached to the next) or the leg just finished, so the inside of a corner
counts against the arc, not against the line it is leaving. The expected
order of MISSION_ITEM_REACHED follows the items, DO_JUMP repeats included.
"""
from __future__ import annotations

import math
import os

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from vocab.mission_items import FRAME_LOCAL_NED  # noqa: E402
from vocab.geodesy import DEFAULT_HOME, geodetic_to_ned  # noqa: E402

C = mavlink
NAV_WITH_POSITION = (C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_TIME, C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TURNS,
                     C.MAV_CMD_NAV_LAND, C.MAV_CMD_NAV_TAKEOFF)


def expected_reached(items) -> list[int]:
    """Item sequence numbers in the order the navigator reports them reached."""
    out, jumps, seq = [], {}, 0
    while seq < len(items) and len(out) < 10_000:
        item = items[seq]
        out.append(seq)
        if item.command == C.MAV_CMD_DO_JUMP:
            done = jumps.get(seq, 0)
            if item.param2 < 0 or done < item.param2:
                jumps[seq] = done + 1
                seq = int(item.param1)
                continue
        if item.command == C.MAV_CMD_NAV_RETURN_TO_LAUNCH or item.command == C.MAV_CMD_NAV_LAND:
            return out
        seq += 1
    return out


def planned_points(items, start_ne, home=DEFAULT_HOME) -> dict[int, tuple[float, float]]:
    """Horizontal NED point (truth frame) of each NAV item; items at 'here'
    (lat = lon = 0) take the previous point; RTL goes to the start."""
    points, last = {}, tuple(start_ne)
    for item in items:
        if item.command == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            last = tuple(start_ne)
        elif item.command in NAV_WITH_POSITION:
            if item.frame == FRAME_LOCAL_NED:
                last = (item.x * 1e-4, item.y * 1e-4)
            elif item.x or item.y:
                n, e, _ = geodetic_to_ned(home, item.x * 1e-7, item.y * 1e-7, home[2])
                last = (n, e)
        else:
            continue
        points[item.seq] = last
    return points


def _segment_distance(p, a, b) -> float:
    ax, ay = b[0] - a[0], b[1] - a[1]
    length2 = ax * ax + ay * ay
    k = 0.0 if length2 < 1e-9 else max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / length2))
    return math.hypot(p[0] - a[0] - k * ax, p[1] - a[1] - k * ay)


def _legs_in_time(reached, points, start_ne):
    """(t_from, leg, previous leg) for each stretch between the NAV items
    actually reached, in the order they were (DO_JUMP loops included)."""
    stretches, prev_point, prev_leg, t_from = [], tuple(start_ne), None, -math.inf
    nav = [(t, seq) for t, seq in reached if seq in points]
    for t, seq in nav:
        leg = (prev_point, points[seq])
        stretches.append((t_from, leg, prev_leg))
        prev_point, prev_leg, t_from = points[seq], leg, t
    stretches.append((t_from, (prev_point, prev_point), prev_leg))
    return stretches


def cross_track(truth, t0: float, t1: float, items, reached, start_ne) -> dict:
    points = planned_points(items, start_ne)
    stretches = _legs_in_time(reached, points, start_ne)
    t, pos = truth["t"], truth["pos"]
    sel = np.flatnonzero((t >= t0) & (t <= t1))
    errors = []
    k = 0
    for i in sel:
        while k + 1 < len(stretches) and t[i] >= stretches[k + 1][0]:
            k += 1
        _, leg, prev = stretches[k]
        p = (pos[i, 0], pos[i, 1])
        d = _segment_distance(p, *leg)
        if prev is not None:
            d = min(d, _segment_distance(p, *prev))
        errors.append(d)
    e = np.array(errors) if errors else np.zeros(1)
    worst = int(np.argmax(e))
    return {"max_cross_track_m": float(e.max()), "rms_cross_track_m": float(np.sqrt(np.mean(e ** 2))),
            "max_cross_track_at_s": float(t[sel[worst]]) if errors else 0.0}


def land_point(items, start_ne):
    """Where the mission means to touch down: its LAND item, or home for RTL."""
    points = planned_points(items, start_ne)
    for seq in reversed(expected_reached(items)):
        if items[seq].command == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return tuple(start_ne)
        if items[seq].command == C.MAV_CMD_NAV_LAND:
            return points[seq]
    return None


def evaluate(truth, items, rec, origin) -> dict:
    start = (float(origin[0]), float(origin[1]))
    reached = [seq for _, seq in rec.reached]
    out = {"reached": reached, "expected_reached": expected_reached(items)}
    out["reached_in_order"] = reached == out["expected_reached"]
    out["jumps"] = {str(i.seq): reached.count(i.seq) - 1 for i in items if i.command == C.MAV_CMD_DO_JUMP}
    if "mission_start" in rec.phases and "mission_end" in rec.phases:
        out.update(cross_track(truth, rec.phases["mission_start"], rec.phases["mission_end"], items,
                               rec.reached, start))
    target = land_point(items, start)
    if target is not None and "disarmed" in rec.phases:
        t = truth["t"]
        end = truth["pos"][np.searchsorted(t, rec.phases["disarmed"]).clip(0, len(t) - 1)]
        out["land_error_m"] = float(math.hypot(end[0] - target[0], end[1] - target[1]))
    if target is not None:
        out.update(runway_touchdown(truth, target))
    return out


def runway_touchdown(truth, aim, run_speed: float = 10.0, flight_s: float = 30.0) -> dict:
    """A runway landing judged as ArduPlane and PX4 users judge one: for a vehicle that took off with
    a ground run (on its wheels above ``run_speed`` m/s), its first wheel contact after ``flight_s``
    in the air -- how far past the aim point ``aim`` (north, east) along the take-off run's line, how
    far off that line, the sink rate and when. {} for a vehicle that took off vertically."""
    t, p, v, ground = truth["t"], truth["pos"], truth["vel"], truth["on_ground"]
    speed = np.hypot(v[:, 0], v[:, 1])
    if not len(t) or not (ground & (speed > run_speed)).any() or ground.all():
        return {}
    start, liftoff = int(np.argmax(ground & (speed > 1.0))), int(np.argmax(~ground))
    line = p[liftoff, :2] - p[start, :2]
    if np.hypot(*line) < 1.0:
        return {}
    line = line / np.hypot(*line)
    after = (t > t[liftoff] + flight_s) & ground
    if not after.any():
        return {}
    i = int(np.argmax(after))
    rel = p[i, :2] - np.asarray(aim)
    touchdowns = np.asarray(truth["touchdowns"], dtype=float).reshape(-1, 2)
    sink = touchdowns[np.argmin(np.abs(touchdowns[:, 0] - t[i])), 1] if len(touchdowns) else math.nan
    return {"runway_past_aim_m": float(rel @ line),
            "runway_off_centreline_m": float(rel[1] * line[0] - rel[0] * line[1]),     # right of the line +
            "runway_sink_mps": float(sink), "runway_touchdown_s": float(t[i])}


def max_tilt_deg(truth) -> float:
    """The largest tilt from level (deg) in a truth log, from roll and pitch."""
    roll, pitch = truth["euler"][:, 0], truth["euler"][:, 1]
    tilt = np.degrees(np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0)))
    return float(tilt.max()) if len(tilt) else 0.0


def _signed_distance(p, a, b):
    """Signed distance of points ``p`` (N x 2) from the line a -> b, positive to its right."""
    d = np.asarray(b, float) - np.asarray(a, float)
    d /= np.hypot(*d) or 1.0
    rel = p - np.asarray(a, float)
    return rel[:, 1] * d[0] - rel[:, 0] * d[1]


def _stats(prefix: str, e) -> dict:
    e = np.abs(np.asarray(e, float))
    return {f"{prefix}_rms": float(np.sqrt(np.mean(e * e))), f"{prefix}_max": float(e.max())} if len(e) else {}


def wing_flight(truth, items, reached, speed: float | None = None) -> dict:
    """A hand-launched, belly-landed wing's mission judged from ground truth (seed 002's flight):

    - on the legs from the end of the take-off (its item reached) to the last waypoint: the
      cross-track error from the planned leg flown (the climb-out's leg from the launch point),
      the height error from each leg's altitude above the launch point (the mission's relative
      altitudes: home is where it was armed, in the hand), the airspeed error from ``speed`` (if given);
    - the loiters' radius error (distance from the centre less the radius) while circling, from the
      first time within 10 % of the radius;
    - the largest bank from the throw to the touchdown (``bank_max_deg``);
    - the belly landing: the first ground contact after the launch -- its distance from the
      LAND item's point (and along and across the approach: positive past the aim, right of the
      line), the sink rate, and how far it slid until it stopped.

    ``reached``: [(sim s, seq)] of MISSION_ITEM_REACHED. Keys absent where the flight has no such part."""
    t, p = truth["t"], truth["pos"]
    start = p[0, :2]
    launch_down = p[0, 2]
    points = planned_points(items, tuple(start))
    when = {seq: s for s, seq in reached}
    out = {}
    legs = [(when[prev], when[seq], points[prev], points[seq], items[seq].z)
            for prev, seq in zip(sorted(points), sorted(points)[1:])
            if prev in when and seq in when and items[seq].command == C.MAV_CMD_NAV_WAYPOINT]
    xt, dh, dv = [], [], []
    air = truth["airspeed"] if "airspeed" in truth else np.linalg.norm(truth["vel"], axis=1)
    for t0, t1, a, b, alt in legs:
        sel = (t >= t0) & (t <= t1)
        xt.append(_signed_distance(p[sel, :2], a, b))
        dh.append(-(p[sel, 2] - launch_down) - alt)
        dv.append(air[sel] - (speed or 0.0))
    if legs:
        out.update(_stats("cross_track", np.concatenate(xt)), **_stats("height_err", np.concatenate(dh)))
        if speed:
            out.update(_stats("airspeed_err", np.concatenate(dv)))
    radius = [(when.get(seq - 1), when.get(seq), points[seq], abs(items[seq].param3))
              for seq in points if items[seq].command == C.MAV_CMD_NAV_LOITER_TURNS and items[seq].param3]
    circ = [_on_circle(np.hypot(*(p[(t >= t0) & (t <= t1), :2] - c).T) - r, r) for t0, t1, c, r in radius
            if t0 and t1]
    if circ:
        out.update(_stats("loiter_radius_err", np.concatenate(circ)))
    out.update(_belly_touchdown(truth, items, points))
    end = out.get("touchdown_s", t[-1])
    airborne = (t > t[np.argmax(np.linalg.norm(truth["vel"], axis=1) > 1.0)]) & (t < end)
    if airborne.any():
        out["bank_max_deg"] = float(np.degrees(np.abs(truth["euler"][airborne, 0])).max())
    return out


def _on_circle(err, radius: float):
    """The radius errors from the first time within 10 % of the radius on (the way onto the circle left out)."""
    near = np.flatnonzero(np.abs(err) < 0.1 * radius)
    return err[near[0]:] if len(near) else err[:0]


def _belly_touchdown(truth, items, points) -> dict:
    land = [seq for seq in points if items[seq].command == C.MAV_CMD_NAV_LAND]
    touchdowns = np.asarray(truth["touchdowns"], dtype=float).reshape(-1, 2)
    if not land or not len(touchdowns):
        return {}
    t, p, v = truth["t"], truth["pos"], truth["vel"]
    seq = land[-1]
    aim, before = np.asarray(points[seq]), np.asarray(points[max(s for s in points if s < seq)])
    td_t, sink = touchdowns[0]               # a hand-launched wing's first contact is its landing
    i = min(int(np.searchsorted(t, td_t)), len(t) - 1)
    moving = np.flatnonzero((t > td_t) & (np.hypot(v[:, 0], v[:, 1]) > 0.05))
    stop = moving[-1] + 1 if len(moving) else i
    stop = min(stop, len(t) - 1)
    line = (aim - before) / (np.hypot(*(aim - before)) or 1.0)
    rel = p[i, :2] - aim
    return {"touchdown_from_aim_m": float(np.hypot(*rel)), "touchdown_past_aim_m": float(rel @ line),
            "touchdown_off_line_m": float(rel[1] * line[0] - rel[0] * line[1]), "touchdown_sink_mps": float(sink),
            "touchdown_s": float(td_t), "slide_m": float(np.hypot(*(p[stop, :2] - p[i, :2]))),
            "stop_from_aim_m": float(np.hypot(*(p[stop, :2] - aim)))}
