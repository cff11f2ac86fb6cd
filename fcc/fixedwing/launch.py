"""Hand launch: a take-off that starts in a thrower's hand instead of on a runway (FW_LAUN_DETCN_ON 1).

As PX4's fixed-wing launch detector (FW_LAUN_DETCN_ON, FW_LAUN_AC_THLD, FW_LAUN_AC_T,
FW_LAUN_MOT_DEL) and ArduPlane's TKOFF_THR_MINACC do it: armed in TAKEOFF (or MISSION at its
NAV_TAKEOFF), the aircraft waits in the hand -- phase LAUNCH: motor off, wings level, pitch held
(fcc/fixedwing/pid_control.py) -- until the accelerometer's forward specific force has stayed
above FW_LAUN_AC_THLD for FW_LAUN_AC_T: the throw. FW_LAUN_MOT_DEL later the motor comes on
and the climb-out begins, phase FLY: straight ahead on the course the aircraft was thrown on,
at the take-off's climb angle and the cruise speed, to the take-off altitude (done within
FW_TKO_ACC_V of it, as the runway take-off of fcc/fixedwing/runway.py).

The field: home is where the aircraft was armed, in the hand, FW_LAUN_HGT above the ground --
so a landing aims that far below home (ours; PX4 and ArduPlane land at home's altitude and
leave the difference to a rangefinder or the flare).
"""
from __future__ import annotations

from fcc.fixedwing.phases import FLY, LAUNCH
from fcc.fixedwing.runway import Command, Takeoff
from vocab.params import Param

PARAMS = (
    Param("FW_LAUN_DETCN_ON", 0, 0, 1, "Take-off by hand launch (launch detection) instead of a runway: 1 yes",
          integer=True),
    Param("FW_LAUN_AC_THLD", 30.0, 5.0, 200.0, "Hand launch: forward acceleration that is a throw (m/s^2)"),
    Param("FW_LAUN_AC_T", 0.05, 0.0, 1.0, "Hand launch: how long the acceleration must last (s)"),
    Param("FW_LAUN_MOT_DEL", 0.0, 0.0, 10.0, "Hand launch: motor start delay after the throw (s)"),
    Param("FW_LAUN_HGT", 1.8, 0.0, 10.0, "Hand launch: the hand's height above the ground (m)"),
)


class LaunchDetector:
    """The throw, from the IMU's forward specific force; ``launched_us`` once seen (None before)."""

    def __init__(self, p):
        self.threshold, self.hold_us = p["FW_LAUN_AC_THLD"], int(p["FW_LAUN_AC_T"] * 1e6)
        self.reset()

    def reset(self) -> None:
        self.launched_us = None
        self._above_since = None

    def update(self, now_us: int, imu) -> None:
        if self.launched_us is not None or imu is None:
            return
        if imu.ax < self.threshold:
            self._above_since = None
        elif self._above_since is None:
            self._above_since = now_us
        if self._above_since is not None and now_us - self._above_since >= self.hold_us:
            self.launched_us = now_us


class HandLaunch(Takeoff):
    """A Takeoff (start, course, field, target altitude, speed) that starts with a throw, seen by ``detector``."""

    def __init__(self, start, chi: float, ground_down: float, alt_down: float, speed: float, p, detector,
                 now_us=lambda: 0):
        super().__init__(start, chi, ground_down, alt_down, speed, p)
        self.detector, self.now_us = detector, now_us
        self.motor_delay_us = int(p["FW_LAUN_MOT_DEL"] * 1e6)

    def command(self, pos, follower) -> Command:
        line = (*self.start, self.chi)
        launched = self.detector.launched_us
        if launched is None or self.now_us() < launched + self.motor_delay_us:
            return Command(self.speed, self.climb, self.chi, LAUNCH, line, down=self.alt)
        self.airborne = True
        _, gamma, chi = follower.command(self.leg, pos, self.speed)
        return Command(self.speed, min(gamma, self.climb), chi, FLY, line, down=self.alt)
