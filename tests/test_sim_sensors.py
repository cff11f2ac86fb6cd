"""Sensor models of sim_bridge.sensors and the Simulation API that wraps them."""
import math
import statistics

import pytest

from sim_bridge import sensors as S
from vocab.frames import G, ned_to_body, quat_from_euler
from sim_bridge.sensors import Sensors, isa_pressure_pa
from sim_bridge.simulation import GpsSample, SensorSample, Simulation, TruthSample
from vocab.geodesy import geodetic_to_ned, ned_to_geodetic

RATE = 250
LEVEL = (1.0, 0.0, 0.0, 0.0)
REST = (0.0, 0.0, -G)


def samples(sensors, n, f=REST, omega=(0.0, 0.0, 0.0), q=LEVEL, alt=488.0):
    return [sensors.hil_sensor(round(k * 1e6 / RATE), f, omega, q, alt) for k in range(n)]


def white_sigma(xs):
    """Std of the white part of a series: consecutive differences remove slow bias/drift."""
    return statistics.pstdev([b - a for a, b in zip(xs, xs[1:])]) / math.sqrt(2)


def test_imu_noise_matches_density_times_sqrt_rate():
    out = samples(Sensors({}, seed=3), 5000)
    acc = S.ACC_NOISE_DENSITY * math.sqrt(RATE)       # 0.0294 m/s^2
    gyro = S.GYRO_NOISE_DENSITY * math.sqrt(RATE)     # 0.00295 rad/s
    for axis in ("xacc", "yacc", "zacc"):
        assert white_sigma([getattr(s, axis) for s in out]) == pytest.approx(acc, rel=0.05)
    for axis in ("xgyro", "ygyro", "zgyro"):
        assert white_sigma([getattr(s, axis) for s in out]) == pytest.approx(gyro, rel=0.05)
    mean_z = statistics.fmean(s.zacc for s in out)
    assert abs(mean_z + G) < 0.1                      # small turn-on bias + walk


def test_noise_scale_scales_every_sigma():
    a = samples(Sensors({"noise_scale": 2.0}, seed=3), 2000)
    acc = 2 * S.ACC_NOISE_DENSITY * math.sqrt(RATE)
    assert white_sigma([s.xacc for s in a]) == pytest.approx(acc, rel=0.06)
    mags = [s.xmag for s in a if s.fields_updated & S.FLAGS_MAG]
    assert white_sigma(mags) == pytest.approx(2 * S.MAG_NOISE, rel=0.15)


def test_mag_and_baro_noise():
    out = samples(Sensors({}, seed=5), 10000)
    mag = [s for s in out if s.fields_updated & S.FLAGS_MAG]
    baro = [s for s in out if s.fields_updated & S.FLAGS_BARO]
    assert white_sigma([s.zmag for s in mag]) == pytest.approx(S.MAG_NOISE, rel=0.1)
    assert statistics.fmean(s.zmag for s in mag) == pytest.approx(S.MAG_FIELD_NED[2], abs=0.002)
    assert white_sigma([s.pressure_alt for s in baro]) == pytest.approx(S.BARO_ALT_NOISE, rel=0.1)
    for s in baro[:20]:   # pressure and pressure altitude are one measurement
        assert s.abs_pressure == pytest.approx(isa_pressure_pa(s.pressure_alt) / 100, rel=1e-12)


def test_same_seed_same_noise_different_seed_different():
    a, b, c = (samples(Sensors({}, seed=seed), 300) for seed in (7, 7, 8))
    assert a == b
    assert [s.xacc for s in a] != [s.xacc for s in c]
    ga, gb = (Sensors({}, seed=7) for _ in range(2))
    assert [ga.hil_gps(k * 4000, (1.0, 2.0, -3.0), (0.0, 0.0, 0.0)) for k in range(100)] == \
           [gb.hil_gps(k * 4000, (1.0, 2.0, -3.0), (0.0, 0.0, 0.0)) for k in range(100)]


def test_an_aircraft_grade_imu_scales_the_biases_alone():
    """imu_bias_scale: the turn-on and Gauss-Markov biases of accelerometer and gyro scale; the white noise, the
    other sensors and the random streams stay as they are."""
    mems, tactical = Sensors({}, seed=3), Sensors({"imu_bias_scale": 0.1}, seed=3)
    assert tactical.turn_on_bias == pytest.approx(tuple(0.1 * b for b in mems.turn_on_bias))
    a, b = samples(mems, 500), samples(tactical, 500)
    bias = [x.xacc - y.xacc for x, y in zip(a, b)]              # the same noise draws: only the bias differs
    assert white_sigma(bias) < 0.02 * white_sigma([x.xacc for x in a])      # only the bias walk's steps
    assert abs(bias[-1]) > 0.0 and [x.pressure_alt for x in a] == [y.pressure_alt for y in b]
    with pytest.raises(ValueError, match="imu_bias_scale"):
        Sensors({"imu_bias_scale": -1.0})


