"""Mean wind, 1-cosine gust and Dryden turbulence of sim_bridge.environment."""
import math
import statistics

import pytest

from sim_bridge.environment import FT, GUST_MIN_CONVECTION, Environment, dryden_low_altitude

POS = (0.0, 0.0, -3.0)


def test_calm_by_default_and_wind_direction_is_where_it_blows_from():
    assert Environment({}).wind_ned(5.0, POS) == (0.0, 0.0, 0.0)
    assert Environment({"wind_speed": 5.0}).wind_ned(0.0, POS) == pytest.approx((-5.0, 0.0, 0.0))
    assert Environment({"wind_speed": 5.0, "wind_dir_deg": 90}).wind_ned(0.0, POS) == \
        pytest.approx((0.0, -5.0, 0.0))
    with pytest.raises(ValueError, match="unknown keys"):
        Environment({"wind": 3})


@pytest.mark.parametrize("wind_speed", [0.0, 10.0])
def test_one_minus_cosine_gust_profile(wind_speed):
    amp, length, start = (5.0, -5.0, 2.5), 10.0, 2.0
    env = Environment({"wind_speed": wind_speed, "gust": {"amplitude": list(amp), "length_m": length,
                                                          "start_s": start}})
    u = max(wind_speed, GUST_MIN_CONVECTION)
    t_peak, t_end = start + length / u, start + 2 * length / u
    assert env.gust_ned(start - 0.01) == (0.0, 0.0, 0.0)
    assert env.gust_ned(t_peak) == pytest.approx(amp)
    assert env.gust_ned(start + 0.5 * length / u) == pytest.approx(tuple(a / 2 for a in amp))   # x = L/2
    assert env.gust_ned(start + 1.5 * length / u) == pytest.approx(tuple(a / 2 for a in amp))   # symmetric
    assert env.gust_ned(t_end + 0.01) == (0.0, 0.0, 0.0)
    ts = [start + k * 0.01 for k in range(round((t_end - start) / 0.01) + 1)]
    peak_t = max(ts, key=lambda t: env.gust_ned(t)[0])
    assert peak_t == pytest.approx(t_peak, abs=0.01)
    assert env.wind_ned(t_peak, POS) == pytest.approx((amp[0] - wind_speed, amp[1], amp[2]))


def test_dryden_parameters_follow_mil_f_8785c():
    su, sw, lu, lw = dryden_low_altitude(15.0, 1000 * FT)     # at 1000 ft the three axes coincide
    assert (su, sw) == pytest.approx((1.5, 1.5)) and (lu, lw) == pytest.approx((1000 * FT, 1000 * FT))
    su, sw, lu, lw = dryden_low_altitude(15.0, 0.0)           # clipped at 10 ft
    assert lw == pytest.approx(10 * FT)
    assert su / sw == pytest.approx(1 / (0.177 + 0.00823) ** 0.4)
    assert lu == pytest.approx(10 * FT / (0.177 + 0.00823) ** 1.2)


def turbulence(seed, seconds=600.0, dt=0.01, airspeed=20.0, w20=15.0):
    env = Environment({"wind_speed": 0.0, "turbulence": {"w20": w20}}, seed=seed)
    return [env.wind_ned(k * dt, POS, airspeed) for k in range(round(seconds / dt))]


def test_turbulence_intensity_and_time_scale():
    su, sw, lu, lw = dryden_low_altitude(15.0, 3.0)           # 2.94, 1.5 m/s; 23.0, 3.05 m
    series = turbulence(seed=1)
    for axis, sigma in ((0, su), (1, su), (2, sw)):
        xs = [w[axis] for w in series]
        assert statistics.pstdev(xs) == pytest.approx(sigma, rel=0.15)
        assert abs(statistics.fmean(xs)) < 0.3 * sigma
    # u is first-order: autocorrelation exp(-tau V / L_u) = exp(-1) at tau = L_u / V
    lag = round(lu / 20.0 / 0.01)
    xs = [w[0] for w in series]
    m = statistics.fmean(xs)
    rho = statistics.fmean((a - m) * (b - m) for a, b in zip(xs, xs[lag:])) / statistics.pvariance(xs)
    assert rho == pytest.approx(math.exp(-1), abs=0.12)


