"""The float32 number format object (``formats.base.NumberFormat``): binary32 C.

The law's expressions are printed as they are (``printer.Float32Printer``, the sliding-mode chain
as statements by ``command_block``), values cross the C interface as ``float``.
"""
from __future__ import annotations

import numpy as np

from ... import model
from ...transform import guard_nonfinite, merge_observer_input
from ..base import NumberFormat, Templates
from .binary32 import literal
from .command_block import command_blocks, saturates_on_pattern
from .command_guard import command_guard, guard_names
from .printer import Float32Printer

NAME = "float32"
C_TYPE = "float"


class Float32Format(NumberFormat):
    """binary32 C: the law's expressions printed as they are, values passed as ``float``."""

    name = NAME
    c_type = C_TYPE
    templates = Templates("controller.h.j2", "controller.c.j2", "controller_test.c.j2")
    needs_state_ranges = False
    integer = False
    state_dtype = np.float32

    def lower(self, law, cfg, state_ranges):
        # the merged observer input where the law shows it, and the combined finiteness check
        # (codegen.transform): d_hat, v in bar; a non-finite value anywhere gives u_min
        return guard_nonfinite(merge_observer_input(law)), None

    def printer(self, law, plan):
        return Float32Printer()

    def context(self, law, plan) -> dict:
        pr = self.printer(law, plan)
        used = {sym.name for st in law.steps + law.updates for sym in st.expr.free_symbols}

        def block(step) -> dict:
            return {"target": str(step.target), "rhs": pr.doprint(step.expr), "equation": step.equation,
                    "comment": step.comment, "lines": []}

        steps, updates = command_blocks(law, pr)
        guard_names(law)

        return {
            "prefix": law.prefix,
            "PREFIX": law.prefix.upper(),
            "guard": f"{law.prefix.upper()}_H",
            "header": f"{law.prefix}.h",
            "source": f"{law.prefix}.c",
            "c_type": C_TYPE,
            "sample_time": literal(law.sample_time),
            "sample_time_text": f"{law.sample_time:g}",
            "u_min": literal(law.u_min),
            "u_max": literal(law.u_max),
            "states": [{"name": s.name, "unit": s.unit, "description": s.description,
                        "init": pr.doprint(s.init), "init_equation": s.init_equation} for s in law.states],
            "unused_init_inputs": [i.name for i in model.INIT_INPUTS
                                   if not any(i in s.init.free_symbols for s in law.states)],
            "constants": [{"name": c.name, "exact": f"{c.value:.17g}", "literal": literal(c.value),
                           "meaning": c.meaning} for c in law.constants],
            "steps": [x if isinstance(x, dict) else block(x) for x in steps],
            "updates": [x if isinstance(x, dict) else block(x) for x in updates],
            "output": str(law.output),
            # the guard after the step's saturation, unless that saturates on the pattern already
            "command_guard": (None if saturates_on_pattern(law)
                              else command_guard(law.u_min, law.u_max, str(law.output))),
            "summary": law.summary,
            "unused_inputs": [i.name for i in law.inputs if i.name not in used],
            # the state member a non-finite value makes NaN (codegen.transform.guard_nonfinite)
            "poisoned": next((str(up.target) for up in law.updates if "nf" in {x.name for x in up.expr.free_symbols}),
                             ""),
        }

    def to_c(self, plan, name, value):
        return value          # cffi rounds a Python float to the C's float

    def from_c(self, plan, name, value):
        return value


FLOAT32 = Float32Format()
