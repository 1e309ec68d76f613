"""The float32 command's range decided on its binary32 bit pattern, so that an analyser proves it.

Frama-C 25's Eva keeps a NaN on both branches of a float comparison, so over a float saturation it
cannot prove that a NaN input gives a command within the limits.  On the bit pattern the same
decisions are unsigned integer comparisons, which Eva reads exactly: the contract ``U_MIN <=
\\result <= U_MAX`` is then proved for every input and state, NaN and infinities included
(``esostc prove``'s any-float harness).  Two forms, neither changing a value:

* the sliding-mode block of the ESO-STC and the STC saturates on the pattern itself where both
  limits are >= 0 (``pattern_saturation``; ``command_block.pattern_saturation_lines`` prints it);
* elsewhere (the PID, limits below zero) the float saturation stays and the step ends with a guard
  (``command_guard``): the pattern kept when it is a value of [u_min, u_max], u_min's otherwise.
  At run time it changes nothing (the saturation already takes a NaN to u_min).

The pattern is read through a union of the command and a uint32_t (C99 6.5.2.3: the member read
reinterprets the stored representation), MISRA's advisory Rule 19.2 deviated for it
(misra/deviations.md).

A non-negative binary32 value's bit pattern grows with the value from 0 (+0) to 0x7F800000
(+inf); a negative one's grows with the magnitude from 0x80000000 (-0) to 0xFF800000 (-inf); the
NaNs lie above each.  So [u_min, u_max] is one interval of patterns when both limits have the
same sign and two when they straddle zero.
"""
from __future__ import annotations

import struct

from .binary32 import to_float32

SIGN = 0x80000000
WORD_NAME = "u_word"          # the C's union of the command and its pattern (checked against the law's names)
BITS_NAME = f"{WORD_NAME}.bits"


def bit_pattern(x: float) -> int:
    """The binary32 bit pattern of x (rounded to binary32) as an unsigned integer."""
    return int(struct.unpack("<I", struct.pack("<f", to_float32(x)))[0])


def pattern_intervals(u_min: float, u_max: float) -> list[tuple[int, int]]:
    """The bit-pattern intervals of the binary32 values in [u_min, u_max] the saturation can
    return: both zeros where zero lies strictly inside (an unsaturated -0 passes), +0 only where
    zero is the lower limit (the saturation then returns the limit's ``0.0f`` for a -0; a -0
    reaching the guard would give u_min, +0, the same value)."""
    lo, hi = to_float32(u_min), to_float32(u_max)
    if not lo < hi:
        raise ValueError(f"command limits [{u_min}, {u_max}] are not increasing in binary32")
    if lo >= 0.0:
        return [(bit_pattern(lo), bit_pattern(hi))]
    if hi < 0.0:
        return [(bit_pattern(hi), bit_pattern(lo))]
    # lo < 0 <= hi: the non-negative values [+0, hi], the negative ones [-0, lo]
    return [(0, bit_pattern(hi)), (SIGN, bit_pattern(lo))]


def _hex(n: int) -> str:
    return f"0x{n:08X}U"


def hex_pattern(x: float) -> str:
    """x's binary32 pattern as a C unsigned literal (+inf's: 0x7F800000U)."""
    return _hex(bit_pattern(x))


def pattern_saturation(u_min: float, u_max: float) -> bool:
    """Whether the sliding-mode command block saturates on the pattern itself (limits >= 0: the
    patterns of [+0, +inf] grow with the value), so that no guard follows it."""
    return to_float32(u_min) >= 0.0 and to_float32(u_max) > to_float32(u_min)


def union_lines(value: str) -> list[str]:
    """The union of a float and its pattern, initialised with ``value``."""
    return ["union {", "    float value;", "    uint32_t bits;", f"}} {WORD_NAME} = {{ {value} }};"]


def _outside_one(lo: int, hi: int) -> str:
    """The C condition: u_bits outside [lo, hi] (no ``< 0U`` test, which is never true)."""
    above = f"{BITS_NAME} > {_hex(hi)}"
    return above if lo == 0 else f"({BITS_NAME} < {_hex(lo)}) || ({above})"


def command_guard(u_min: float, u_max: float, value: str) -> dict:
    """What the template prints after the saturation of the command ``value``: ``lines``, the union and the
    replacement; ``outside``, the C condition true when the pattern is not a value of [u_min, u_max];
    ``fallback``, u_min's pattern; ``intervals``, the patterns accepted (for the comment)."""
    spans = pattern_intervals(u_min, u_max)
    if len(spans) == 1:
        outside = _outside_one(*spans[0])
    else:
        outside = f"({_outside_one(*spans[0])}) && ({_outside_one(*spans[1])})"
    fallback = _hex(bit_pattern(u_min))
    return {"outside": outside, "fallback": fallback, "word": WORD_NAME,
            "lines": [*union_lines(value), f"if ({outside}) {{", f"    {BITS_NAME} = {fallback};", "}"],
            "intervals": ", ".join(f"[{_hex(a)}, {_hex(b)}]" for a, b in spans)}


def law_names(law) -> set[str]:
    """Every name the law's steps and updates use or assign (the printed C's locals must not be one)."""
    return {x.name for st in law.steps + law.updates for x in st.expr.free_symbols | {st.target}}


def guard_names(law) -> None:
    """Refuse a law whose own names collide with the guard's locals."""
    clash = law_names(law) & {WORD_NAME}
    if clash:
        raise ValueError(f"the law uses {sorted(clash)}, the float32 command guard's local names")
