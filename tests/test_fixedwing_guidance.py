"""Fixed-wing path following (fcc/fixedwing/guidance.py) flown by the back-stepping cascade on the A-37.

In one process (sitl/experiments/backstepping.py): four 4 km legs of a square at 1000 m and
100 m/s, each left where the turn onto the next begins, then a clockwise loiter of 1 km radius
(45 deg of bank at that speed) about the square's centre. The loiter also found that the
cascade must unwrap the course command before differentiating it: crossing +-180 deg once a lap
threw the radius 25-58 m off (fixed in fcc/fixedwing/backstepping.py; now a steady 7 m inside).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from fcc.fixedwing.backstepping import THEOREM_2
from fcc.fixedwing.guidance import Leg, Orbit, PathFollower, cross_track, passed, turn_lead
from sim_bridge.vehicle import load_vehicle
from sitl.experiments import backstepping as bs

SIDE, ALT, SPEED = 4000.0, 1000.0, 100.0
CORNERS = ((0.0, 0.0), (SIDE, 0.0), (SIDE, SIDE), (0.0, SIDE), (0.0, 0.0))
LEGS = [Leg(a, b, ALT, SPEED) for a, b in zip(CORNERS, CORNERS[1:])]
ORBIT = Orbit((SIDE / 2, SIDE / 2), 1000.0, True, ALT + 100.0, SPEED)


class Mission:
    """The legs in turn, then the loiter; records which path flew when. Each leg is left when its end
    is passed, or with ``anticipate`` where the turn onto the next leg starts (at 45 deg of bank, the
    cascade's 60 deg limit kept in reserve)."""

    def __init__(self, anticipate: bool = True):
        self.follower, self.index, self.log, self.anticipate = PathFollower(), 0, [], anticipate

    def __call__(self, t, state, position):
        while self.index < len(LEGS) and passed(LEGS[self.index], position, self._lead()):
            self.index += 1
        path = LEGS[self.index] if self.index < len(LEGS) else ORBIT
        self.log.append(self.index)
        return self.follower.command(path, position, math.sqrt(sum(v * v for v in state.v_ned)))


    def _lead(self) -> float:
        if not self.anticipate or self.index + 1 >= len(LEGS):
            return 0.0
        return turn_lead(LEGS[self.index], LEGS[self.index + 1], SPEED, math.radians(45.0))


@pytest.fixture(scope="module")
def flight():
    mission = Mission()
    run = bs.fly(load_vehicle("a37"), THEOREM_2, 280.0, profile=mission, start=(SPEED, ALT))
    return run, mission.log[::bs.RECORD_EVERY]


def test_every_leg_is_flown_on_its_line(flight):
    """From 35 % of each leg on the aircraft is within 5 m of the line and 3 m of its height (the
    turn onto it starts early, so it arrives from the inside of the corner and converges)."""
    run, legs = flight
    pos, legs = np.asarray(run.position), np.asarray(legs)
    assert set(legs) >= {0, 1, 2, 3, 4}                     # every leg, then the loiter
    for k, leg in enumerate(LEGS):
        on_leg = [(p, fraction(leg, p)) for p, i in zip(pos, legs) if i == k]
        settled = [p for p, f in on_leg if 0.35 < f < 0.95]
        assert len(settled) > 50, k
        assert max(abs(cross_track(leg, p)) for p in settled) < 5.0, k
        assert max(abs(-p[2] - ALT) for p in settled) < 3.0, k


def fraction(leg: Leg, p) -> float:
    return ((p[0] - leg.a[0]) * (leg.b[0] - leg.a[0]) + (p[1] - leg.a[1]) * (leg.b[1] - leg.a[1])) / SIDE ** 2


@pytest.mark.parametrize("anticipate, overshoot_range", [(False, (500.0, 1000.0)), (True, (-1.0, 10.0))])
def test_turn_anticipation_stops_the_corner_overshoot(anticipate, overshoot_range):
    """Leaving a leg only at its end overshoots the next line by about a turn radius (839 m measured);
    starting the turn R tan(dchi/2) early does not overshoot it at all."""
    mission = Mission(anticipate)
    run = bs.fly(load_vehicle("a37"), THEOREM_2, 75.0, profile=mission, start=(SPEED, ALT))
    legs = mission.log[::bs.RECORD_EVERY]
    beyond = max(-cross_track(LEGS[1], p) for p, i in zip(run.position, legs) if i == 1)   # left of a right turn
    assert overshoot_range[0] < beyond < overshoot_range[1]


def test_the_loiter_holds_its_radius_and_climbs_to_its_height(flight):
    run, legs = flight
    pos = np.asarray(run.position)[np.asarray(legs) == len(LEGS)]
    settled = pos[3 * len(pos) // 4:]                        # the last quarter of the loiter
    radius = np.hypot(settled[:, 0] - ORBIT.centre[0], settled[:, 1] - ORBIT.centre[1])
    assert np.max(np.abs(radius - ORBIT.radius)) < 10.0
    assert np.max(np.abs(-settled[:, 2] - ORBIT.alt)) < 3.0
    heading = np.unwrap(np.arctan2(settled[:, 1] - ORBIT.centre[1], settled[:, 0] - ORBIT.centre[0]))
    assert heading[-1] > heading[0]                          # clockwise seen from above: the bearing grows