def test_noise_off_is_exact():
    sensors = Sensors({"noise": False})
    q = quat_from_euler(0.3, -0.2, 2.0)
    f, omega = (0.5, -0.25, -9.0), (0.1, -0.2, 0.3)
    s = samples(sensors, 1, f=f, omega=omega, q=q, alt=500.0)[0]
    assert (s.xacc, s.yacc, s.zacc, s.xgyro, s.ygyro, s.zgyro) == f + omega
    assert (s.xmag, s.ymag, s.zmag) == ned_to_body(q, *S.MAG_FIELD_NED)
    assert s.pressure_alt == 500.0 and s.abs_pressure == isa_pressure_pa(500.0) / 100
    assert sensors.turn_on_bias == (0.0,) * 6
    g = sensors.hil_gps(0, (10.0, -20.0, -30.0), (1.0, 2.0, -0.5))
    assert geodetic_to_ned(sensors.home, g.lat * 1e-7, g.lon * 1e-7, g.alt * 1e-3) == \
        pytest.approx((10.0, -20.0, -30.0), abs=0.01)
    assert (g.vn, g.ve, g.vd, g.vel) == (100, 200, -50, 224)
    assert g.cog == round(math.degrees(math.atan2(2, 1)) * 100) and g.fix_type == 3


def test_fields_updated_per_sample_type():
    out = samples(Sensors({}), RATE)                   # one second
    flags = [s.fields_updated for s in out]
    assert all(f & 0x3F == 0x3F for f in flags)        # accel + gyro every sample
    assert not any(f & 0x400 for f in flags)           # never differential pressure
    assert sum(1 for f in flags if f & S.FLAGS_MAG) == 100
    assert all(f & S.FLAGS_MAG in (0, 0x1C0) for f in flags)
    assert sum(1 for f in flags if f & S.FLAGS_BARO) == 50
    assert all(f & 0x1A00 in (0, 0x1A00) for f in flags)
    assert flags[0] == 0x3F | 0x1C0 | 0x1A00           # everything at t = 0
    assert set(flags) <= {0x3F, 0x3F | 0x1C0, 0x3F | 0x1A00, 0x3F | 0x1C0 | 0x1A00}


def test_mag_keeps_last_value_between_updates():
    out = samples(Sensors({}, seed=1), 10)
    for prev, cur in zip(out, out[1:]):
        if not cur.fields_updated & S.FLAGS_MAG:
            assert (cur.xmag, cur.ymag, cur.zmag) == (prev.xmag, prev.ymag, prev.zmag)


def test_gps_reports_delayed_position_at_its_rate():
    sensors = Sensors({"noise": False, "gps_delay_s": 0.1})
    v = (3.0, -4.0, -1.0)
    fixes = []
    for k in range(2 * RATE):
        t = k / RATE
        g = sensors.hil_gps(round(t * 1e6), tuple(c * t for c in v), v)
        if g:
            fixes.append((t, g))
    assert len(fixes) == 20 and fixes[0][0] == 0.0
    for t, g in fixes[2:]:
        pos = geodetic_to_ned(sensors.home, g.lat * 1e-7, g.lon * 1e-7, g.alt * 1e-3)
        assert pos == pytest.approx(tuple(c * (t - 0.1) for c in v), abs=0.012)   # degE7 ~ 1.1 cm
        assert g.time_usec == round(t * 1e6) and g.vel == 500


