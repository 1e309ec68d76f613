"""Law transformations: pure functions DiscreteLaw -> DiscreteLaw, shared by every number format.

``merge_observer_input`` -- the merged observer input.
    In the ESO of eq. (6)-(8) the command enters exactly where the disturbance does
    (x2_hat' = d_hat + ... + g0 u), so every discretisation keeps the u column of Bd equal to g0
    times the d_hat column of Ad - I (zoh: Bd_u = (Ad - I) A^-1 B_u; euler and the tustin
    realisation likewise).  With the disturbance and the super-twisting integral stored in bar,

        d_bar = d_hat / g0        v_bar = v / g0,

    the observer takes one input ``q = d_bar + u`` in place of d_hat and u:

        x1_hat+ = x1_hat + Ad[0][1] x2_hat + Bd[0][0] q + Bd[0][1] e
        x2_hat+ =          Ad[1][1] x2_hat + Bd[1][0] q + Bd[1][1] e
        d_bar+  = d_bar  + Ad[2][1]/g0 x2_hat + Bd[2][0]/g0 q + Bd[2][1]/g0 e

    (Bd[2][0]/g0 = Ad[2][2] - 1): 9 products instead of 12, and the command's d and v terms
    need no product (``w_bar = r_ddot / g0 - v_bar - d_bar``).  The identity is *detected* from
    the law's Ad and Bd (``input_gain``: least-squares g with the largest deviation at most
    ``MERGE_RTOL`` of the u column's magnitude, u not fed through); where it does not hold, or the
    rewritten updates do not show it, the law is returned unchanged (today's form).  The
    transformed law is the same controller: only float64 noise of the coefficients (relative
    ``MERGE_RTOL`` at most, in practice ~1e-14) differs; every coefficient that comes out within
    ``MERGE_RTOL`` of +/-1 is exactly +/-1 (e.g. d_bar's initial value -u0, exact in any format).

``model_states`` maps stored state values back to the model's (d_hat = g0 d_bar, v = g0 v_bar);
``stored_states`` the other way.  ``DiscreteLaw.scaled_states`` records the scaling.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import sympy as sp

from . import model
from .discretize import Constant, DiscreteLaw, StateSpec, check_first_command

MERGE_RTOL = 1e-9     # detection of the identity and snapping of coefficients to +/-1 (relative)

d_bar, v_bar, q = sp.symbols("d_bar v_bar q", real=True)
# the states stored over g0 and their model counterparts
SCALED = ((model.d_hat, d_bar), (model.v, v_bar))


# ----------------------------------------------------------------------------- detection
def input_gain(law: DiscreteLaw, rtol: float = MERGE_RTOL) -> float | None:
    """g with Bd[:, 0] = g (Ad - I)[:, 2] (the u column of the observer equals g times its d_hat
    column, the identity above), or None where it does not hold within ``rtol`` of max|Bd[:, 0]|,
    the law has no observer, or u feeds through the output equation."""
    if not law.Ad or not law.Bd:
        return None
    Ad, Bd = np.array(law.Ad, dtype=float), np.array(law.Bd, dtype=float)
    if Ad.shape != (3, 3) or Bd.shape != (3, 2):
        return None
    if law.Dd and np.any(np.array(law.Dd, dtype=float)[:, 0] != 0.0):
        return None
    col = Ad[:, 2] - np.eye(3)[:, 2]
    bu = Bd[:, 0]
    den = float(col @ col)
    if not (den > 0.0 and np.all(np.isfinite(col)) and np.all(np.isfinite(bu))):
        return None
    g = float(col @ bu) / den
    if not (math.isfinite(g) and g > 0.0):
        return None
    if not float(np.max(np.abs(bu - g * col))) <= rtol * float(np.max(np.abs(bu))):
        return None
    return g


# ----------------------------------------------------------------------------- linear algebra on steps
def _snap(c: float, rtol: float) -> float:
    """+/-1 for a coefficient within ``rtol`` of it, else c."""
    for one in (1.0, -1.0):
        if abs(c - one) <= rtol:
            return one
    return c


def _coef(c: float) -> sp.Expr:
    return sp.Integer(int(c)) if c in (1.0, -1.0, 0.0) else sp.Float(c, 17)


def _linear(expr: sp.Expr) -> dict | None:
    """{symbol: coefficient} (key 1: the constant) of an expression that is a sum of numeric
    multiples of symbols, else None."""
    out: dict = {}
    for term in sp.Add.make_args(sp.expand(expr)):
        c, rest = term.as_coeff_Mul()
        if not (rest == 1 or isinstance(rest, sp.Symbol)) or not c.is_Number:
            return None
        key = 1 if rest == 1 else rest
        out[key] = out.get(key, 0.0) + float(c)
    return out


def _build(lin: dict) -> sp.Expr:
    return sp.Add(*(_coef(c) * (sp.Integer(1) if k == 1 else k) for k, c in lin.items() if c != 0.0))


def _products(lin: dict) -> int:
    return sum(1 for k, c in lin.items() if k != 1 and abs(c) != 1.0)


def _scale(expr: sp.Expr, k: float, rtol: float) -> sp.Expr:
    """k * expr, the factor folded into each additive term's numeric coefficient (snapped)."""
    terms = []
    for term in sp.Add.make_args(sp.expand(expr)):
        c, rest = term.as_coeff_Mul()
        terms.append(_coef(_snap(float(c) * k, rtol)) * rest)
    return sp.Add(*terms)


