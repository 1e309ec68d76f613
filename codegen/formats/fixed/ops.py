"""The integer IR of a fixed-point step: ``Term`` (one product of a sum), ``Op`` (one operation),
``FixedPlan`` (the lowered law), and the bit-exact value of a term's product as the C forms it.

The plan is plain data: the C printer (``printer``), the bit-exact Python model (``emulation``)
and the error bound (``bounds``) read it; none of them re-derives the mathematics.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ...discretize import DiscreteLaw
from .qformat import RAW_MAX

M32 = 2 ** 32 - 1              # uint32 arithmetic wraps modulo 2^32


def offset_fits_int32(lo: int, hi: int, add: int) -> bool:
    """Whether an operand of raw range [lo, hi] plus the constant ``add`` is formed in int32_t before its
    cast to uint32_t: the constant and the sum's whole range, which starts at 0 or above, fit in it. An
    analyser's intervals then see the operand's range (a cast of a range straddling 0 to uint32_t reads as
    every uint32_t value)."""
    return -RAW_MAX <= add <= RAW_MAX and 0 <= lo + add and hi + add <= RAW_MAX


@dataclass(frozen=True)
class Term:
    """One product ``coef * factor`` of a sum, formed on the offset operand ``xo = factor - offset``
    (an unsigned value: the factor's raw range starts at ``offset``) and added (``sign`` +1) or
    subtracted in the sum's accumulator format, modulo 2^32:

    * ``zero``: no product: the term stays below the sum's tolerance over the operand's whole
      range (a coefficient of float noise, 1e-18, leaves no other form); its mean is folded in the
      constant and its spread is its error
    * ``shift``/``mul1``: ``(xo >> pre) * k[0]``
    * ``mul2``: ``xr * k[0] + ((xr * k[1]) >> k[2])`` with ``xr = xo >> pre`` (``xr * k[1] < 2^32``)
    * ``mul3``: ``((xo >> 16) * k[0]) << pre + ((k[0] * (xo & 0xFFFF)) >> (16 - pre))
      + ((k[1] * (xo >> 16)) >> (16 - pre))``
    * ``mul4``: ``mul3`` plus ``(k[1] * (xo & 0xFFFF)) >> (32 - pre)``

    The product is within ``err`` accumulator units of ``|coef| 2^(acc - frac) xo`` once ``center``
    (folded into the sum's constant) is added."""
    coef: float
    factors: tuple[str, ...]
    form: str
    pre: int
    k: tuple[int, ...]
    offset: int
    sign: int
    err: float
    center: float
    span: int = 2 ** 32      # the factor's raw range's width (hi - lo); unknown: as wide as uint32_t

    @property
    def signed_offset(self) -> bool:
        """Whether ``factor - offset`` is formed in int32_t before the cast (``offset_fits_int32``)."""
        return self.offset != 0 and offset_fits_int32(self.offset, self.offset + self.span, -self.offset)

    @property
    def mult(self) -> int:
        return self.k[0]

    @property
    def shift(self) -> int:
        return self.pre

    def scale(self) -> float:
        """The constant the product applies to xo, in accumulator units per raw unit."""
        if self.form == "zero":
            return 0.0
        if self.form in ("shift", "mul1"):
            return self.k[0] * 2.0 ** -self.pre
        if self.form == "mul2":
            return (self.k[0] + self.k[1] * 2.0 ** -self.k[2]) * 2.0 ** -self.pre
        return (self.k[0] * 65536 + self.k[1]) * 2.0 ** (self.pre - 32)


@dataclass(frozen=True)
class Op:
    target: str
    kind: str                   # lin | clamp | gate | sign | sign_mul | sqrt_abs
    equation: str
    comment: str
    terms: tuple[Term, ...] = ()
    const_raw: int = 0          # lin: the sum's constant (uint32: offsets, centring, rounding half, bias)
    acc_frac: int = 0           # lin: accumulator fraction bits
    args: tuple = ()            # clamp: (x, lo_raw, hi_raw); gate: (dv, u_eq, u, sense); sign_mul: (sgn, x)
    sqrt_shift: int = 0         # sqrt_abs: left shift (>0) or rounded right shift (<0) of |x|
    sqrt_extra: int = 0         # sqrt_abs: the root's extra fraction bits (isqrt's f)
    is_update: bool = False     # writes a state
    const_value: float = 0.0    # lin: the exact constant term (the reference's)
    limits: tuple = ()          # clamp, gate: the exact (lo, hi) of the law
    out_shift: int = 0          # clamp: shift into the target's format (> 0 exact left, < 0 rounded right)
    base: str | None = None     # lin, delta form: the state the rounded sum is added to
    sum_shift: int = 0          # lin: right shift of the (offset, unsigned) sum into the target's format
    sum_off: int = 0            # lin: added after the shift (undoes the offset)
    arith_err: float = 0.0      # lin: bound on the arithmetic error of the sum, accumulator units
    precision: int = 0          # lin: the precision class the products were chosen for (bits)


@dataclass(frozen=True)
class FixedPlan:
    law: DiscreteLaw                       # the law as the reference sees it (with the limits)
    ops: tuple[Op, ...]
    frac: dict                             # name -> fraction bits
    ranges: dict                           # name -> Interval (proved; a state's: its entry limit)
    inputs: tuple[str, ...]
    states: tuple[str, ...]
    output: str
    # <prefix>_init(st, y0, u0): ops in the order the C runs them, on the inputs INIT_INPUTS
    # limited by ``init_limits``; each state's last op is ``<state>_init`` (stored in its format)
    init_ops: tuple[Op, ...] = ()
    raw_ranges: dict = dataclasses.field(default_factory=dict)   # name -> (lo, hi): each raw value's proved range
    entry: dict = dataclasses.field(default_factory=dict)  # input or state -> (lo, hi) raw entry limits

    def raw(self, name: str, value: float) -> int:
        return int(round(value * 2.0 ** self.frac[name]))

    def init_limits(self) -> dict[str, tuple[int, int]]:
        """Raw limits y0 and u0 enter ``<prefix>_init`` through: y0 the declared y range (as the
        step's y, in y's format), u0 the command range [U_MIN_RAW, U_MAX_RAW] (in u's format)."""
        u_clamp = next(op for op in self.ops if op.target == self.output)
        return {"y0": self.entry["y"], "u0": (u_clamp.args[1], u_clamp.args[2])}

    def stored_limits(self) -> dict[str, tuple[int, int]]:
        """Raw range of each state as stored: what an update or the init can leave in it."""
        r = self.raw_ranges
        return {s: (min(r[s + "_next"][0], r[s + "_init"][0]), max(r[s + "_next"][1], r[s + "_init"][1]))
                for s in self.states}

    def lsb(self, name: str) -> float:
        return 2.0 ** -self.frac[name]


def stored_state(target: str) -> str:
    """The state an update (``<state>_next``) or an init op (``<state>_init``) stores."""
    for suffix in ("_next", "_init"):
        if target.endswith(suffix):
            return target[:-len(suffix)]
    raise AssertionError(f"{target} stores no state")


def product(t: Term, x: int) -> int:
    """The term's product on the raw factor ``x``, as the C forms it (uint32 arithmetic)."""
    if t.form == "zero":
        return 0
    xo = (x - t.offset) & M32
    if t.form in ("shift", "mul1"):
        return ((xo >> t.pre) * t.k[0]) & M32
    if t.form == "mul2":
        xr = xo >> t.pre
        return (xr * t.k[0] + ((xr * t.k[1]) >> t.k[2])) & M32
    xh, xl = xo >> 16, xo & 0xFFFF
    s = 16 - t.pre
    p = (((xh * t.k[0]) & M32) << t.pre) + ((t.k[0] * xl) >> s) + ((t.k[1] * xh) >> s)
    if t.form == "mul4":
        p += (t.k[1] * xl) >> (32 - t.pre)
    return p & M32
