"""The fixed-point number format object (``formats.base.NumberFormat``): Q-format int32 C.

It lowers the law (``lower.build_plan`` on the widened closed-loop ranges, refused by
``bounds.check_feasible`` where the command cannot be computed to ``[ranges] max_command_error``),
names its printer (``printer.FixedPrinter``) and templates, builds the templates' context, and
passes values to the C and back as raw integers.
"""
from __future__ import annotations

import numpy as np

from ...errors import ConfigError, UsageError
from ...transform import merge_observer_input
from ..base import NumberFormat, Templates
from .bounds import check_feasible
from .isqrt import template_constants
from .lower import build_plan
from .ops import FixedPlan, stored_state
from .printer import FixedPrinter
from .qformat import int_literal, q_name, to_raw
from .ranges import state_ranges_from

NAME = "fixed"
C_TYPE = "int32_t"


def _sqrt_context(plan: FixedPlan) -> dict | None:
    """The square root routine's tables and constants (``isqrt``), for the template; one routine
    per controller, so every root of the law has the same extra fraction bits."""
    extras = {op.sqrt_extra for op in plan.ops + plan.init_ops if op.kind == "sqrt_abs"}
    if not extras:
        return None
    if len(extras) > 1:
        raise AssertionError("one square root routine per controller: the roots differ in their extra bits")
    return template_constants(extras.pop())


def _reads(ops) -> set[str]:
    """The names the printed C of ``ops`` reads: a product below its sum's tolerance ("zero") is folded into
    the sum's constant, so its factor is not read."""
    return ({f for op in ops for t in op.terms if t.form != "zero" for f in t.factors}
            | {a for op in ops for a in op.args if isinstance(a, str)} | {op.base for op in ops if op.base})


def _check_every_value_is_used(plan: FixedPlan) -> None:
    """A step value no later operation reads: every product of it fell below its sum's tolerance (a gain far
    from the others, so the law loses a term at the format's resolution), and the C would carry an unused
    variable (which the strict flags refuse). Refused, naming the value and its equation."""
    read = _reads(plan.ops)
    for op in plan.ops:
        if not op.is_update and op.target != plan.output and op.target not in read:
            raise ConfigError("controller.number_format",
                              f"fixed point: {op.target} ({op.equation}: {op.comment}) adds nothing to the step at the "
                              "format's resolution (its products are below their sums' tolerance: a gain or range "
                              "far from the others); use number_format = \"float32\", or gains nearer the paper's")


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
                             "(pipeline.render_full's ranges: host_sim.loop.simulate.ClosedLoopRanges)")
        # the merged observer input where the law shows it (codegen.transform): d_hat, v in bar,
        # one input q = d_bar + u; the closed-loop ranges are given under the stored names too
        law = merge_observer_input(law)
        plan = build_plan(law, state_ranges_from(law, state_ranges.as_dict(), cfg.ranges.y))
        check_feasible(plan, cfg.ranges.max_command_error)
        _check_every_value_is_used(plan)
        return plan.law, plan

    def printer(self, law, plan):
        return FixedPrinter(plan, law.prefix)

    def context(self, law, plan) -> dict:
        pr = self.printer(law, plan)
        frac, rng = plan.frac, plan.ranges

        def block(op) -> dict:
            return {"target": op.target, "rhs": pr.rhs(op), "equation": op.equation, "comment": op.comment,
                    "fmt": pr.describe(op), "store": stored_state(op.target) if op.is_update else None}

        used, init_used = _reads(plan.ops), _reads(plan.init_ops)
        units = {i.name: i.unit for i in law.inputs}
        descr = {i.name: i.description for i in law.inputs}
        u_clamp = next(op for op in plan.ops if op.target == plan.output)
        stored = plan.stored_limits()
        io = [{"NAME": n.upper(), "frac": frac[n], "q": q_name(frac[n]), "lo": f"{rng[n].lo:g}",
               "hi": f"{rng[n].hi:g}", "unit": units[n], "doc": descr[n]} for n in plan.inputs]
        io.append({"NAME": "U", "frac": frac[plan.output], "q": q_name(frac[plan.output]),
                   "lo": f"{law.u_min:g}", "hi": f"{law.u_max:g}", "unit": "bar", "doc": "command u"})
        states = [{"name": s.name, "unit": s.unit, "description": s.description, "q": q_name(frac[s.name]),
                   "frac": frac[s.name], "init_equation": s.init_equation,
                   "lo": f"{rng[s.name].lo:.6g}", "hi": f"{rng[s.name].hi:.6g}",
                   "lo_raw": int_literal(plan.entry[s.name][0]), "hi_raw": int_literal(plan.entry[s.name][1]),
                   "stored_lo_raw": int_literal(stored[s.name][0]), "stored_hi_raw": int_literal(stored[s.name][1])}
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
            "header": f"{law.prefix}.h", "source": f"{law.prefix}.c", "summary": law.summary,
            "sample_time_text": f"{law.sample_time:g}",
            "sample_time_ns": int_literal(int(round(law.sample_time * 1e9))), "io_formats": io,
            "u_min_raw": int_literal(u_clamp.args[1]), "u_max_raw": int_literal(u_clamp.args[2]),
            "states": states, "inputs": inputs,
            "unused_inputs": [f"{n}_raw" for n in plan.inputs if n not in used],
            "ops": [block(op) for op in plan.ops], "output": plan.output, "sqrt": _sqrt_context(plan),
            "uses_sqrt": "sqrt" in helpers, "uses_out": "out" in helpers, "uses_offset": "offset" in helpers,
            "uses_mul_sign": "mul_sign" in helpers, "uses_sgn": "sgn" in helpers,
            "product_helpers": pr.product_helpers(),
            "init_ops": [block(op) for op in plan.init_ops], "init_inputs": init_inputs,
        }

    def to_c(self, plan, name, value):
        return to_raw(value, plan.frac[name])

    def from_c(self, plan, name, value):
        return value * 2.0 ** -plan.frac[name]


FIXED = FixedFormat()
