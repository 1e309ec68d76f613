"""The text of a robust study: the summary the command prints, ``runs.csv`` and ``summary.md``
(no matplotlib: the figures are ``robust_output``'s)."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from codegen.config.schema import CASE_PLANT_KEYS
from host_sim.loop.margins import METHOD as MARGIN_METHOD

from .robust import METRICS, SETTLED_B, WORST_LISTED, RobustResult, column_label, column_parts, column_spec

SUMMARY_TITLE = "# esostc robust: Monte Carlo over the uncertain plant"


PERCENTILES = (50, 95, 99)


def params_text(result: RobustResult, i: int, column: str | None = None) -> str:
    """The sampled plant of sample ``i``; on an envelope case's column, with the keys the case replaces."""
    case = None if column is None else column_parts(result.cfg, column)[1]
    own = {k: getattr(case, k) for k in CASE_PLANT_KEYS
           if case is not None and getattr(case, k) is not None}
    parts = [f"{k} = {v:.6g}" + (f" (the case: {own[k]:g})" if k in own else "")
             for k, v in zip(result.keys, result.values[i])]
    parts += [f"{k} = {v:g} (the case's)" for k, v in own.items() if k not in result.keys]
    return ", ".join(parts) or "nominal plant"


def summary_lines(result: RobustResult) -> list[str]:
    """What the command prints: failures and the worst sample of each controller."""
    r = result.cfg.robust
    where = f" {result.cfg.source}" if result.cfg.source else ""
    lines = [(f"robust{where}: {result.samples} samples (seed {result.seed}), "
              f"{result.duration:g} s each, on {result.workers} worker{'s' if result.workers != 1 else ''}; "
              f"spec after the first period: Error_a <= {r.error_a_max:g} m, Error_b <= {r.error_b_max:g} m")]
    if not result.keys:
        noise = result.cfg.plant.sensor_noise
        lines.append("note: [uncertainty] lists no plant key, so every sample is the nominal plant"
                     + (f", differing only in its sensor-noise seed (sensor_noise {noise:g} m)" if noise > 0 else
                        " and, with plant.sensor_noise = 0, every run is the same run"))
    if result.partial:
        done = sum(result.runs_done(k) for k in result.kinds)
        lines.append(f"PARTIAL ({result.partial}): {done} of {result.samples * len(result.kinds)} runs finished; "
                     "the figures below are over the finished runs only")
    for kind in result.kinds:
        fails, n = result.failures(kind), result.runs_done(kind)
        own = column_spec(result.cfg, kind)
        spec = ("" if own == (r.error_a_max, r.error_b_max)
                else f" (this case's: Error_a <= {own[0]:g} m, Error_b <= {own[1]:g} m)")
        head = f"{column_label(kind)}: {fails} of {n} samples fail the spec{spec} ({100.0 * fails / max(n, 1):.1f} %)"
        div = result.divergences(kind)
        if div:
            head += f", {div} diverged (the plant state went non-finite)"
        worst = result.worst(kind, 1)
        if not worst:
            lines.append(f"{head}; no run finished")
            continue
        w = worst[0]
        m = result.metrics[kind][w]
        t = result.diverged_at(kind, w)
        what = (f"diverged at t = {t:g} s" if t is not None else
                f"settled Error_b {m[SETTLED_B]:.3e} m, Error_a {m[SETTLED_B - 1]:.3e} m")
        lines.append(f"{head}; worst sample {w}: {what} ({params_text(result, w, kind)})")
    for kind, m in result.margins.items():
        lines.append(f"{column_label(kind)} linearised loop on the nominal plant: {m.text()}")
    return lines


def _fmt(x) -> str:
    return format(float(x), ".17g")


def runs_head(keys: Sequence[str]) -> str:
    """The first line of ``runs.csv`` (without its newline)."""
    return ",".join(["controller", "sample", *keys, *METRICS, "ok", "reason"])


def runs_row(result: RobustResult, kind: str, i: int) -> str:
    """The line of ``runs.csv`` of run ``i`` of ``kind`` (without its newline)."""
    m = result.metrics[kind][i]
    return ",".join([kind, str(i), *(_fmt(v) for v in result.values[i]), *(_fmt(v) for v in m),
                     "true" if result.ok[kind][i] else "false", result.reason(kind, i)])


def runs_csv(result: RobustResult) -> str:
    """One row per controller and finished sample; floats exact (17 significant digits); ``reason``
    says why a run fails (``diverged at t = ... s``, or the settled metric over the spec)."""
    lines = [runs_head(result.keys)]
    for kind in result.kinds:
        lines += [runs_row(result, kind, int(i)) for i in np.flatnonzero(result.done(kind))]
    return "\n".join(lines) + "\n"


