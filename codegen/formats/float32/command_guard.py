"""The float32 step's command guard: the command's binary32 bit pattern checked against those of
[u_min, u_max] before it is returned, u_min in its place otherwise.

At run time the guard never changes a value: the saturation before it already takes every
command, NaN included (a NaN fails both comparisons), into the limits.  The pattern is read
through a union of the command and a uint32_t (C99 6.5.2.3: the member read reinterprets the
stored representation), MISRA's advisory Rule 19.2 deviated for it (misra/deviations.md).  It is there for the
proof: Frama-C 25's Eva keeps a NaN on both branches of a float comparison, so over the
saturation alone it cannot prove that a NaN input gives a command within the limits.  On the
bit pattern the same decision is an unsigned integer comparison, which Eva reads exactly, and
the contract ``U_MIN <= \\result <= U_MAX`` is then proved for every input and state, NaN and
infinities included (``esostc prove``'s any-float harness).  It costs an integer compare and a
select (two register moves where the float and integer registers differ).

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
    return: +0 for a zero limit (the C's ``0.0f``), no -0 (the saturation returns a limit's
    literal or a value strictly between the limits)."""
    lo, hi = to_float32(u_min), to_float32(u_max)
    if not lo < hi:
        raise ValueError(f"command limits [{u_min}, {u_max}] are not increasing in binary32")
    if lo >= 0.0:
        return [(bit_pattern(lo), bit_pattern(hi))]
    if hi < 0.0:
        return [(bit_pattern(hi), bit_pattern(lo))]
    # lo < 0 <= hi: the non-negative values [+0, hi], the negative ones (-0, lo]
    return [(0, bit_pattern(hi)), (SIGN + 1, bit_pattern(lo))]


def _hex(n: int) -> str:
    return f"0x{n:08X}U"


def _outside_one(lo: int, hi: int) -> str:
    """The C condition: u_bits outside [lo, hi] (no ``< 0U`` test, which is never true)."""
    above = f"{BITS_NAME} > {_hex(hi)}"
    return above if lo == 0 else f"({BITS_NAME} < {_hex(lo)}) || ({above})"


def command_guard(u_min: float, u_max: float) -> dict:
    """What the template prints: ``outside``, the C condition true when the pattern is not a
    value of [u_min, u_max]; ``fallback``, u_min's pattern; ``intervals``, the patterns
    accepted (for the comment)."""
    spans = pattern_intervals(u_min, u_max)
    if len(spans) == 1:
        outside = _outside_one(*spans[0])
    else:
        outside = f"({_outside_one(*spans[0])}) && ({_outside_one(*spans[1])})"
    return {"outside": outside, "fallback": _hex(bit_pattern(u_min)), "word": WORD_NAME,
            "intervals": ", ".join(f"[{_hex(a)}, {_hex(b)}]" for a, b in spans)}


def guard_names(law) -> None:
    """Refuse a law whose own names collide with the guard's locals."""
    names = {x.name for st in law.steps + law.updates for x in st.expr.free_symbols | {st.target}}
    clash = names & {WORD_NAME}
    if clash:
        raise ValueError(f"the law uses {sorted(clash)}, the float32 command guard's local names")
