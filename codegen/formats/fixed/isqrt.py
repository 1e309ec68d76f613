"""Square root of a uint32 without a loop: normalise, a 32-entry table, one Newton step with its
second-order term.  This module is the one description of the routine: its tables (printed into
the C by the fixed-point template), its bit-exact model and its error bound.

For ``n > 0`` the routine returns about ``sqrt(n) * 2^f`` (``f`` extra fraction bits, 0..5):

1. **Normalise** ``a = n * 4^k`` into [2^30, 2^32) by four conditional shifts (16, 8, 4, 2 bits;
   ARMv6-M has no count-leading-zeros), so ``sqrt(a)`` lies in [2^15, 2^16).
2. **Table**: 16 segments of 2^26 cover [2^30, 2^31) and 16 of 2^27 cover [2^31, 2^32) (about
   equal relative widths, so equal errors: 32 entries do what 48 uniform ones would); ``ROOT[i]``
   is the root of the segment's midpoint rounded to an integer ``y0``, ``INV[i] = round(2^30 / y0)``.
3. **Newton step with the second-order term**: with ``r = a - y0^2`` (|r| < 2^27),
   ``sqrt(a) = y0 + d - d^2 / (2 y0) + O(d^3 / y0^2)`` where ``d = r / (2 y0)``; every product is
   a 32-bit unsigned product (``r`` offset by 2^27 and cut to 17 bits, ``d`` carried with ``G``
   fraction bits; ``d^2`` is exact modulo 2^32 whatever the sign of ``d``).
4. **Denormalise** by one rounded right shift of ``G - f + k`` bits.

``ERROR`` bounds ``|root - sqrt(a)|`` in units of 1 (the normalised root) before the final shift:
the Taylor remainder at the ends of each segment plus the four truncations (the cut of ``r``, the
rounding of ``INV``, the two floor shifts).  An exhaustive check over all 3 * 2^30 normalised
arguments measured at most 0.1135 (``python3 benchmarks/isqrt_exhaustive.py``, a few minutes);
``ERROR`` is the proved bound.  The result is then within ``0.5 + ERROR * 2^f * min(1, sqrt(n) / 2^15)`` of
``sqrt(n) * 2^f`` (``output_error``): normalisation by ``4^k`` shrinks the approximation error by
``2^k``, and ``2^-k <= sqrt(n) / 2^15``.
"""
from __future__ import annotations

import math

import numpy as np

SPLIT = 1 << 31                # [2^30, 2^31): segments of 2^LOW_BITS; [2^31, 2^32): of 2^HIGH_BITS
LOW_BITS, HIGH_BITS = 26, 27
FIRST = 1 << (30 - LOW_BITS)   # 16: (a >> LOW_BITS) - FIRST indexes the lower half from 0
ENTRIES = 2 * FIRST            # 32: (a >> HIGH_BITS) indexes the upper half from FIRST
G = 6                          # fraction bits of the root inside the routine
R_OFFSET = 1 << 27             # |r| < 2^27 on every segment
R_CUT = 11                     # low bits of r + R_OFFSET dropped before the product with INV
D_SHIFT = 31 - G - R_CUT       # d = r INV / 2^(31 - G) with r = t 2^R_CUT - R_OFFSET
D_OFFSET_SHIFT = G - 4         # R_OFFSET INV / 2^(31 - G) = INV << (G - 4)
C_SHIFT = 15 + G               # d^2 / (2 y0) = (d^2 / 2^16) INV / 2^(15 + G) in units of 2^-G
MAX_EXTRA_BITS = G - 1         # f: the final shift G - f + k is at least one bit
M32 = 2 ** 32 - 1


def segment(i: int) -> tuple[int, int]:
    """The arguments [lo, hi] of table entry ``i``."""
    if i < FIRST:
        lo = (i + FIRST) << LOW_BITS
        return lo, lo + (1 << LOW_BITS) - 1
    lo = i << HIGH_BITS
    return lo, lo + (1 << HIGH_BITS) - 1


def index(a: int) -> int:
    """The table entry of a normalised argument (as the C computes it)."""
    return (a >> LOW_BITS) - FIRST if a < SPLIT else a >> HIGH_BITS


ROOT = tuple(round(math.sqrt((segment(i)[0] + segment(i)[1] + 1) / 2.0)) for i in range(ENTRIES))
INV = tuple(round(2.0 ** 30 / y) for y in ROOT)


