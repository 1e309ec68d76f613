"""Q-format fixed point on int32, with no 64-bit type.

Pipeline stage "number format" for integer-only targets.  From a DiscreteLaw and declared
ranges it builds a ``FixedPlan``:

1. **Ranges.** Inputs: the declared ``[ranges]``.  States: the ranges a closed-loop
   simulation visits (given by the caller), hulled with every value ``<prefix>_init(y0, u0)``
   can give them (y0 over the declared ``y`` range, u0 over [u_min, u_max]: ``init_range``),
   widened by ``STATE_MARGIN`` of their span on each side; position-like states are hulled with
   the declared ``y`` range.  Intermediates: interval arithmetic through the lowered step.
   On entry the inputs and the states are limited to these ranges, so every value the step
   ever sees lies in the proved region, whatever the state struct holds.
2. **Formats.** Each variable gets the most fraction bits whose int32 raw value keeps
   ``HEADROOM_BITS`` spare over its proved range (raw range symmetric, +/-(2^31 - 1)); the
   position inputs take the position state's format (``POSITION_INPUTS``).
3. **Operations.** A sum of products is accumulated in uint32 on offset operands (each
   operand minus the low end of its raw range) from 32-bit partial products (``Term``: the
   form per term from the precision it needs, ``FORM_COST`` and ``LITERAL_COST`` its price),
   at a per-sum fraction whose proved span stays within 31 bits; one unsigned shift and one
   offset round it to nearest (half up).  A sum exact in its own format needs neither (the
   printer writes it as plain int32 arithmetic).  The command path's sums get per-sum precision
   classes (``choose_command_precision``), the state updates ``STATE_PRECISION_BITS``.
   ``sqrt(|s|)`` is a square root without a loop (``isqrt``: normalisation, a 32-entry
   table, one Newton step with its second-order term) with ``SQRT_EXTRA_BITS`` more fraction
   bits than its argument's shift allows; ``sgn`` is branch-free.
4. **Error bound.** ``error_bound`` returns, per sample, a bound on |fixed - float64
   reference| from the entry limits' rounding, the constant rounding, each product's and each
   rounding step's error (half an LSB) and the square root's (``isqrt.output_error``); a limit
   counts only where a value can reach it; as for float32, where a value's error can reach a
   sign change (sgn, the anti-windup decision) the bound includes the jump.

The plan is plain data: the C printer and the bit-exact Python model (``emulate``, and
``emulate_init`` for ``init_ops``, the init lowered like the step) read it, and so does the
error bound; none of them re-derives the mathematics.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from .. import model
from ..config import ConfigError
from ..discretize import DiscreteLaw
from ..errors import UsageError
from ..reference import Float64Reference
from ..sampling import SampleStream
from ..transform import merge_observer_input
from . import isqrt
from .base import NumberFormat, Templates

NAME = "fixed"
C_TYPE = "int32_t"
RAW_MAX = 2 ** 31 - 1          # int32 raw values are kept in [-RAW_MAX, RAW_MAX]
HEADROOM_BITS = 1              # each variable's proved range uses at most half its format
STATE_MARGIN = 1.0             # simulated state span widened by this much on each side
SQRT_EXTRA_BITS = 3            # the root's fraction bits beyond half its argument's (isqrt's f)
POSITION_STATES = ("x1_hat", "y_prev")
POSITION_INPUTS = ("y", "r")


# ----------------------------------------------------------------------------- intervals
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


# ----------------------------------------------------------------------------- plan
# Each product of a sum is formed from 32-bit unsigned partial products (no 64-bit type, so no
# library multiply on ARMv6-M); the form is chosen per term from the precision the term needs.
FORM_COST = {"zero": 0.0, "shift": 0.3, "mul1": 1.0, "mul2": 2.2, "mul3": 3.5, "mul4": 4.6}
LITERAL_COST = 0.2             # a multiplier above 255 is a literal-pool load (Thumb-1 movs takes 8 bits)
STATE_PRECISION_BITS = 18      # state updates: arithmetic error within 2^-26 of the sum's span
COMMAND_BOUND_TARGET = 9e-6    # bar: the command path is made as cheap as this per-step bound allows
COMMAND_PRECISION_BITS = (18, 20, 22, 24, 26, 28, 30)   # tried in turn for the command path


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


def _sym(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def limit_states(law: DiscreteLaw, state_ranges: dict, input_ranges: dict) -> DiscreteLaw:
    """The fixed-point law: inputs and states limited on entry to their proved ranges.

    The limits are part of the law (the float64 reference applies them too), so the
    verification compares like with like.  Whatever the state struct holds, the step starts
    from the proved region.
    """
    clamp = {_sym(i.name): model.Saturate(_sym(i.name), sp.Float(input_ranges[i.name].lo, 17),
                                          sp.Float(input_ranges[i.name].hi, 17)) for i in law.inputs}
    clamp.update({_sym(s.name): model.Saturate(_sym(s.name), sp.Float(state_ranges[s.name].lo, 17),
                                               sp.Float(state_ranges[s.name].hi, 17)) for s in law.states})
    steps = tuple(model.Step(st.target, st.expr.xreplace(clamp), st.equation, st.comment) for st in law.steps)
    ups = tuple(model.Step(st.target, st.expr.xreplace(clamp), st.equation, st.comment) for st in law.updates)
    # init: y0 enters like y (limited to its declared range), each state limited to its proved range
    y_in = input_ranges["y"]
    y0_in = {model.y0: model.Saturate(model.y0, sp.Float(y_in.lo, 17), sp.Float(y_in.hi, 17))}
    states = tuple(dataclasses.replace(s, init=model.Saturate(s.init.xreplace(y0_in),
                                                              sp.Float(state_ranges[s.name].lo, 17),
                                                              sp.Float(state_ranges[s.name].hi, 17)))
                   for s in law.states)
    return dataclasses.replace(law, steps=steps, updates=ups, states=states)


def state_ranges_from(law: DiscreteLaw, simulated: dict, y_range: tuple[float, float]) -> dict:
    """Widen the simulated state ranges (see module docstring)."""
    out = {}
    for s in law.states:
        lo, hi = simulated[s.name]
        init = init_range(s, y_range, (law.u_min, law.u_max))
        lo, hi = min(lo, init[0]), max(hi, init[1])
        span = max(hi - lo, 1e-9 * max(1.0, abs(lo), abs(hi)))
        lo, hi = lo - STATE_MARGIN * span, hi + STATE_MARGIN * span
        if s.name in POSITION_STATES:
            lo, hi = min(lo, y_range[0]), max(hi, y_range[1])
        out[s.name] = Interval(*_outward_to_grid(lo, hi))
    return out


RANGE_GRID_BITS = 24   # widened state ranges are rounded outward to 2^-24 of their span's power of two


def _outward_to_grid(lo: float, hi: float) -> tuple[float, float]:
    """lo down and hi up to a multiple of a power of two 2^RANGE_GRID_BITS times finer than the
    span: the simulated extremes carry the last bits of the host's libm and compiler (relative
    differences near 2^-52), and the plan (formats, raw limits, comments) must not; only an
    extreme within that noise of a grid point could still move it. All of it is exact (scaling by
    a power of two, floor, ceil). A coarser grid widens the ranges more and costs instructions
    on the M0+ (2^-6: 19 more in the ESO-STC step; 2^-24: 4)."""
    _, e = math.frexp(hi - lo)
    q = math.ldexp(1.0, e - RANGE_GRID_BITS)
    return math.floor(lo / q) * q, math.ceil(hi / q) * q


def init_range(s, y_range: tuple[float, float], u_range: tuple[float, float]) -> tuple[float, float]:
    """The values a state's initial value ``s.init`` takes for y0 in ``y_range`` and u0 in
    ``u_range``: its extremes at the corners (an init is a constant or a constant times a limited
    y0 or u0, monotone in each)."""
    fn = sp.lambdify(model.INIT_INPUTS, s.init, modules=[{"Saturate": model.Saturate.numpy_impl}, "numpy"])
    vals = [float(fn(a, b)) for a in y_range for b in u_range]
    return min(vals), max(vals)


def stored_state(target: str) -> str:
    """The state an update (``<state>_next``) or an init op (``<state>_init``) stores."""
    for suffix in ("_next", "_init"):
        if target.endswith(suffix):
            return target[:-len(suffix)]
    raise AssertionError(f"{target} stores no state")


def build_plan(law: DiscreteLaw, state_ranges: dict, command_target: float = COMMAND_BOUND_TARGET) -> FixedPlan:
    """Lower the law to integer operations with proved ranges and formats.

    A state's format holds its entry range and every value its update can give it (the real
    ranges do not depend on the formats: a first lowering finds them).  The command path's
    products are chosen per sum (``choose_command_precision``): every sum starts in the cheapest
    precision class, and the sum whose next class lowers the per-step command error bound most per
    unit of product cost is raised, until the bound is within ``command_target`` (the most precise
    classes where it never is).
    """
    input_ranges = {i.name: Interval(*i.range) for i in law.inputs}
    qlaw = limit_states(law, state_ranges, input_ranges)
    probe = _lower(qlaw, input_ranges, state_ranges, {s: frac_for(iv.mag) for s, iv in state_ranges.items()},
                   COMMAND_PRECISION_BITS[-1], check=False)
    qlaw = limit_command_operand(qlaw, probe.ranges)
    probe = _lower(qlaw, input_ranges, state_ranges, {s: frac_for(iv.mag) for s, iv in state_ranges.items()},
                   COMMAND_PRECISION_BITS[-1], check=False)
    sums = {op.target: op.acc_frac for op in probe.step_ops if op.kind == "lin"}
    # (an update's sum may not be finer than its state: its span within 2^30 LSBs of the state)
    state_frac = {s: min(frac_for(iv.hull(probe.ranges[s + "_next"]).mag), sums.get(s + "_next", 62))
                  for s, iv in state_ranges.items()}
    path = _command_path(probe.step_ops, law.output.name)
    lin = {op.target for op in probe.step_ops if op.kind == "lin" and op.terms}
    command_sums = [st.target.name for st in qlaw.steps if st.target.name in path and st.target.name in lin]

    def lowered(classes: dict[str, int]) -> FixedPlan:
        bits = {t: COMMAND_PRECISION_BITS[i] for t, i in classes.items()}
        return _lower(qlaw, input_ranges, state_ranges, state_frac, bits).plan(qlaw, law)

    return choose_command_precision(lowered, command_sums, command_target)


def _command_path(ops, output: str) -> set[str]:
    """The sums lowered before the command (the anti-windup decision and the updates come after it)."""
    names: set[str] = set()
    for op in ops:
        if op.target == output:
            break
        names.add(op.target)
    return names


def product_cost(plan: FixedPlan) -> float:
    """The plan's products weighed by FORM_COST (the cost the per-sum precision choice minimises)."""
    return sum(FORM_COST[t.form] for op in plan.ops for t in op.terms)


