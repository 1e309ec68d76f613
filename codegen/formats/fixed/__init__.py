"""Q-format fixed point on int32, with no 64-bit type: the fixed-point backend of the generator.

Pipeline stage "number format" for integer-only targets.  From a DiscreteLaw and the closed-loop
state ranges it builds a ``FixedPlan`` and prints it as C.  One module per floor, each importing
only the ones listed before it:

* ``qformat``: Q-format numerics (``Interval``, the fraction bits of a range, raw values, literals)
* ``isqrt``: the loop-free square root (its tables, bit-exact model and error bound)
* ``ops``: the integer IR (``Term``, ``Op``, ``FixedPlan``) and a product's bit-exact value
* ``ranges``: the proved ranges (entry limits, widened state ranges, the command operand's limit)
* ``products``: the product form of each term of a sum, from 32-bit partial products
* ``bounds``: the error bound against the float64 reference and the feasibility check
* ``emulation``: the bit-exact Python model of the step and the init (``emulate``, ``emulate_init``)
* ``lower``: lowering of a DiscreteLaw to the plan (``build_plan``)
* ``printer``: the plan as integer-only C99 (``FixedPrinter``)
* ``format``: the ``FixedFormat`` object the generator and the host side ask (``FIXED``)

The plan is plain data: the C printer, the bit-exact model and the error bound read it; none of
them re-derives the mathematics.  This package's namespace holds the names the host side and
the tests use (``fixed.emulate``, ``fixed.error_bound``, ...).
"""
from __future__ import annotations

from .bounds import check_feasible, error_bound, worst_command_error
from .emulation import emulate, emulate_init
from .format import FIXED, FixedFormat
from .lower import build_plan
from .ops import FixedPlan, Op, Term
from .printer import FixedPrinter
from .qformat import INT32_MAX, INT32_MIN, RAW_MAX, Interval, int32_literal, int64_literal, int_literal, q_name, to_raw

__all__ = ["FIXED", "INT32_MAX", "INT32_MIN", "RAW_MAX", "FixedFormat", "FixedPlan", "FixedPrinter", "Interval", "Op",
           "Term", "build_plan", "check_feasible", "emulate", "emulate_init", "error_bound", "int32_literal",
           "int64_literal", "int_literal", "q_name", "to_raw", "worst_command_error"]
