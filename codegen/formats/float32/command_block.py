"""The sliding-mode command block of the float32 C: sgn(s), |s|^(1/2), the saturation and the
anti-windup decision printed as statements (``command_blocks``), and what the C prints for each
step (``printed_statements``, for the report's traceability)."""
from __future__ import annotations

import re

import sympy as sp

from ... import model
from . import command_guard
from .printer import Float32Printer

# Locals of the printed sign and saturation block (``command_blocks``).
_BLOCK_NAMES = ("sq", "z", "dvh", "dvl", "dvg")


def _sign_saturation_pattern(law):
    """The law's sgn/|s|^(1/2)/saturation/anti-windup chain, where it has the sliding-mode shape:
    ``sg = sign(s)``, ``ssq = sg sqrt(|s|)``, ``u = Saturate(uc, lo, hi)``, ``sgi =
    IntegralGate(sg, uc, u, sense, lo, hi)`` and one update ``v + K sgi (+ nf)``; else None."""
    by = {st.target: st for st in law.steps}
    out = by.get(law.output)
    gate = next((st for st in law.steps if isinstance(st.expr, model.IntegralGate)), None)
    if out is None or gate is None or not isinstance(out.expr, model.Saturate):
        return None
    uc, lo, hi = out.expr.args
    sg, g_uc, g_u, sense = gate.expr.args[:4]
    if not (isinstance(uc, sp.Symbol) and g_uc == uc and g_u == law.output and sg in by
            and isinstance(by[sg].expr, sp.sign) and isinstance(by[sg].expr.args[0], sp.Symbol)):
        return None
    s = by[sg].expr.args[0]
    users = [st for st in law.steps + law.updates if sg in st.expr.free_symbols and st is not gate]
    if len(users) != 1 or users[0] not in law.steps or sp.expand(users[0].expr - sg * sp.sqrt(sp.Abs(s))) != 0:
        return None
    ssq = users[0]
    ups = [up for up in law.updates if gate.target in up.expr.free_symbols]
    if len(ups) != 1 or any(gate.target in st.expr.free_symbols for st in law.steps):
        return None
    k = ups[0].expr.coeff(gate.target)
    rest = sp.expand(ups[0].expr - k * gate.target)
    if not (k.is_Number and k != 0) or gate.target in rest.free_symbols:
        return None
    nf = sp.Symbol("nf", real=True)
    poison = nf in rest.free_symbols and sp.expand(rest).coeff(nf) == 1
    if command_guard.law_names(law) & set(_BLOCK_NAMES):
        return None
    return {"s": s, "sg": by[sg], "ssq": ssq, "u": out, "gate": gate, "update": ups[0], "k": float(k),
            "sense": int(sense), "uc": uc, "lo": lo, "hi": hi, "rest": rest - nf if poison else rest,
            "poison": poison, "on_pattern": command_guard.pattern_saturation(float(lo), float(hi))}


PATTERN_NOTE = ("; decided on the command's binary32 pattern: a non-negative value's grows with the value up to "
                "+inf's, a negative value's and a NaN's lie above it (unsigned comparisons, which a proof reads "
                "exactly)")


def float_saturation_lines(u: str, uc: str, lo: str, hi: str, tail: str) -> list[str]:
    """The saturation and the anti-windup decision by float comparisons (limits of any sign; the
    template's command guard follows)."""
    return [
        f"float {u} = {uc};",
        "float dvg; /* the integral's increment, T k2 sgi */",
        f"if ({uc} > {lo}) {{",
        "    dvg = dvh + dvl;",
        f"    if ({uc} > {hi}) {{",
        f"        {u} = {hi};",
        "        dvg = dvh;",
        "    }",
        "} else {",
        f"    {u} = {lo};",
        f"    dvg = ({uc} < {lo}) ? dvl : {tail};",
        "}",
    ]


def pattern_saturation_lines(pat, u: str, uc: str, lo: str) -> list[str]:
    """The same decisions on the command's bit pattern (limits >= 0, ``command_guard``): a pattern
    within those of (u_min, u_max] (of [+0, u_max] for u_min = 0) is the value itself; one at most
    u_min's (u_min > 0) a value at most u_min; one above u_max's up to +inf's a value above u_max;
    one above +inf's a negative value (-0 included) or a NaN, which go to u_min as the float
    comparisons send them. Unsigned comparisons on every path, the common one first and empty, and
    Eva reads the command's range exactly (no guard after it).

    Below the lower limit the integral takes dvl, at it (u_eq = u_min) dvh + dvl, and a NaN poisons
    it (``tail``). With u_min = 0 and the poison the lower branch tells them apart on the pattern too:
    there u_eq is finite or NaN (never infinite: the finiteness check made it NaN), so -0's pattern is
    the one value at the limit, and nf is +0 for a finite u_eq and NaN otherwise."""
    word, bits = command_guard.WORD_NAME, command_guard.BITS_NAME
    b_lo, b_hi = command_guard.hex_pattern(float(pat["lo"])), command_guard.hex_pattern(float(pat["hi"]))
    tail = "(dvg + nf)" if pat["poison"] else "dvg"
    float_lower = [f"    {bits} = {b_lo};", f"    dvg = ({uc} < {lo}) ? dvl : {tail};"]
    if pat["poison"] and float(pat["lo"]) == 0.0:
        negative = [f"    dvg = ({bits} == {command_guard.hex_pattern(-0.0)}) ? {tail} : (dvl + nf);",
                    f"    {bits} = {b_lo};"]
    else:
        negative = float_lower
    within = f"{bits} <= {b_hi}" if float(pat["lo"]) == 0.0 else f"({bits} > {b_lo}) && ({bits} <= {b_hi})"
    lines = [
        "float dvg = dvh + dvl; /* the integral's increment, T k2 sgi */",
        *command_guard.union_lines(uc),
        # the common case first: a compiler then lays it out on the straight path
        f"if ({within}) {{ /* within the limits: the value itself, and dvh + dvl */",
    ]
    if float(pat["lo"]) > 0.0:
        lines += [f"}} else if ({bits} <= {b_lo}) {{ /* at most u_min */", *float_lower]
    return [
        *lines,
        f"}} else if ({bits} <= {command_guard.hex_pattern(float('inf'))}) {{ /* above u_max, +inf included */",
        f"    {bits} = {b_hi};",
        "    dvg = dvh;",
        "} else { /* below zero (-0 included) or a NaN */",
        *negative,
        "}",
        f"const float {u} = {word}.value;",
    ]


