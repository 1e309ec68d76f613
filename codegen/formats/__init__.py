"""Number formats of the emitted C (literal printing, operation rules, error analysis).

One backend package per format, SymForce's shape (``symforce/codegen/backends/<lang>/``):
``float32/`` and ``fixed/``, each with its numbers, bounds, printer and format object (fixed point
also its integer IR, lowering and bit-exact emulation); the templates they name stay in the
top-level ``templates/``.  Each format implements ``base.NumberFormat``; ``FORMATS`` holds one
object per format, keyed by the config's ``number_format`` value, and ``number_format_for(cfg)``
is the one lookup of the format a config emits (``"auto"`` resolved against the target).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from ..targets import resolve_number_format
from .base import Lowered, NumberFormat, StateRanges, Templates
from .fixed.format import FIXED
from .float32.format import FLOAT32

if TYPE_CHECKING:
    from ..config import Config

FORMATS: dict[str, NumberFormat] = {f.name: f for f in (FLOAT32, FIXED)}

__all__ = ["FIXED", "FLOAT32", "FORMATS", "Lowered", "NumberFormat", "StateRanges", "Templates", "number_format_for"]


def number_format_for(cfg: Config) -> NumberFormat:
    """The number format ``cfg`` emits: its ``[controller] number_format``, or for ``"auto"`` the
    default of its ``[target]`` (float32 without a target)."""
    return FORMATS[resolve_number_format(cfg.controller.number_format, cfg.target.name or None)]
