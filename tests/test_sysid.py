"""Identification excitation (fcc/control/sysid.py): signals, the DO_SYSID command, the flight log."""
import math
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from conftest import inst
from fcc.control.sysid import excitation
from fcc.services.commands import MAV_CMD_DO_SYSID
from sitl.flight import FlightRecord, run_flight
from sitl.processes import SitlConfig

M = mavlink


def test_chirp_sweeps_from_f0_to_f1_with_faded_ends():
    t = np.arange(0.0, 20.0, 0.001)
    e = np.array([excitation(0, x, 20.0, 0.5, 4.0, 0.3) for x in t])
    crossings = t[1:][np.diff(np.sign(e)) != 0]
    early, late = np.diff(crossings[(crossings > 1.5) & (crossings < 3.0)]), np.diff(crossings[crossings > 18.0])
    f_early, f_late = 0.5 / early.mean(), 0.5 / late.mean()
    assert f_early == pytest.approx(0.5 + 3.5 * 2.25 / 20.0, rel=0.05)     # f(t) = f0 + (f1 - f0) t / T
    assert f_late == pytest.approx(0.5 + 3.5 * 19.0 / 20.0, rel=0.05)
    assert e[0] == 0.0 and abs(e[-1]) < 1e-3 and np.abs(e).max() == pytest.approx(1.0, abs=1e-3)
    assert excitation(0, 20.0, 20.0, 0.5, 4.0, 0.3) == 0.0                  # nothing after the end


@pytest.mark.parametrize("signal, pattern", [(1, [1, -1, 0, 0]), (2, [1, 1, 1, -1, -1, 1, -1, 0, 0, 0])])
def test_doublets_and_3211_follow_their_unit_pattern(signal, pattern):
    unit = 0.4
    got = [excitation(signal, (k + 0.5) * unit, 60.0, 0.0, 0.0, unit) for k in range(2 * len(pattern))]
    assert got == [float(p) for p in pattern * 2]                          # and it repeats


def excite_pitch(gcs, plan, rec: FlightRecord):
    gcs.wait_heartbeat()
    assert gcs.command_ok(MAV_CMD_DO_SYSID, 2, 0, 0.05, 6.0) == M.MAV_RESULT_DENIED     # on the ground
    assert gcs.command_ok(MAV_CMD_DO_SYSID, 7, 0, 0.05, 6.0) == M.MAV_RESULT_DENIED     # no axis 7
    gcs.arm(60)
    gcs.take_off(15.0, 60)
    gcs.hold(3.0)
    rec.mark("sysid", gcs)
    assert gcs.command_ok(MAV_CMD_DO_SYSID, 2, 0, 0.05, 6.0, 0.5, 3.0) == M.MAV_RESULT_ACCEPTED
    gcs.wait(lambda: any("SysId done" in text for _, _, text in gcs.statustexts), 10, "excitation done")
    rec.mark("done", gcs)
    gcs.command_ok(M.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan)
    gcs.wait(lambda: not gcs.armed, 60, "landed")


def test_do_sysid_excites_the_pitch_mixer_input_and_the_log_has_it(tmp_path):
    cfg = SitlConfig(instance=inst(76), run_dir=str(tmp_path), fcc_args=["--param", "LOG_RATE_HZ=250"])
    summary = run_flight(cfg, None, script=excite_pitch)
    assert summary["ok"], summary.get("error")
    log = np.load(tmp_path / "fcc_log.npz")
    t, active, value = (log[f"SysIdStatus.{k}"] for k in ("t_us", "active", "value"))
    on = active > 0.5
    span = (t[on][-1] - t[on][0]) * 1e-6
    assert span == pytest.approx(6.0, abs=0.01) and set(log["SysIdStatus.axis"][on]) == {2.0}
    assert np.abs(value[on]).max() == pytest.approx(0.05, rel=0.01)
    assert np.diff(log["ActuatorControls.t_us"]).max() == 4000                 # logged at the full 250 Hz
    ctl_t = log["ActuatorControls.t_us"]
    window = (ctl_t >= t[on][0]) & (ctl_t <= t[on][-1])
    q = np.interp(ctl_t[window], log["VehicleAttitude.t_us"], log["VehicleAttitude.q"])
    assert np.std(q) > 0.1 and np.std(log["ActuatorControls.roll"][window]) < 0.2 * np.std(
        log["ActuatorControls.pitch"][window])                                # pitch moved, roll hardly
    assert float(log["param.MIX_RATE_Q"]) == pytest.approx(0.079)              # the flown gains are in the log


def test_flight_log_is_written_when_no_identification_ran(tmp_path):
    """SysIdStatus is logged but only published by an excitation: its absence must not lose the log."""
    from fcc.logger import TopicLogger
    from fcc.topics import Bus, SysIdStatus, VehicleStatus
    bus = Bus()
    log = TopicLogger(bus, topics=(VehicleStatus, SysIdStatus))
    bus.publish(VehicleStatus(**{f: 0 for f in VehicleStatus.__slots__}))
    log.update(0)
    log.write(str(tmp_path / "log.npz"), {"MIX_RATE_Q": 0.079})
    data = np.load(tmp_path / "log.npz")
    assert "VehicleStatus.armed" in data.files and not any(k.startswith("SysIdStatus") for k in data.files)
    assert float(data["param.MIX_RATE_Q"]) == 0.079


def test_gcs_sysid_excites_a_live_vehicle(sitl_factory, capsys):
    """`gcs sysid` against a running SITL (wall clock, 10x): refused on the ground, then a
    pitch doublet in a hover, followed to its end."""
    from conftest import mavlink_client
    from gcs_tools.cli import main
    n = inst(78)
    sitl_factory(n, speed=10.0)
    assert main(["sysid", "pitch", "--duration", "3", "--instance", str(n), "--timeout", "30"]) == 1
    assert "not in the air" in capsys.readouterr().err
    api = mavlink_client(n)
    api.wait_heartbeat(timeout=30)
    arm, takeoff = (M.MAV_CMD_COMPONENT_ARM_DISARM, (1,)), (M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, 0, 0, 8.0))
    for command, params in (arm, takeoff):
        for _ in range(30):                                  # arming waits for the estimator to converge
            api.mav.command_long_send(1, 1, command, 0, *params, *[0.0] * (7 - len(params)))
            ack = api.recv_match(type="COMMAND_ACK", blocking=True, timeout=2)
            if ack is not None and ack.result == M.MAV_RESULT_ACCEPTED:
                break
        else:
            pytest.fail(f"command {command} not accepted")
    deadline = time.monotonic() + 30.0
    while not ((hb := api.recv_match(type="EXTENDED_SYS_STATE", blocking=True, timeout=1)) and hb.landed_state == 2):
        assert time.monotonic() < deadline, "never in the air after the take-off"
    assert main(["sysid", "pitch", "--signal", "doublets", "--amp", "0.03", "--duration", "3",
                 "--instance", str(n), "--timeout", "30"]) == 0
    out = capsys.readouterr().out
    assert "SysId: pitch doublets, amplitude 0.03, 3 s" in out and "SysId done: pitch doublets" in out
