"""The tuning result as FCC parameters, and the files the FCC and the ground tools load.

``fcc_params`` maps the designs onto the FCC's parameter names and units
(the ``Param`` declarations of fcc/model.py, fcc/control/*.py, fcc/multirotor/control/*.py,
fcc/estimation/accel_observer.py):

    MDL_C_THR, MDL_C_LON/LAT/DOWN    Step 4 (Appendix B), m/s^2 per unit throttle, 1/s
    ATT_R_* / ATT_P_*                Step 2, Eq. 27, angle PID on radians:
                                     KP 1/rad, KI 1/(rad s), FF 1/s, KD s/rad, WC rad/s
                                     (outputs the normalised torque delta the mixer takes)
    YAW_R_KFF/KP/KI/FF               Step 3, Eq. 28 on rad/s: KFF, KP s/rad, KI 1/rad, FF 1/s
    OBS_L_H, OBS_L_V                 Step 5, Eq. 30, 1/s (lon and lat share OBS_L_H)
    FL_H_* / FL_V_*                  Eq. 20-22: KP 1/s, KI 1/s^2, FF 1/s
    POS_H_WN/ZETA, POS_V_WN/ZETA     Eq. 34: the FCC computes K_P = w_n^2, K_D = 2 zeta w_n

Only the parameters given are produced (a partial file: the others keep
their airframe defaults). The seed identifies pitch only and takes roll
equal by symmetry (Appendix A): ``roll=None`` copies the pitch gains.

Files (``write_param_file``; the format from the extension or ``fmt``):

    qgc   (.params, .txt)  QGroundControl's ``sysid compid NAME VALUE TYPE`` lines, written by
                           gcs_tools.param_client.write_file: ``gcs params load FILE`` sets them
                           on a running FCC (over MAVLink, float32), and QGC/MAVProxy read it.
    json  (.json)          the FCC's own per-instance file, ``<state-dir>/params.json`` (a JSON
                           object NAME: value, as fcc.params.ParamStore saves it): loaded at boot.
    toml  (.toml)          a ``[params]`` table for an airframe file (fcc/airframes/*.toml).

Every value is checked against the FCC's parameter table (name known,
within its bounds) before anything is written.
"""
from __future__ import annotations

import json
import math
import os
import tomllib

from gcs_tools.tune.design import observer_gain
from vocab.params import fcc_table

__all__ = ["fcc_param_table", "check_params", "fcc_params", "write_param_file", "read_param_file"]


def fcc_param_table() -> dict:
    """{name: vocab.params.Param} of the whole FCC, as it ships its table (vocab/fcc_parameters.json)."""
    return fcc_table()


def check_params(params: dict, table: dict | None = None) -> dict:
    """Each value validated by its declaration (Param.check); ValueError listing every problem."""
    table = table or fcc_param_table()
    out, problems = {}, []
    for name, value in params.items():
        if name not in table:
            problems.append(f"{name}: not an FCC parameter")
            continue
        try:
            out[name] = table[name].check(value)
        except (TypeError, ValueError) as exc:
            problems.append(str(exc))
    if problems:
        raise ValueError("parameters the FCC would refuse: " + "; ".join(problems))
    return out


def _pid_entries(prefix, d):
    return {f"{prefix}_KP": d.kp, f"{prefix}_KI": d.ki, f"{prefix}_FF": d.ff, f"{prefix}_KD": d.kd,
            f"{prefix}_WC": d.wc}