def test_gps_noise_and_slow_drift():
    home = S.DEFAULT_HOME
    white, drift = [], []
    for seed in range(8):
        sensors = Sensors({}, seed=seed)
        norths = []
        for k in range(30 * RATE):
            g = sensors.hil_gps(k * 4000, (0.0, 0.0, -10.0), (0.0, 0.0, 0.0))
            if g:
                norths.append(geodetic_to_ned(home, g.lat * 1e-7, g.lon * 1e-7, g.alt * 1e-3)[0])
                assert 10 <= g.satellites_visible <= 12
        white.append(white_sigma(norths))
        drift.append(abs(statistics.fmean(norths[-10:]) - statistics.fmean(norths[:10])))
    assert statistics.fmean(white) == pytest.approx(S.GPS_H_NOISE, rel=0.15)
    # 1 s means 30 s apart: wander 0.1 m * sqrt(1 - exp(-60/300)) = 0.043 m and white 0.022 m -> 0.05 m RMS
    assert math.sqrt(statistics.fmean(d * d for d in drift)) < 0.08
    assert sensors.eph == 11 and sensors.epv == 21     # cm, 1-sigma per axis


def test_baro_isa_at_home_altitude():
    s = samples(Sensors({"noise": False}), 1)[0]
    # ISA at 488 m: 955.98 hPa (954.6 hPa is the ISA value at 500 m)
    assert s.abs_pressure == pytest.approx(955.98, abs=0.01)
    assert s.pressure_alt == 488.0 and s.temperature == pytest.approx(11.828)
    assert isa_pressure_pa(0.0) == 101325.0


def test_geodetic_conversion_is_exactly_invertible():
    home = S.DEFAULT_HOME
    for ned in ((0.0, 0.0, 0.0), (1234.5, -987.6, -55.5), (-3.0, 4.0, 2.0)):
        assert geodetic_to_ned(home, *ned_to_geodetic(home, *ned)) == pytest.approx(ned, abs=1e-9)
    lat, lon, _ = ned_to_geodetic(home, 111.32, 0.0, 0.0)
    assert lat - home[0] == pytest.approx(0.001, rel=1e-3)


def test_bad_sensor_config():
    with pytest.raises(ValueError, match="unknown keys"):
        Sensors({"gps_rate": 5})
    with pytest.raises(ValueError, match="mag_rate_hz"):
        Sensors({"mag_rate_hz": 0})


# -- Simulation API -----------------------------------------------------------------

def test_simulation_lockstep_sequence():
    sim = Simulation("quad_x", seed=1)
    assert sim.time_usec == 0 and sim.dt == 1 / 250
    first = sim.sensor_sample()
    assert isinstance(first, SensorSample) and first.time_usec == 0 and first.fields_updated == 0x1BFF
    assert isinstance(sim.gps_sample(), GpsSample)
    gps = 0
    for k in range(1, RATE + 1):
        sim.step([0.0] * 4 + [0.7, -1.0])             # extra entries ignored
        s = sim.sensor_sample()
        gps += sim.gps_sample() is not None
        assert s.time_usec == 4000 * k
    assert gps == 10 and sim.time_usec == 1_000_000
    assert s.zacc == pytest.approx(-G, abs=0.2)
    truth = sim.truth()
    assert isinstance(truth, TruthSample) and truth.pos_ned == (0.0, 0.0, 0.0)
    assert (truth.lat_deg, truth.lon_deg, truth.alt_m) == S.DEFAULT_HOME
    with pytest.raises(ValueError, match="3 controls for 4 motors"):
        sim.step([0.5] * 3)


def test_simulation_is_reproducible_from_seed():
    def fly(seed):
        sim = Simulation("x8", env={"wind_speed": 4, "turbulence": {"w20": 7.7}}, seed=seed)
        out = []
        for _ in range(200):
            sim.step([0.75] * 8)
            out.append((sim.sensor_sample(), sim.gps_sample(), sim.truth()))
        return out
    a, b, c = fly(11), fly(11), fly(12)
    assert a == b and a != c
    assert a[-1][2].pos_ned[2] < -0.1                  # it climbed


def test_simulation_truth_in_flight():
    sim = Simulation("quad_x", env={"wind_speed": 5.0, "wind_dir_deg": 90.0}, sensors={"noise": False})
    sim.body.reset(position=(0.0, 0.0, -20.0), rotor_speed=math.sqrt(1 / sim.vehicle.thrust_to_weight))
    for _ in range(RATE):
        sim.step([sim.body.w[0]] * 4)
    t = sim.truth()
    assert t.alt_m == pytest.approx(508.0, abs=1e-3)
    assert t.vel_ned[1] < -0.5                          # wind from the east pushes west
    assert t.airspeed == pytest.approx(math.dist(t.vel_ned, (0.0, -5.0, 0.0)))
    s = sim.sensor_sample()
    assert s.pressure_alt == pytest.approx(t.alt_m)
    assert (s.xacc, s.yacc, s.zacc) == pytest.approx(sim.body.specific_force_body())
