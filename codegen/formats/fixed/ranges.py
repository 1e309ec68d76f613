"""The proved ranges of a fixed-point law: the entry limits it gets, the widened closed-loop state
ranges, the initial values' ranges, and the limit of the command's widest operand.

Inputs: the declared ``[ranges]``.  States: the ranges a closed-loop simulation visits (given by
the caller), hulled with every value ``<prefix>_init(y0, u0)`` can give them (``init_range``),
widened by ``STATE_MARGIN`` of their span on each side; position-like states are hulled with the
declared ``y`` range.  The limits are part of the law (the float64 reference applies them too).
"""
from __future__ import annotations

import dataclasses
import math

import sympy as sp

from ... import model
from ...discretize import DiscreteLaw
from .qformat import Interval

STATE_MARGIN = 1.0             # simulated state span widened by this much on each side
POSITION_STATES = ("x1_hat", "y_prev")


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
