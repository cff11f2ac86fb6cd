"""``python -m companion``: the vision computer of seed 004 section 4.2 as a process.

It is an ordinary MAVLink client of the FCC on the API port (where MAVSDK
or a PX4 companion would connect), on the simulated clock (GCS lockstep,
gcs_tools.simgcs), plus a UDP socket on which the simulator's camera
delivers LANDING_TARGET detections (vocab.ports.sim_vision(instance)).
It takes off, enters OFFBOARD, lands on the marker by Eq. 32
(companion.landing), disarms, writes its log (``--log``, .npz) and prints
one JSON line with the outcome.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import socket
import sys

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from companion.landing import LandingGains, LandingLaw  # noqa: E402
from companion.marker_filter import MarkerFilter  # noqa: E402
from gcs_tools.simgcs import MASK_ACCEL, MASK_POSITION, GcsTimeout, SimClockGcs  # noqa: E402
from vocab import modes, ports  # noqa: E402

LOCAL_POSITION_HZ = 50.0
TOUCHDOWN_S = 1.0            # descending, on the deck and not sinking this long: landed (our own check)
TOUCHDOWN_HEIGHT_M = 0.3
ON_GROUND = mavlink.MAV_LANDED_STATE_ON_GROUND
FORCE_DISARM = 21196         # COMPONENT_ARM_DISARM param2: disarm even if the FCC does not see it landed


class Camera:
    """The simulator's camera stream: LANDING_TARGET datagrams on UDP."""

    def __init__(self, instance: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", ports.sim_vision(instance)))
        self.sock.setblocking(False)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True

    def drain(self) -> list:
        out = []
        while True:
            try:
                data = self.sock.recv(4096)
            except (BlockingIOError, OSError):
                return out
            for msg in self.parser.parse_buffer(data) or ():
                if msg.get_type() == "LANDING_TARGET" and msg.position_valid:
                    out.append(msg)

    def close(self) -> None:
        self.sock.close()


class VehicleTrack:
    """The FCC's own position/velocity (LOCAL_POSITION_NED) over the last seconds, for geolocation."""

    def __init__(self):
        self.t, self.p, self.v = [], [], []

    def add(self, msg) -> None:
        t = msg.time_boot_ms * 1e-3
        if self.t and t <= self.t[-1]:
            return
        self.t.append(t)
        self.p.append((msg.x, msg.y, msg.z))
        self.v.append((msg.vx, msg.vy, msg.vz))
        if len(self.t) > 500:
            del self.t[:250], self.p[:250], self.v[:250]

    def position_at(self, t: float) -> np.ndarray:
        p = np.asarray(self.p)
        return np.array([np.interp(t, self.t, p[:, i]) for i in range(3)])


class Companion:
    def __init__(self, instance: int, gains: LandingGains, takeoff_alt: float):
        self.gcs = SimClockGcs(instance)
        self.camera = Camera(instance)
        self.track = VehicleTrack()
        self.filter = MarkerFilter()
        self.law = LandingLaw(gains)
        self.takeoff_alt = takeoff_alt
        self.rows = []
        self.events = []
        self._resting_since = None

    def run(self, timeout_s: float) -> dict:
        gcs = self.gcs
        gcs.wait_heartbeat()
        gcs.command_ok(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                       1e6 / LOCAL_POSITION_HZ)
        gcs.arm(60.0)
        self._event("armed")
        gcs.take_off(self.takeoff_alt, 60.0)
        lp = gcs.latest["LOCAL_POSITION_NED"]
        here = (lp.x, lp.y, lp.z)
        gcs.wait(lambda: self._hold(here) and self.filter.ready, 60.0, "marker in sight")
        main, sub = modes.OFFBOARD
        if gcs.command_ok(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub) \
                != mavlink.MAV_RESULT_ACCEPTED:
            raise RuntimeError("OFFBOARD refused")
        self._event("offboard")
        gcs.wait(self._guide, timeout_s, "landed on the marker")
        self._event("landed")
        # the FCC refuses to disarm what it does not see as landed; the companion has seen the deck
        force = 0 if gcs.landed_state == ON_GROUND else FORCE_DISARM
        gcs.command_ok(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, force)
        gcs.wait(lambda: not gcs.armed, 5.0, "disarmed")
        self._event("disarmed")
        return {"ok": True, "events": self.events}

    def _event(self, name: str) -> None:
        self.events.append((round(self.gcs.sim_s, 3), name))

    def _observe(self) -> list:
        """New telemetry and detections: feed the track and the filter."""
        lp = self.gcs.latest.get("LOCAL_POSITION_NED")
        if lp is not None:
            self.track.add(lp)
        detections = self.camera.drain() if self.track.t else []
        for d in detections:
            t = d.time_usec * 1e-6
            self.filter.update(t, self.track.position_at(t) + (d.x, d.y, d.z), d.distance)
        return detections

    def _hold(self, here) -> bool:
        self._observe()
        self.gcs.setpoint(MASK_POSITION, pos=here)
        return True

    def _guide(self) -> bool:
        """One control step (a barrier): Eq. 32 while airborne; True once landed."""
        gcs = self.gcs
        seen = self._observe()
        if gcs.landed_state == ON_GROUND:
            return True
        t = gcs.sim_s
        lp = gcs.latest["LOCAL_POSITION_NED"]
        p_cur, v_cur = np.array((lp.x, lp.y, lp.z)), np.array((lp.vx, lp.vy, lp.vz))
        self.filter.predict(t)
        p_mark, v_mark, a_mark = self.filter.state(t)
        if self._on_deck(t, p_mark - p_cur, v_cur - v_mark):
            return True
        phase = self.law.phase
        a_cmd, v_cmd = self.law.command(t, p_mark - p_cur, v_mark, v_cur, a_mark)
        if self.law.phase != phase:
            self._event(self.law.phase)
        gcs.setpoint(MASK_ACCEL, acc=a_cmd)
        meas = (seen[-1].x, seen[-1].y, seen[-1].z) if seen else (math.nan,) * 3
        self.rows.append((t, *meas, *(p_mark - p_cur), *v_mark, *p_cur, *v_cur, *v_cmd, *a_cmd,
                          ("track", "descend").index(self.law.phase)))
        return False

    def _on_deck(self, t: float, r, v_rel) -> bool:
        """Landed by the companion's own judgement: descending, within TOUCHDOWN_HEIGHT_M
        of the deck and not sinking for TOUCHDOWN_S. The FCC's land detector usually
        says so first; this also ends a landing with a controller whose throttle does
        not wind down on the deck (the FF-PID baseline), as a vision computer seeing the
        deck would."""
        resting = self.law.phase == "descend" and r[2] < TOUCHDOWN_HEIGHT_M and abs(v_rel[2]) < 0.1
        if not resting:
            self._resting_since = None
            return False
        if self._resting_since is None:
            self._resting_since = t
        return t - self._resting_since >= TOUCHDOWN_S

    def write_log(self, path: str) -> None:
        data = np.array(self.rows, dtype=float).reshape(-1, 23)
        np.savez(path, t=data[:, 0], r_meas=data[:, 1:4], r_est=data[:, 4:7], v_mark=data[:, 7:10],
                 p_cur=data[:, 10:13], v_cur=data[:, 13:16], v_cmd=data[:, 16:19], a_cmd=data[:, 19:22],
                 phase=data[:, 22], events=np.array(self.events, dtype=object), allow_pickle=True)

    def close(self) -> None:
        self.gcs.close()
        self.camera.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="companion", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--instance", type=int, default=0)
    ap.add_argument("--gains", default="{}", help="JSON of companion.landing.LandingGains fields")
    ap.add_argument("--takeoff-alt", type=float, default=8.0)
    ap.add_argument("--timeout", type=float, default=120.0, help="sim seconds allowed for the landing")
    ap.add_argument("--log", default=None, help="write the companion's log here (.npz)")
    args = ap.parse_args(argv)
    try:
        gains = LandingGains(**json.loads(args.gains))
    except (TypeError, ValueError) as exc:
        print(f"companion: bad --gains: {exc}", file=sys.stderr)
        return 2
    comp = Companion(args.instance, gains, args.takeoff_alt)
    try:
        result = comp.run(args.timeout)
    except (GcsTimeout, RuntimeError) as exc:
        result = {"ok": False, "error": str(exc), "events": comp.events}
    finally:
        comp.close()
        if args.log:
            comp.write_log(args.log)
    print(json.dumps(result), flush=True)
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
