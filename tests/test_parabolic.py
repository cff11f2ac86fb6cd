"""Seed 003: Taylor-mode automatic differentiation, the feedback linearisation's structure, and the
ballistic phase flown on the simulator's transport (sitl/experiments/parabolic.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fcc.control import taylor as T
from fcc.control.taylor import Jet
from sim_bridge.vehicle import load_vehicle
from vocab.atmosphere import air, gravity


def test_jets_give_the_derivatives_of_elementary_functions():
    t = Jet.variable(0.3, 4)
    for jet, exact in ((T.sin(t * t), lambda x: math.sin(x * x)), (T.atan2(T.sin(t), 1.0 + t), None),
                       (T.sqrt(1.0 + t * t) / (2.0 + T.cos(t)), lambda x: math.sqrt(1 + x * x) / (2 + math.cos(x))),
                       (T.asin(0.5 * t), lambda x: math.asin(0.5 * x)), (T.atan(t), math.atan)):
        f = exact or (lambda x: math.atan2(math.sin(x), 1.0 + x))
        h = 1e-2          # central differences, 5-point: the 1st and 2nd derivatives to ~1e-8
        fd1 = (-f(0.3 + 2 * h) + 8 * f(0.3 + h) - 8 * f(0.3 - h) + f(0.3 - 2 * h)) / (12 * h)
        fd2 = (-f(0.3 + 2 * h) + 16 * f(0.3 + h) - 30 * f(0.3) + 16 * f(0.3 - h) - f(0.3 - 2 * h)) / (12 * h * h)
        assert jet.derivative(0) == pytest.approx(f(0.3), abs=1e-12)
        assert jet.derivative(1) == pytest.approx(fd1, abs=1e-7)
        assert jet.derivative(2) == pytest.approx(fd2, abs=1e-5)


def test_the_taylor_expansion_of_an_ode_is_its_solution():
    """z' = -z^2, z(0) = 1: z = 1/(1 + t) = 1 - t + t^2 - t^3 + ..."""
    (z,) = T.ode_taylor(lambda s: [-1.0 * s[0] * s[0]], [1.0], 4)
    assert z.c == pytest.approx([1.0, -1.0, 1.0, -1.0, 1.0])


@pytest.fixture(scope="module")
def entry():
    from sitl.experiments import parabolic as pb
    v = load_vehicle("zero_g")
    vel, euler, rates, thrust, _ = pb.entry_state(v, 0.0)
    return pb.model(v), [*vel, *euler, *rates, thrust / v.max_thrust, 0.0]


def test_two_integrators_on_the_throttle_give_relative_degrees_3_3_3_2_and_an_invertible_decoupling(entry):
    from fcc.fixedwing.parabolic import ORDERS, N_STATE, decoupling, relative_degrees
    m, z = entry
    rho, g = air(6000.0).density, gravity(6000.0)
    assert relative_degrees(m, z, rho, g) == ORDERS == (3, 3, 3, 2)
    assert sum(ORDERS) == N_STATE                  # full linearisation: no zero dynamics
    _, _, a = decoupling(m, z, rho, g)
    assert np.linalg.cond(a) < 1e4                 # 231 at the entry


def test_the_output_derivatives_agree_with_a_simulated_trajectory(entry):
    """y, y', y'', y''' by the jets against a polynomial fit of the outputs along an RK4 trajectory."""
    from fcc.fixedwing.parabolic import dynamics, output_derivatives, outputs
    m, z = entry
    rho, g = air(6000.0).density, gravity(6000.0)
    u = (0.3, 0.01, 0.02, -0.01)

    def f(s):
        return [float(x) for x in dynamics(m, s, u, rho, g)]

    h, traj = 0.01, [z]
    for _ in range(6):
        s = traj[-1]
        k1 = f(s)
        k2 = f([a + h / 2 * b for a, b in zip(s, k1)])
        k3 = f([a + h / 2 * b for a, b in zip(s, k2)])
        k4 = f([a + h * b for a, b in zip(s, k3)])
        traj.append([a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)])
    ys = np.array([[float(y) for y in outputs(s)] for s in traj])
    jets = output_derivatives(m, z, u, rho, g, 3)
    t = np.arange(len(ys)) * h
    for i in range(4):
        c = np.polyfit(t, ys[:, i], 5)[::-1]
        np.testing.assert_allclose(jets[i], [c[0], c[1], 2 * c[2], 6 * c[3]], rtol=1e-3, atol=1e-5)


