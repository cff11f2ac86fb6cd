"""Failsafes, each fault injected mid-mission by a bundled scenario file
(missions/scenarios/*.toml), judged on ground truth and the STATUSTEXTs the
ground station received (sitl.scenario_run).

- low_battery / link_loss: emergency return to the first take-off
  position, touchdown within 0.5 m, disarmed.
- link_blip: a link drop shorter than FS_GCS_TIMEOUT does nothing.
- critical_battery: lands where it is. geofence: RTL. imu_loss: critical
  failure, motors stopped.
- gps_loss: lands in place on attitude + baro, within 3 m of where the
  landing began (drag-measured velocity damped, see fcc/multirotor/control/cascade.py).
"""
import numpy as np
import pytest

from conftest import inst, mavlink_client
from sitl.scenario_run import run_scenario

PASSING = ["low_battery", "link_loss", "link_blip", "critical_battery", "geofence", "imu_loss", "gps_loss"]


def _fly(tmp_path, name, instance):
    summary = run_scenario(name, instance=instance, run_dir=str(tmp_path / name))
    return summary, summary["expect"]


@pytest.mark.parametrize("name", PASSING)
def test_scenario(tmp_path, name):
    summary, verdicts = _fly(tmp_path, name, inst(18))
    assert summary["expect"], summary.get("error")
    assert summary["passed"], (verdicts, summary.get("error"), summary["events"])
    if name == "low_battery":       # home before the pack reached the critical level (3S x 3.5 V)
        truth = np.load(tmp_path / name / "truth.npz")   # judged as the FCC does: held for BAT_LOW_T = 3 s
        n = int(round(3.0 / (truth["t"][1] - truth["t"][0])))
        assert np.convolve(truth["battery_v"], np.ones(n) / n, mode="valid").min() > 3 * 3.5
        assert not any("critical" in text.lower() for _, _, text in summary["events"])
        log = np.load(tmp_path / name / "fcc_log.npz")             # the cause is in the flight log
        assert log["HealthStatus.battery_low"].max() == 1.0


def test_gps_loss_with_the_ffpid_baseline_lands_and_disarms(tmp_path):
    """Regression: without GPS the FF-PID baseline read the FL controller's
    thrust state (AttributeError, a task fault), and the position module
    published no descending reference, so the land detector never saw the
    touchdown of a controller that holds hover throttle on the ground."""
    summary = run_scenario("gps_loss", instance=inst(18), run_dir=str(tmp_path), params={"ACC_CTRL": 1})
    assert summary["passed"], (summary["expect"], summary.get("error"), summary["events"])
    assert summary["fcc"]["task_faults"]["errors"] == 0


def test_link_loss_before_any_gcs_was_seen_does_nothing(tmp_path):
    """The FCC never heard a GCS heartbeat: the link-loss failsafe stays quiet."""
    summary = run_scenario("link_blip", instance=inst(18), run_dir=str(tmp_path / "silent"), gcs_heartbeat=False)
    assert summary["passed"], summary["expect"]
    assert not any("link lost" in text.lower() for _, _, text in summary["events"])


def test_sitl_fault_injects_at_run_time(sitl_factory, capsys):
    """`sitl fault` reaches a running simulator; a bad fault is refused with its reason."""
    from sitl.cli import main
    procs = sitl_factory(inst(19))
    # the simulator answers faults between its steps: only once the FCC (slow to boot on a busy machine) drives it
    api = mavlink_client(procs.cfg.instance)
    assert api.wait_heartbeat(timeout=30), "no FCC heartbeat"
    api.close()
    assert main(["fault", "gps_degrade", "noise_m=2.0", "--instance", str(inst(19))]) == 0
    assert '"ok": true' in capsys.readouterr().out
    assert main(["fault", "motor_failure", "motor=9", "--instance", str(inst(19))]) == 1
    assert "motor" in capsys.readouterr().out
    assert procs.alive()