def saturates_on_pattern(law) -> bool:
    """Whether ``command_blocks`` saturates the command on its bit pattern (the sliding-mode shape with
    limits >= 0), so that the template's command guard is not needed after it."""
    pat = _sign_saturation_pattern(law)
    return pat is not None and pat["on_pattern"]


def command_blocks(law, pr) -> tuple[list, list]:
    """The steps and updates to print, with the sliding-mode chain as statements.

    Where the law has the shape of ``_sign_saturation_pattern`` (the ESO-STC and the STC), sgn(s)
    becomes one comparison of s: |s|^(1/2) takes its sign by a negation and the integral's
    increment T k2 sgn(s) (the gate's factor folded in) is selected as ``dvh`` (allowed at the
    upper limit) or ``dvl`` (at the lower limit); the saturation compares the command with the
    limits once each and picks the increment with it, so the anti-windup costs no arithmetic.
    It computes exactly the law's values (sgn(s) is +/-1 or 0, the increments are exact
    multiples, one of dvh, dvl is zero).  A compiler turns the assignments into IT blocks and
    branches.  Otherwise the steps print as they are.  Returns (steps, updates): Step objects to
    print as assignments, or dicts already laid out as lines."""
    pat = _sign_saturation_pattern(law)
    if pat is None:
        return list(law.steps), list(law.updates)
    s, uc = pr.doprint(pat["s"]), pr.doprint(pat["uc"])
    lo, hi = pr.doprint(pat["lo"]), pr.doprint(pat["hi"])
    k, u = pat["k"], str(law.output)
    up_name, down_name = ("dvh", "dvl") if pat["sense"] < 0 else ("dvl", "dvh")   # raised by s > 0
    sign_lines = [
        f"const float sq = sqrtf(fabsf({s}));",
        f"float {pat['ssq'].target} = sq;",
        "const float z = sq - sq; /* 0 (NaN for a non-finite s) */",
        "float dvh = z; /* the integral's increment where the upper limit allows it */",
        "float dvl = z; /* ... where the lower limit allows it */",
        f"if ({s} > 0.0f) {{",
        f"    {up_name} = {pr.number(k)};",
        "}",
        f"if ({s} < 0.0f) {{",
        f"    {pat['ssq'].target} = -sq;",
        f"    {down_name} = {pr.number(-k)};",
        "}",
    ]
    tail = "((dvh + dvl) + nf)" if pat["poison"] else "(dvh + dvl)"
    sat_lines = (pattern_saturation_lines(pat, u, uc, lo) if pat["on_pattern"]
                 else float_saturation_lines(u, uc, lo, hi, tail))
    sg, ssq, out, gate, upd = pat["sg"], pat["ssq"], pat["u"], pat["gate"], pat["update"]

    def lines_block(first, second, lines, of_second):
        """The block printing steps ``first`` and ``second``; ``statements``: (step printed, assigned
        name, right-hand side) of every assignment in it (``printed_statements``)."""
        stmts = []
        for line in lines:
            m = re.match(r"^\s*(?:(?:const\s+)?float\s+)?(\w+)\s*=\s*(.*?);", line)
            if m:
                stmts.append((str(second.target if m.group(1) in of_second else first.target), m.group(1), m.group(2)))
        return {"target": str(first.target), "rhs": "", "equation": first.equation,
                "comment": f"{first.comment}; {second.equation}: {second.comment}", "lines": lines,
                "statements": stmts}

    steps = []
    for st in law.steps:
        if st is sg:
            steps.append(lines_block(sg, ssq, sign_lines, {str(ssq.target)}))
        elif st is out:
            block = lines_block(out, gate, sat_lines, {"dvg"})
            if pat["on_pattern"]:
                block["comment"] += PATTERN_NOTE
            steps.append(block)
        elif st is not ssq and st is not gate:
            steps.append(st)
    dvg = sp.Symbol("dvg", real=True)
    updates = [model.Step(up.target, pat["rest"] + dvg, up.equation, up.comment.replace(
        "; non-finite (nf) after", "; dvg includes nf (non-finite) after")) if up is upd else up
               for up in law.updates]
    return steps, updates


def printed_statements(law, pr=None) -> dict[tuple[str, str], list[tuple[str, str]]]:
    """How the C prints each step: ("step" | "update", target) -> [(assigned name, right-hand
    side), ...] (one assignment for a plain step; the block's for the sliding-mode chain, see
    ``command_blocks``). For the report's traceability."""
    if pr is None:
        pr = Float32Printer()
    steps, updates = command_blocks(law, pr)
    out: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for x in steps:
        if isinstance(x, dict):
            for step, name, rhs in x["statements"]:
                out.setdefault(("step", step), []).append((name, rhs))
        else:
            out[("step", str(x.target))] = [(str(x.target), pr.doprint(x.expr))]
    for x in updates:
        out[("update", str(x.target))] = [(str(x.target), pr.doprint(x.expr))]
    return out
