"""Text output of the experiments (``sitl fly --scenario``, benchmarks/control_quality.py)."""
from __future__ import annotations

from gcs_tools.tune.pipeline import markdown_table


def accel_table(controllers: dict) -> list[str]:
    """Per axis and controller: rise time, overshoot, steady-state error, RMS tracking error."""
    lines = [f"  {'axis':5} {'controller':8} {'rise s':>7} {'overshoot %':>11} {'ss max':>8} {'ss mean':>8} {'RMS':>7}"
             "   (m/s^2, true acceleration)"]
    axes = sorted({a for r in controllers.values() for a in (r.get("axes") or {})}, key="lon lat down".split().index)
    for axis in axes:
        for name, r in controllers.items():
            a = (r.get("axes") or {}).get(axis)
            if a:
                lines.append(f"  {axis:5} {name:8} {a['rise_s_mean']:7.2f} {a['overshoot_pct_max']:11.1f} "
                             f"{a['ss_error_max']:8.3f} {a['ss_error_mean']:8.3f} {a['rms']:7.3f}")
    return lines


def observer_table(obs: dict) -> list[str]:
    lines = [f"  observer ({obs['controller']} run, hover): {'axis':5} {'bias meas':>10} {'bias est':>9} "
             f"{'std meas':>9} {'std est':>8} {'noise reduction':>16}"]
    for axis in ("lon", "lat", "down"):
        o = obs[axis]
        lines.append(f"  {'':28}{axis:5} {o['meas_bias']:10.4f} {o['est_bias']:9.4f} {o['meas_std']:9.4f} "
                     f"{o['est_std']:8.4f} {o['noise_reduction']:15.2f}x")
    return lines


def format_experiment(summary: dict) -> str:
    lines = [f"experiment {summary.get('experiment')}: {'ok' if summary.get('ok') else 'FAILED'}"]
    if summary.get("error"):
        lines.append(f"  error: {summary['error']}")
    if "controllers" in summary:
        lines += accel_table(summary["controllers"])
        for name, r in summary["controllers"].items():
            if r.get("error"):
                lines.append(f"  {name}: {r['error']}")
    if "observer" in summary:
        lines += observer_table(summary["observer"])
    if "tune" in summary:
        lines += ["  identified vs the simulator's vehicle:"] + [
            f"    {line}" for line in markdown_table(summary["tune"]["truth"]).splitlines()]
        lines.append(f"  tuned parameter file: {summary['tune']['params_file']}")
    for key, value in summary.get("figures", {}).items():
        lines.append(f"  {key}: {value:.4f}" if isinstance(value, float) else f"  {key}: {value}")
    for png in summary.get("pngs", []):
        lines.append(f"  figure: {png}")
    return "\n".join(lines)