def fcc_params(*, pitch=None, roll=None, yaw=None, drag=None, c_thr=None, c_lon=None, c_lat=None,
               c_down=None, obs_bw_h=None, obs_bw_v=None, fl_h=None, fl_v=None, pos_h=None, pos_v=None,
               check: bool = True) -> dict:
    """{FCC parameter: value} of the tuning steps given.

    pitch, roll: design.PIDDesign (Eq. 27; roll None -> the pitch gains); yaw:
    the FF-PI design (Eq. 28). drag: dragfit.DragFit, or c_thr/c_lon/c_lat/c_down
    numbers (these override the fit). obs_bw_h/v: observer error bandwidths
    (rad/s), L = w - C (Eq. 30; lon/lat share OBS_L_H: the mean of C_lon, C_lat).
    fl_h, fl_v: (K_P, K_I, F_f) from design.fl_pi_gains. pos_h, pos_v: (w_n, zeta)."""
    out = {}
    c = dict(drag.params()) if drag is not None else {}
    for name, v in (("MDL_C_THR", c_thr), ("MDL_C_LON", c_lon), ("MDL_C_LAT", c_lat), ("MDL_C_DOWN", c_down)):
        if v is not None:
            c[name] = float(v)
    out.update(c)
    if pitch is not None:
        out.update(_pid_entries("ATT_P", pitch))
        out.update(_pid_entries("ATT_R", roll if roll is not None else pitch))
    elif roll is not None:
        out.update(_pid_entries("ATT_R", roll))
    if yaw is not None:
        out.update({"YAW_R_KFF": yaw.kff, "YAW_R_KP": yaw.kp, "YAW_R_KI": yaw.ki, "YAW_R_FF": yaw.ff})
    if obs_bw_h is not None:
        if "MDL_C_LON" not in c or "MDL_C_LAT" not in c:
            raise ValueError("the horizontal observer gain needs C_lon and C_lat (Eq. 30)")
        out["OBS_L_H"] = observer_gain(0.5 * (c["MDL_C_LON"] + c["MDL_C_LAT"]), obs_bw_h)
    if obs_bw_v is not None:
        if "MDL_C_DOWN" not in c:
            raise ValueError("the vertical observer gain needs C_down (Eq. 30)")
        out["OBS_L_V"] = observer_gain(c["MDL_C_DOWN"], obs_bw_v)
    for axis, g in (("H", fl_h), ("V", fl_v)):
        if g is not None:
            out.update({f"FL_{axis}_KP": g[0], f"FL_{axis}_KI": g[1], f"FL_{axis}_FF": g[2]})
    for axis, g in (("H", pos_h), ("V", pos_v)):
        if g is not None:
            out.update({f"POS_{axis}_WN": g[0], f"POS_{axis}_ZETA": g[1]})
    out = {k: float(v) for k, v in out.items()}
    return check_params(out) if check else out


def _fmt(path, fmt):
    if fmt:
        return fmt
    ext = os.path.splitext(str(path))[1].lower()
    return {".json": "json", ".toml": "toml"}.get(ext, "qgc")


def write_param_file(path, params: dict, fmt: str | None = None, sysid: int = 1, compid: int = 1,
                     comment: str = "") -> str:
    """Write ``params`` (checked against the FCC table) as 'qgc', 'json' or 'toml' (see the
    module docstring); returns the format used."""
    fmt = _fmt(path, fmt)
    table = fcc_param_table()
    params = check_params(params, table)
    if fmt == "qgc":
        from gcs_tools.link import mavlink as C
        from gcs_tools.param_client import Param, write_file
        items = [Param(n, v, C.MAV_PARAM_TYPE_INT32 if table[n].integer else C.MAV_PARAM_TYPE_REAL32)
                 for n, v in sorted(params.items())]
        write_file(path, items, sysid, compid)
    elif fmt == "json":
        with open(path, "w", encoding="utf-8") as f:
            json.dump(dict(sorted(params.items())), f, indent=1, sort_keys=True)
            f.write("\n")
    elif fmt == "toml":
        lines = [f"# {line}" for line in comment.splitlines()] + ["[params]"]
        for n, v in sorted(params.items()):
            value = repr(int(v)) if table[n].integer else repr(float(v))
            lines.append(f"{n} = {value}")
        with open(path, "w", encoding="utf-8") as f:
            f.write("\n".join(lines) + "\n")
    else:
        raise ValueError("fmt must be 'qgc', 'json' or 'toml'")
    return fmt


def read_param_file(path, fmt: str | None = None) -> dict:
    """{name: value} of a file written by :func:`write_param_file` (or QGC/MAVProxy, the FCC)."""
    fmt = _fmt(path, fmt)
    if fmt == "qgc":
        from gcs_tools.param_client import read_file
        return {name: value for _, name, value in read_file(path)}
    if fmt == "json":
        with open(path, encoding="utf-8") as f:
            return {k: float(v) for k, v in json.load(f).items()}
    with open(path, "rb") as f:
        return {k: float(v) for k, v in tomllib.load(f).get("params", {}).items() if not math.isnan(v)}
