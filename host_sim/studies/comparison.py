"""The controllers compared (ESO-STC, STC baseline, PID baseline) at the paper's loads: each controller
built once and run on a config's plant (``Simulator``), the tracking metrics of a run (``metrics``), a
run's time series as CSV, and the metric tables as Markdown (Table 1 and the loads). ``esostc simulate``
and ``esostc reproduce`` (``reproduce``, ``reproduce_output``) use them.

Every run uses the generated C of the controller in the C closed loop; nothing here stands in for the
controller.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from codegen.config import Config, default_duration
from codegen.constants import KIND_LABELS
from host_sim.loop.simulate import LoopModule, Run, tracking_errors, with_load

LABELS = KIND_LABELS
PAPER_TABLE1 = {"eso-stc": (4.63e-4, 1.6e-3), "stc": (4.63e-4, 1.6e-3), "pid": (1.3e-3, 2.6e-3)}


@dataclass
class Metrics:
    controller: str
    load: float
    error_a: float          # whole run
    error_b: float
    error_a_settled: float  # after the first period of the reference
    error_b_settled: float


def metrics(cfg: Config, kind: str, load: float, run: Run) -> Metrics:
    period = 1.0 / cfg.reference.frequency
    ea, eb = tracking_errors(run)
    eas, ebs = tracking_errors(run, start=period) if run.t[-1] >= period else (float("nan"), float("nan"))
    return Metrics(kind, load, ea, eb, eas, ebs)


class Simulator:
    """Builds each controller once and runs it on the plant of a config (with a load)."""

    def __init__(self, cfg: Config):
        self.cfg = cfg
        self._modules: dict[str, LoopModule] = {}

    def module(self, kind: str) -> LoopModule:
        if kind not in self._modules:
            self._modules[kind] = LoopModule.build(self.cfg, kind)
        return self._modules[kind]

    def run(self, kind: str, load: float | None = None, duration: float | None = None) -> tuple[Config, Run]:
        cfg = with_load(self.cfg, load)
        dur = duration if duration is not None else default_duration(cfg)
        return cfg, self.module(kind).run_c(cfg, dur)


def write_csv(path: Path, cfg: Config, run: Run) -> None:
    """Time series of one run: time, reference, position, measurement, command, states."""
    names = list(run.states)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "r_m", "x_m", "y_m", "u_bar", *names])
        for k in range(len(run.t)):
            w.writerow([f"{run.t[k]:.6f}", f"{run.r[k]:.9e}", f"{run.x[k]:.9e}", f"{run.y[k]:.9e}",
                        f"{run.u[k]:.9e}", *(f"{run.states[nm][k]:.9e}" for nm in names)])


def fmt_metric(x: float) -> str:
    return "n/a" if x != x else f"{x:.3e}"


def table_markdown(table: list[Metrics]) -> str:
    lines = ["| controller | Error_a (m) | Error_b (m) | Error_a after 1st period (m) | "
             "Error_b after 1st period (m) | paper Error_a (m) | paper Error_b (m) |",
             "|---|---|---|---|---|---|---|"]
    for m in table:
        pa, pb = PAPER_TABLE1[m.controller]
        lines.append(f"| {LABELS[m.controller]} | {fmt_metric(m.error_a)} | {fmt_metric(m.error_b)} | "
                     f"{fmt_metric(m.error_a_settled)} | {fmt_metric(m.error_b_settled)} | {pa:.3g} | {pb:.3g} |")
    return "\n".join(lines)
