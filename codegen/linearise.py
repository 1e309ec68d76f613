"""The emitted discrete law as a linear system from the measurement y to the command u, for loop margins.

Every step of a ``DiscreteLaw`` is linear in its states and inputs except for the saturation, the
integrator gate, the non-finite guard and the super-twisting terms.  Within the limits the saturation
and the gate pass their argument and the guard is 0.  The super-twisting terms have no linearisation
at s = 0 (|s|^(1/2) has an infinite slope there); they are replaced by their DESCRIBING FUNCTIONS at
the amplitude A of s in the loop: for s = A sin(theta) the first harmonic of

    sgn(s)               is  (4 / (pi A)) s
    |s|^(1/2) sgn(s)     is  (4 I / (pi A^(1/2))) s,   I = int_0^(pi/2) sin^(3/2) = sqrt(pi) G(5/4) / (2 G(7/4))

(G: the gamma function), the equivalent gains of harmonic balance.  The result is the quasi-linear
law at that amplitude: a finite gain where the true law's small-signal gain is infinite.  The reference
inputs are held at 0 (a deviation from the operating point does not move them).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sympy as sp

from .discretize import DiscreteLaw
from .model import IntegralGate, NonFinite, Saturate

# int_0^(pi/2) sin^(3/2) theta d theta
SIN_THREE_HALVES = math.sqrt(math.pi) * math.gamma(1.25) / (2.0 * math.gamma(1.75))


def sign_gain(amplitude: float) -> float:
    """The describing function of sgn at amplitude ``amplitude``."""
    return 4.0 / (math.pi * amplitude)


def half_power_gain(amplitude: float) -> float:
    """The describing function of |s|^(1/2) sgn(s) at amplitude ``amplitude``."""
    return 4.0 * SIN_THREE_HALVES / (math.pi * math.sqrt(amplitude))


@dataclass(frozen=True)
class LinearLaw:
    """x[k+1] = A x[k] + B y[k], u[k] = C x[k] + D y[k] on the law's stored states (float64)."""

    states: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    amplitude: float | None              # the amplitude of s the super-twisting terms are taken at

    def response(self, z: np.ndarray) -> np.ndarray:
        """u / y at the points ``z`` of the complex plane (the law's transfer function)."""
        n = len(self.states)
        out = np.empty(len(z), dtype=complex)
        for i, zi in enumerate(z):
            out[i] = (self.C @ np.linalg.solve(zi * np.eye(n) - self.A, self.B)).item() + self.D if n else self.D
        return out


def _nonlinear_terms(expr: sp.Expr, sign_of: dict, amplitude: float | None) -> sp.Expr:
    """``expr`` with its nonlinear parts replaced (module docstring)."""
    def need() -> float:
        if amplitude is None or not amplitude > 0.0:
            raise ValueError("linearise: the law has super-twisting terms; their describing functions need "
                                 "the amplitude of s (> 0)")
        return amplitude

    def half_power(term: sp.Expr) -> sp.Expr:
        factors = list(term.args)
        for f in factors:
            if f in sign_of:
                root = sp.sqrt(sp.Abs(sign_of[f]))
                if root in factors:
                    rest = [g for g in factors if g is not f and g != root]
                    return sp.Mul(*rest) * half_power_gain(need()) * sign_of[f]
        return term

    expr = expr.replace(lambda e: e.is_Mul, half_power)
    expr = expr.replace(lambda e: isinstance(e, sp.sign), lambda e: sign_gain(need()) * e.args[0])
    expr = expr.replace(lambda e: isinstance(e, (Saturate, IntegralGate)), lambda e: e.args[0])
    return expr.replace(lambda e: isinstance(e, NonFinite), lambda e: sp.Integer(0))


def linearise(law: DiscreteLaw, amplitude: float | None = None) -> LinearLaw:
    """The quasi-linear law (module docstring) of ``law`` at the amplitude ``amplitude`` of s (None for a law
    without super-twisting terms, the PID)."""
    y = next(sp.Symbol(i.name, real=True) for i in law.inputs if i.name == "y")
    held = {sp.Symbol(i.name, real=True): 0 for i in law.inputs if i.name != "y"}
    states = [sp.Symbol(s.name, real=True) for s in law.states]
    known: dict = {}
    sign_of: dict = {}
    for step in law.steps:
        if isinstance(step.expr, sp.sign):
            sign_of[step.target] = step.expr.args[0]
        known[step.target] = _nonlinear_terms(step.expr, sign_of, amplitude).subs(known).subs(held)
    nxt = [_nonlinear_terms(s.expr, sign_of, amplitude).subs(known).subs(held) for s in law.updates]
    u = known[law.output]
    by_target = dict(zip((s.target for s in law.updates), nxt))
    variables = [*states, y]
    rows = []
    for e in [by_target[s] for s in states] + [u]:
        e = sp.expand(e)
        coeffs = [e.coeff(v) for v in variables]
        if sp.expand(e - sum(c * v for c, v in zip(coeffs, variables))) != 0 or any(c.free_symbols for c in coeffs):
            raise ValueError(f"linearise: {e} is not linear in the states and y")
        rows.append([float(c) for c in coeffs])
    m = np.array(rows, dtype=float)
    n = len(states)
    return LinearLaw(tuple(s.name for s in law.states), m[:n, :n], m[:n, n:], m[n:, :n], float(m[n, n]), amplitude)


def sliding_variable(law: DiscreteLaw):
    """A numpy function s(states..., inputs...) of the law's sliding variable ``s`` (keyword arguments by
    name), or None for a law without one."""
    known: dict = {}
    for step in law.steps:
        known[step.target] = step.expr.subs(known)
        if step.target.name == "s":
            names = sorted(str(v) for v in known[step.target].free_symbols)
            clip = {"Saturate": lambda a, lo, hi: np.clip(a, lo, hi)}     # a fixed-point law's range clamps
            return sp.lambdify([sp.Symbol(n, real=True) for n in names], known[step.target], [clip, "numpy"]), names
    return None
