"""The float32 C printer: a sympy C99 printer with no double, ``f`` literals, only the functions we allow."""
from __future__ import annotations

import sympy as sp
from sympy.printing.c import C99CodePrinter

from ... import model
from .binary32 import literal


class Float32Printer(C99CodePrinter):
    """Prints the expressions of a DiscreteLaw as float32 C.

    Everything outside a small, known set of operations is refused rather than printed
    the way sympy would (which could bring in ``pow`` or a double literal).
    """

    def __init__(self):
        # "strict" (sympy >= 1.13): refuse what C cannot print instead of printing a comment;
        # sympy 1.12 has no such setting (and this printer refuses those cases itself)
        super().__init__({"strict": True} if "strict" in C99CodePrinter._default_settings else {})

    def number(self, value: float) -> str:
        """How a number of the law prints: its binary32 literal (a tuning build prints a run-time
        coefficient instead: ``host_sim.studies.tuning_build``)."""
        return literal(value)

    def _print_Float(self, expr):
        return self.number(float(expr))

    def _print_Add(self, expr, order=None):
        """A sum, evaluated left to right: its products first, then the plain terms (one
        parenthesised sum when there are several), positive terms first among each.

        C evaluates ``a + b + c`` as ``(a + b) + c``; this order lets a compiler that fuses a
        multiply with an add (``vmla``, unfused, so rounding twice like the host) accumulate the
        products without a copy of a term still needed elsewhere, and adds the plain terms at the
        end.  The float32 error bound (``formats.float32.error_bound``) holds for a sum of three or
        more terms in any order, and a sum of two rounds once in either order.  MISRA C:2012 rule
        12.1: a product inside a sum gets its own parentheses."""
        terms = list(self._as_ordered_terms(expr, order=order))
        parts = []
        for term in terms:
            neg = term.could_extract_minus_sign()
            mag = -term if neg else term
            parts.append((neg, mag, isinstance(mag, sp.Mul)))
        products = sorted((p for p in parts if p[2]), key=lambda p: p[0])
        # the finiteness check nf (codegen.transform.guard_nonfinite) last: it only ever adds +0 or NaN
        plain = sorted((p for p in parts if not p[2]), key=lambda p: (p[0], str(p[1]) == "nf"))
        if products and len(plain) > 1:
            inner = self._signed([(False if all(p[0] for p in plain) else p[0], p[1], False) for p in plain])
            plain = [(all(p[0] for p in plain), sp.Symbol(f"({inner})"), False)]
        return self._signed(products + plain)

    def _signed(self, parts) -> str:
        out = []
        for i, (neg, mag, product) in enumerate(parts):
            text = self._print(mag)
            if product:
                text = f"({text})"
            if i == 0:
                out.append(f"-{text}" if neg else text)
            else:
                out.append(f"- {text}" if neg else f"+ {text}")
        return " ".join(out)

    def _print_NonFinite(self, expr):
        # x - x: +0 for a finite x, NaN for a NaN or an infinity (see model.NonFinite)
        terms = [f"({self._print(a)} - {self._print(a)})" for a in expr.args]
        return terms[0] if len(terms) == 1 else "(" + " + ".join(terms) + ")"

    def _print_Integer(self, expr):
        return self.number(float(expr))

    def _print_Rational(self, expr):
        return self.number(float(expr))

    # sympy's singletons, which some sympy releases print through methods of their own (1.12: a
    # plain "0"): every number is a float32 literal here
    _print_Zero = _print_One = _print_NegativeOne = _print_Integer
    _print_Half = _print_Rational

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
        # NaN fails the first comparison and lands on lo (see model.Saturate).
        return f"(({x} > {lo}) ? (({x} < {hi}) ? {x} : {hi}) : {lo})"

    def _print_IntegralGate(self, expr):
        dv, ueq, u = (self._print(a) for a in expr.args[:3])   # lo, hi: for the error analysis only
        rel = ">" if int(expr.args[3]) > 0 else "<"
        # the increment is dropped when it pushes further into the saturation (u_eq - u != 0)
        return f"((({ueq} - {u}) * {dv}) {rel} 0.0f) ? 0.0f : {dv}"

    def _print_Function(self, expr):
        raise NotImplementedError(f"function {expr.func} has no float32 emission")


def print_expr(expr: sp.Expr) -> str:
    return Float32Printer().doprint(expr)


def print_step(step: model.Step) -> str:
    """The right-hand side of one assignment."""
    return print_expr(step.expr)