def test_the_ballistic_phase_holds_microgravity_for_over_15_s():
    """The issue's goal, on the true state: |a| < 0.01 g for at least 15 s; measured 16.6 s (exact entry),
    16.4 s with 0.02 rad / rad/s perturbations; velocity within 0.03 m/s of the parabola after 5 s."""
    from sitl.experiments import parabolic as pb
    m = pb.metrics(pb.fly(load_vehicle("zero_g"), 20.0, perturbation=0.02))
    assert m["micro_g_s"] >= 15.0, m
    assert m["accel_g_max_after_5s"] < 0.01
    assert m["vel_err_after_5s_mps"] < 0.1
    assert m["pos_err_max_m"] < 3.0                # measured 1.6 m: the first second's transient


def test_the_whole_manoeuvre_pulls_up_floats_15_s_and_pulls_out_to_level_flight():
    """Level at 150 m/s, the back-stepping pull-up to 45 deg, the push-over, the ballistic phase to -45 deg,
    the pull-out: measured 15.8 s below 0.01 g (the goal: 15), residual <= 0.0013 g, within 0.33 m of the
    parabola fixed at t_in, 2.9 g at most in the pull-out, no abort."""
    from sitl.experiments import parabolic as pb
    run = pb.fly_manoeuvre(load_vehicle("zero_g"), 60.0)
    m = pb.manoeuvre_metrics(run)
    assert m["aborted"] == "" and m["end_phase"] == "pull-out" and abs(m["end_gamma_deg"]) < 1.0
    assert m["micro_g_s"] >= 15.0 and m["accel_g_max_after_5s"] < 0.005, m
    assert m["pos_err_max_m"] < 1.0 and m["vel_err_after_5s_mps"] < 0.02
    assert m["load_g_max"] < pb.LOAD_BOX_G[1] + 0.5            # the pull-up and pull-out stay near 2-3 g
    assert {"level", "pull-up", "ballistic", "pull-out"} == set(run.phase)


def test_leaving_the_box_aborts_to_level_flight():
    from sitl.experiments import parabolic as pb
    assert pb._box(math.radians(16.0), 1.0, 120.0).startswith("alpha")
    assert pb._box(0.0, 2.8, 120.0).startswith("load factor")
    assert pb._box(0.0, 0.0, 60.0).startswith("speed")
    assert pb._box(0.0, 0.0, 120.0) == ""


def test_a_ground_station_flies_the_parabola_mode_on_the_fcc(tmp_path):
    """Through MAVLink (missions/scenarios/parabola.toml): DO_SET_MODE to PARABOLA (custom main 4, sub 20) is
    accepted and shows in HEARTBEAT, the FCC pulls up, floats, pulls out and hands back to LOITER. On its
    estimated state the 0 g is rougher than on the truth: measured 12.1 s below 0.01 g, 0.007 g RMS."""
    from conftest import inst
    from sitl.scenario_run import run_scenario
    s = run_scenario("parabola", instance=inst(68), run_dir=str(tmp_path / "run"))
    texts = [text for _, _, text in s["events"]]
    order = [texts.index(x) for x in ("Mode PARABOLA", "Parabola: pull-up", "Parabola: 0 g", "Parabola: fixed",
                                      "Parabola: pull-out", "Mode LOITER")]
    assert order == sorted(order), texts
    f = s["figures"]
    assert s["passed"] and f["aborted"] == "" and f["ballistic_s"] > 12.0, f
    assert f["micro_g_s"] >= 8.0 and f["accel_g_rms"] < 0.02
    log = dict(np.load(tmp_path / "run" / "fcc_log.npz"))
    assert (log["VehicleStatus.sub_mode"] == 20).any()          # logged
    assert log["BallisticCommand.fixed"].any()


def test_the_parabola_mode_is_refused_where_the_airframe_does_not_offer_it():
    from fcc.commander import Commander
    from fcc.fixedwing import vehicle
    from fcc.app import param_groups
    from fcc.params import ParamStore
    from fcc.airframes import load_airframe
    from fcc.topics import Bus
    from vocab import modes
    from vocab.params import collect
    for name, offered in (("a37", False), ("zero_g", True)):
        p = ParamStore(collect(param_groups("fixedwing")), load_airframe(name).params)
        c = Commander(Bus(), p, **vehicle.commander_options(p))
        ok, why = c.set_mode(*modes.PARABOLA)
        assert ok == offered, (name, why)
        assert offered or "not available" in why
