"""``esostc verify``: the generated C built on the host and checked against the float64 reference
of the same DiscreteLaw.

``verify_config`` renders a config's controller (the closed-loop ranges, for fixed point, from the
host's range provider), builds exactly those files with cffi and runs the checks of its number
format (``host_sim.formats``: ``host_sim.checks.step_checks`` says what each check is); ``verify``
runs them on a build already made.  ``Check``, ``VerifyResult`` and ``CController`` are handed on
from ``step_checks``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

from codegen.config import Config
from codegen.discretize import DiscreteLaw
from codegen.emit import check_output_dir, write_output
from codegen.formats import Lowered
from codegen.pipeline import cmake_lists
from host_sim.formats import host_format
from host_sim.loop.simulate import ClosedLoopRanges, LoopModule, rendered_for

from .step_checks import CController, Check, VerifyResult

__all__ = ["CController", "Check", "VerifyResult", "verify", "verify_config"]


def verify(lowered: Lowered, cfg: Config, module, ranges: ClosedLoopRanges | None = None) -> VerifyResult:
    """Run the checks of ``lowered``'s number format (a ``codegen.pipeline.Rendered``) on ``module``,
    the cffi build of its files (``ranges``: the provider it was rendered with, whose float32 build
    the fixed-point comparison loop reuses; by default a new one)."""
    res = VerifyResult()
    host_format(lowered).verify(lowered, cfg, module, res, ranges if ranges is not None else ClosedLoopRanges())
    return res


def _no_stage(message: str) -> None:
    """The default ``stage`` callback: says nothing (the command layer prints, esostc.progress)."""


def verify_config(cfg: Config, kind: str = "eso-stc", keep: Path | None = None,
                  stage: Callable[[str], None] = _no_stage) -> tuple[VerifyResult, DiscreteLaw]:
    """Generate into a temporary folder, build exactly those files, verify; returns (result, law).

    ``keep``: also write the verified files there (checked before any work). ``stage(message)``
    is called once the controller is generated (a config it refuses raises before any stage)."""
    if keep is not None:
        check_output_dir(keep)
    ranges = ClosedLoopRanges()     # its float32 build is the fixed-point comparison loop's too
    r = rendered_for(cfg, kind, ranges)
    stage(f"building the generated {r.law.prefix}.c ({r.number_format}) with cffi and stepping it beside the "
          f"float64 reference ({cfg.verify.vectors} open-loop vectors, {cfg.verify.duration:g} s closed loop)")
    result = verify(r, cfg, LoopModule.build_rendered(r).module, ranges)
    if keep is not None:
        write_output([*r.files, cmake_lists([r])], keep)   # with its CMakeLists.txt, as generate writes it
    return result, r.law
