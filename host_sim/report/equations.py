"""The model as text: the continuous law (eq. 6-8, 19, 23, saturation, anti-windup) per equation group,
the discretisation method, the continuous and discrete matrices, and the keys and anchors of the
equations the steps implement."""
from __future__ import annotations

import re

import numpy as np
import sympy as sp

from codegen import model
from codegen.config import Config
from codegen.discretize import DiscreteLaw, observer_numeric

from .mathml import math
from .records import EquationBlock, MatrixBlock, StepRow

# Equation groups of the ESO-STC, by the numbers the paper gives them (Step.equation names them).
KNOWN_GROUPS = {"6-8": (6, 7, 8), "19": (19,), "23": (23,)}


GROUP_TITLES = {"6-8": "Extended state observer, eq. (6)-(8)", "19": "Sliding variable, eq. (19)",
                "23": "Super-twisting control law, eq. (23)", "saturation": "Command saturation",
                "anti-windup": "Anti-windup: conditional integration"}


METHOD_TEXT = {
    "zoh": "exact zero-order hold: [Ad Bd; 0 I] = expm([A B; 0 0] T); the states are the estimates "
           "(Cd = I, Dd = 0)",
    "euler": "forward Euler: Ad = I + A T, Bd = B T; the states are the estimates (Cd = I, Dd = 0)",
    "tustin": "bilinear transform (trapezoidal rule) of the whole observer with its output equation: the "
              "estimates are Cd xi + Dd w with the measured y fed through (Dd != 0), the command u held "
              "over the period (codegen.discretize.tustin_realisation)",
}


def rounded(expr, digits: int = 6):
    return expr.xreplace({f: sp.Float(float(f), digits) for f in expr.atoms(sp.Float)})


def strip_input_limits(expr, inputs: set[str]):
    """Display form of a fixed-point step: the inputs are limited once on entry, refer to them by name."""
    rep = {s: s.args[0] for s in expr.atoms(model.Saturate)
           if isinstance(s.args[0], sp.Symbol) and s.args[0].name in inputs}
    return expr.xreplace(rep)


