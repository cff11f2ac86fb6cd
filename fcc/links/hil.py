"""The FCC's side of the PX4 simulator MAVLink API (TCP client, lockstep).

The FCC connects to the simulator on TCP 4560 + instance (retrying while it
starts), sends one HEARTBEAT, then for every HIL_SENSOR runs one loop tick
and answers with HIL_ACTUATOR_CONTROLS stamped with the sensor's time: the
simulator's ``time_usec`` *is* the FCC clock. HIL_GPS is turned into a GPS
topic (a position off the Earth, |lat| > 90 or |lon| > 180 deg, is dropped and counted); HIL_STATE_QUATERNION (ground truth) is never read for control. A
pitot's differential pressure (bit 0x400) becomes the airspeed sensor topic.

``fields_updated`` decides which sensor topics a HIL_SENSOR carries, group
by group, as PX4 does: a group counts only if all its bits are set. Every
HIL_SENSOR is a tick, IMU bits or not: the simulator waits for our answer,
and a sample without accelerometer and gyro (a failed IMU) must still get
one -- the estimator sees the IMU topic go stale instead of the loop
stopping. A group with a NaN, inf or absurd value (a magnitude of 1e6 or more: a broken simulator; found by fuzzing) is dropped
and counted (``bad_samples``), as a sensor driver drops an invalid sample:
the topic goes stale and the health monitor's timeouts judge it.
BATTERY_STATUS from the simulator becomes the battery topic.

HIL_ACTUATOR_CONTROLS: the motor outputs in channels 0..n-1 (n = the
airframe's motor count, the mixer's output length), and the payload gripper
on channel n, the first after the motors (the convention sim_bridge's
vehicle files follow, e.g. x8.toml's ``[gripper] channel = 8``): 1.0 while
the latest GripperCommand on the bus is grab (action 1, MAV_CMD_DO_GRIPPER
param2), else 0.0 (released, or no command yet). One gripper: the command's
instance is not looked at. Further channels stay 0.
"""
from __future__ import annotations

import math
import os
import socket
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from fcc.topics import (GripperCommand, SensorAirspeed, SensorBaro, SensorBattery, SensorGps, SensorImu,  # noqa: E402
                        SensorMag)
from vocab import hil_codec, ports  # noqa: E402

ACCEL_GYRO = 0x3F
MAG = 0x1C0
BARO = 0x200 | 0x800 | 0x1000
DIFF_PRESSURE = 0x400        # a pitot's (fixed-wing); the temperature bit of BARO comes with it
MODE_ARMED = 1 | 128
FLAG_LOCKSTEP = 1
UINT16_MAX = 65535
SENSOR_LIMIT = 1e6           # no sensor reads this (m/s^2, rad/s, gauss, hPa, m, degC): a broken sample
GRIPPER_GRAB = 1             # GRIPPER_ACTIONS: 0 release, 1 grab


class _Sink:
    def write(self, data):
        pass