def choose_command_precision(lowered, sums: list[str], command_target: float) -> FixedPlan:
    """Per-sum precision classes for the command path.

    ``lowered(classes)`` lowers the law with each sum of ``sums`` in its class (an index into
    COMMAND_PRECISION_BITS).  First the cheapest class that, given to every sum, keeps the command's
    error bound within ``command_target`` (bisection; the most precise where none does); then, one
    sum at a time, the class of the sum whose lowering saves the most product cost while the bound
    stays within the target is lowered, until no sum can be.  Deterministic: ties go to the sum
    lowered first.
    """
    top = len(COMMAND_PRECISION_BITS) - 1
    plans: dict[int, FixedPlan] = {}

    def uniform(i: int) -> FixedPlan:
        if i not in plans:
            plans[i] = lowered({t: i for t in sums})
        return plans[i]

    lo, hi = 0, top
    if worst_command_error(uniform(hi)) > command_target:
        return uniform(hi)
    while lo < hi:
        mid = (lo + hi) // 2
        if worst_command_error(uniform(mid)) <= command_target:
            hi = mid
        else:
            lo = mid + 1
    classes = {t: hi for t in sums}
    plan = uniform(hi)
    cost = product_cost(plan)
    while True:
        best = None
        for t in sums:
            if classes[t] == 0:
                continue
            trial = {**classes, t: classes[t] - 1}
            p = lowered(trial)
            c = product_cost(p)
            if c < cost and worst_command_error(p) <= command_target and (best is None or c < best[0]):
                best = (c, trial, p)
        if best is None:
            return plan
        cost, classes, plan = best


COMMAND_MARGIN = 1e-3     # of the command range: how far past a limit a limited operand keeps the command


def limit_command_operand(qlaw: DiscreteLaw, ranges: dict) -> DiscreteLaw:
    """Limit the widest operand of the unsaturated command to where the command saturates anyway.

    With u = sat(u_eq) and u_eq = sum c_i x_i, the term c x with the widest span is limited to
    [a, b] such that beyond either end u_eq lies past the same command limit (by COMMAND_MARGIN
    of the command range) whatever the other terms are: the command and the anti-windup decision
    (u_eq against u) are then the same as without the limit, and the sum spans far less, so its
    32-bit accumulator keeps more fraction bits.  The limit is part of the law (the reference
    applies it too).
    """
    out = next((st for st in qlaw.steps if st.target == qlaw.output), None)
    if out is None or not isinstance(out.expr, model.Saturate) or not isinstance(out.expr.args[0], sp.Symbol):
        return qlaw
    ueq, u_lo, u_hi = out.expr.args[0], float(out.expr.args[1]), float(out.expr.args[2])
    idx = next((i for i, st in enumerate(qlaw.steps) if st.target == ueq), None)
    if idx is None:
        return qlaw
    step = qlaw.steps[idx]
    terms = []
    const = 0.0
    for term in sp.Add.make_args(sp.expand(step.expr)):
        coef, rest = term.as_coeff_Mul()
        if rest == 1:
            const += float(coef)
        elif isinstance(rest, sp.Symbol) and rest.name in ranges:
            terms.append((float(coef), rest))
        else:
            return qlaw
    if len(terms) < 2:
        return qlaw
    def span(j: int) -> float:
        iv = ranges[terms[j][1].name]
        return abs(terms[j][0]) * (iv.hi - iv.lo)

    i = max(range(len(terms)), key=span)
    c, x = terms[i]
    others = Interval(const, const)
    for j, (cj, xj) in enumerate(terms):
        if j != i:
            others = others + ranges[xj.name].scale(cj)
    mu = COMMAND_MARGIN * (u_hi - u_lo)
    beyond_hi, beyond_lo = (u_hi + mu - others.lo) / c, (u_lo - mu - others.hi) / c
    a, b = (beyond_lo, beyond_hi) if c > 0 else (beyond_hi, beyond_lo)
    iv = ranges[x.name]
    if not iv.lo < a < b < iv.hi:
        return qlaw
    limited = model.Saturate(x, sp.Float(a, 17), sp.Float(b, 17))
    steps = list(qlaw.steps)
    steps[idx] = model.Step(step.target, step.expr.xreplace({x: limited}), step.equation,
                            f"{step.comment} ({x.name} limited to [{a:.6g}, {b:.6g}], where the command "
                            f"saturates either way)")
    return dataclasses.replace(qlaw, steps=tuple(steps))


