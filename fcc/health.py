"""Health monitor: battery, ground-station link, GPS, IMU and geofence.

One task at 10 Hz (FCC clock) turns raw conditions into debounced flags
(:class:`HealthStatus`); the commander decides what to do about them. Every
threshold and enable switch is a parameter. Seed 004's FCC "continuously
checks voltage of a main battery and wireless link status"; the rest are
the failsafes PX4 and ArduPilot users rely on.

- battery: low / critical when the per-cell voltage stays below
  BAT_LOW_CELL / BAT_CRIT_CELL for BAT_LOW_T (sag spikes don't count);
  latched -- a resting battery recovers a little, the emergency stands.
- GCS link: lost when no ground-station HEARTBEAT arrived for
  FS_GCS_TIMEOUT, measured in the clock of the endpoint the ground station
  talks on (DESIGN.md 'Time': a real client at any speed-up is judged in
  its own seconds, a scripted one in sim seconds); nothing until a ground
  station was seen once; restored as soon as one is heard again.
- GPS: lost after FS_GPS_TIMEOUT without a 3-D fix.
- IMU: lost after FS_IMU_TIMEOUT without a sample.
- geofence: outside GF_RADIUS of home or above GF_ALT_MAX (GF_ENABLE).
"""
from __future__ import annotations

import math

from fcc.topics import HealthStatus, SensorBattery, SensorGps, SensorImu, VehicleLocalPosition, VehicleStatus
from vocab.params import Param

PARAMS = (
    Param("FS_BAT_ENABLE", 1, 0, 1, "Battery failsafe: 1 = on", integer=True),
    Param("BAT_LOW_CELL", 3.5, 2.5, 4.2, "Low-battery threshold per cell (V): return to the first take-off point"),
    Param("BAT_CRIT_CELL", 3.3, 2.5, 4.2, "Critical-battery threshold per cell (V): land where it is"),
    Param("BAT_LOW_T", 3.0, 0.0, 60.0, "Voltage must stay below a threshold this long (s)"),
    Param("FS_GCS_ENABLE", 1, 0, 1, "Ground-station link-loss failsafe: 1 = on", integer=True),
    Param("FS_GCS_TIMEOUT", 5.0, 1.0, 300.0, "No GCS heartbeat for this long means link lost (s, GCS clock)"),
    Param("FS_GPS_ENABLE", 1, 0, 1, "GPS-loss failsafe: 1 = on", integer=True),
    Param("FS_GPS_TIMEOUT", 2.0, 0.2, 60.0, "No 3-D fix for this long means GPS lost (s)"),
    Param("FS_IMU_TIMEOUT", 0.1, 0.01, 5.0, "No IMU sample for this long means IMU lost (s)"),
    Param("GF_ENABLE", 0, 0, 1, "Geofence: 1 = on", integer=True),
    Param("GF_RADIUS", 100.0, 5.0, 10000.0, "Geofence radius around home (m)"),
    Param("GF_ALT_MAX", 120.0, 2.0, 10000.0, "Geofence ceiling above home (m)"),
)


class HealthMonitor:
    def __init__(self, bus, params, gcs_silence):
        """``gcs_silence()``: microseconds since the last GCS heartbeat on the
        freshest link, each in its own clock, or None before any."""
        self.bus = bus
        self.gcs_silence = gcs_silence
        self.configure(params)
        self._below = {"low": None, "critical": None}
        self._latched = {"low": False, "critical": False}

    def configure(self, p) -> None:
        self.bat_on = bool(p["FS_BAT_ENABLE"])
        self.low_v, self.crit_v = p["BAT_LOW_CELL"], p["BAT_CRIT_CELL"]
        self.bat_t_us = int(p["BAT_LOW_T"] * 1e6)
        self.gcs_on = bool(p["FS_GCS_ENABLE"])
        self.gcs_timeout_us = int(p["FS_GCS_TIMEOUT"] * 1e6)
        self.gps_on = bool(p["FS_GPS_ENABLE"])
        self.gps_timeout_us = int(p["FS_GPS_TIMEOUT"] * 1e6)
        self.imu_timeout_us = int(p["FS_IMU_TIMEOUT"] * 1e6)
        self.fence_on = bool(p["GF_ENABLE"])
        self.fence_r, self.fence_alt = p["GF_RADIUS"], p["GF_ALT_MAX"]

    def update(self, now_us: int) -> None:
        silence = self.gcs_silence()
        gps = self.bus.get(SensorGps)
        imu = self.bus.get(SensorImu)
        self.bus.publish(HealthStatus(
            t_us=now_us,
            battery_low=self._battery(now_us, "low", self.low_v),
            battery_critical=self._battery(now_us, "critical", self.crit_v),
            gcs_seen=silence is not None,
            gcs_lost=self.gcs_on and silence is not None and silence > self.gcs_timeout_us,
            gps_lost=self.gps_on and (gps is None or gps.fix_type < 3 or now_us - gps.t_us > self.gps_timeout_us),
            imu_lost=imu is None or now_us - imu.t_us > self.imu_timeout_us,
            fence_breach=self._outside_fence()))

    def _battery(self, now_us: int, level: str, cell_v: float) -> bool:
        b = self.bus.get(SensorBattery)
        if not self.bat_on or b is None or not b.cells or math.isnan(b.voltage):
            return self._latched[level]
        if b.voltage / b.cells >= cell_v:
            self._below[level] = None
        elif self._below[level] is None:
            self._below[level] = now_us
        elif now_us - self._below[level] >= self.bat_t_us:
            self._latched[level] = True
        return self._latched[level]

    def _outside_fence(self) -> bool:
        pos = self.bus.get(VehicleLocalPosition)
        st = self.bus.get(VehicleStatus)
        if not self.fence_on or pos is None or st is None or not st.home_valid or not pos.xy_valid:
            return False
        return (math.hypot(pos.x - st.home_x, pos.y - st.home_y) > self.fence_r
                or st.home_z - pos.z > self.fence_alt)
