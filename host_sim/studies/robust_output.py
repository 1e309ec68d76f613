"""The output folder of ``esostc robust``: runs.csv, summary.md and the figures.

Separate from the engine (``host_sim.studies.robust``) so that Dask workers, which import the engine,
never load matplotlib. Written through the one output writer (``codegen.output``).
"""
from __future__ import annotations

import math
import os
import textwrap
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from codegen import output
from codegen.constants import KINDS

from . import plots
from .robust import SETTLED_B, RobustResult, column_label, column_parts, loop_module
from .robust_text import params_text, runs_csv, summary_markdown

MANIFEST_KIND = "robust"


# every file a study may write (figures of every controller): with --force, one of them in the place
# of a file of the user's is refused before the study, not after it
NAMES = ("runs.csv", "summary.md", "hist_error_b_settled.png", "error_b_vs_parameters.png",
         *(f"worst_{kind}.png" for kind in KINDS))


def check_robust_out(out: str | Path, force: bool = False) -> None:
    """Refuse, before the study runs, an output that is not a previous study (unless ``force``), or
    (with ``force``) one holding a file of the user's where the study writes one of its own."""
    output.check_dir(out, output.manifest_owner(MANIFEST_KIND), force=force, option="--out", names=NAMES)


# samples a scatter draws at most: beyond, every k-th (matplotlib holds every point of every panel
# until the figure is saved, so a study of 10^5 samples would cost the client its memory here)
SCATTER_MAX = 20000


def _scatter_step(samples: int) -> int:
    """A scatter draws every k-th sample: at most SCATTER_MAX."""
    return -(-samples // SCATTER_MAX)


def _drawn(samples: int) -> np.ndarray:
    """(samples,) bool: the samples a scatter draws."""
    drawn = np.zeros(samples, dtype=bool)
    drawn[::_scatter_step(samples)] = True
    return drawn


def _figures(result: RobustResult) -> Iterator[tuple[str, object]]:
    """The study's figures one at a time (each saved and closed before the next is drawn: a study of many
    columns kept every worst-run figure open at once)."""
    plt = plots.plt
    mm = plots.MM
    spec_b = result.cfg.robust.error_b_max * mm

    fig, axes = plt.subplots(len(result.kinds), 1, figsize=(8, 2.6 * len(result.kinds) + 0.6),
                             constrained_layout=True, squeeze=False)
    for ax, kind in zip(axes[:, 0], result.kinds):
        eb = result.metrics[kind][result.done(kind), SETTLED_B] * mm
        fin = eb[np.isfinite(eb)]
        ax.hist(fin, bins=min(60, max(10, int(math.sqrt(max(1, fin.size))))), color="C0")
        ax.axvline(spec_b, color="C3", ls="--", lw=1.0, label=f"spec {spec_b:g} mm")
        gone = eb.size - fin.size
        ax.set_title(f"{column_label(kind)}: settled Error_b over {eb.size} samples "
                     f"({result.failures(kind)} fail" + (f", {gone} non-finite, not drawn" if gone else "") + ")")
        ax.set_ylabel("samples")
        ax.legend(loc="upper right")
    axes[-1, 0].set_xlabel("Error_b after the first period (mm)")
    yield "hist_error_b_settled.png", fig

    if result.keys:
        ncols = min(3, len(result.keys))
        nrows = math.ceil(len(result.keys) / ncols)
        fig, axes = plt.subplots(nrows, ncols, figsize=(4.0 * ncols, 3.0 * nrows), constrained_layout=True,
                                 squeeze=False)
        for j, key in enumerate(result.keys):
            ax = axes[j // ncols, j % ncols]
            for c, kind in enumerate(result.kinds):
                eb = result.metrics[kind][:, SETTLED_B]
                sel = result.done(kind) & np.isfinite(eb)
                sel &= _drawn(result.samples)
                ax.scatter(result.values[sel, j], eb[sel] * mm, s=6, color=f"C{c}", label=column_label(kind))
            ax.axhline(spec_b, color="C3", ls="--", lw=0.8)
            ax.set_xlabel(key)
            ax.set_ylabel("settled Error_b (mm)")
        for j in range(len(result.keys), nrows * ncols):
            axes[j // ncols, j % ncols].set_axis_off()
        axes[0, 0].legend(loc="upper left", fontsize=8)
        step = _scatter_step(result.samples)
        fig.suptitle("Settled Error_b against each sampled parameter"
                     + (f" (every {step}th of {result.samples} samples drawn)" if step > 1 else ""))
        yield "error_b_vs_parameters.png", fig

    for kind in result.kinds:
        worst = result.worst(kind, 1)
        if not worst:      # a partial study in which no run of this controller finished
            continue
        i = worst[0]
        c = result.sample_config(i)
        base, case = column_parts(result.cfg, kind)
        run = loop_module(result.cfg, base).run_c(c, result.duration, case=case)
        eb = result.metrics[kind][i, SETTLED_B]
        what = (f"diverged at t = {run.diverged_at:g} s" if run.diverged_at is not None else
                f"settled Error_b {eb * mm:.3g} mm")
        fig = plots.single(c, run, "")
        fig.axes[0].set_title(f"{column_label(kind)}, worst sample {i} ({what})\n"
                              + "\n".join(textwrap.wrap(params_text(result, i, kind), 110)), fontsize=8)
        yield f"worst_{kind}.png", fig


def write_summary(stage: Path, result: RobustResult, figures: bool = True) -> list[str]:
    """The figures (unless not ``figures``) and ``summary.md`` into a study's stage folder, whose
    ``runs.csv`` is written (or streamed) apart; the names written, runs.csv first. Ctrl-C while the
    figures are drawn or saved leaves none of them in the stage."""
    names: list[str] = []
    try:
        for name, fig in (_figures(result) if figures else ()):
            names.append(name)
            plots.save(fig, stage / name)
    except KeyboardInterrupt:
        for name in names:
            if (stage / name).exists():
                os.remove(stage / name)
        raise
    (stage / "summary.md").write_text(summary_markdown(result, names), encoding="utf-8", newline="\n")
    return ["runs.csv", "summary.md", *names]


def write_robust(result: RobustResult, out_dir: str | Path, force: bool = False, figures: bool = True) -> list[str]:
    """``runs.csv``, ``summary.md`` and (unless not ``figures``) the figures into ``out_dir`` (all or
    nothing); the names written."""
    with output.staged_dir(out_dir, output.manifest_owner(MANIFEST_KIND), force=force, option="--out",
                           manifest=MANIFEST_KIND, purpose="robust") as stage:
        (stage / "runs.csv").write_text(runs_csv(result), encoding="utf-8", newline="\n")
        return write_summary(stage, result, figures)