def _error_bound() -> float:
    """A bound on |G-bit root - sqrt(a)| over [2^30, 2^32) (see the module docstring)."""
    worst = 0.0
    for i, (y0, inv) in enumerate(zip(ROOT, INV)):
        lo, hi = segment(i)
        # the truncated series is exact at r = 0 and its remainder grows with |r|: the segment's ends
        remainder = 0.0
        for a in (lo, hi):
            d = (a - y0 * y0) / (2.0 * y0)
            remainder = max(remainder, abs(math.sqrt(a) - (y0 + d - d * d / (2.0 * y0))))
        d_max = max(abs(lo - y0 * y0), abs(hi - y0 * y0)) / (2.0 * y0)
        cut = 2.0 ** R_CUT / (2.0 * y0)                      # r's dropped low bits
        inv_rel = abs(inv * y0 / 2.0 ** 30 - 1.0)             # INV's rounding, relative
        d_err = cut + d_max * inv_rel + 2.0 ** -G             # ... and the floor of d's shift
        c_err = 2.0 ** -G + inv / 2.0 ** (15 + 2 * G) + (2.0 * d_max * d_err + d_err ** 2) / (2.0 * y0) \
            + d_max ** 2 * inv_rel / (2.0 * y0)
        worst = max(worst, remainder + d_err + c_err)
    return worst


ERROR = _error_bound()


def check_tables() -> None:
    """The ranges the C relies on (asserted at import; the C comments state them)."""
    for i, y0 in enumerate(ROOT):
        lo, hi = segment(i)
        assert index(lo) == index(hi) == i, i
        r_lo, r_hi = lo - y0 * y0, hi - y0 * y0
        assert -R_OFFSET <= r_lo and r_hi < R_OFFSET, i              # t = (r + R_OFFSET) >> R_CUT
        assert (1 << 15) <= y0 < (1 << 16) and INV[i] < (1 << 15), i
        assert ((r_hi + R_OFFSET) >> R_CUT) * INV[i] < (1 << 32), i   # t * INV[i] < 2^32
        d = max(-r_lo, r_hi) * INV[i] / 2.0 ** (31 - G) + 1.0
        assert d * d < 2.0 ** 32, i                                  # d^2 exact in 32 bits


check_tables()


def _newton(a, y0, inv):
    """Step 3 of the routine on a normalised argument and its table entry: the root with G
    fraction bits.  The same operators serve Python integers (the model) and int64 arrays."""
    t = ((a - y0 * y0 + R_OFFSET) & M32) >> R_CUT
    d = (((t * inv) >> D_SHIFT) - (inv << D_OFFSET_SHIFT)) & M32
    c = ((((d * d) & M32) >> 16) * inv) >> C_SHIFT
    return ((y0 << G) + d - c) & M32


_ROOTS, _INVS = np.array(ROOT, dtype=np.int64), np.array(INV, dtype=np.int64)


def normalised_root(a: np.ndarray) -> np.ndarray:
    """The G-bit root of normalised arguments (an int64 array in [2^30, 2^32)), as the C forms it."""
    i = np.where(a < SPLIT, (a >> LOW_BITS) - FIRST, a >> HIGH_BITS)
    return _newton(a, _ROOTS[i], _INVS[i])


def isqrt_newton(n: int, f: int) -> int:
    """The C routine in Python integers: about sqrt(n) * 2^f for a uint32 n (0 for 0)."""
    if n == 0:
        return 0
    a, k = n, 0
    for shift in (16, 8, 4, 2):
        if a < 1 << (32 - shift):
            a, k = a << shift, k + shift // 2
    i = index(a)
    root = _newton(a, ROOT[i], INV[i])
    s = G - f + k
    return (root + (1 << (s - 1))) >> s


def output_error(n_max_sqrt, f: int):
    """Bound on |isqrt_newton(n, f) - sqrt(n) 2^f| for sqrt(n) <= ``n_max_sqrt`` (scalar or array)."""
    return 0.5 + ERROR * 2.0 ** f * np.minimum(1.0, np.asarray(n_max_sqrt, dtype=float) / 2.0 ** 15)


def template_constants(f: int) -> dict:
    """The routine's tables and constants for the fixed-point C template, with ``f`` extra
    fraction bits."""
    return {"root": ROOT, "inv": INV, "entries": ENTRIES, "first": FIRST, "split": SPLIT,
            "low_bits": LOW_BITS, "high_bits": HIGH_BITS, "r_offset": R_OFFSET, "r_cut": R_CUT, "g": G,
            "d_shift": D_SHIFT, "d_offset_shift": D_OFFSET_SHIFT, "c_shift": C_SHIFT,
            "extra": f, "base_shift": G - f, "error": f"{ERROR:.3f}"}


def exhaustive_error(chunk: int = 1 << 24) -> float:
    """The largest |root - sqrt(a)| over every normalised argument, before the final shift (the
    bound ERROR claims; numpy over 3 * 2^30 arguments: a few minutes)."""
    worst = 0.0
    for start in range(1 << 30, 1 << 32, chunk):
        a = np.arange(start, start + chunk, dtype=np.int64)
        err = np.abs(normalised_root(a) / 2.0 ** G - np.sqrt(a.astype(np.float64)))
        worst = max(worst, float(err.max()))
    return worst
