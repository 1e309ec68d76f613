"""A forward error bound of float32 C against the float64 reference.

``error_bound`` walks the very expressions of a DiscreteLaw and returns, per sample, a bound on
|float32 C result - float64 reference| from the standard model of rounding (each +, -, *, sqrt
rounds with relative error at most u = 2^-24; every constant is rounded once to binary32).
Discontinuities are handled explicitly: where the error of ``s`` can reach zero, sgn(s) may differ
(bound 2), and where the unsaturated command is within its error of a limit the anti-windup
decision may differ (bound |dv|).  The bound assumes no fused multiply-add contraction (targets
build with -ffp-contract=off; contraction would only lower the error).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import sympy as sp

from ... import model
from .binary32 import UNIT_ROUNDOFF, to_float32


def _sqrt_err(a: np.ndarray, ea: np.ndarray) -> np.ndarray:
    ra = np.sqrt(np.abs(a))
    with np.errstate(divide="ignore", invalid="ignore"):
        lin = np.where(ra > 0.0, ea / ra, np.inf)
    return np.minimum(lin, np.sqrt(ea)) + UNIT_ROUNDOFF * (ra + np.sqrt(ea))


def _is_power_of_two(c: float) -> bool:
    m, _ = math.frexp(abs(c))
    return c != 0.0 and m == 0.5


def _near(x: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Where a value known to within ``e`` may lie on either side of zero (never when exact)."""
    return (np.abs(x) <= e) & (e > 0.0)


def error_bound(expr: sp.Expr, env: dict) -> tuple[Any, Any]:
    """Evaluate ``expr`` in float64 and bound the float32 error.

    ``env`` maps each free symbol to ``(value, error)`` arrays.  Returns ``(value, error)``.
    """
    u = UNIT_ROUNDOFF
    if isinstance(expr, sp.Symbol):
        return env[expr]
    if expr.is_Integer:
        return np.float64(int(expr)), np.float64(0.0)
    if expr.is_Number:
        c = float(expr)
        return np.float64(c), np.float64(abs(c - to_float32(c)))
    args = [error_bound(a, env) for a in expr.args]
    if isinstance(expr, sp.Add):
        val = sum(a for a, _ in args)
        err = sum(e for _, e in args)
        if len(args) == 2:
            # one rounding, relative to the computed sum: exact when the two cancel (Sterbenz)
            return val, err + u * (np.abs(val) + err)
        # n terms in any order: each partial sum is at most the sum of magnitudes
        mag = sum(np.abs(a) + e for a, e in args)
        return val, err + (len(args) - 1) * u * mag
    if isinstance(expr, sp.Mul):
        val, err = args[0]
        first_exact = expr.args[0].is_Number and _is_power_of_two(float(expr.args[0]))
        for i, (node, (b, eb)) in enumerate(zip(expr.args[1:], args[1:])):
            prod = val * b
            carried = np.abs(val) * eb + np.abs(b) * err + err * eb   # |a~ b~ - a b|
            # scaling by a power of two (e.g. a negation) rounds nothing
            exact = (node.is_Number and _is_power_of_two(float(node))) or (i == 0 and first_exact)
            err = carried if exact else carried + u * (np.abs(prod) + carried)
            val = prod
        return val, err
    if isinstance(expr, sp.Pow) and expr.exp == sp.Rational(1, 2):
        a, ea = args[0]
        return np.sqrt(a), _sqrt_err(a, ea)
    if isinstance(expr, sp.Abs):
        a, ea = args[0]
        return np.abs(a), ea
    if isinstance(expr, sp.sign):
        a, ea = args[0]
        return np.sign(a), np.where(_near(a, ea), 2.0, 0.0)
    if isinstance(expr, model.Saturate):
        (x, ex), (lo, _), (hi, _) = args
        return model.Saturate.numpy_impl(x, lo, hi), ex      # a clamp is 1-Lipschitz
    if isinstance(expr, model.IntegralGate):
        (dv, edv), (ueq, eu), (uv, _), (sense, _), (lo, _), (hi, _) = args
        val = model.IntegralGate.numpy_impl(dv, ueq, uv, sense)
        # the decision may differ only where u_eq is within its error of a limit (the excess
        # changes sign or vanishes there) or where dv may have either sign
        unsure = _near(ueq - lo, eu) | _near(ueq - hi, eu) | _near(dv, edv)
        return val, np.where(unsure, np.abs(dv) + edv, edv)
    if isinstance(expr, model.NonFinite):
        # +0 for finite arguments, exactly (x - x), which is all the bound covers
        return np.zeros_like(np.asarray(args[0][0], dtype=float)), np.zeros_like(np.asarray(args[0][0], dtype=float))
    raise NotImplementedError(f"no float32 error rule for {type(expr).__name__}: {expr}")
