"""Lowering of a DiscreteLaw to a ``FixedPlan``: integer operations with proved ranges and formats.

1. **Ranges** (``ranges``): inputs and states limited on entry to their proved ranges, so every
   value the step ever sees lies in the proved region, whatever the state struct holds;
   intermediates: interval arithmetic through the lowered step.
2. **Formats.** Each variable gets the most fraction bits whose int32 raw value keeps
   ``HEADROOM_BITS`` spare over its proved range (``qformat.frac_for``); the position inputs take
   the position state's format (``POSITION_INPUTS``).
3. **Operations.** A sum of products is accumulated in uint32 on offset operands (each operand
   minus the low end of its raw range) from 32-bit partial products (``products``), at a per-sum
   fraction whose proved span stays within 31 bits; one unsigned shift and one offset round it to
   nearest (half up).  A sum exact in its own format needs neither (the printer writes it as plain
   int32 arithmetic).  The command path's sums get per-sum precision classes
   (``choose_command_precision``), the state updates ``STATE_PRECISION_BITS``.  ``sqrt(|s|)`` is
   a square root without a loop (``isqrt``) with ``SQRT_EXTRA_BITS`` more fraction bits than its
   argument's shift allows; ``sgn`` is branch-free.
"""
from __future__ import annotations

import math

import sympy as sp

from ... import model
from ...config import ConfigError
from ...discretize import DiscreteLaw
from .bounds import worst_command_error
from .isqrt import MAX_EXTRA_BITS, output_error
from .ops import FixedPlan, Op, stored_state
from .products import FORM_COST, choose_product
from .qformat import RAW_MAX, Interval, frac_for, q_name, to_raw, to_raw_inward
from .ranges import POSITION_STATES, limit_command_operand, limit_states

SQRT_EXTRA_BITS = 3            # the root's fraction bits beyond half its argument's (isqrt's f)
POSITION_INPUTS = ("y", "r")
STATE_PRECISION_BITS = 18      # state updates: arithmetic error within 2^-26 of the sum's span
COMMAND_BOUND_TARGET = 9e-6    # bar: the command path is made as cheap as this per-step bound allows
COMMAND_PRECISION_BITS = (18, 20, 22, 24, 26, 28, 30)   # tried in turn for the command path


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
            self.entry[name] = (to_raw(iv.lo, f), to_raw(iv.hi, f))
            self.add_value(name, iv, f, self.entry[name])
        for name, iv in state_ranges.items():        # limited on entry, limits rounded inwards
            f = state_frac[name]
            self.entry[name] = (to_raw_inward(iv.lo, f, up=True), to_raw_inward(iv.hi, f, up=False))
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
        r = to_raw(value, frac)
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
        lo_r, hi_r = to_raw_inward(lo_v, f, up=True), to_raw_inward(hi_v, f, up=False)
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
        extra = max(0, min(SQRT_EXTRA_BITS, MAX_EXTRA_BITS, frac_for(iv.mag) - fq))
        hi = math.ceil(math.sqrt(amax) * 2.0 ** extra + float(output_error(math.sqrt(amax), extra)))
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
            t = choose_product(coef, x, gamma, xlo, xhi, tol)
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


def _strip_entry_limits(expr: sp.Expr, names: set) -> sp.Expr:
    """Inputs and states are limited once on entry (in the C and the model): refer to them by name."""
    rep = {}
    for s in expr.atoms(model.Saturate):
        if isinstance(s.args[0], sp.Symbol) and s.args[0].name in names:
            rep[s] = s.args[0]
    return expr.xreplace(rep)


def _check_fits(lowering: Lowering) -> None:
    for name, iv in lowering.ranges.items():
        lo, hi = lowering.raw[name]
        if lo < -RAW_MAX or hi > RAW_MAX:
            raise ConfigError("ranges", f"fixed point: {name} in [{iv.lo:g}, {iv.hi:g}] does not fit "
                                        f"{q_name(lowering.frac[name])}; narrow the declared ranges")
        if lowering.frac[name] < -31 or lowering.frac[name] > 62:
            raise ConfigError("ranges", f"fixed point: {name} in [{iv.lo:g}, {iv.hi:g}] needs "
                                        f"{lowering.frac[name]} fraction bits, outside what int32 can hold usefully")
