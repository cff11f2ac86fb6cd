"""The PX4 simulator MAVLink API over TCP, in lockstep, with pacing.

Protocol (PX4-Autopilot ``simulator_mavlink``): the simulator listens on TCP
4560 + instance and the autopilot connects. Each step the simulator sends
HIL_GPS (when a fix is due), HIL_STATE_QUATERNION (ground truth, at the rate
the autopilot asked with SET_MESSAGE_INTERVAL; off until asked),
BATTERY_STATUS (10 Hz of sim time) and HIL_SENSOR -- always last, because
the IMU sample is what clocks the autopilot's loop, so everything of the
same instant is already in its buffer. The autopilot answers with
HIL_ACTUATOR_CONTROLS and only then does the simulator step: lockstep.
Every actuator message steps it, lockstep flag or not (a non-lockstep
autopilot then simply runs at the simulator's pace). Before the first one
the simulator free-runs at 1 / FREE_RUN_S, and the first frames are
stamped one period after 0 (see ``begin``).

BATTERY_STATUS (msg 147, as a smart battery / power module would send it):
id 0, function ALL, type LIPO, temperature INT16_MAX (unknown), voltages[]
the cell voltages in mV (the pack voltage / cells; unused cells UINT16_MAX,
cells 11-14 in voltages_ext), current_battery in cA, current_consumed mAh,
energy_consumed hJ, battery_remaining % (the true SoC), time_remaining s
(remaining charge / current), charge_state UNDEFINED (judging low/critical
is the autopilot's job).

Run-time fault injection: UDP 4660 + instance on the same host takes JSON
datagrams ``{"fault": {...}}`` (a fault table as in sim_bridge/faults.py,
at_s omitted = now) and answers each with ``{"ok": true, "t_s": ...,
"fault": {...}}`` or ``{"ok": false, "error": "..."}``. The socket is polled,
non-blocking, every CONTROL_POLL_S of sim time (so at most that often in
wall time at speed 1); a fault takes effect from the instant polled on.
gcs_link faults are refused there: the launcher owns that link.

Vision (only with a world that has a platform, sim_bridge/world.py): each
camera detection goes out as LANDING_TARGET (msg 149) in a UDP datagram to
127.0.0.1:5760 + instance (vocab.ports.SIM_VISION), fire-and-forget (nobody need
listen), before that step's HIL_SENSOR. It comes from the vision computer
(sysid 1, compid 191 MAV_COMP_ID_ONBOARD_COMPUTER, its own sequence):
time_usec = sim time, target_num 0, frame MAV_FRAME_LOCAL_OFFSET_NED (NED axes, origin
at the vehicle) with x, y, z
the marker's position *relative to the vehicle* (p_marker - p_vehicle, NED,
m), distance = |(x, y, z)|, angle_x/y and size_x/y 0 (not modelled), q
identity, type LANDING_TARGET_TYPE_VISION_FIDUCIAL, position_valid 1.

Pacing: ``speed`` > 0 holds sim time = speed x wall time by sleeping;
``speed`` = 0 runs free. When the autopilot disconnects the server returns
cleanly (after writing the truth log, if asked for one).
"""
from __future__ import annotations

import json
import math
import os
import socket
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from sim_bridge.battery import BatterySample  # noqa: E402
from sim_bridge.simulation import Simulation  # noqa: E402
from sim_bridge.truth_log import TruthLog  # noqa: E402
from vocab import hil_codec, ports  # noqa: E402

VISION_HOST = "127.0.0.1"
VISION_COMPID = 191          # MAV_COMP_ID_ONBOARD_COMPUTER: the vision computer
CONTROL_POLL_S = 0.05        # sim seconds between polls of the fault-control socket
HIL_STATE_QUATERNION = 115
UINT16_MAX, INT16_MAX, INT32_MAX = 65535, 32767, 2**31 - 1
CELL_SLOTS, CELL_EXT_SLOTS = 10, 4
IDLE_CONTROLS = (0.0,) * 16
FREE_RUN_S = 0.2             # wall seconds without controls before a free-running step (before lockstep)


class _Sink:
    """pymavlink wants a file to write to; we send packed bytes ourselves."""

    def write(self, data):
        pass