class SimLink:
    """TCP link to the simulator; ``run(on_tick)`` drives the FCC loop."""

    def __init__(self, bus, instance: int = 0, host: str = "127.0.0.1", mav_type: int = 2):
        self.bus = bus
        self.addr = (host, ports.sim(instance))
        self.mav = mavlink.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
        self.parser = hil_codec.StreamParser()
        self.mav_type = mav_type
        self.sock = None
        self.now_us = 0
        self.ticks = 0
        self._seq = 0
        self._controls = [0.0] * 16
        self.bad_samples = 0
        self.idle = None             # idle(sock): the wait for the simulator's next frames (FCC: serve GCS)

    def connect(self, timeout_s: float = 30.0) -> None:
        """Connect, retrying while the simulator starts (PX4 does the same)."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.sock = socket.create_connection(self.addr, timeout=2.0)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise ConnectionError(f"no simulator on tcp:{self.addr[0]}:{self.addr[1]}") from None
                time.sleep(0.1)
        self.sock.settimeout(None)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.attach(self.sock)

    def attach(self, sock) -> None:
        """Use ``sock`` (a connected socket, or anything with its ``recv`` and
        ``sendall``: sitl.one_process's direct link) and say hello on it."""
        self.sock = sock
        hb = self.mav.heartbeat_encode(self.mav_type, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0)
        sock.sendall(hb.pack(self.mav))

    def run(self, on_tick, should_stop=lambda: False) -> None:
        """Receive until the simulator closes; one ``on_tick(now_us)`` per IMU sample.

        ``on_tick`` returns the motor outputs (list, 0..1) and the armed flag.
        """
        recv = self.sock.recv
        parse = self.parser.parse
        while not should_stop():
            if self.idle is not None:
                self.idle(self.sock)
            try:
                data = recv(65536)
            except (ConnectionError, OSError):
                return
            if not data:
                return
            for msg in parse(data):
                if self._handle(msg):
                    motors, armed = on_tick(self.now_us)
                    self._send_actuators(motors, armed)

    def _handle(self, msg) -> bool:
        """Publish the message's sensor topics; True when it is an IMU sample (a tick)."""
        mid = msg.get_msgId()
        if mid == mavlink.MAVLINK_MSG_ID_HIL_SENSOR:
            return self._sensor(msg)
        if mid == mavlink.MAVLINK_MSG_ID_HIL_GPS:
            if not (abs(msg.lat) <= 900_000_000 and abs(msg.lon) <= 1_800_000_000):
                self.bad_samples += 1        # no place on Earth: a driver drops it (found by fuzzing)
                return False
            self.bus.publish(SensorGps(
                t_us=msg.time_usec, lat_deg=msg.lat * 1e-7, lon_deg=msg.lon * 1e-7, alt_m=msg.alt * 1e-3,
                vn=msg.vn * 0.01, ve=msg.ve * 0.01, vd=msg.vd * 0.01, fix_type=msg.fix_type,
                satellites=msg.satellites_visible, eph=msg.eph * 0.01, epv=msg.epv * 0.01))
        elif mid == mavlink.MAVLINK_MSG_ID_BATTERY_STATUS:
            self._battery(msg)
        return False

    def _battery(self, msg) -> None:
        cells = [v for v in msg.voltages if v != UINT16_MAX]
        self.bus.publish(SensorBattery(
            t_us=self.now_us, voltage=sum(cells) * 1e-3 if cells else math.nan, cells=len(cells),
            current=msg.current_battery * 0.01 if msg.current_battery >= 0 else math.nan,
            remaining=msg.battery_remaining / 100.0 if msg.battery_remaining >= 0 else math.nan,
            consumed_mah=float(msg.current_consumed)))

    @property
    def bad_frames(self) -> int:
        return self.parser.bad_frames

    def _sensor(self, msg) -> bool:
        bits = msg.fields_updated
        t = msg.time_usec
        self.now_us = t
        # one check per group: NaN and inf propagate through the sum of magnitudes (so does an overflow)
        if bits & MAG == MAG and self._valid(abs(msg.xmag) + abs(msg.ymag) + abs(msg.zmag)):
            self.bus.publish(SensorMag(t_us=t, x=msg.xmag, y=msg.ymag, z=msg.zmag))
        if bits & BARO == BARO and self._valid(abs(msg.abs_pressure) + abs(msg.pressure_alt) + abs(msg.temperature)):
            self.bus.publish(SensorBaro(t_us=t, pressure_hpa=msg.abs_pressure, alt_m=msg.pressure_alt,
                                        temperature_c=msg.temperature))
        if bits & DIFF_PRESSURE and self._valid(abs(msg.diff_pressure) + abs(msg.temperature)):
            self.bus.publish(SensorAirspeed(t_us=t, diff_pressure_hpa=msg.diff_pressure, temperature_c=msg.temperature))
        if bits & ACCEL_GYRO == ACCEL_GYRO and self._valid(abs(msg.xacc) + abs(msg.yacc) + abs(msg.zacc)
                                                            + abs(msg.xgyro) + abs(msg.ygyro) + abs(msg.zgyro)):
            self.bus.publish(SensorImu(t_us=t, ax=msg.xacc, ay=msg.yacc, az=msg.zacc,
                                       gx=msg.xgyro, gy=msg.ygyro, gz=msg.zgyro))
        self.ticks += 1
        return True

    def _valid(self, total: float) -> bool:
        if total < SENSOR_LIMIT:          # False for NaN and inf too
            return True
        self.bad_samples += 1
        return False

    def _send_actuators(self, motors, armed: bool) -> None:
        controls = self._controls
        n = len(motors)
        controls[:n] = motors
        if n < len(controls):
            grip = self.bus.get(GripperCommand)
            controls[n] = 1.0 if grip is not None and grip.action == GRIPPER_GRAB else 0.0
        self._seq = (self._seq + 1) & 0xFF
        self.sock.sendall(hil_codec.HIL_ACTUATOR_CONTROLS.encode(
            self._seq, 1, 1, self.now_us, controls, MODE_ARMED if armed else 0, FLAG_LOCKSTEP))

    def close(self) -> None:
        if self.sock:
            self.sock.close()