def _uses(exprs, sym) -> list[int]:
    return [i for i, e in enumerate(exprs) if sym in e.free_symbols]


def _linear_use(expr: sp.Expr, sym: sp.Symbol) -> tuple[float, sp.Expr] | None:
    """The coefficient of ``sym`` in ``expr`` when it occurs as exactly one term c*sym of a sum."""
    terms = [t for t in sp.Add.make_args(expr) if sym in t.free_symbols]
    if len(terms) != 1:
        return None
    c, rest = terms[0].as_coeff_Mul()
    return (float(c), terms[0]) if rest == sym else None


def _rescale_locals(steps: list, updates: list, depends: set, g: float, output, rtol: float) -> None:
    """Fold the one coefficient every consumer applies to a linear local into the local itself,
    where that does not add products (latest local first, so a rescaled local's coefficients
    reach the locals it reads): w = r_ddot - g v_bar - g d_bar used as (1/g0) w becomes
    w_bar = r_ddot/g0 - v_bar - d_bar used as w_bar.  Only locals that read a scaled state."""
    for i in range(len(steps) - 1, -1, -1):
        st = steps[i]
        if st.target == output or not (st.expr.free_symbols & depends):
            continue
        lin = _linear(st.expr)
        if lin is None:
            continue
        consumers = [("s", j) for j in range(i + 1, len(steps)) if st.target in steps[j].expr.free_symbols]
        consumers += [("u", j) for j in _uses([u.expr for u in updates], st.target)]
        uses: list[tuple[str, int, float, sp.Expr]] = []
        for where, j in consumers:
            e = (steps if where == "s" else updates)[j].expr
            use = _linear_use(e, st.target)
            if use is None:
                break
            uses.append((where, j, *use))
        if not uses or len(uses) != len(consumers):
            continue
        c = uses[0][2]
        if any(abs(cu - c) > rtol * abs(c) for _, _, cu, _ in uses) or abs(c) == 1.0:
            continue
        sign, c = (sp.Integer(1) if c > 0 else sp.Integer(-1)), abs(c)    # the sign stays with the consumers
        new = {k: _snap(v * c, rtol) for k, v in lin.items()}
        if _products(new) > _products(lin) + len(uses):
            continue
        bar = abs(c * g - 1.0) <= rtol
        target = sp.Symbol(f"{st.target.name}_bar", real=True) if bar else st.target
        comment = st.comment + (" (over g0, in bar)" if bar else f" (times {c:.9g})")
        steps[i] = model.Step(target, _build(new), st.equation, comment)
        depends.add(target)
        for where, j, _cu, term in uses:
            seq = steps if where == "s" else updates
            old = seq[j]
            args = [sign * target if t == term else t for t in sp.Add.make_args(old.expr)]
            seq[j] = model.Step(old.target, sp.Add(*args), old.equation, old.comment)


