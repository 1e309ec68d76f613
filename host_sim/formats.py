"""The host side of each number format: how verify and the emulator comparison handle the C of one
format, and what the report's tables are registered on (``HOST_FORMATS``, by the format's name;
``host_format(lowered)``).

The generator's format object (``codegen.formats``) says how the law is lowered and printed and
how one value crosses the C interface; this adapter says what the host does with a whole build of
that format: which checks verify makes (``host_sim.checks.step_checks``) and in which
representation the emulator comparison feeds the verify vectors to the C.  The report's number
tables and traceability of a format are registered on its adapter class
(``host_sim.report.variables.format_rows``), so that verify does not import the report (nor the
report's matplotlib).  Apart from the format's own code, only these read the format's plan; every
other caller holds a ``Lowered`` and asks them.
"""
from __future__ import annotations

import abc
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from codegen.config import Config
from codegen.formats import FIXED, FLOAT32, Lowered
from codegen.vectors import fixed_vectors, open_loop_vectors
from host_sim.checks.step_checks import (
    CController,
    VerifyResult,
    verify_closed_loop,
    verify_fixed_closed_loop,
    verify_fixed_open_loop,
    verify_open_loop,
)

if TYPE_CHECKING:
    from host_sim.loop.simulate import ClosedLoopRanges

INPUTS = ("y", "r", "r_dot", "r_ddot")     # the step's inputs, in the order of its arguments


class HostFormat(abc.ABC):
    """What the host does with the C of one number format."""

    name: ClassVar[str]                 # the format's name (codegen.formats.FORMATS)

    @abc.abstractmethod
    def verify(self, lowered: Lowered, cfg: Config, module, res: VerifyResult, ranges: ClosedLoopRanges) -> None:
        """The open- and closed-loop checks of the cffi build ``module`` (``ranges``: the range
        provider the build was rendered with, whose float32 builds a comparison loop reuses)."""

    @abc.abstractmethod
    def vectors(self, lowered: Lowered, cfg: Config, n: int, seed: int) -> tuple[dict, list]:
        """The verify vectors as the C takes them: (state columns by name, the four input columns)."""


class Float32Host(HostFormat):
    """float32 C: checked from float32 values against the first-order error bound."""

    name = FLOAT32.name

    def verify(self, lowered, cfg, module, res, ranges) -> None:
        ctrl = CController(module, lowered.law)
        verify_open_loop(lowered.law, cfg, ctrl, res)
        verify_closed_loop(lowered, cfg, ctrl, res)

    def vectors(self, lowered, cfg, n, seed):
        state, inputs, _m = open_loop_vectors(lowered.law, cfg, n, seed)
        return ({k: np.asarray(v, dtype=np.float32).tolist() for k, v in state.items()},
                [np.asarray(inputs[k], dtype=np.float32).tolist() for k in INPUTS])


class FixedHost(HostFormat):
    """Fixed-point C: checked from raw values, bit-exactly against the plan's integer model and
    against the plan's error bound; its closed loop against the float32 build of the same law."""

    name = FIXED.name

    def verify(self, lowered, cfg, module, res, ranges) -> None:
        verify_fixed_open_loop(lowered.plan, cfg, module, res)
        verify_fixed_closed_loop(lowered, cfg, module, ranges.float32_loop(cfg, lowered.law.kind), res)

    def vectors(self, lowered, cfg, n, seed):
        raw_state, raw_in = fixed_vectors(lowered.plan, cfg, n, seed)
        return ({k: [int(x) for x in v] for k, v in raw_state.items()}, [[int(x) for x in raw_in[k]] for k in INPUTS])


HOST_FORMATS: dict[str, HostFormat] = {h.name: h for h in (Float32Host(), FixedHost())}


def host_format(lowered: Lowered) -> HostFormat:
    """The host side of ``lowered``'s number format."""
    return HOST_FORMATS[lowered.fmt.name]
