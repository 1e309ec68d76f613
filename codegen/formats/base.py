"""The interface of a number format of the emitted C, shaped like SymForce's ``CodegenConfig``.

A number format is everything that differs between the float32 and the fixed-point C of one
``DiscreteLaw``: how the law is lowered (nothing for float32, a ``FixedPlan`` of integer operations
for fixed point), which printer writes its expressions, which templates lay out the files, what
the templates are given, and how the host side passes values to the C and reads them back.  The
generator (``pipeline``, ``emit``, ``ctests``) asks the format object (``formats.FORMATS``,
``formats.number_format_for``) instead of comparing format names; the host side asks the
``Lowered`` it holds, and its adapter per format (``host_sim.formats``).  The cmocka test file of
each format is built in ``codegen.ctests`` (its golden vectors come from the float64 reference and
the format's bounds).

``StateRanges`` is the plain data a format that ``needs_state_ranges`` is lowered with: the
host side computes it (``pipeline.RangeProvider``: ``host_sim.loop.simulate.ClosedLoopRanges``), so
the generator stays pure.  ``Lowered`` is the product of the number-format stage: the law the reference evaluates, the
format, and the format's plan bound to it, so that a caller passes one value and never asks which
format it holds (``lowered.to_c(name, value)``, ``lowered.from_c(name, raw)``).
"""
from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

if TYPE_CHECKING:
    from ..config import Config
    from ..discretize import DiscreteLaw


@dataclass(frozen=True)
class StateRanges:
    """(min, max) of every controller state visited in closed loop, per state name."""

    ranges: tuple[tuple[str, float, float], ...]

    @classmethod
    def from_dict(cls, d: dict[str, tuple[float, float]]) -> "StateRanges":
        return cls(tuple((k, float(lo), float(hi)) for k, (lo, hi) in sorted(d.items())))

    def as_dict(self) -> dict[str, tuple[float, float]]:
        return {k: (lo, hi) for k, lo, hi in self.ranges}


@dataclass(frozen=True)
class Templates:
    """The jinja templates (``templates/*.j2``) of one number format."""

    header: str     # <prefix>.h
    source: str     # <prefix>.c
    test: str       # <prefix>_test.c (cmocka, ``--tests``)


class NumberFormat(abc.ABC):
    """One number format of the emitted C.

    ``plan`` below is what ``lower`` returns besides the law: the format's own lowering of the
    law (``fixed.FixedPlan`` for fixed point; ``None`` for float32, which prints the law directly);
    this interface does not look inside it (``Any``), so it imports no format.  Callers outside
    the format hold the two bound together as a ``Lowered``.
    """

    name: ClassVar[str]                 # the config's ``number_format`` value
    c_type: ClassVar[str]               # C type of every value at the step's interface
    templates: ClassVar[Templates]
    needs_state_ranges: ClassVar[bool]  # ``lower`` needs the closed-loop ``StateRanges``
    integer: ClassVar[bool]             # values cross the C interface as raw integers
    state_dtype: ClassVar[Any]          # numpy dtype of one state member as the C stores it
    method_note: ClassVar[str] = ""     # appended to the law's method note in the files' provenance

    @abc.abstractmethod
    def lower(self, law: DiscreteLaw, cfg: Config,
              state_ranges: StateRanges | None) -> tuple[DiscreteLaw, Any]:
        """The number-format stage: (the law the reference evaluates, the format's plan)."""

    @abc.abstractmethod
    def printer(self, law: DiscreteLaw, plan: Any):
        """The printer of the step's expressions (the format's ``printer`` module)."""

    @abc.abstractmethod
    def context(self, law: DiscreteLaw, plan: Any) -> dict:
        """What the header and source templates are rendered with."""

    @abc.abstractmethod
    def to_c(self, plan: Any, name: str, value: float):
        """The argument the C takes for the real ``value`` of input ``name`` (host side)."""

    @abc.abstractmethod
    def from_c(self, plan: Any, name: str, value):
        """The real value of what the C returns or stores for ``name`` (scalars or arrays)."""

    def __repr__(self) -> str:
        return f"<number format {self.name}>"


@dataclass(frozen=True)
class Lowered:
    """One controller through the number-format stage (``NumberFormat.lower``'s two values and the
    format that made them).

    ``plan`` is the format's own lowering of the law (``fixed.FixedPlan``; ``None`` for float32):
    only the format's code and its host-side adapter (``host_sim.formats``) look inside it; every
    other caller goes through the methods below, which hand it to the format.
    """

    law: DiscreteLaw      # the law the reference evaluates (with the fixed-point limits, if any)
    fmt: NumberFormat     # the number format (formats.FORMATS)
    plan: Any             # the format's plan of the law (formats.base.NumberFormat)

    @property
    def number_format(self) -> str:
        """The format's name: float32 | fixed."""
        return self.fmt.name

    @property
    def state_names(self) -> list[str]:
        """The members of ``<prefix>_state_t``, in order."""
        return [s.name for s in self.law.states]

    def to_c(self, name: str, value: float):
        """The argument the C takes for the real ``value`` of ``name`` (host side)."""
        return self.fmt.to_c(self.plan, name, value)

    def from_c(self, name: str, raw):
        """The real value of what the C returns or stores for ``name`` (scalars or arrays)."""
        return self.fmt.from_c(self.plan, name, raw)
