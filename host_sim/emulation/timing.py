"""One controller's step on one board: its static cycle bound (``wcet``) beside the emulator's estimates of
traced steps, against ``[firmware] cycle_budget`` of a sample period at the board's clock (issue 25 item 4).
"""
from __future__ import annotations

from dataclasses import dataclass

from codegen.boards import BOARDS

from .bit_exact import compare_with_host
from .wcet import Bound


@dataclass(frozen=True)
class StepTiming:
    """One controller's step on one target: the static bound beside the emulated steps' estimates."""

    kind: str
    target: str
    number_format: str
    bound: Bound
    measured: tuple[int, float, int]         # min, median, max estimated cycles over ``vectors`` steps
    vectors: int
    budget: float                            # cycles: [firmware] cycle_budget of a period at the core clock
    clock_hz: int

    @property
    def within_budget(self) -> bool:
        return self.bound.cycles <= self.budget

    def line(self) -> str:
        lo, med, hi = self.measured
        verdict = "within" if self.within_budget else "OVER"
        return (f"wcet {self.target} {self.kind} ({self.number_format}): bound {self.bound.cycles} cycles over every "
                f"path of the compiled step ({self.bound.instructions} instructions on the costliest); measured "
                f"median {med:g}, max {hi} over {self.vectors} vectors (bound / max {self.bound.cycles / hi:.3f}); "
                f"budget {self.budget:.0f} cycles ({verdict})")


def step_timing(cfg, kind: str, target: str, vectors: int = 300) -> StepTiming:
    """The static bound of ``kind``'s step for ``target`` in the target's number format and the emulator's
    estimates of ``vectors`` steps of the same image (``bit_exact.compare_with_host``), with the budget of
    ``[firmware] cycle_budget``."""
    rep = compare_with_host(cfg, kind, target, vectors, bound=True)
    clock = cfg.firmware.core_clock_hz or BOARDS[target].core_hz
    budget = cfg.firmware.cycle_budget * cfg.controller.sample_time * clock
    return StepTiming(kind, target, rep.number_format, rep.bound, rep.cycle_stats, vectors, budget, clock)