def test_turbulence_seeded_and_advanced_once_per_time():
    a, b, c = turbulence(3, 5.0), turbulence(3, 5.0), turbulence(4, 5.0)
    assert a == b and a != c
    env = Environment({"turbulence": {"w20": 7.7}}, seed=3)
    first = env.wind_ned(0.1, POS)
    assert env.wind_ned(0.1, POS) == first                     # same t: no advance
    assert env.wind_ned(0.2, POS) != first
    assert Environment({"turbulence": {"w20": 0.0}}).wind_ned(1.0, POS) == (0.0, 0.0, 0.0)


def test_wind_shear_follows_the_logarithmic_profile():
    """MIL-F-8785C 3.7.3: wind_speed at 20 ft, ln(h/z0)/ln(20 ft/z0) above and below it, 0 under z0."""
    env = Environment({"wind_speed": 10.0, "wind_dir_deg": 270.0, "shear": {"z0_m": 0.6}})
    assert env.wind_ned(0.0, (0.0, 0.0, -20 * FT))[1] == pytest.approx(10.0)          # from the west: blows east
    assert env.wind_ned(0.0, (0.0, 0.0, -100.0))[1] == pytest.approx(
        10.0 * math.log(100.0 / 0.6) / math.log(20 * FT / 0.6))
    assert env.wind_ned(0.0, (0.0, 0.0, -0.3)) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="shear"):
        Environment({"shear": {"z0_m": 10.0}})


def test_an_aircraft_flies_through_a_frozen_gust_at_its_airspeed():
    """Seed 001's gust: [5, 5, 5] m/s, 10 spans of the A-37 (103 m), entered at t = 100 s: flown at
    100 m/s, the peak comes 1.03 s in and the air is calm again at 2.06 s."""
    span = 10.302
    env = Environment({"gust": {"amplitude": [5.0, 5.0, 5.0], "length_m": 10 * span, "start_s": 100.0,
                                "convected_by": "airspeed"}})
    dt, seen = 0.004, {}
    for k in range(round(103.0 / dt)):
        t = k * dt
        seen[round(t, 3)] = env.wind_ned(t, (0.0, 0.0, -1000.0), airspeed=100.0)
    assert seen[99.996] == (0.0, 0.0, 0.0)
    assert seen[101.032][0] == pytest.approx(5.0, abs=1e-3)
    assert seen[102.1] == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="convected_by"):
        Environment({"gust": {"amplitude": [1, 0, 0], "convected_by": "ground"}})


def test_dryden_above_2000_ft_is_isotropic_with_the_standards_intensities():
    """MIL-F-8785C medium/high altitude: L = 1750 ft on every axis, sigma from Fig. 11 (moderate,
    1e-3: 10.6 ft/s at 3750 ft); between 1000 and 2000 ft the two models blend linearly."""
    from sim_bridge.environment import dryden, dryden_low_altitude
    su, sw, lu, lw = dryden(15.4, 3750 * FT)
    assert su == sw == pytest.approx(10.6 * FT) and lu == lw == pytest.approx(1750 * FT)
    assert dryden(15.4, 3750 * FT, "1e-5")[0] == pytest.approx(23.0 * FT)
    assert dryden(7.7, 1000.0) == dryden(7.7, 1000.0, "1e-2")            # light: 1e-2
    low, high = dryden_low_altitude(15.4, 1000 * FT), dryden(15.4, 2000 * FT)
    assert dryden(15.4, 1500 * FT) == pytest.approx(tuple((a + b) / 2 for a, b in zip(low, high)))
    env = Environment({"turbulence": {"w20": 15.4, "probability": "1e-4"}}, seed=1)
    assert env.wind_ned(0.0, (0.0, 0.0, -1500.0)) != (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="probability"):
        Environment({"turbulence": {"w20": 7.7, "probability": "1e-9"}})
