"""IEEE-754 binary32 numbers: the rounding of a float64 value and the shortest C literal."""
from __future__ import annotations

import numpy as np

UNIT_ROUNDOFF = 2.0 ** -24     # relative error of one rounding to nearest


def to_float32(x: float) -> float:
    """The binary32 value nearest to x, as a Python float."""
    return float(np.float32(x))


def literal(x: float) -> str:
    """Shortest decimal that reads back to the same binary32, with the ``f`` suffix."""
    f = np.float32(x)
    if not np.isfinite(f):
        raise ValueError(f"constant {x!r} is not finite in float32")
    pos = np.format_float_positional(f, unique=True, trim="0")
    sci = np.format_float_scientific(f, unique=True, trim="0")
    text = pos if len(pos) <= len(sci) else sci
    assert np.float32(text) == f, (x, text)
    return text + "f"
