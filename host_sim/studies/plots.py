"""Figures of the experiments (matplotlib, non-interactive)."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

MM = 1e3


def finite(run):
    """``run`` cut before its plant state went non-finite (itself when it stayed finite): what a
    figure can draw (matplotlib refuses NaN or infinite axis limits)."""
    if getattr(run, "diverged_at", None) is None:
        return run
    part = run.finite_part()

    def cut(a):
        return None if a is None else a[part]

    return dataclasses.replace(run, t=run.t[part], r=run.r[part], x=run.x[part], y=run.y[part], u=run.u[part],
                               states={k: v[part] for k, v in run.states.items()},
                               inputs={k: v[part] for k, v in run.inputs.items()},
                               xdot=cut(run.xdot), pressure=cut(run.pressure))


def mark_divergence(fig, run) -> None:
    """A dotted line at the time ``run`` diverged on every axis of ``fig``, labelled on the first."""
    t = getattr(run, "diverged_at", None)
    if t is None:
        return
    for ax in fig.axes:
        ax.axvline(t, color="C3", ls=":", lw=1.0)
    fig.axes[0].text(t, 0.5, f" diverged at t = {t:g} s", transform=fig.axes[0].get_xaxis_transform(),
                     color="C3", fontsize=8, ha="right" if t > 0 else "left")


def save(fig, path: Path) -> None:
    # no timestamp in the PNG metadata, so the same run gives the same file
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def observer(cfg, run, d_true):
    whole, run = run, finite(run)
    d_true = d_true[:len(run.t)]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    a1.plot(run.t, run.y * MM, label="measured position y", lw=1.2)
    a1.plot(run.t, run.states["x1_hat"] * MM, "--", label="ESO estimate x1_hat", lw=1.0)
    a1.set_ylabel("position (mm)")
    a1.legend(loc="upper right")
    a1.set_title("Fig. 1 analogue: extended state observer")
    a2.plot(run.t, d_true, label="lumped disturbance d* (plant)", lw=1.2)
    a2.plot(run.t, run.model_state("d_hat"), "--", label="ESO estimate d_hat", lw=1.0)
    a2.set_ylabel("disturbance (m/s^2)")
    a2.set_xlabel("time (s)")
    a2.legend(loc="upper right")
    mark_divergence(fig, whole)
    return fig


def tracking(cfg, run):
    whole, run = run, finite(run)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    a1.plot(run.t, run.r * MM, label="reference x1d", lw=1.2)
    a1.plot(run.t, run.x * MM, "--", label="position x1 (ESO-STC)", lw=1.0)
    a1.set_ylabel("position (mm)")
    a1.legend(loc="upper right")
    a1.set_title("Fig. 2 analogue: ESO-STC tracking")
    a2.plot(run.t, (run.r - run.x) * MM, lw=1.0)
    a2.set_ylabel("error x1d - x1 (mm)")
    a2.set_xlabel("time (s)")
    _zoom_error(a2, run, cfg)
    mark_divergence(fig, whole)
    return fig


def _zoom_error(ax, run, cfg):
    """Scale the error axis to the settled error (the start-up transient would hide it); nothing
    to scale to in a run cut short by its divergence."""
    if not len(run.t):
        return
    period = 1.0 / cfg.reference.frequency
    sel = run.t >= min(period, run.t[-1] / 2)
    err = np.abs(run.r[sel] - run.x[sel])
    err = err[np.isfinite(err)]
    if not err.size:
        return
    lim = max(float(np.max(err)) * MM * 1.5, 1e-3)
    ax.set_ylim(-lim, lim)
    ax.text(0.01, 0.95, "axis scaled to the error after the first period", transform=ax.transAxes,
            va="top", fontsize=8, color="0.4")


def _overlay(cfg, runs: dict, title: str, label: str):
    """Reference and each run's position above, each run's error below."""
    wholes, runs = runs, {name: finite(run) for name, run in runs.items()}
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    first = max(runs.values(), key=lambda r: len(r.t))
    a1.plot(first.t, first.r * MM, "k", label="reference", lw=1.4)
    for name, run in runs.items():
        a1.plot(run.t, run.x * MM, "--", label=label.format(name), lw=1.0)
        a2.plot(run.t, (run.r - run.x) * MM, label=label.format(name), lw=1.0)
    a1.set_ylabel("position (mm)")
    a1.legend(loc="upper right")
    a1.set_title(title)
    a2.set_ylabel("error (mm)")
    a2.set_xlabel("time (s)")
    a2.legend(loc="upper right")
    # a diverged run would set the scale (its last finite values are huge): the axes fit the others
    steady = [runs[name] for name, run in wholes.items() if run.diverged_at is None] or list(runs.values())
    _zoom_error(a2, max(steady, key=lambda r: _settled(cfg, r)), cfg)
    if len(steady) < len(runs):
        pos = np.concatenate([first.r, *(r.x for r in steady)]) * MM
        pos = pos[np.isfinite(pos)]
        if pos.size:
            pad = max(0.05 * float(np.ptp(pos)), 1e-3)
            a1.set_ylim(float(pos.min()) - pad, float(pos.max()) + pad)
    for run in wholes.values():
        mark_divergence(fig, run)
    return fig


def controllers(cfg, runs: dict):
    return _overlay(cfg, runs, "Fig. 4 analogue: ESO-STC, STC and PID", "{}")


def _settled(cfg, run):
    if not len(run.t):
        return -np.inf
    sel = run.t >= min(1.0 / cfg.reference.frequency, run.t[-1] / 2)
    err = np.abs(run.r[sel] - run.x[sel])
    err = err[np.isfinite(err)]
    return float(np.max(err)) if err.size else -np.inf


def loads(cfg, runs: dict):
    return _overlay(cfg, runs, "Fig. 5 analogue: ESO-STC under loads", "load {}")


def commands(cfg, runs: dict):
    fig, ax = plt.subplots(1, 1, figsize=(8, 3.5), constrained_layout=True)
    for name, whole in runs.items():
        run = finite(whole)
        ax.plot(run.t, run.u, label=name, lw=1.0)
    ax.axhline(cfg.controller.u_min, color="0.5", lw=0.8, ls=":")
    ax.axhline(cfg.controller.u_max, color="0.5", lw=0.8, ls=":")
    ax.set_ylabel("valve command u (bar)")
    ax.set_xlabel("time (s)")
    ax.set_title("Valve command")
    ax.legend(loc="upper right")
    for run in runs.values():
        mark_divergence(fig, run)
    return fig


def single(cfg, run, title: str):
    whole, run = run, finite(run)
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
    a1.plot(run.t, run.r * MM, label="reference", lw=1.2)
    a1.plot(run.t, run.x * MM, "--", label="position", lw=1.0)
    a1.set_ylabel("position (mm)")
    a1.legend(loc="upper right")
    a1.set_title(title)
    a2.plot(run.t, (run.r - run.x) * MM, lw=1.0)
    a2.set_ylabel("error (mm)")
    _zoom_error(a2, run, cfg)
    a3.plot(run.t, run.u, lw=1.0)
    a3.set_ylabel("command (bar)")
    a3.set_xlabel("time (s)")
    mark_divergence(fig, whole)
    return fig


def lag_sweep(lags_s, series: dict, delay: float, marker_lag: float | None = None):
    """Settled Error_b against the valve lag: ``series`` maps a label to (values, tuned?)."""
    fig, ax = plt.subplots(1, 1, figsize=(8, 4.5), constrained_layout=True)
    colors: dict[str, str] = {}
    for label, (values, tuned) in series.items():
        base = label.split(" ")[0]
        kw = {"color": colors[base]} if base in colors else {}
        (line,) = ax.plot(np.asarray(lags_s) * MM, values, "--" if tuned else "-",
                          marker="s" if tuned else "o", ms=4, lw=1.2, label=label, **kw)
        colors.setdefault(base, line.get_color())
    ax.set_yscale("log")
    if marker_lag is not None:
        ax.axvline(marker_lag * MM, color="0.5", lw=0.8, ls=":")
        ax.text(marker_lag * MM, 0.02, " pressure regulator", transform=ax.get_xaxis_transform(),
                fontsize=8, color="0.4")
    ax.set_xlabel("valve lag valve_tau (ms)")
    ax.set_ylabel("settled Error_b (m)")
    ax.set_title(f"Settled Error_b against the valve lag (transport delay {delay * MM:g} ms)")
    ax.grid(True, which="both", lw=0.4, color="0.85")
    ax.legend(loc="upper left")
    return fig