def symbol(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def _matrix_block(name: str, meaning: str, m) -> MatrixBlock:
    a = np.atleast_2d(np.asarray(m, dtype=float))
    shown = sp.Matrix([[sp.Float(float(x), 7) for x in row] for row in a])
    return MatrixBlock(name, meaning, [[float(x) for x in row] for row in a],
                       math(symbol(name), "=", shown))


# ----------------------------------------------------------------------------- equations
def equation_keys(label: str) -> list[str]:
    """The equation groups a step's label names: "eq. (6)-(8), zoh" -> ["6-8"]; "saturation" -> ["saturation"]."""
    keys: list[str] = []
    for a, b in re.findall(r"\((\d+)\)(?:\s*-\s*\((\d+)\))?", label):
        nums = range(int(a), int(b or a) + 1)
        key = next((k for k, g in KNOWN_GROUPS.items() if set(nums) & set(g)), f"{a}-{b}" if b else a)
        if key not in keys:
            keys.append(key)
    if not keys:
        word = label.split(",")[0].strip().lower() or "other"
        keys.append(re.sub(r"[^a-z0-9]+", "-", word).strip("-") or "other")
    return keys


def short_label(key: str) -> str:
    """ "6-8" -> "(6)-(8)", "19" -> "(19)", "saturation" -> "saturation"."""
    if key[0].isdigit():
        return "-".join(f"({n})" for n in key.split("-"))
    return key


def eq_anchor(key: str) -> str:
    return f"eq-{key}"


def _continuous_forms(cfg: Config) -> dict[str, tuple[list[str], list[str]]]:
    """The paper's forms of each equation group: (MathML blocks, notes)."""
    e, y, x1, x2, u = model.e, model.y, model.x1_hat, model.x2_hat, model.u
    A, B = model.observer_matrices()
    X = sp.Matrix(model.OBSERVER_STATES)
    rhs = (A * X + B * sp.Matrix([u, y])).subs(y, e + x1).expand()
    dots = [symbol(f"{s.name}_dot") for s in model.OBSERVER_STATES]
    obs = [math(e, "=", y - x1)] + [math(dots[i], "=", rhs[i]) for i in range(3)]
    obs.append(math(symbol("x_hat_dot"), "=", symbol("A"), "<mo>&InvisibleTimes;</mo>", symbol("x_hat"), "+",
                    symbol("B"), '<mo>&InvisibleTimes;</mo><mrow><mo>(</mo><mtable><mtr><mtd><mi>u</mi></mtd></mtr>'
                    '<mtr><mtd><mi>y</mi></mtd></mtr></mtable><mo>)</mo></mrow>'))
    obs.append(math(symbol("A"), "=", A, "<mo>,</mo><mspace width='1em'/>", symbol("B"), "=", B))
    s_expr = [st for st in model.control_steps() if st.target == model.s][0].expr
    s_paper = s_expr.xreplace({model.ey: y - model.r, model.e2: x2 - model.r_dot})
    e1 = symbol("e1")
    sliding = [math(model.s, "=", s_paper),
               math(model.s, "=", model.c1 * e1 + symbol("e1_dot"), "<mo>,</mo><mspace width='1em'/>",
                    e1, "=", y - model.r)]
    gate, v_update = model.integral_steps()
    law = [math(u, "=", model.control_law_paper()),
           math(symbol("v_dot"), "=", model.k2 * sp.sign(model.s))]
    sat = [math(u, "=", model.Saturate(model.u_eq, model.u_min, model.u_max))]
    aw = [math(gate.target, "=", gate.expr), math(v_update.target, "=", v_update.expr)]
    c = cfg.controller
    return {
        "6-8": (obs, [f"Gains: beta1 = {c.beta1:g} 1/s, beta2 = {c.beta2:g} 1/s^2, beta3 = {c.beta3:g} 1/s^3, "
                      f"g0 = {c.g0:g} (m/s^2)/bar. Characteristic polynomial s^3 + beta1 s^2 + beta2 s + beta3 "
                      "(A is the error-dynamics matrix A1 of eq. (12)-(13))."]),
        "19": (sliding, [f"c1 = {c.c1:g} 1/s: on the surface s = 0 the tracking error decays as e1' = -c1 e1, "
                         f"a pole at -c1 (see the pole map)."]),
        "23": (law, [f"k1 = {c.k1:g}, k2 = {c.k2:g}; e2 = x2_hat - r_dot stands for e1' (the estimated "
                     "velocity error); the integral v is advanced by forward Euler."]),
        "saturation": (sat, [f"Limits [u_min, u_max] = [{c.u_min:g}, {c.u_max:g}] bar; a NaN maps to u_min "
                             "(the actuator's safe side)."]),
        "anti-windup": (aw, ["The STC integral's increment sgn(s) is dropped while it would push the command "
                             "further into the saturation it is in (sense -1: v enters u with a minus sign); "
                             "inside the limits the law is exact."]),
    }


def _symbolic_chain() -> list[model.Step]:
    gate, v_update = model.integral_steps()
    return list(model.control_steps()) + [gate, v_update]


def equation_blocks(cfg: Config, law: DiscreteLaw, steps: list[StepRow]) -> list[EquationBlock]:
    """The paper's equation groups (and any other label a step names), each with its steps and C lines."""
    forms = _continuous_forms(cfg)
    chain = _symbolic_chain() if law.kind == "eso-stc" else []
    keys: list[str] = []
    for key in list(forms) + [a[len("eq-"):] for s in steps for a in s.equation_anchors]:
        if key not in keys:
            keys.append(key)
    out = []
    for key in keys:
        mathml, notes = forms.get(key, ([], []))
        members = [s for s in steps if eq_anchor(key) in s.equation_anchors]
        block = EquationBlock(eq_anchor(key), key, GROUP_TITLES.get(key, f"eq. {short_label(key)}"
                                                                   if key[0].isdigit() else key),
                              mathml, notes,
                              [math(st.target, "=", st.expr) for st in chain if key in equation_keys(st.equation)],
                              [s.anchor for s in members],
                              [s.target + {"update": " (next)", "init": " (initial)"}.get(s.role, "")
                               for s in members])
        seen: set[str] = set()
        for ref in (ref for s in members for ref in s.lines):
            if ref.anchor not in seen:
                seen.add(ref.anchor)
                block.lines.append(ref)
        out.append(block)
    return out


def matrix_blocks(cfg: Config, law: DiscreteLaw) -> tuple[list[MatrixBlock], list[MatrixBlock]]:
    A, B = observer_numeric(cfg)
    cont = [_matrix_block("A", "continuous observer (eq. 6-8), x_hat' = A x_hat + B [u, y]", A),
            _matrix_block("B", "input matrix, columns u, y", B)]
    if not law.Ad:
        return cont, []
    return cont, [_matrix_block("A_d", "xi[k+1] = Ad xi[k] + Bd w[k]", law.Ad),
                  _matrix_block("B_d", "columns u, y", law.Bd),
                  _matrix_block("C_d", "estimates = Cd xi[k] + Dd w[k]", law.Cd),
                  _matrix_block("D_d", "columns u, y (the u column is always 0)", law.Dd)]