class SimServer:
    """One simulator instance serving one autopilot connection."""

    def __init__(self, sim: Simulation, instance: int = 0, speed: float = 0.0,
                 host: str = "127.0.0.1", truth_log: str | None = None,
                 truth_rate_hz: float = 50.0, max_sim_s: float = math.inf):
        self.sim = sim
        self.port = ports.sim(instance)
        self.host = host
        self.speed = speed
        self.max_sim_s = max_sim_s
        self.mav = mavlink.MAVLink(_Sink(), srcSystem=1, srcComponent=51)
        self.parser = hil_codec.StreamParser()
        self._seq = 0
        self.truth_interval_us = 0
        self._next_truth_us = 0
        self.log = TruthLog(truth_log, sim, truth_rate_hz, info={"sys_name": "pysitl sim_bridge",
                                                                "sim_vehicle": sim.vehicle.name,
                                                                "sim_seed": sim.seed}) if truth_log else None
        self.steps = 0
        self.pause = time.sleep      # the pacing wait (sitl.one_process serves ground stations in it)
        self.control_port = ports.sim_control(instance)
        self.control = None
        self._poll_every = max(1, round(sim.rate_hz * CONTROL_POLL_S))
        self._next_poll = math.inf
        self.vision_addr = (VISION_HOST, ports.sim_vision(instance))
        self.vision = None
        if sim.world is not None and sim.world.camera is not None:
            self.vision = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.vision_mav = mavlink.MAVLink(_Sink(), srcSystem=1, srcComponent=VISION_COMPID)

    def listen(self) -> socket.socket:
        """Bind the HIL TCP port and the fault-control UDP port."""
        srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        srv.bind((self.host, self.port))
        srv.listen(1)
        self.open_control()
        return srv

    def open_control(self) -> None:
        """Bind the fault-control UDP port (a busy port only warns)."""
        control = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            control.bind((self.host, self.control_port))
        except OSError as exc:
            control.close()
            print(f"sim_bridge: no fault control (udp:{self.host}:{self.control_port}: {exc})", file=sys.stderr)
            return
        control.setblocking(False)
        self.control = control
        self._next_poll = 0

    def serve(self, srv: socket.socket) -> None:
        """Accept one autopilot and run lockstep until it disconnects."""
        conn, _ = srv.accept()
        srv.close()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        try:
            self._run(conn)
        finally:
            conn.close()
            self.finish()

    def finish(self) -> None:
        """Close the side sockets and write the truth log (once the autopilot is gone)."""
        if self.control:
            self.control.close()
            self.control = None
        if self.vision:
            self.vision.close()
            self.vision = None
        if self.log:
            self.log.write()
            self.log = None

    def _run(self, conn: socket.socket) -> None:
        conn.settimeout(FREE_RUN_S)          # until the autopilot's first controls (_wait_actuators)
        out = self.begin()
        while out:
            conn.sendall(out)
            controls = self._wait_actuators(conn)
            if controls is None:
                return
            out = self.advance(controls)

    def begin(self) -> bytes:
        """Starts the pacing clock; the first frames come one step in, at
        time_usec = one period: PX4 rejects an IMU sample stamped 0 ('gyro
        timestamp error') and then waits for the next one."""
        self._wall0 = time.monotonic()
        return self.advance(IDLE_CONTROLS)

    def advance(self, controls) -> bytes:
        """One lockstep step on the autopilot's actuator controls: the next
        instant's messages, or b"" once max_sim_s is reached."""
        sim = self.sim
        if sim.time_usec >= self.max_sim_s * 1e6:
            return b""
        sim.step(controls)
        self.steps += 1
        if self.log:
            self.log.record()
        if self.speed > 0:
            lag = sim.time_usec / 1e6 / self.speed - (time.monotonic() - self._wall0)
            if lag > 0:
                self.pause(lag)
        if self.steps >= self._next_poll:
            self._next_poll = self.steps + self._poll_every
            self.poll_control()
        return self._outgoing()

    def actuators(self, data: bytes):
        """The controls of the last HIL_ACTUATOR_CONTROLS in ``data`` (None if
        none), answering the commands that came with them."""
        controls = None
        for msg in self.parser.parse(data):
            mid = msg.get_msgId()
            if mid == mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS:
                controls = msg.controls
                self.sim.armed = bool(msg.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            elif mid == mavlink.MAVLINK_MSG_ID_COMMAND_LONG:
                self._command(msg)
        return controls

    def _wait_actuators(self, conn: socket.socket):
        """Block until HIL_ACTUATOR_CONTROLS arrives; None when the link closes.
        Until the first one the simulator free-runs, as PX4's simulators do:
        with no controls within FREE_RUN_S it steps on idle controls (PX4
        answers only once its sensor pipeline has run on a few samples;
        an autopilot that answers every frame, like ours, never sees this)."""
        while True:
            try:
                data = conn.recv(4096)
            except socket.timeout:
                return IDLE_CONTROLS
            except ConnectionError:
                return None
            if not data:
                return None
            controls = self.actuators(data)
            if controls is not None:
                conn.settimeout(None)
                return controls

    @property
    def bad_frames(self) -> int:
        return self.parser.bad_frames

    def poll_control(self) -> None:
        """Answer every fault command waiting on the control socket (never blocks)."""
        while True:
            try:
                data, addr = self.control.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            reply = self.fault_command(data)
            try:
                self.control.sendto(json.dumps(reply).encode(), addr)
            except OSError:
                pass

    def fault_command(self, data: bytes) -> dict:
        """One JSON command ``{"fault": {...}}`` -> the reply (see the module docstring)."""
        try:
            request = json.loads(data)
            if not (isinstance(request, dict) and set(request) == {"fault"}):
                raise ValueError('expected {"fault": {...}}')
            spec = request["fault"]
            if isinstance(spec, dict) and spec.get("kind") == "gcs_link":
                raise ValueError("gcs_link faults are applied by the launcher, which owns the GCS link")
            fault = self.sim.inject_fault(spec)
        except ValueError as exc:
            return {"ok": False, "error": str(exc)}
        print(f"sim_bridge: fault at {self.sim.time_usec / 1e6:.3f} s: {fault.as_dict()}", flush=True)
        return {"ok": True, "t_s": self.sim.time_usec / 1e6, "fault": fault.as_dict()}

    def _command(self, msg) -> None:
        """SET_MESSAGE_INTERVAL (as COMMAND_LONG 511) for the ground-truth stream."""
        if msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and int(msg.param1) == HIL_STATE_QUATERNION:
            self.truth_interval_us = max(0, int(msg.param2))
            self._next_truth_us = self.sim.time_usec

    def _outgoing(self) -> bytes:
        """Everything for the current instant, HIL_SENSOR last."""
        sim, mav = self.sim, self.mav
        out = []
        gps = sim.gps_sample()
        if gps is not None:
            out.append(hil_codec.HIL_GPS.encode(
                self._next_seq(), 1, 51, gps.time_usec, gps.fix_type, gps.lat, gps.lon, gps.alt, gps.eph,
                gps.epv, gps.vel, gps.vn, gps.ve, gps.vd, gps.cog, gps.satellites_visible, 0, 0))
        if self.truth_interval_us and sim.time_usec >= self._next_truth_us:
            self._next_truth_us += self.truth_interval_us
            out.append(self._truth_msg().pack(mav))
        if self.vision is not None:
            self._send_landing_target()
        battery = sim.battery_sample()
        if battery is not None:
            out.append(battery_status_msg(mav, battery).pack(mav))
        s = sim.sensor_sample()
        out.append(hil_codec.HIL_SENSOR.encode(
            self._next_seq(), 1, 51, s.time_usec, s.xacc, s.yacc, s.zacc, s.xgyro, s.ygyro, s.zgyro,
            s.xmag, s.ymag, s.zmag, s.abs_pressure, s.diff_pressure, s.pressure_alt, s.temperature,
            s.fields_updated, 0))
        return b"".join(out)

    def _send_landing_target(self) -> None:
        target = self.sim.landing_target()
        if target is None:
            return
        mav = self.vision_mav
        msg = mav.landing_target_encode(
            target.time_usec, 0, mavlink.MAV_FRAME_LOCAL_OFFSET_NED, 0.0, 0.0, target.distance, 0.0, 0.0,
            target.x, target.y, target.z, [1.0, 0.0, 0.0, 0.0], mavlink.LANDING_TARGET_TYPE_VISION_FIDUCIAL, 1)
        try:
            self.vision.sendto(msg.pack(mav), self.vision_addr)
        except OSError:      # nobody listening (ICMP refused) or no route: the datagram is lost, as on a radio
            pass

    def _next_seq(self) -> int:
        self._seq = (self._seq + 1) & 0xFF
        return self._seq

    def _truth_msg(self):
        t = self.sim.truth()
        vn, ve, vd = t.vel_ned
        an, ae, ad = t.accel_ned
        return self.mav.hil_state_quaternion_encode(
            t.time_usec, list(t.q), t.p, t.q_rate, t.r,
            int(round(t.lat_deg * 1e7)), int(round(t.lon_deg * 1e7)), int(round(t.alt_m * 1000)),
            int(round(vn * 100)), int(round(ve * 100)), int(round(vd * 100)),
            int(round(t.airspeed * 100)), int(round(t.airspeed * 100)),
            int(round(an / 9.80665 * 1000)), int(round(ae / 9.80665 * 1000)), int(round(ad / 9.80665 * 1000)))


def battery_status_msg(mav, b: BatterySample):
    """BATTERY_STATUS of one battery sample (field conventions in the module docstring)."""
    cell_mv = min(UINT16_MAX - 1, max(1, round(b.voltage_v / b.cells * 1000)))
    n_main = min(b.cells, CELL_SLOTS)
    n_ext = b.cells - n_main
    voltages = [cell_mv] * n_main + [UINT16_MAX] * (CELL_SLOTS - n_main)
    ext = [cell_mv] * n_ext + [0] * (CELL_EXT_SLOTS - n_ext)
    remaining_s = min(INT32_MAX, round(b.time_remaining_s)) if math.isfinite(b.time_remaining_s) else 0
    return mav.battery_status_encode(
        0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, INT16_MAX, voltages,
        min(INT16_MAX, round(b.current_a * 100)), round(b.consumed_ah * 1000), round(b.energy_j / 100),
        round(b.soc * 100), remaining_s, mavlink.MAV_BATTERY_CHARGE_STATE_UNDEFINED, ext)