def _lower(qlaw: DiscreteLaw, input_ranges: dict, state_ranges: dict, state_frac: dict,
           command_bits: int | dict[str, int], check: bool = True) -> "Lowering":
    """Lower the law; ``command_bits``: the precision class (bits) of the command path's sums, one
    for all or one per sum (a sum not named gets the most precise class)."""
    names = set(input_ranges) | set(state_ranges)
    lowering = Lowering(input_ranges, state_ranges, state_frac)
    lowering.strict = check
    per_sum = command_bits if isinstance(command_bits, dict) else {}
    default = command_bits if isinstance(command_bits, int) else COMMAND_PRECISION_BITS[-1]
    past_command = False
    for st in qlaw.steps:
        if st.target.name == qlaw.output.name:     # past the command: the anti-windup decision
            past_command = True
        lowering.precision = STATE_PRECISION_BITS if past_command else per_sum.get(st.target.name, default)
        lowering.lower(st.target.name, _strip_entry_limits(st.expr, names), st.equation, st.comment, False)
    lowering.precision = STATE_PRECISION_BITS
    for st in qlaw.updates:
        lowering.lower(st.target.name + "_next", _strip_entry_limits(st.expr, names), st.equation,
                       st.comment, True)
    lowering.step_ops = lowering.take_ops()
    # <prefix>_init(st, y0, u0): y0 in y's format, limited to the declared y range; u0 in u's
    # format, limited to the command range; each state's initial value limited to its proved range
    # (limit_states), so any raw y0, u0 give a state inside the proved region
    init_ranges = {"y0": input_ranges["y"], "u0": Interval(qlaw.u_min, qlaw.u_max)}
    u_clamp = next(op for op in lowering.step_ops if op.target == qlaw.output.name)
    init_raw = {"y0": lowering.entry["y"], "u0": (u_clamp.args[1], u_clamp.args[2])}
    for name, src in (("y0", "y"), ("u0", qlaw.output.name)):
        lowering.add_value(name, init_ranges[name], lowering.frac[src], init_raw[name])
    lowering.precision = INIT_PRECISION_BITS
    for s in qlaw.states:
        expr = _strip_entry_limits(s.init, set(init_ranges))
        if expr.is_Number:
            lowering.constant(s.name + "_init", float(expr), lowering.frac[s.name], s.init_equation,
                              f"initial {s.name}")
        else:
            lowering.lower(s.name + "_init", expr, s.init_equation, f"initial {s.name}, limited to its proved range",
                           True)
    lowering.init_ops = lowering.take_ops()
    if check:
        _check_fits(lowering)
    return lowering


INIT_PRECISION_BITS = 30


