"""Health monitor in isolation: debounced battery thresholds, link loss only
after a ground station was seen and measured in its clock, GPS/IMU loss, fence."""
from fcc.app import PARAM_GROUPS
from fcc.health import HealthMonitor
from fcc.params import ParamStore
from fcc.topics import (Bus, HealthStatus, SensorBattery, SensorGps, SensorImu, VehicleLocalPosition,
                        VehicleStatus)
from vocab.params import collect

S = 1_000_000


class Link:
    silence = None


def monitor(**overrides):
    bus, link = Bus(), Link()
    p = ParamStore(collect(PARAM_GROUPS), overrides)
    return bus, link, HealthMonitor(bus, p, lambda: link.silence)


def fresh(bus, t):
    bus.publish(SensorImu(t_us=t))
    bus.publish(SensorGps(t_us=t, fix_type=3))


def step(bus, hm, t):
    fresh(bus, t)
    hm.update(t)
    return bus.get(HealthStatus)


def test_battery_low_needs_the_voltage_to_stay_low_and_then_latches():
    bus, _, hm = monitor()
    bus.publish(SensorBattery(t_us=0, voltage=3 * 3.45, cells=3, current=15.0, remaining=0.3))
    assert not step(bus, hm, 0).battery_low
    bus.publish(SensorBattery(t_us=0, voltage=3 * 3.8, cells=3))        # a sag that recovers does not count
    assert not step(bus, hm, 2 * S).battery_low
    bus.publish(SensorBattery(t_us=0, voltage=3 * 3.45, cells=3))
    step(bus, hm, 3 * S)
    assert step(bus, hm, 6 * S + 1).battery_low and not bus.get(HealthStatus).battery_critical
    bus.publish(SensorBattery(t_us=0, voltage=3 * 3.9, cells=3))        # rested: the emergency stands
    assert step(bus, hm, 7 * S).battery_low


def test_link_loss_only_after_a_ground_station_was_seen():
    bus, link, hm = monitor(FS_GCS_TIMEOUT=5.0)
    assert not step(bus, hm, 100 * S).gcs_lost                         # never seen: nothing
    link.silence = 4 * S
    assert not step(bus, hm, 101 * S).gcs_lost
    link.silence = 6 * S
    h = step(bus, hm, 102 * S)
    assert h.gcs_lost and h.gcs_seen
    link.silence = 0                                                    # heard again
    assert not step(bus, hm, 103 * S).gcs_lost


def test_gps_and_imu_loss_and_the_fence():
    bus, _, hm = monitor(GF_ENABLE=1, GF_RADIUS=50.0, GF_ALT_MAX=30.0)
    bus.publish(VehicleStatus(home_valid=True, home_x=0.0, home_y=0.0, home_z=0.0))
    bus.publish(VehicleLocalPosition(x=30.0, y=30.0, z=-10.0, xy_valid=True))
    h = step(bus, hm, 10 * S)
    assert not (h.gps_lost or h.imu_lost or h.fence_breach)
    bus.publish(VehicleLocalPosition(x=40.0, y=40.0, z=-10.0, xy_valid=True))     # 56.6 m out
    hm.update(11 * S)
    h = bus.get(HealthStatus)
    assert h.fence_breach
    assert h.imu_lost and not h.gps_lost                                # IMU 1 s old, GPS within 2 s
    hm.update(13 * S)
    assert bus.get(HealthStatus).gps_lost


def test_emergency_return_then_a_ground_station_takes_over():
    """Link loss starts the emergency return once; when the link is back the
    ground station's mode change is obeyed and the emergency does not restart."""
    from vocab import modes
    from fcc.commander import Commander
    bus = Bus()
    p = ParamStore(collect(PARAM_GROUPS))
    c = Commander(bus, p)
    c.armed, c.home, c.first_takeoff = True, (0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    bus.publish(HealthStatus(gcs_seen=True, gcs_lost=True))
    c._failsafes(landed=False)
    assert c.mode == modes.RTL and c.failsafe == "gcs_lost"
    assert c.system_status == 5                                         # HEARTBEAT: MAV_STATE_CRITICAL
    assert any("link lost" in text for _, text in bus.drain_events())   # STATUSTEXT
    bus.publish(HealthStatus(gcs_seen=True, gcs_lost=False))            # link back
    assert c.set_mode(*modes.LOITER)[0]
    c._failsafes(landed=False)
    assert c.mode == modes.LOITER
