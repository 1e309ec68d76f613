"""A sympy C99 printer for float32 targets: no double, ``f`` literals, only the functions we allow."""
from __future__ import annotations

import sympy as sp
from sympy.printing.c import C99CodePrinter

from . import model
from .formats import float32


class Float32Printer(C99CodePrinter):
    """Prints the expressions of a DiscreteLaw as float32 C.

    Everything outside a small, known set of operations is refused rather than printed
    the way sympy would (which could bring in ``pow`` or a double literal).
    """

    def __init__(self):
        super().__init__({"strict": True})

    def _print_Float(self, expr):
        return float32.literal(float(expr))

    def _print_Integer(self, expr):
        return float32.literal(float(expr))

    def _print_Rational(self, expr):
        return float32.literal(float(expr))

    def _print_Pow(self, expr):
        if expr.exp == sp.Rational(1, 2):
            return f"sqrtf({self._print(expr.base)})"
        if expr.exp == 2:
            b = self.parenthesize(expr.base, 100)
            return f"{b}*{b}"
        raise NotImplementedError(f"power {expr} has no float32 emission")

    def _print_Abs(self, expr):
        return f"fabsf({self._print(expr.args[0])})"

    def _print_sign(self, expr):
        x = self._print(expr.args[0])
        return f"(({x} > 0.0f) ? 1.0f : (({x} < 0.0f) ? -1.0f : 0.0f))"

    def _print_Saturate(self, expr):
        x, lo, hi = (self._print(a) for a in expr.args)
        # NaN fails both comparisons and lands on lo (see model.Saturate).
        return f"(({x} > {lo}) ? (({x} < {hi}) ? {x} : {hi}) : {lo})"

    def _print_IntegralGate(self, expr):
        dv, ueq, lo, hi = (self._print(a) for a in expr.args[:4])
        sense = int(expr.args[4])
        up, down = (">", "<") if sense > 0 else ("<", ">")   # dv that raises / lowers u
        return (f"((({ueq} > {hi}) && ({dv} {up} 0.0f)) || (({ueq} < {lo}) && ({dv} {down} 0.0f))) "
                f"? 0.0f : {dv}")

    def _print_Function(self, expr):
        raise NotImplementedError(f"function {expr.func} has no float32 emission")


def print_expr(expr: sp.Expr) -> str:
    return Float32Printer().doprint(expr)


def print_step(step: model.Step) -> str:
    """The right-hand side of one assignment."""
    return print_expr(step.expr)