class Lowering:
    """The state of lowering one law: the operations so far and every value's proved range (real
    and raw) and format (inputs and states given, intermediates added as they are lowered).

    ``lower`` appends the operations computing one expression into ``target``; an operand that is
    not a plain name becomes a temporary ``<target>_t<n>`` (numbered across the whole law);
    ``take_ops`` hands over the operations appended since the last call (the step's, the init's).
    ``precision`` (bits) is the precision class of the sums lowered next.
    """

    def __init__(self, input_ranges: dict[str, Interval], state_ranges: dict[str, Interval],
                 state_frac: dict[str, int]):
        self.ranges: dict[str, Interval] = {}
        self.frac: dict[str, int] = {}
        self.raw: dict[str, tuple[int, int]] = {}
        self.entry: dict[str, tuple[int, int]] = {}
        self.ops: list[Op] = []
        self.step_ops: list[Op] = []
        self.init_ops: list[Op] = []
        self.precision = STATE_PRECISION_BITS
        self.strict = True
        self._temps = 0
        # the position and its reference in the format of the position state, where the law has one:
        # the output error (y - x1_hat) and the position error (y - r) are then exact sums
        position = [state_frac[p] for p in POSITION_STATES if p in state_frac]
        for name, iv in input_ranges.items():        # limited on entry, limits rounded to nearest
            f = frac_for(iv.mag)
            if name in POSITION_INPUTS and position:
                f = min(f, position[0])
            self.entry[name] = (_to_raw(iv.lo, f), _to_raw(iv.hi, f))
            self.add_value(name, iv, f, self.entry[name])
        for name, iv in state_ranges.items():        # limited on entry, limits rounded inwards
            f = state_frac[name]
            self.entry[name] = (_to_raw_inward(iv.lo, f, up=True), _to_raw_inward(iv.hi, f, up=False))
            self.add_value(name, iv, f, self.entry[name])

    def plan(self, qlaw: DiscreteLaw, law: DiscreteLaw) -> FixedPlan:
        return FixedPlan(qlaw, tuple(self.step_ops), self.frac, self.ranges,
                         tuple(i.name for i in law.inputs), tuple(s.name for s in law.states),
                         law.output.name, tuple(self.init_ops), self.raw, self.entry)

    def add_value(self, name: str, iv: Interval, frac: int, raw: tuple[int, int]) -> None:
        """A value the lowered operations read: its proved range, its format and its raw range."""
        self.ranges[name], self.frac[name], self.raw[name] = iv, frac, (int(raw[0]), int(raw[1]))

    def take_ops(self) -> list[Op]:
        ops, self.ops = self.ops, []
        return ops

    def constant(self, target: str, value: float, frac: int, eq: str, comment: str) -> None:
        """``target`` = ``value`` stored in a state of ``frac`` fraction bits (an initial value)."""
        r = _to_raw(value, frac)
        self.add_value(target, Interval(value, value), frac, (r, r))
        self.ops.append(Op(target, "lin", eq, comment, const_raw=r, acc_frac=frac, is_update=True,
                           const_value=value))

    def lower(self, target: str, expr: sp.Expr, eq: str, comment: str, is_update: bool) -> None:
        """Append the operations computing ``expr`` into ``target`` (a state's when ``is_update``)."""
        if isinstance(expr, model.Saturate):
            self._clamp(target, expr, eq, comment, is_update)
        elif isinstance(expr, model.IntegralGate):
            self._gate(target, expr, eq, comment)
        elif isinstance(expr, sp.sign):
            self._sign(target, expr, eq, comment)
        elif isinstance(expr, sp.Pow) and expr.exp == sp.Rational(1, 2) and isinstance(expr.base, sp.Abs):
            self._sqrt_abs(target, expr, eq, comment)
        else:
            self._lin(target, expr, eq, comment, is_update)

    def _new_temp(self, base: str) -> str:
        self._temps += 1
        return f"{base}_t{self._temps}"

    def _operand(self, x: sp.Expr, target: str, eq: str, comment: str) -> str:
        if isinstance(x, sp.Symbol):
            return x.name
        tmp = self._new_temp(target)
        self.lower(tmp, x, eq, comment, False)
        return tmp

    def is_sign(self, name: str) -> bool:
        """A value in {-1, 0, 1} (sgn and its gated copies)."""
        return self.frac[name] == 0 and self.ranges[name].mag <= 1.0

    def _clamp(self, target: str, expr: sp.Expr, eq: str, comment: str, is_update: bool) -> None:
        x, lo, hi = expr.args
        xn = self._operand(x, target, eq, comment)
        f = self.frac[xn]
        lo_v, hi_v = float(lo), float(hi)
        # a state is stored in its own format: an exact left shift into a finer one, or a
        # rounded right shift into a coarser one (a state copied from a wider input)
        ft = self.frac[stored_state(target)] if is_update else f
        # limits rounded inwards, so the clamped value never leaves the proved range
        lo_r, hi_r = _to_raw_inward(lo_v, f, up=True), _to_raw_inward(hi_v, f, up=False)
        xlo, xhi = self.raw[xn]
        clo, chi = min(max(xlo, lo_r), hi_r), min(max(xhi, lo_r), hi_r)
        k = ft - f
        const_raw, off = 0, 0
        if k >= 0:
            raw = (clo << k, chi << k)
        else:
            half = 1 << (-k - 1)
            off = (clo + half) >> -k
            const_raw = (half - (off << -k)) % 2 ** 32
            raw = (off, (chi + half) >> -k)
        self.add_value(target, self.ranges[xn].clip(lo_v, hi_v), ft, raw)
        self.ops.append(Op(target, "clamp", eq, comment, args=(xn, lo_r, hi_r), is_update=is_update,
                           limits=(lo_v, hi_v), out_shift=k, const_raw=const_raw, sum_off=off))

    def _gate(self, target: str, expr: sp.Expr, eq: str, comment: str) -> None:
        dv, ueq, u_sat, sense, lo, hi = expr.args
        dvn, un, usn = (self._operand(a, target, eq, comment) for a in (dv, ueq, u_sat))
        if self.frac[un] != self.frac[usn]:
            raise AssertionError("the gate compares u_eq and u in one format")
        r = self.raw[dvn]
        self.add_value(target, self.ranges[dvn].hull(Interval(0.0, 0.0)), self.frac[dvn], (min(r[0], 0), max(r[1], 0)))
        self.ops.append(Op(target, "gate", eq, comment, args=(dvn, un, usn, int(sense)),
                           limits=(float(lo), float(hi))))

    def _sign(self, target: str, expr: sp.Expr, eq: str, comment: str) -> None:
        xn = self._operand(expr.args[0], target, eq, comment)
        r = self.ranges[xn]
        iv = Interval(-1.0 if r.lo < 0 else 0.0, 1.0 if r.hi > 0 else 0.0)
        self.add_value(target, iv, 0, (int(iv.lo), int(iv.hi)))
        self.ops.append(Op(target, "sign", eq, comment, args=(xn,)))

    def _sign_mul(self, target: str, sgn: str, x: str, eq: str, comment: str) -> None:
        """``target`` = sgn * x, sgn in {-1, 0, 1}: a conditional negation, in x's format."""
        m = max(abs(v) for v in self.raw[x])
        self.add_value(target, self.ranges[sgn] * self.ranges[x], self.frac[x], (-m, m))
        self.ops.append(Op(target, "sign_mul", eq, comment, args=(sgn, x)))

    def _sqrt_abs(self, target: str, expr: sp.Expr, eq: str, comment: str) -> None:
        xn = self._operand(expr.base.args[0], target, eq, comment)
        r = self.ranges[xn]
        lo_abs = 0.0 if r.lo <= 0.0 <= r.hi else min(abs(r.lo), abs(r.hi))
        fx = self.frac[xn]
        xmax = max(abs(v) for v in self.raw[xn])
        # |x| raw must stay below 2^32 after the shift to fraction 2 fq
        raw_bits = max(1, xmax.bit_length())
        iv = Interval(math.sqrt(lo_abs), math.sqrt(r.mag))
        fq = min(frac_for(iv.mag), (32 - raw_bits + fx) // 2)
        k = 2 * fq - fx
        amax = xmax << k if k >= 0 else (xmax + (1 << (-k - 1))) >> -k
        extra = max(0, min(SQRT_EXTRA_BITS, isqrt.MAX_EXTRA_BITS, frac_for(iv.mag) - fq))
        hi = math.ceil(math.sqrt(amax) * 2.0 ** extra + float(isqrt.output_error(math.sqrt(amax), extra)))
        self.add_value(target, iv, fq + extra, (0, hi))
        self.ops.append(Op(target, "sqrt_abs", eq, comment, args=(xn,), sqrt_shift=k, sqrt_extra=extra))

    def _lin(self, target: str, expr: sp.Expr, eq: str, comment: str, is_update: bool) -> None:
        raw_terms = []
        const = 0.0
        terms_in = sp.Add.make_args(sp.expand(expr))
        for term in terms_in:
            coef, rest = term.as_coeff_Mul()
            if rest == 1:
                const += float(coef)
                continue
            names = tuple(self._operand(f, target, eq, comment) for f in sp.Mul.make_args(rest))
            if len(names) == 2 and any(self.is_sign(n) for n in names):
                sgn, x = names if self.is_sign(names[0]) else names[::-1]
                if len(terms_in) == 1 and float(coef) == 1.0 and not is_update:
                    self._sign_mul(target, sgn, x, eq, comment)
                    return
                tmp = self._new_temp(target)
                self._sign_mul(tmp, sgn, x, eq, comment)
                names = (tmp,)
            if len(names) != 1:
                raise NotImplementedError(f"fixed point: term {term} of {target} is not supported")
            raw_terms.append((float(coef), names))
        # by operand name, not sympy's order of the Add (which weighs the coefficients' values and
        # changes between sympy releases): the same C whatever the last bits or the sympy version
        raw_terms.sort(key=lambda t: t[1])
        base = None
        if is_update:      # delta form: the state plus a rounded sum of small terms
            s = stored_state(target)
            idx = next((i for i, (_, n) in enumerate(raw_terms) if n == (s,)), None)
            if idx is not None and abs(raw_terms[idx][0] - 1.0) < 0.5:
                base = s
                c = raw_terms[idx][0] - 1.0
                if c == 0.0:
                    del raw_terms[idx]
                else:
                    raw_terms[idx] = (c, (s,))
        iv_sum = Interval(const, const)
        for coef, names in raw_terms:
            iv_sum = iv_sum + self.ranges[names[0]].scale(coef)
        iv = iv_sum + self.ranges[base] if base else iv_sum
        ft = self.frac[stored_state(target)] if is_update else frac_for(iv.mag)
        width = iv_sum.hi - iv_sum.lo
        fa = int(math.floor(math.log2(2.0 ** 32 / width))) if width > 0.0 else ft
        fa = min(fa, ft + 30)
        if raw_terms and fa > ft and self._exact_at(raw_terms, const, ft):
            fa = ft     # every product is exact in the target's format: no shift, no rounding
        while True:
            got = self._sum(target, raw_terms, const, fa, ft, width, is_update)
            if got is not None or not self.strict:
                break
            fa -= 1
        terms, c_acc, err, fa, ft, n, half, m, raw = got if got is not None else self._sum(
            target, raw_terms, const, fa, ft, width, is_update, check=False)
        if base:
            raw = (raw[0] + self.raw[base][0], raw[1] + self.raw[base][1])
        self.add_value(target, iv, ft, raw)
        self.ops.append(Op(target, "lin", eq, comment, terms=tuple(terms),
                           const_raw=(round(c_acc) + half - (m << n)) % 2 ** 32, acc_frac=fa,
                           is_update=is_update, const_value=const, base=base, sum_shift=n, sum_off=m,
                           arith_err=err, precision=self.precision))

    def _exact_at(self, raw_terms, const: float, f: int) -> bool:
        """Whether the sum is exact with ``f`` fraction bits: its constant, and every term a power
        of two times a value of at most ``f`` (less the power) fraction bits, or a coefficient
        times a value in {-1, 0, 1} whose rounding to ``f`` bits the precision class allows
        (half an LSB per step)."""
        if const * 2.0 ** f != round(const * 2.0 ** f):
            return False
        for coef, (x,) in raw_terms:
            m, e = math.frexp(abs(coef))
            if m == 0.5 and self.frac[x] - (e - 1) <= f:
                continue
            if self.is_sign(x) and self.precision <= f:
                continue
            return False
        return True

    def _sum(self, target, raw_terms, const, fa, ft, width, is_update, check=True):
        """The products and offsets of a sum in accumulator ``fa``; None where the offset sum
        would not fit 31 bits (then a coarser accumulator is tried)."""
        if fa < ft:
            if is_update and self.strict:
                raise ConfigError("ranges", f"fixed point: the update of {stored_state(target)} spans more than "
                                            f"its format; narrow the declared ranges")
            ft = fa if not is_update else ft
        if self.strict:
            fa = max(fa, ft)
        tol = max(1.0, width * 2.0 ** (fa - self.precision)) / max(1, len(raw_terms))
        terms = []
        c_acc = const * 2.0 ** fa
        a_lo = a_hi = c_acc
        for coef, (x,) in raw_terms:
            xlo, xhi = self.raw[x]
            gamma = coef * 2.0 ** (fa - self.frac[x])
            a_lo += min(gamma * xlo, gamma * xhi)
            a_hi += max(gamma * xlo, gamma * xhi)
            if xhi == xlo or gamma == 0.0:
                c_acc += gamma * xlo
                continue
            t = _choose_product(coef, x, gamma, xlo, xhi, tol)
            c_acc += gamma * t.offset + t.sign * t.center
            terms.append(t)
        err = 0.5 + sum(t.err for t in terms)
        n = max(0, fa - ft)
        half = (1 << (n - 1)) if n > 0 else 0
        ac_lo, ac_hi = math.floor(a_lo - err), math.ceil(a_hi + err)
        m = (ac_lo + half) >> n
        if ac_hi + half - (m << n) >= 2 ** (31 + min(n, 1)) and check:   # (s >> n) < 2^31 for the int32
            return None
        return terms, c_acc, err, fa, ft, n, half, m, (m, (ac_hi + half) >> n)


def _aligned(xlo: int, a: int) -> int:
    """The offset at or below ``xlo`` for a right shift by ``a``: offset = -2^(a-1) (mod 2^a), so
    that (x - offset) >> a is x / 2^a rounded to nearest (halves up) less a constant, the rounding
    every other shift (the init's, the outputs') applies: equal values stay equal."""
    return xlo if a == 0 else xlo - ((xlo + (1 << (a - 1))) % (1 << a))


def _product_forms(g: float, xlo: int, xhi: int):
    """Ways to form ``g * (x - offset)`` for a raw x in [xlo, xhi] from 32-bit partial products:
    (form, pre, constants, offset, lowest and highest deficit g (x - offset) - product)."""
    out: list[tuple[str, int, tuple[int, ...], int, float, Any]] = [("zero", 0, (0,), xlo, 0.0, g * (xhi - xlo))]
    for a in range(0, (xhi - xlo).bit_length() + 2):
        off = xlo   # one offset per operand: its offset value is formed once for every product
        X = xhi - off
        if X >= 2 ** 32:
            continue
        xr = X >> a
        K = round(g * 2.0 ** a)
        if 0 < K < 2 ** 32:
            d = -(K - g * 2.0 ** a) * xr
            out.append(("shift" if K & (K - 1) == 0 else "mul1", a, (K,), off, min(0.0, d),
                        max(0.0, d) + g * (2 ** a - 1)))
        for j in range(16, 7, -1):          # the finest j with xr * Gl < 2^32 (Gl < 2^j)
            if xr * ((1 << j) - 1) >= 2 ** 32:
                continue
            G = round(g * 2.0 ** (a + j))
            if 0 < G < 2 ** (32 + j):
                d = -(G * 2.0 ** -j - g * 2.0 ** a) * xr
                out.append(("mul2", a, (G >> j, G & ((1 << j) - 1), j), off, min(0.0, d),
                            max(0.0, d) + g * (2 ** a - 1) + 1.0))
            break
    w = max(0, math.frexp(g)[1])
    X = xhi - xlo
    if w <= 16 and X < 2 ** 32:
        z = 32 - w
        G = round(g * 2.0 ** z)
        if 0 < G < 2 ** 32:
            d = -(G * 2.0 ** -z - g) * X
            gl = G & 0xFFFF
            out.append(("mul3", w, (G >> 16, gl), xlo, min(0.0, d),
                        max(0.0, d) + gl * min(X, 65535) * 2.0 ** -z + 2.0))
            if w > 0:      # the fourth partial product: the low halves
                out.append(("mul4", w, (G >> 16, gl), xlo, min(0.0, d), max(0.0, d) + 3.0))
    return out


def _choose_product(coef: float, x: str, gamma: float, xlo: int, xhi: int, tol: float) -> Term:
    """The cheapest product form within ``tol`` accumulator units (the most precise where none is)."""
    g = abs(gamma)
    cands = [(FORM_COST[f] + LITERAL_COST * sum(1 for c in k[:2] if c > 255), (hi - lo) / 2.0, f, a, k, off, lo, hi)
             for f, a, k, off, lo, hi in _product_forms(g, xlo, xhi)]
    ok = [c for c in cands if c[1] <= tol]
    best = min(ok, key=lambda c: (c[0], c[1])) if ok else min(cands, key=lambda c: (c[1], c[0]))
    _, err, form, a, k, off, lo, hi = best
    t = Term(coef, (x,), form, a, k, off, 1 if gamma > 0 else -1, err, (lo + hi) / 2.0)
    if xlo <= 0 <= xhi:
        # centred on the deficit at x = 0, so a sum of zeros is exactly zero (an equilibrium stays
        # one, sgn(0) stays 0): at most the deficit's whole spread instead of half of it
        d0 = g * (0 - off) - product(t, 0)
        t = dataclasses.replace(t, center=d0, err=max(d0 - lo, hi - d0))
    return t


def _strip_entry_limits(expr: sp.Expr, names: set) -> sp.Expr:
    """Inputs and states are limited once on entry (in the C and the model): refer to them by name."""
    rep = {}
    for s in expr.atoms(model.Saturate):
        if isinstance(s.args[0], sp.Symbol) and s.args[0].name in names:
            rep[s] = s.args[0]
    return expr.xreplace(rep)


def _to_raw(v: float, f: int) -> int:
    r = round(v * 2.0 ** f)
    return max(-RAW_MAX, min(RAW_MAX, r))


def _to_raw_inward(v: float, f: int, up: bool) -> int:
    r = math.ceil(v * 2.0 ** f) if up else math.floor(v * 2.0 ** f)
    return max(-RAW_MAX, min(RAW_MAX, r))


def _check_fits(lowering: Lowering) -> None:
    for name, iv in lowering.ranges.items():
        lo, hi = lowering.raw[name]
        if lo < -RAW_MAX or hi > RAW_MAX:
            raise ConfigError("ranges", f"fixed point: {name} in [{iv.lo:g}, {iv.hi:g}] does not fit "
                                        f"{q_name(lowering.frac[name])}; narrow the declared ranges")
        if lowering.frac[name] < -31 or lowering.frac[name] > 62:
            raise ConfigError("ranges", f"fixed point: {name} in [{iv.lo:g}, {iv.hi:g}] needs "
                                        f"{lowering.frac[name]} fraction bits, outside what int32 can hold usefully")


# ----------------------------------------------------------------------------- bit-exact model
M32 = 2 ** 32 - 1


def rshift_round(x: int, n: int) -> int:
    """(x + 2^(n-1)) >> n with an arithmetic shift: round to nearest, halves up."""
    return (x + (1 << (n - 1))) >> n if n > 0 else x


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


def emulate(plan: FixedPlan, state: dict, inputs: dict) -> tuple[int, dict, dict, int]:
    """The generated integer step in Python integers: (u, next state, all values, the count of
    values outside their proved raw range: 0, or the plan is wrong)."""
    env = {}
    for name in plan.inputs:
        lo, hi = plan.entry[name]
        env[name] = min(max(int(inputs[name]), lo), hi)
    for name in plan.states:
        lo, hi = plan.entry[name]
        env[name] = min(max(int(state[name]), lo), hi)
    outside = _run_ops(plan, plan.ops, env)
    nxt = {s: env[s + "_next"] for s in plan.states}
    return env[plan.output], nxt, env, outside


def emulate_init(plan: FixedPlan, y0_raw: int, u0_raw: int) -> dict:
    """The generated ``<prefix>_init(st, y0_raw, u0_raw)`` in Python integers: the raw state."""
    env = {name: min(max(int(raw), lo), hi)
           for (name, (lo, hi)), raw in zip(plan.init_limits().items(), (y0_raw, u0_raw))}
    _run_ops(plan, plan.init_ops, env)
    return {s: env[s + "_init"] for s in plan.states}


def _run_ops(plan: FixedPlan, ops, env: dict) -> int:
    """Run ``ops`` on the raw values in ``env`` (adding every result); returns how many results
    left their proved raw range."""
    outside = 0
    for op in ops:
        if op.kind == "lin":
            acc = op.const_raw
            for t in op.terms:
                p = product(t, env[t.factors[0]])
                acc = (acc + p) & M32 if t.sign > 0 else (acc - p) & M32
            if op.arith_err == 0.0:                   # a constant (an initial value)
                v = op.const_raw
            else:
                v = (acc >> op.sum_shift) + op.sum_off
                if op.base:
                    v += env[op.base]
        elif op.kind == "clamp":
            x, lo, hi = op.args
            c = min(max(env[x], lo), hi)
            k = op.out_shift
            v = c << k if k >= 0 else (((c + op.const_raw) & M32) >> -k) + op.sum_off
        elif op.kind == "gate":
            dv, ueq, usat, sense = op.args
            blocked = sense * env[dv] * (env[ueq] - env[usat]) > 0
            v = 0 if blocked else env[dv]
        elif op.kind == "sign":
            x = env[op.args[0]]
            v = (x > 0) - (x < 0)
        elif op.kind == "sign_mul":
            sg, x = env[op.args[0]], env[op.args[1]]
            v = x if sg > 0 else (-x if sg < 0 else 0)
        elif op.kind == "sqrt_abs":
            a = abs(env[op.args[0]])
            k = op.sqrt_shift
            a = a << k if k >= 0 else (a + (1 << (-k - 1))) >> -k
            v = isqrt.isqrt_newton(a, op.sqrt_extra)
        else:
            raise AssertionError(op.kind)
        lo, hi = plan.raw_ranges[op.target]
        if not lo <= v <= hi:
            outside += 1
        env[op.target] = v
    return outside


# ----------------------------------------------------------------------------- feasibility
def worst_command_error(plan: FixedPlan, n: int = 2000, seed: int = 0) -> float:
    """Largest per-step error bound of the command before saturation over the proved region, away from
    sgn switches (saturation only removes error).

    Sampled deterministically: every corner of the inputs' and states' ranges plus ``n``
    uniform points.
    """
    names = list(plan.inputs) + list(plan.states)
    corners = np.array(list(itertools.product((0.0, 1.0), repeat=len(names))))
    rng = SampleStream(seed)
    unit = np.vstack([corners, rng.uniform(0.0, 1.0, (n, len(names)))])
    vals = {nm: plan.ranges[nm].lo + unit[:, i] * (plan.ranges[nm].hi - plan.ranges[nm].lo)
            for i, nm in enumerate(names)}
    env = error_bound(plan, {k: vals[k] for k in plan.states}, {k: vals[k] for k in plan.inputs})
    flips = np.zeros(len(unit), dtype=bool)
    for op in plan.ops:
        if op.kind in ("sign", "gate"):
            flips |= np.asarray(env[op.target][1]) * np.ones(len(unit)) >= 1.0
    # the unsaturated command's error (plus the limits' rounding): saturation makes a sample exact,
    # and a region where the command mostly saturates must not hide the error where it does not
    out = next(op for op in plan.ops if op.target == plan.output)
    if out.kind == "clamp":
        err = np.asarray(env[out.args[0]][1]) * np.ones(len(unit)) + max(_limit_errors(plan, out))
    else:
        err = np.asarray(env[plan.output][1]) * np.ones(len(unit))
    return float(err[~flips].max()) if (~flips).any() else float("inf")


def check_feasible(plan: FixedPlan, max_command_error: float) -> float:
    """Refuse a plan whose command cannot be computed to ``max_command_error`` (bar) per step."""
    worst = worst_command_error(plan)
    if not worst <= max_command_error:
        raise ConfigError("ranges.max_command_error",
                          f"fixed point: the declared ranges allow a per-step command error of {worst:.3g} bar, "
                          f"above {max_command_error:g} bar; narrow the declared ranges or use float32")
    return worst


# ----------------------------------------------------------------------------- error bound
def error_bound(plan: FixedPlan, state: dict, inputs: dict) -> dict:
    """Per-sample bound on |fixed - float64 reference| of every value (arrays of samples).

    ``state`` and ``inputs`` are the real values the fixed-point raw values stand for (so
    both sides start from identical numbers).  On entry both sides limit them: the reference to
    the proved ranges, the C to those rounded into each format (a state's inwards).
    """
    env = {}
    for name, v in {**state, **inputs}.items():
        a = np.asarray(v, dtype=float)
        env[name] = (a, np.zeros_like(a))
    # limited on entry: the C at its raw limits (an input's rounded to nearest, a state's inwards),
    # the reference at the real ones
    for name in plan.inputs + plan.states:
        iv, (lo, hi), q = plan.ranges[name], plan.entry[name], plan.lsb(name)
        a, e = env[name]
        ref = np.clip(a, iv.lo, iv.hi)
        env[name] = (ref, e + np.abs(np.clip(a, lo * q, hi * q) - ref))
    for op in plan.ops:
        env[op.target] = _op_bound(plan, op, env)
    return env


def _limit_errors(plan: FixedPlan, clamp: Op) -> tuple[float, float]:
    """How far a clamp's raw limits (rounded inwards into its operand's format) lie from the law's."""
    q = 2.0 ** -plan.frac[clamp.args[0]]
    return abs(clamp.args[1] * q - clamp.limits[0]), abs(clamp.args[2] * q - clamp.limits[1])


def _near(x, e):
    return (np.abs(x) <= e) & (e > 0.0)


def _op_bound(plan: FixedPlan, op: Op, env: dict):
    ft = plan.frac[op.target]
    if op.kind == "lin":
        val = np.float64(op.const_value)
        err = np.float64(op.arith_err * 2.0 ** -op.acc_frac)
        if op.base:
            bv, be = env[op.base]
            val, err = val + bv, err + be
        for t in op.terms:
            xv, xe = env[t.factors[0]]
            val = val + t.coef * xv
            err = err + abs(t.coef) * xe
        if op.sum_shift > 0:
            err = err + 0.5 * 2.0 ** -ft
        return val, err
    if op.kind == "clamp":
        xv, xe = env[op.args[0]]
        lo_t, hi_t = op.limits
        val = np.where(xv > lo_t, np.where(xv < hi_t, xv, hi_t), lo_t)
        rounding = 0.5 * 2.0 ** -ft if op.out_shift < 0 else 0.0
        lo_e, hi_e = _limit_errors(plan, op)
        near = xe + max(lo_e, hi_e) + rounding
        # past a limit by more than x's error (and the limit's rounding) both sides give that limit
        past = np.where(xv - xe > hi_t + hi_e, hi_e + rounding, np.where(xv + xe < lo_t - lo_e, lo_e + rounding, near))
        # inside both sides' limits by more than x's error, neither side limits
        return val, np.where((xv - xe > lo_t + lo_e) & (xv + xe < hi_t - hi_e), xe + rounding, past)
    if op.kind == "gate":
        dv, ueq, usat, sense = op.args
        (dvv, dve), (uv, ue), (usv, _) = env[dv], env[ueq], env[usat]
        val = model.IntegralGate.numpy_impl(dvv, uv, usv, sense)
        lo_t, hi_t = op.limits
        # the C clamps at the limits rounded inwards: within that of a limit the excess is unsure
        lim_err = max(_limit_errors(plan, next(o for o in plan.ops if o.target == usat)))
        unsure = _near(uv - lo_t, ue + lim_err) | _near(uv - hi_t, ue + lim_err) | _near(dvv, dve)
        return val, np.where(unsure, np.abs(dvv) + dve, dve)
    if op.kind == "sign":
        xv, xe = env[op.args[0]]
        return np.sign(xv), np.where(_near(xv, xe), 2.0, 0.0)
    if op.kind == "sign_mul":
        (sv, se), (xv, xe) = env[op.args[0]], env[op.args[1]]
        return sv * xv, np.abs(sv) * xe + np.abs(xv) * se + se * xe
    if op.kind == "sqrt_abs":
        xv, xe = env[op.args[0]]
        a = np.abs(xv)
        fq = plan.frac[op.target] - op.sqrt_extra     # the argument's scale: a = |x| 2^(2 fq)
        ae = xe + (0.5 * 2.0 ** -(2 * fq) if op.sqrt_shift < 0 else 0.0)
        ra = np.sqrt(a)
        # |sqrt(a') - sqrt(a)| = |a' - a| / (sqrt(a') + sqrt(a)), and a' >= a - ae
        den = ra + np.sqrt(np.maximum(a - ae, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            lin = np.where(den > 0.0, ae / den, np.inf)
        # the routine's own error on the argument it sees (|x| + its error, as a raw root)
        own = isqrt.output_error(np.sqrt(a + ae) * 2.0 ** fq, op.sqrt_extra) * 2.0 ** -plan.frac[op.target]
        return ra, np.minimum(lin, np.sqrt(ae)) + own
    raise AssertionError(op.kind)


# ----------------------------------------------------------------------------- the format
def _sqrt_context(plan: FixedPlan) -> dict | None:
    """The square root routine's tables and constants (``isqrt``), for the template; one routine
    per controller, so every root of the law has the same extra fraction bits."""
    extras = {op.sqrt_extra for op in plan.ops + plan.init_ops if op.kind == "sqrt_abs"}
    if not extras:
        return None
    if len(extras) > 1:
        raise AssertionError("one square root routine per controller: the roots differ in their extra bits")
    f = extras.pop()
    return {"root": isqrt.ROOT, "inv": isqrt.INV, "entries": isqrt.ENTRIES, "first": isqrt.FIRST,
            "split": isqrt.SPLIT, "low_bits": isqrt.LOW_BITS, "high_bits": isqrt.HIGH_BITS,
            "r_offset": isqrt.R_OFFSET, "r_cut": isqrt.R_CUT, "g": isqrt.G, "d_shift": isqrt.D_SHIFT,
            "d_offset_shift": isqrt.D_OFFSET_SHIFT, "c_shift": isqrt.C_SHIFT,
            "extra": f, "base_shift": isqrt.G - f, "error": f"{isqrt.ERROR:.3f}"}


class FixedFormat(NumberFormat):
    """Q-format int32 C: the law lowered to a ``FixedPlan``, values passed as raw integers."""

    name = NAME
    c_type = C_TYPE
    templates = Templates("controller_fixed.h.j2", "controller_fixed.c.j2", "controller_fixed_test.c.j2")
    needs_state_ranges = True
    integer = True
    state_dtype = np.int32
    method_note = "; Q-format int32, 32-bit partial products"

    def lower(self, law, cfg, state_ranges):
        if state_ranges is None:
            raise UsageError("the fixed-point format needs the closed-loop state ranges "
                             "(host_sim.simulate.closed_loop_state_ranges)")
        # the merged observer input where the law shows it (codegen.transform): d_hat, v in bar,
        # one input q = d_bar + u; the closed-loop ranges are given under the stored names too
        law = merge_observer_input(law)
        plan = build_plan(law, state_ranges_from(law, state_ranges.as_dict(), cfg.ranges.y))
        check_feasible(plan, cfg.ranges.max_command_error)
        return plan.law, plan

    def printer(self, law, plan):
        # the printer reads this module's formats and literals: imported here, not at the top (a cycle)
        from ..printer import FixedPrinter  # noqa: PLC0415

        return FixedPrinter(plan, law.prefix)

    def context(self, law, plan) -> dict:
        pr = self.printer(law, plan)
        frac, rng = plan.frac, plan.ranges

        def block(op) -> dict:
            return {"target": op.target, "rhs": pr.rhs(op), "equation": op.equation, "comment": op.comment,
                    "fmt": pr.describe(op), "store": stored_state(op.target) if op.is_update else None}

        def read(ops) -> set[str]:
            return {f for op in ops for t in op.terms for f in t.factors} | \
                {a for op in ops for a in op.args if isinstance(a, str)}

        used, init_used = read(plan.ops), read(plan.init_ops)
        units = {i.name: i.unit for i in law.inputs}
        descr = {i.name: i.description for i in law.inputs}
        u_clamp = next(op for op in plan.ops if op.target == plan.output)
        io = [{"NAME": n.upper(), "frac": frac[n], "q": q_name(frac[n]), "lo": f"{rng[n].lo:g}",
               "hi": f"{rng[n].hi:g}", "unit": units[n], "doc": descr[n]} for n in plan.inputs]
        io.append({"NAME": "U", "frac": frac[plan.output], "q": q_name(frac[plan.output]),
                   "lo": f"{law.u_min:g}", "hi": f"{law.u_max:g}", "unit": "bar", "doc": "command u"})
        states = [{"name": s.name, "unit": s.unit, "description": s.description, "q": q_name(frac[s.name]),
                   "init_equation": s.init_equation, "lo": f"{rng[s.name].lo:.6g}", "hi": f"{rng[s.name].hi:.6g}",
                   "lo_raw": int_literal(plan.entry[s.name][0]), "hi_raw": int_literal(plan.entry[s.name][1])}
                  for s in law.states]
        init_doc = {"y0": ("measured position", "the declared range of y", "m"),
                    "u0": ("pressure the valve holds", "the command range [u_min, u_max]", "bar")}
        init_inputs = [{"name": n, "q": q_name(frac[n]), "lo_raw": int_literal(lo), "hi_raw": int_literal(hi),
                        "lo": f"{rng[n].lo:g}", "hi": f"{rng[n].hi:g}", "doc": init_doc[n][0],
                        "limit": init_doc[n][1], "unit": init_doc[n][2], "used": n in init_used}
                       for n, (lo, hi) in plan.init_limits().items()]
        inputs = [{"name": n, "q": q_name(frac[n]), "lo": f"{rng[n].lo:g}", "hi": f"{rng[n].hi:g}",
                   "unit": units[n], "lo_raw": int_literal(plan.entry[n][0]),
                   "hi_raw": int_literal(plan.entry[n][1])} for n in plan.inputs if n in used]
        helpers = pr.helpers()
        return {
            "prefix": law.prefix, "PREFIX": law.prefix.upper(), "guard": f"{law.prefix.upper()}_H",
            "header": f"{law.prefix}.h", "summary": law.summary, "sample_time_text": f"{law.sample_time:g}",
            "sample_time_ns": int_literal(int(round(law.sample_time * 1e9))), "io_formats": io,
            "u_min_raw": int_literal(u_clamp.args[1]), "u_max_raw": int_literal(u_clamp.args[2]),
            "states": states, "inputs": inputs,
            "unused_inputs": [f"{n}_raw" for n in plan.inputs if n not in used],
            "ops": [block(op) for op in plan.ops], "output": plan.output, "sqrt": _sqrt_context(plan),
            "uses_sqrt": "sqrt" in helpers, "uses_out": "out" in helpers, "uses_mul_sign": "mul_sign" in helpers,
            "uses_sgn": "sgn" in helpers,
            "init_ops": [block(op) for op in plan.init_ops], "init_inputs": init_inputs,
        }

    def test_context(self, cfg, law, plan) -> dict:
        # the vectors use this module's model and bound: imported here, not at the top (a cycle)
        from ..vectors import (  # noqa: PLC0415
            FIXED_BOUND_SLACK,
            GOLDEN_SEED,
            INIT_FIXED_TOL_LSB,
            INIT_U0_FRACTION,
            fixed_golden_vectors,
        )

        columns, rows, n, m = fixed_golden_vectors(cfg, plan)
        wide = {"u", "u_tol"} | {f"{p}_{k}" for k in plan.states for p in ("next", "tol")}
        y0_real = 0.5 * (plan.ranges["y"].lo + plan.ranges["y"].hi)
        y0_raw = plan.raw("y", y0_real)
        u0_real = law.u_min + INIT_U0_FRACTION * (law.u_max - law.u_min)
        u0_raw = plan.raw(plan.output, u0_real)
        exact = emulate_init(plan, y0_raw, u0_raw)
        ref = Float64Reference(law).initial_state(y0_raw * 2.0 ** -plan.frac["y"],
                                                  u0_raw * 2.0 ** -plan.frac[plan.output])
        init_checks = []
        for s in law.states:
            want = plan.raw(s.name, float(ref[s.name]))
            if abs(exact[s.name] - want) > INIT_FIXED_TOL_LSB:
                raise AssertionError(f"{law.prefix}_init: the bit-exact {s.name} {exact[s.name]} is not within "
                                     f"{INIT_FIXED_TOL_LSB} LSB of the reference {want}")
            init_checks.append({"name": s.name, "value": int32_literal(want), "tol": INIT_FIXED_TOL_LSB,
                                "exact": int32_literal(exact[s.name])})
        # first step from there at rest on the reference: r = y0 (in r's format), r_dot = r_ddot = 0
        first_in = {"y": y0_raw, "r": plan.raw("r", y0_raw * 2.0 ** -plan.frac["y"]), "r_dot": 0, "r_ddot": 0}
        u_first = emulate(plan, exact, first_in)[0]
        if abs(u_first - u0_raw) > INIT_FIXED_TOL_LSB:
            raise AssertionError(f"{law.prefix}: the first command {u_first} is not within {INIT_FIXED_TOL_LSB} "
                                 f"LSB of u0 {u0_raw}")
        return {
            "prefix": law.prefix,
            "PREFIX": law.prefix.upper(),
            "header": f"{law.prefix}.h",
            "test_file": f"{law.prefix}_test.c",
            "states": list(plan.states),
            "inputs": list(plan.inputs),
            "formats": [{"name": k, "q": q_name(plan.frac[k]), "lo": f"{plan.ranges[k].lo:g}",
                         "hi": f"{plan.ranges[k].hi:g}"}
                        for k in list(plan.states) + list(plan.inputs) + [plan.output]],
            "columns": ", ".join(columns),
            "rows": [", ".join((int64_literal if c in wide else int32_literal)(v) for c, v in zip(columns, row))
                     for row in rows],
            "n_vectors": len(rows), "n_random": n, "n_edge": m, "seed": GOLDEN_SEED,
            "slack": f"{FIXED_BOUND_SLACK:g}",
            "y0": int32_literal(y0_raw), "y0_real": f"{y0_real:g}",
            "u0": int32_literal(u0_raw), "u0_real": f"{u0_real:g}",
            "init_checks": init_checks, "init_tol": INIT_FIXED_TOL_LSB,
            "first_inputs": [int32_literal(first_in[i]) for i in plan.inputs],
            "u_first": int32_literal(u_first),
            "state_limits": [{"name": k,
                              "lo": int32_literal(max(INT32_MIN + 1, math.floor(plan.ranges[k].lo / plan.lsb(k)))),
                              "hi": int32_literal(min(INT32_MAX, math.ceil(plan.ranges[k].hi / plan.lsb(k))))}
                             for k in plan.states],
        }

    def test_title(self, law) -> str:
        return f"{law.title}: cmocka test against float64 golden vectors and the bit-exact model"

    def to_c(self, plan, name, value):
        raw = int(np.rint(value * 2.0 ** plan.frac[name]))
        return max(-RAW_MAX, min(RAW_MAX, raw))

    def from_c(self, plan, name, value):
        return value * 2.0 ** -plan.frac[name]


FIXED = FixedFormat()
