"""Q-format numbers on int32: intervals, the fraction bits a range gets, raw values and C literals.

A real value ``v`` with ``f`` fraction bits is the raw int32 ``round(v * 2^f)``, kept in
[-RAW_MAX, RAW_MAX] (symmetric: INT32_MIN is never produced); ``Q{31-f}.{f}`` names the format.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

RAW_MAX = 2 ** 31 - 1          # int32 raw values are kept in [-RAW_MAX, RAW_MAX]
HEADROOM_BITS = 1              # each variable's proved range uses at most half its format


@dataclass(frozen=True)
class Interval:
    lo: float
    hi: float

    @property
    def mag(self) -> float:
        return max(abs(self.lo), abs(self.hi))

    def __add__(self, o: "Interval") -> "Interval":
        return Interval(self.lo + o.lo, self.hi + o.hi)

    def scale(self, c: float) -> "Interval":
        a, b = self.lo * c, self.hi * c
        return Interval(min(a, b), max(a, b))

    def __mul__(self, o: "Interval") -> "Interval":
        p = (self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi)
        return Interval(min(p), max(p))

    def hull(self, o: "Interval") -> "Interval":
        return Interval(min(self.lo, o.lo), max(self.hi, o.hi))

    def clip(self, lo: float, hi: float) -> "Interval":
        return Interval(min(max(self.lo, lo), hi), max(min(self.hi, hi), lo))


def frac_for(mag: float) -> int:
    """Fraction bits of the int32 format holding +/-mag with HEADROOM_BITS to spare."""
    if mag <= 0.0:
        return 30
    return int(math.floor(math.log2(RAW_MAX / (mag * 2.0 ** HEADROOM_BITS))))


def q_name(frac: int) -> str:
    return f"Q{31 - frac}.{frac}"


def int_literal(v: int) -> str:
    """A C integer literal of the right type: plain within int32, LL beyond (int64_t)."""
    if -2147483647 <= v <= 2147483647:
        return str(v)
    return f"{v}LL"


INT32_MIN = -(2 ** 31)
INT32_MAX = 2 ** 31 - 1


def int32_literal(v: int) -> str:
    """An int32_t value of the test vectors (INT32_MIN by name: -2147483648 is not a literal)."""
    if not INT32_MIN <= v <= INT32_MAX:
        raise AssertionError(f"{v} is not an int32 value")
    return "INT32_MIN" if v == INT32_MIN else str(v)


def int64_literal(v: int) -> str:
    return f"{v}LL" if not INT32_MIN < v <= INT32_MAX else str(v)


def to_raw(v: float, f: int) -> int:
    """The raw value of ``v`` with ``f`` fraction bits, rounded to nearest and kept in [-RAW_MAX, RAW_MAX]."""
    r = round(v * 2.0 ** f)
    return max(-RAW_MAX, min(RAW_MAX, r))


def to_raw_inward(v: float, f: int, up: bool) -> int:
    """The raw value of ``v`` rounded up (``up``) or down: a limit rounded inwards stays inside the range."""
    r = math.ceil(v * 2.0 ** f) if up else math.floor(v * 2.0 ** f)
    return max(-RAW_MAX, min(RAW_MAX, r))
