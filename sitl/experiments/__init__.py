"""Seed 004's three experiments as scenario kinds (``[experiment] kind = ...``).

- ``accel_steps`` (sitl.experiments.accel_steps): FL vs FF-PID on
  acceleration steps and ramps, section 4.1, Figs. 3-4 and 8;
- ``moving_platform`` (sitl.experiments.moving_platform): a companion process
  lands the vehicle on a moving deck by Eq. 32, section 4.2, Figs. 12-13;
- ``pick_and_place`` (sitl.experiments.pick_place): the X8 carries an object
  with its magnetic gripper on a mission, section 4.3, Figs. 16-17;
- ``tune`` (sitl.experiments.tune): section 3.3's procedure end to end, an
  identification flight, ``gcs tune`` on its log, flights with the result;
- ``parabola`` (sitl.experiments.parabolic, seed 003): a ground station asks the
  FCC for the PARABOLA mode and the flight is judged on its microgravity;
- ``track`` (sitl.experiments.gain_scheduled, seed 000): a ground station asks the
  fighter's FCC for the TRACK mode, judged on its errors against the reference.

``plan_for(scenario)`` checks the [experiment] table before anything flies.
"""
from __future__ import annotations

from sitl.experiments import accel_steps, gain_scheduled, moving_platform, parabolic, pick_place, tune


def plan_for(scenario):
    """The experiment's typed plan, or None for a plain mission scenario."""
    table = scenario.experiment
    kind = table.get("kind")
    if kind == "accel_steps":
        return accel_steps.plan_from_table(table, scenario.path)
    if kind == "moving_platform":
        return moving_platform.plan_from_table(table, scenario.world, scenario.path)
    if kind == "pick_and_place":
        return pick_place.plan_from_table(table, scenario.world, scenario.path)
    if kind == "tune":
        return tune.plan_from_table(table, scenario.path)
    if kind == "parabola":
        return parabolic.plan_from_table(table, scenario.path)
    if kind == "track":
        return gain_scheduled.plan_from_table(table, scenario.path)
    return None


def runner_for(plan):
    """``run_experiment(plan, cfg)`` of an experiment that flies itself (None: a mission flies it)."""
    return {accel_steps.AccelStepPlan: accel_steps.run_experiment,
            moving_platform.PlatformPlan: moving_platform.run_experiment,
            tune.TunePlan: tune.run_experiment, parabolic.ParabolaPlan: parabolic.run_experiment,
            gain_scheduled.TrackPlan: gain_scheduled.run_experiment}.get(type(plan))
