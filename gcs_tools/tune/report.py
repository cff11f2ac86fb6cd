"""PNG reports of the tuning steps (matplotlib, Agg backend: headless).

- ``plot_tf_fit``: an identified transfer function over the data (seed 004
  Figs. 18-19: output and model on top, input below, residual between).
- ``plot_drag_fit``: the Appendix B curve fits (Figs. 20-21): per axis the
  data and fitted line, the residuals against x, their histogram.
- ``plot_designs``: step responses of the designed loops on every model
  they were designed for, with the python-control margins in the legend.
- ``plot_frequency_fit``: a frequency-domain fit (the fixed-wing path's,
  fixedwing.AngleFit): the estimated response's magnitude and phase with the
  model's, the points fitted marked, and the coherence.
- ``plot_step_responses``: step responses given as curves, one panel each.
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import control as ct  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gcs_tools.tune.design import _Loops  # noqa: E402

__all__ = ["plot_tf_fit", "plot_drag_fit", "plot_designs", "plot_frequency_fit", "plot_step_responses"]

MAX_POINTS = 20000          # scatter points drawn per axis (a random subset beyond)


def plot_tf_fit(fit, path, title: str = "", input_label: str = "input", output_label: str = "rate (rad/s)",
                mse_unit: str = "(rad/s)^2"):
    """Data and model output, residual, input of a sysid.TFFit; saved to ``path``."""
    fig, (ax_y, ax_e, ax_u) = plt.subplots(3, 1, figsize=(10, 7), sharex=True,
                                           gridspec_kw=dict(height_ratios=(3, 1.2, 1.5)))
    t = fit.t - fit.t[0]
    ax_y.plot(t, fit.y, color="0.6", lw=0.8, label="measured")
    ax_y.plot(t, fit.y_fit, color="C3", lw=1.2, label="model")
    ax_y.set_ylabel(output_label)
    ax_y.legend(loc="upper right")
    ax_y.set_title(f"{title + ': ' if title else ''}{fit.text()}\nMSE {fit.mse:.4g} {mse_unit}, "
                   f"fit {fit.fit_percent:.1f} %", fontsize=10)
    ax_e.plot(t, fit.residuals, color="C0", lw=0.6)
    ax_e.axhline(0.0, color="k", lw=0.5)
    ax_e.set_ylabel("residual")
    ax_u.plot(t, fit.u, color="C2", lw=0.9)
    ax_u.set_ylabel(input_label)
    ax_u.set_xlabel("time (s)")
    for ax in (ax_y, ax_e, ax_u):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _subset(n, rng):
    return np.arange(n) if n <= MAX_POINTS else np.sort(rng.choice(n, MAX_POINTS, replace=False))


def plot_drag_fit(drag, path, title: str = "Appendix B curve fits (Eq. 2-4)"):
    """Table 8 fits of a dragfit.DragFit: line over data, residuals vs x, residual histogram."""
    fits = (drag.lon, drag.lat, drag.down)
    fig, axes = plt.subplots(3, 3, figsize=(13, 9), gridspec_kw=dict(height_ratios=(3, 1.6, 1.6)))
    rng = np.random.default_rng(0)
    labels = {"lon": ("v_lon (m/s)", "a_lon + C_thr u cos(phi) sin(theta)"),
              "lat": ("v_lat (m/s)", "a_lat - C_thr u sin(phi)"),
              "down": ("v_down (m/s)", "a_down + C_thr u cos(phi) cos(theta) - g")}
    for col, f in enumerate(fits):
        xl, yl = labels[f.axis]
        idx = _subset(len(f.x), rng)
        ax = axes[0, col]
        ax.scatter(f.x[idx], f.y[idx], s=2, color="C0", alpha=0.3, rasterized=True, label="data")
        xs = np.array([f.x.min(), f.x.max()])
        ax.plot(xs, -f.c * xs + f.intercept, color="C3", lw=1.5,
                label=f"y = -{f.c:.4g} x {f.intercept:+.3g}")
        ax.set_title(f"C_{f.axis} = {f.c:.4g} 1/s (+/- {f.c_std:.2g}), RMSE {f.rmse:.3g} m/s^2", fontsize=10)
        ax.set_xlabel(xl)
        ax.set_ylabel(f"{yl} (m/s^2)", fontsize=8)
        ax.legend(loc="upper right", fontsize=8)
        r = f.residuals
        ax = axes[1, col]
        ax.scatter(f.x[idx], r[idx], s=2, color="C1", alpha=0.3, rasterized=True)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xlabel(xl)
        ax.set_ylabel("residual (m/s^2)")
        ax = axes[2, col]
        ax.hist(r, bins=60, color="C1", alpha=0.8)
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlabel(f"residual (m/s^2), mean {np.mean(r):+.3g}")
        ax.set_ylabel("samples")
        for a in axes[:, col]:
            a.grid(alpha=0.3)
    method = {"hover": f"g / u_hover, u_hover = {drag.u_hover:.4g} ({drag.n_hover} samples)",
              "joint": "least squares on Eq. 4", "given": "given"}[drag.c_thr_method]
    fig.suptitle(f"{title}\nC_thr = {drag.c_thr:.4g} m/s^2 ({method})", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_designs(designs: dict, path, t_end: float | None = None):
    """Step responses of designs {axis name: design.PIDDesign}, each on the models it was
    designed for (nominal solid, perturbed dashed); margins (python-control) in the legend."""
    fig, axes = plt.subplots(1, len(designs), figsize=(6.0 * len(designs), 6.2), squeeze=False)
    for ax, (name, d) in zip(axes[0], designs.items()):
        models = d.reports["_models"]
        for i, (label, (num, den)) in enumerate(models.items()):
            m = _Loops(num, den, None, d.kind, d.ff, d.wc, d.kff if d.kind == "ffpi" else None)
            cl = ct.tf(*m.loops(d.x)[1])
            rep = d.reports[label]
            if i == 0:
                te = t_end or max(12.0 * rep["step"]["RiseTime"], 0.3)
            t = np.linspace(0.0, te, 1000)
            _, y = ct.step_response(cl, t)
            marg = "\n    ".join(f"{k}: PM {v['pm_deg']:.0f} deg, GM {v['gm_db']:.1f} dB"
                               for k, v in rep.items() if isinstance(v, dict) and "pm_deg" in v)
            ax.plot(t, y, ls="-" if i == 0 else "--", lw=1.4 if i == 0 else 0.9,
                    label=f"{label}: overshoot {rep['step']['Overshoot']:.0f} %, rise "
                          f"{rep['step']['RiseTime']:.3g} s\n    {marg}")
        ax.axhline(1.0, color="k", lw=0.5)
        gains = (f"K_P {d.kp:.3g}, K_I {d.ki:.3g}, K_D {d.kd:.3g}" if d.kind == "pid"
                 else f"K_FF {d.kff:.3g}, K_P {d.kp:.3g}, K_I {d.ki:.3g}")
        ax.set_title(f"{name} ({'robust' if d.robust else 'nominal'} {d.method})\n{gains}", fontsize=10)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("response to a unit step command")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2 if len(models) > 2 else 1,
                  frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_frequency_fit(fit, path, title: str = ""):
    """Bode plot of a frequency-domain fit: the estimate (filled: the points fitted, open: left out) and the
    model over the estimate's frequencies, the coherence below; saved to ``path``."""
    fr = fit.response
    f, h = fr.f_hz, fr.h
    fm = np.logspace(np.log10(f.min()), np.log10(f.max()), 400)
    hm = fit.frequency(2 * np.pi * fm)
    fig, (ax_m, ax_p, ax_c) = plt.subplots(3, 1, figsize=(9, 8), sharex=True,
                                           gridspec_kw=dict(height_ratios=(3, 3, 1.4)))
    used = fit.used
    for ax, data, model, unit in ((ax_m, 20 * np.log10(np.abs(h)), 20 * np.log10(np.abs(hm)), "dB"),
                                  (ax_p, np.degrees(np.angle(h)), np.degrees(np.unwrap(np.angle(hm))), "deg")):
        if unit == "deg":      # the data's phase wrapped onto the model's branch
            ref = np.interp(f, fm, model)
            data = ref + ((data - ref + 180.0) % 360.0 - 180.0)
        ax.semilogx(f[used], data[used], "o", ms=4, color="C0", label="estimate (fitted)")
        ax.semilogx(f[~used], data[~used], "o", ms=4, mfc="none", color="0.6", label="estimate (not fitted)")
        ax.semilogx(fm, model, color="C3", lw=1.4, label="model")
        ax.set_ylabel(f"{'magnitude' if unit == 'dB' else 'phase'} ({unit})")
        ax.grid(alpha=0.3, which="both")
    ax_m.legend(loc="lower left", fontsize=8)
    head = f"{title}\n" if title else ""
    ax_m.set_title(f"{head}{fit.text()}\norder {fit.order[0]}/{fit.order[1]}, J {fit.cost:.3g}", fontsize=9)
    ax_c.semilogx(f, fr.coherence, "o-", ms=3, color="C2")
    ax_c.set_ylim(0.0, 1.05)
    ax_c.set_ylabel("coherence")
    ax_c.set_xlabel("frequency (Hz)")
    ax_c.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_step_responses(panels: dict, path, ylabel: str = "response to a unit step command"):
    """Step responses {panel title: [(label, t, y, dashed), ...]}, one panel each (a row of up to 2 panels
    per line); saved to ``path``."""
    n = len(panels)
    cols = min(n, 2)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(6.5 * cols, 4.8 * rows), squeeze=False)
    for ax, (title, curves) in zip(axes.flat, panels.items()):
        for label, t, y, dashed in curves:
            ax.plot(t, y, ls="--" if dashed else "-", lw=0.9 if dashed else 1.4, label=label)
        ax.axhline(1.0, color="k", lw=0.5)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