# ----------------------------------------------------------------------------- the transformation
def merge_observer_input(law: DiscreteLaw, rtol: float = MERGE_RTOL) -> DiscreteLaw:
    """The law with the merged observer input (module docstring), or ``law`` itself where the
    identity is not detected (``input_gain`` None) or the law does not have the ESO's states."""
    g = input_gain(law, rtol)
    names = {s.name for s in law.states}
    if g is None or law.scaled_states or not {"d_hat", "v"} <= names:
        return law
    sub = {old: g * new for old, new in SCALED}
    new_of = dict(SCALED)
    depends = {new for _, new in SCALED}
    steps = []
    for st in law.steps:
        expr = st.expr.xreplace(sub)
        if expr.free_symbols & depends:
            lin = _linear(expr)
            expr = _build(lin) if lin is not None else expr
            depends.add(st.target)
        steps.append(model.Step(st.target, expr, st.equation, st.comment))

    updates = []
    u = law.output
    for up in law.updates:
        target = new_of.get(up.target, up.target)
        lin = _linear(up.expr.xreplace(sub))
        if lin is None:
            return law
        if target != up.target:
            lin = {k: _snap(c / g, rtol) for k, c in lin.items()}
        if u in lin or (target in (model.x1_hat, model.x2_hat, d_bar) and d_bar in lin):
            alpha, beta = lin.pop(d_bar, 0.0), lin.pop(u, 0.0)
            own = 1.0 if target == d_bar else 0.0
            if not abs(alpha - beta - own) <= rtol * max(abs(alpha), abs(beta)):
                return law            # the rewritten update does not show the identity
            lin[q] = beta
            if own:
                lin[d_bar] = 1.0
        comment = up.comment.replace(up.target.name, target.name)
        updates.append(model.Step(target, _build(lin), up.equation,
                                  comment + (" (merged input q)" if q in lin else "")))
    if not any(q in up.expr.free_symbols for up in updates):
        return law
    steps.append(model.Step(q, d_bar + u, updates[0].equation,
                            "observer input: disturbance estimate plus applied command, in bar (u enters "
                            "the observer exactly where d_hat does)"))
    _rescale_locals(steps, updates, depends, g, u, rtol)

    states = []
    for s in law.states:
        sym = sp.Symbol(s.name, real=True)
        if sym in new_of:
            new = new_of[sym]
            states.append(StateSpec(new.name, _scale(s.init, 1.0 / g, rtol), "bar",
                                    f"{s.description}, over g0 ({s.name} / g0)",
                                    f"{s.init_equation}; stored as {new.name} = {s.name} / g0"))
        else:
            states.append(s)
    out = dataclasses.replace(
        law, steps=tuple(steps), updates=tuple(updates), states=tuple(states),
        summary=law.summary + ("Stored in bar: d_bar = d_hat / g0, v_bar = v / g0; the observer takes",
                               "the one input q = d_bar + u (u enters it exactly where d_hat does)."),
        constants=_constants(law, steps, updates, g),
        scaled_states=tuple((new.name, old.name, g) for old, new in SCALED))
    check_first_command(out)
    return out


def _floats(steps) -> list[float]:
    out = []
    for st in steps:
        for term in sp.Add.make_args(st.expr):
            c, _ = term.as_coeff_Mul()
            if c.is_Float:
                out.append(float(c))
    return out


def _constants(law: DiscreteLaw, steps, updates, g: float) -> tuple[Constant, ...]:
    """The folded constants the transformed steps use, for the files' documentation: the law's own
    (those still used), those divided by g0 (named .../g0), then any new coefficient."""
    used = _floats(list(steps) + list(updates))

    def key(x: float) -> float:
        with np.errstate(over="ignore"):     # a constant beyond float32 is inf here: a key, not a warning
            return abs(float(np.float32(x)))

    before = {key(c) for c in _floats(law.steps + law.updates)}

    f32 = {key(c) for c in used}
    out: list[Constant] = []
    seen: set[float] = set()
    for k in law.constants:
        meaning = k.meaning.replace("observer gain of u", "observer gain of q = d_bar + u")
        for value, suffix, why in ((k.value, "", meaning), (k.value / g, "/g0", f"{meaning}, over g0")):
            if key(value) in f32 and key(value) not in seen:
                out.append(Constant(k.name + suffix, value, why))
                seen.add(key(value))
    for c in used:
        if key(c) not in seen and key(c) not in before:
            out.append(Constant(f"c{len(out)}", c, "coefficient of the merged-input law"))
            seen.add(key(c))
    return tuple(out)


# ----------------------------------------------------------------------------- non-finite values
def _propagates(expr: sp.Expr, sym: sp.Symbol, defs: dict) -> bool:
    """Whether a non-finite value of ``sym`` always makes ``expr`` non-finite: through sums,
    products (inf * 0 is NaN), |.| and positive powers (square roots), through locals (``defs``),
    never through sign, the saturation or the gate (whose values stay finite)."""
    if isinstance(expr, sp.Symbol):
        return expr == sym or (expr in defs and _propagates(defs[expr], sym, defs))
    if isinstance(expr, (sp.Add, sp.Mul)):
        return any(_propagates(a, sym, defs) for a in expr.args)
    if isinstance(expr, sp.Abs):
        return _propagates(expr.args[0], sym, defs)
    if isinstance(expr, sp.Pow) and expr.exp.is_positive:
        return _propagates(expr.base, sym, defs)
    return False


