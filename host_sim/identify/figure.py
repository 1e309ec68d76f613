"""The figure of ``esostc identify --plot``: each log's measured position against the model's, and the residual."""
from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from host_sim.studies.plots import MM, save  # noqa: E402

from .estimate import Identification, LogFit  # noqa: E402
from .log import BenchLog  # noqa: E402

UM = 1e6
__all__ = ["logs_against_model", "measured_vs_model", "save"]


def measured_vs_model(ident: Identification, logs: Sequence[BenchLog], validate: BenchLog | None = None):
    """Two panels per log (position in mm: measured and model; residual in um), the validation log last."""
    pairs: list[tuple[BenchLog, LogFit, str]] = [(log, fit, "") for log, fit in zip(logs, ident.fits)]
    if validate is not None and ident.validation is not None:
        pairs.append((validate, ident.validation, "validation: "))
    return logs_against_model(pairs, ident.sigma)


def logs_against_model(pairs: Sequence[tuple[BenchLog, LogFit, str]], sigma: float):
    """The panels of ``measured_vs_model`` for each (log, its fit, a title prefix); ``sigma``: the
    residual's standard deviation (the shaded +-2 sigma band). Also esostc report's figure."""
    fig, axes = plt.subplots(2 * len(pairs), 1, figsize=(8, 3.2 * len(pairs) + 0.6), sharex=False,
                             constrained_layout=True, squeeze=False)
    for i, (log, fit, what) in enumerate(pairs):
        top, bottom = axes[2 * i, 0], axes[2 * i + 1, 0]
        top.plot(log.t, log.y * MM, lw=1.0, label="measured")
        top.plot(log.t, fit.y_model * MM, "--", lw=1.0, label="model")
        top.set_ylabel("position (mm)")
        top.set_title(f"{what}{log.source or 'log'}: NRMSE fit {fit.fit:.2f} %")
        top.legend(loc="upper right")
        bottom.plot(log.t, fit.residual * UM, lw=0.6, color="C2")
        bottom.axhline(0.0, color="0.5", lw=0.6)
        band = 2.0 * sigma * UM
        bottom.axhspan(-band, band, color="C2", alpha=0.12, lw=0)
        bottom.set_ylabel("residual (um)")
        bottom.set_xlabel("time (s)")
        bottom.set_xlim(float(np.min(log.t)), float(np.max(log.t)))
    return fig
