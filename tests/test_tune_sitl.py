"""Issue #7 end to end in SITL (missions/scenarios/tune_x8.toml): an X8 whose mass and drag
the FCC and the tool are not told about is identified from its own flight log, retuned,
and flown with the result. Truth is the simulator's vehicle file."""
import json

import numpy as np
import pytest

from conftest import inst
from sim_bridge.vehicle import load_vehicle
from sitl.scenario_run import run_scenario


@pytest.mark.long
def test_identify_retune_and_fly_an_unknown_x8(tmp_path):
    s = run_scenario("tune_x8", instance=inst(77), run_dir=str(tmp_path))
    assert s["ok"], s.get("error")
    truth = {row["quantity"]: row for row in s["tune"]["truth"]}
    true = load_vehicle("missions/vehicles/x8_unknown.toml")
    assert truth["MDL_C_LON"]["true"] == pytest.approx(true.drag[0])          # the table compares with it
    for name in ("MDL_C_LON", "MDL_C_LAT", "MDL_C_DOWN"):                     # drag within 10 %
        assert abs(truth[name]["error_pct"]) < 10.0, truth[name]
    assert abs(truth["MDL_C_THR"]["error_pct"]) < 2.0                         # C_thr = n T_max / m: the mass
    for axis in ("roll", "pitch", "yaw"):                                     # the rate-stabilised models
        assert abs(truth[f"{axis} dc_gain"]["error_pct"]) < 5.0 and abs(truth[f"{axis} wn"]["error_pct"]) < 5.0
    # throttle -> a_down: the small-signal C_thr and the motors' lag (a mean of their 0.04/0.06 s)
    assert abs(truth["thrust C_thr"]["error_pct"]) < 10.0 and abs(truth["thrust tau"]["error_pct"]) < 15.0
    with open(s["tune"]["params_file"]) as f:
        tuned = json.load(f)
    tuned = tuned.get("params", tuned)
    assert tuned["MDL_C_LON"] == pytest.approx(truth["MDL_C_LON"]["identified"], rel=1e-6)
    log = np.load(tmp_path / "tuned" / "hover" / "fcc_log.npz")                # the FCC booted with the file
    assert float(log["param.MDL_C_LON"]) == pytest.approx(tuned["MDL_C_LON"], rel=1e-6)
    tuned_runs = s["validation"]["tuned"]
    assert tuned_runs["hover"]["hover_rms_horizontal_m"] <= 0.10 and tuned_runs["hover"]["hover_rms_altitude_m"] <= 0.15
    assert tuned_runs["mission"]["max_cross_track_m"] <= 0.5 and tuned_runs["mission"]["land_error_m"] <= 0.5
    assert {p.rsplit("/", 1)[-1] for p in s["pngs"]} >= {"rate_roll.png", "rate_pitch.png", "rate_yaw.png",
                                                         "rate_thrust.png", "drag.png", "designs.png"}
    assert s["passed"]