NF = sp.Symbol("nf", real=True)


def guard_nonfinite(law: DiscreteLaw) -> DiscreteLaw:
    """The law with one combined finiteness check (float32 only: integers are always finite).

    ``nf = NonFinite(u_eq, x...)`` is 0, or NaN when anything is non-finite: u_eq itself carries
    every input and state whose non-finite value reaches it (``_propagates``: for the ESO-STC and
    the STC all of them), the other inputs and states (the PID's unused r_ddot) are checked
    alongside.  The saturation takes ``u_ck = u_eq + nf``, so a NaN, an infinity or an overflow
    anywhere gives exactly u_min through the NaN path of ``Saturate`` (an infinite u_eq alone
    would saturate at either limit), and the integral's update adds nf, so the state becomes
    non-finite (``<prefix>_state_is_finite`` is false until ``<prefix>_init``).  For finite
    values nothing changes (nf = +0)."""
    out = next((st for st in law.steps if st.target == law.output), None)
    if out is None or not isinstance(out.expr, model.Saturate) or not isinstance(out.expr.args[0], sp.Symbol):
        return law
    u_eq = out.expr.args[0]
    taken = {st.target.name for st in law.steps} | {s.name for s in law.states} | {i.name for i in law.inputs}
    ck = sp.Symbol(f"{u_eq.name}_ck", real=True)
    if NF.name in taken or ck.name in taken or u_eq not in {st.target for st in law.steps}:
        return law
    defs = {st.target: st.expr for st in law.steps}
    names = [i.name for i in law.inputs] + [s.name for s in law.states]
    extra = [sp.Symbol(n, real=True) for n in names if not _propagates(u_eq, sp.Symbol(n, real=True), defs)]
    steps: list[model.Step] = []
    for st in law.steps:
        # the steps after the check read the checked command
        expr = st.expr.xreplace({u_eq: ck}) if any(x.target == ck for x in steps) else st.expr
        steps.append(model.Step(st.target, expr, st.equation, st.comment))
        if st.target == u_eq:
            checked = ", ".join([u_eq.name] + [x.name for x in extra])
            steps.append(model.Step(NF, model.NonFinite(u_eq, *extra), "non-finite values",
                                    f"x - x of {checked}: 0, or NaN when any input or state is non-finite "
                                    "(the combined finiteness check)"))
            steps.append(model.Step(ck, u_eq + NF, "non-finite values",
                                    "unsaturated command, NaN when anything is non-finite (the saturation "
                                    "takes NaN to u_min)"))
    gates = {st.target for st in steps if isinstance(st.expr, model.IntegralGate)}
    updates = []
    fed = False
    for up in law.updates:
        if up.expr.free_symbols & gates:
            updates.append(model.Step(up.target, up.expr + NF, up.equation,
                                      up.comment + "; non-finite (nf) after a non-finite input or state"))
            fed = True
        else:
            updates.append(up)
    if not fed:
        return law
    return dataclasses.replace(law, steps=tuple(steps), updates=tuple(updates))


# ----------------------------------------------------------------------------- state values
def model_states(law: DiscreteLaw, values: dict) -> dict:
    """``values`` (stored states by name) with the model's states added: d_hat = g0 d_bar, v = g0
    v_bar (arrays or scalars); unchanged for a law without scaled states."""
    out = dict(values)
    for stored, name, g in law.scaled_states:
        if stored in values:
            out[name] = np.asarray(values[stored], dtype=float) * g
    return out


def stored_states(law: DiscreteLaw, values: dict) -> dict:
    """The law's stored states from values given in the model's names (d_bar = d_hat / g0...);
    names the law stores as they are pass through."""
    scaled = {name: (stored, g) for stored, name, g in law.scaled_states}
    out = {}
    for s in law.states:
        if s.name in values:
            out[s.name] = values[s.name]
    for name, (stored, g) in scaled.items():
        if stored not in out and name in values:
            out[stored] = np.asarray(values[name], dtype=float) / g
    return out


def model_name(law: DiscreteLaw, stored: str) -> tuple[str, float]:
    """(the model's name, g) of a stored state: ("d_hat", g0) for "d_bar"; (stored, 1.0) if unscaled."""
    for s, name, g in law.scaled_states:
        if s == stored:
            return name, g
    return stored, 1.0