def _quantiles(x: np.ndarray) -> list[float]:
    x = np.nan_to_num(x, nan=np.inf)
    return [float(np.percentile(x, q, method="inverted_cdf")) for q in PERCENTILES] + [float(np.max(x))]


def summary_markdown(result: RobustResult, figures: Sequence[str]) -> str:
    cfg, r = result.cfg, result.cfg.robust
    out = [SUMMARY_TITLE, ""]
    if result.partial:
        done = sum(result.runs_done(k) for k in result.kinds)
        out += [f"**PARTIAL ({result.partial}): {done} of {result.samples * len(result.kinds)} runs finished.** "
                "Everything below is over the finished runs only; `runs.csv` lists them.", ""]
    out += [
           (f"Config `{cfg.source or '(in memory)'}`: {result.samples} samples, seed {result.seed}, "
            f"{result.duration:g} s per run at T = {cfg.controller.sample_time:g} s, reference "
            f"`x1d = {cfg.reference.amplitude:g} sin(2 pi {cfg.reference.frequency:g} t) + "
            f"{cfg.reference.offset:g}` m."),
           (f"Spec, after the first period of the reference ({1.0 / cfg.reference.frequency:g} s): "
            f"Error_a <= {r.error_a_max:g} m and Error_b <= {r.error_b_max:g} m, every metric finite."),
           ("Each run is the controller's generated C in the C closed loop on the sampled plant; sample i "
            "draws from `numpy.random.SeedSequence(seed, spawn_key=(i,))`."), "",
           "## Uncertain plant parameters (uniform)", ""]
    if result.keys:
        out += ["| key | nominal | low | high |", "|---|---|---|---|"]
        for key, lo, hi in cfg.uncertainty.ranges:
            out.append(f"| {key} | {getattr(cfg.plant, key)} | {lo:g} | {hi:g} |")
    else:
        out.append("None: every sample is the nominal plant (with its own noise seed).")
    for kind in result.kinds:
        done = result.done(kind)
        m, fails, n = result.metrics[kind], result.failures(kind), result.runs_done(kind)
        out += ["", f"## {column_label(kind)}", "",
                f"Failures: {fails} of {n} ({100.0 * fails / max(n, 1):.2f} %)"
                + (f", {result.divergences(kind)} of them diverged (the plant state went non-finite)"
                   if result.divergences(kind) else "") + ".", ""]
        if not n:
            out.append("No run finished.")
            continue
        out += ["| metric | p50 | p95 | p99 | max |", "|---|---|---|---|---|"]
        for j, name in enumerate(METRICS):
            unit = "bar/s" if name == "command_rate_rms" else "m"
            out.append(f"| {name} ({unit}) | " + " | ".join(f"{q:.3e}" for q in _quantiles(m[done, j])) + " |")
        out += ["", f"Worst {min(WORST_LISTED, n)} samples by settled Error_b:", "",
                "| sample | error_a_settled (m) | error_b_settled (m) | ok | reason | " + " | ".join(result.keys)
                + (" |" if result.keys else "|"),
                "|---|---|---|---|---|" + "---|" * len(result.keys)]
        for i in result.worst(kind):
            out.append(f"| {i} | {m[i, SETTLED_B - 1]:.3e} | {m[i, SETTLED_B]:.3e} | "
                       f"{'yes' if result.ok[kind][i] else 'no'} | {result.reason(kind, i)} | "
                       + " | ".join(f"{v:.6g}" for v in result.values[i]) + (" |" if result.keys else "|"))
    out += ["", "Quantiles are order statistics (numpy `inverted_cdf`); a non-finite run counts as +inf."]
    if result.margins:
        out += ["", "## Linearised loop on the nominal plant", "",
                f"{MARGIN_METHOD[0].upper()}{MARGIN_METHOD[1:]}.", "",
                "| controller | stable | gain margin (dB) | phase margin (deg) | crossover (rad/s) | delay margin (ms) "
                "| s amplitude |", "|---|---|---|---|---|---|---|"]
        for kind, mg in result.margins.items():
            out.append(f"| {column_label(kind)} | {'yes' if mg.stable else 'NO'} | " + " | ".join(mg.cells()) + " |")
    out += ["", "## Figures", ""]
    out += [f"- ![{name}]({name})" for name in figures]
    out += ["", "All runs: `runs.csv`.", ""]
    return "\n".join(out)
