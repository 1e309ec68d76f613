"""Traceability of the generated C: each step of the DiscreteLaw (float32: as the generator prints
it; fixed point: each operation of the plan) is found in the C by the statement that assigns exactly
that expression; every other line is attributed to the region it sits in; each step gets its lines back."""
from __future__ import annotations

import re
from dataclasses import dataclass

import sympy as sp

from codegen.discretize import DiscreteLaw
from codegen.emit import GeneratedFile
from codegen.formats import fixed, float32

from .equations import eq_anchor, equation_keys, rounded, short_label, strip_input_limits, symbol
from .mathml import math
from .records import ApiEntry, CodeFile, CodeLine, LineRef, OpRow, StepRow

# Regions of the generated C that are not steps: anchor -> (section title, link text).
REGIONS = {"provenance": "provenance", "interface": "interface", "constants": "constants",
           "number-format": "number format", "states": "states"}


# ----------------------------------------------------------------------------- traceability
# a declaration (const or not), a store into the state, or (in a statement block of the float32
# step, codegen.formats.float32.command_blocks) a plain assignment
_STMT_RE = re.compile(r"^\s*(?:(?:const\s+)?\w+\s+(?P<decl>\w+)|st->(?P<store>\w+)|(?P<assign>\w+))\s*=\s*"
                      r"(?P<rhs>.*?);(?:\s*/\*.*\*/)?\s*$", re.S)


_STMT_START_RE = re.compile(r"^\s*(?:const\s+\w+\s+\w+|st->\w+)\s*=")


_FUNC_RE = re.compile(r"^(?:static\s+)?[A-Za-z_][\w\s\*]*?\b(?P<name>\w+)\s*\([^;]*\)\s*$")
# the first line of a signature whose parameters go on over the next lines (one a line, aligned)
_SIGNATURE_OPEN_RE = re.compile(r"^(?:static\s+)?[A-Za-z_][\w\s\*]*?\b\w+\s*\([^;()]*,\s*$")


def _signature(lines: list[str], first: int, last: int) -> str:
    """The code of lines ``first`` to ``last`` on one line, as ``_FUNC_RE`` and ``_PROTO_RE`` read it."""
    return " ".join(line.strip() for line in lines[first:last + 1])


_RETURN_RE = re.compile(r"^\s*return\s+(?P<name>\w+)\s*;\s*$")


def normalise_c(text: str) -> str:
    return re.sub(r"\s+", "", text)


def slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", name).strip("-")


@dataclass
class _Unit:
    kind: str            # blank | comment | code
    first: int
    last: int
    func: str            # enclosing function ("" at file level, "<struct>" in a typedef struct)


def _units(lines: list[str]) -> list[_Unit]:
    out: list[_Unit] = []
    func = ""
    i, n = 0, len(lines)
    while i < n:
        s = lines[i].strip()
        if not s:
            out.append(_Unit("blank", i, i, func))
            i += 1
            continue
        if s.startswith("/*"):
            j = i
            while "*/" not in lines[j] and j + 1 < n:
                j += 1
            out.append(_Unit("comment", i, j, func))
            i = j + 1
            continue
        j = i
        if _STMT_START_RE.match(lines[i]) and not s.endswith(";"):
            while j + 1 < n and not lines[j].rstrip().endswith(";"):
                j += 1
        elif _SIGNATURE_OPEN_RE.match(lines[i]):
            while j + 1 < n and ")" not in lines[j]:
                j += 1
        if not lines[i].startswith((" ", "\t")):
            m = _FUNC_RE.match(_signature(lines, i, j))
            if m and j + 1 < n and lines[j + 1].strip() == "{":
                func = m.group("name")
            elif s.startswith("typedef struct"):
                func = "<struct>"
        out.append(_Unit("code", i, j, func))
        if lines[i].startswith("}"):
            func = ""
        i = j + 1
    return out


_PROTO_RE = re.compile(r"^[A-Za-z_][\w\s\*]*?\b(?P<name>\w+)\s*\([^;]*\)\s*;\s*$")


_DEFINE_RE = re.compile(r"^#define\s+(?P<name>\w+)\s*(?P<value>.*)$")


def _doc_of(comment: list[str]) -> str:
    text = " ".join(re.sub(r"^\s*(/\*+|\*/|\*)?\s?", "", ln).replace("*/", "").strip() for ln in comment)
    text = re.sub(r"\s+", " ", text).strip()
    return text.split("@param")[0].strip()


def trace_file(gf: GeneratedFile, prefix: str, statements: dict[tuple[str, str, str], tuple[str, str]],
               by_name: dict[tuple[str, str], tuple[str, str]], variables: dict[str, str], constants: dict[str, str],
               api: dict[str, ApiEntry]) -> CodeFile:
    """Link every non-blank line of one generated file.

    ``statements``: (function, assigned name, normalised printed rhs) -> (anchor, label) of the step,
    operation or initial value; ``by_name``: (function, assigned name) -> (anchor, label), the
    fallback when the expression is not found;
    ``variables``: variable name -> its anchor; ``constants``: folded constant name -> its anchor.
    Functions and macros found on the way are added to ``api`` (name -> entry).
    """
    lines = gf.text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    fslug = slug(gf.name)
    links: list[tuple[str, str, str]] = [("", "", "")] * len(lines)
    units = _units(lines)
    first_comment = next((k for k, u in enumerate(units) if u.kind == "comment"), None)

    def set_unit(u: _Unit, link: tuple[str, str, str]) -> None:
        for k in range(u.first, u.last + 1):
            links[k] = link

    def entry(name: str, kind: str, text: str, k: int, line: int) -> ApiEntry:
        e = api.setdefault(name, ApiEntry(f"api-{slug(name)}", name, kind, "", text))
        prev = units[k - 1] if k > 0 else None
        if not e.doc and prev is not None and prev.kind == "comment":
            e.doc = _doc_of(lines[prev.first:prev.last + 1])
        if kind == "static function":
            e.kind = kind
        e.where.append(LineRef(gf.name, line + 1, f"c-{fslug}-L{line + 1}"))
        return e

    for k, u in enumerate(units):
        if u.kind != "code":
            continue
        text = "\n".join(lines[u.first:u.last + 1])
        head = lines[u.first]
        m = _STMT_RE.match(text)
        r = _RETURN_RE.match(text)
        link = None
        if not head.startswith((" ", "\t", "{", "}")):
            signature = _signature(lines, u.first, u.last)
            fm = _FUNC_RE.match(signature)
            pm = _PROTO_RE.match(signature)
            dm = _DEFINE_RE.match(head)
            if fm and u.func == fm.group("name"):
                e = entry(fm.group("name"), "static function" if head.startswith("static") else "function",
                          signature, k, u.first)
                link = (e.anchor, e.name, "function")
            elif pm and not head.startswith("#"):
                e = entry(pm.group("name"), "function", signature, k, u.first)
                link = (e.anchor, e.name, "function")
            elif dm and not re.fullmatch(r"\w+_H", dm.group("name")):
                fb = re.fullmatch(rf"{prefix.upper()}_(\w+)_FRAC_BITS", dm.group("name"))
                if fb and fb.group(1).lower() in variables:
                    link = (variables[fb.group(1).lower()], fb.group(1).lower(), "variable")
                else:
                    e = entry(dm.group("name"), "macro", dm.group("value").strip(), k, u.first)
                    link = (e.anchor, e.name, "macro")
        if link is not None:
            pass
        elif m:
            name = m.group("decl") or m.group("store") or m.group("assign")
            hit = statements.get((u.func, name, normalise_c(m.group("rhs"))))
            loads_state = m.group("decl") and m.group("rhs").strip().startswith("st->")
            if hit:
                link = (hit[0], hit[1], "expression")
            elif (u.func, name) in by_name and not loads_state:
                link = (*by_name[(u.func, name)], "name")
            elif name in variables:
                link = (variables[name], name, "variable")
        elif r and (u.func, r.group("name")) in by_name:
            link = (by_name[(u.func, r.group("name"))][0], f"returns {r.group('name')}", "name")
        elif u.func == "<struct>":
            mm = re.match(r"^\s*\w+\s+(\w+)\s*;", head)
            if mm and mm.group(1) in variables:
                link = (variables[mm.group(1)], mm.group(1), "variable")
            else:
                link = ("states", REGIONS["states"], "region")
        if link is None and u.func and u.func in api:
            link = (api[u.func].anchor, u.func, "region")
        if link is None:
            link = ("interface", REGIONS["interface"], "region")
        set_unit(u, link)

    for k, u in enumerate(units):
        if u.kind != "comment":
            continue
        nxt = units[k + 1] if k + 1 < len(units) else None
        if nxt is not None and nxt.kind == "code" and links[nxt.first][0]:
            target, label, how = links[nxt.first]
            set_unit(u, (target, label, how if how == "region" else "comment"))
            continue
        body = " ".join(lines[u.first:u.last + 1])
        if k == first_comment and "generator:" in body:
            reg = "provenance"
        elif "Constants folded" in body:
            reg = "constants"
        elif "Number format" in body:
            reg = "number-format"
        elif u.func == "<struct>":
            reg = "states"
        elif u.func in api:
            set_unit(u, (api[u.func].anchor, u.func, "region"))
            continue
        else:
            reg = "interface"
        set_unit(u, (reg, REGIONS[reg], "region"))
        if reg == "constants":     # one line per folded constant: link it to its row
            for i in range(u.first, u.last + 1):
                cm = re.match(r"^\s*\*\s+(\S+)\s+=", lines[i])
                if cm and cm.group(1) in constants:
                    links[i] = (constants[cm.group(1)], cm.group(1), "constant")

    out = []
    for i, text in enumerate(lines):
        target, label, how = links[i] if text.strip() else ("", "", "")
        out.append(CodeLine(i + 1, text, f"c-{fslug}-L{i + 1}", target, label, how))
    return CodeFile(gf.name, fslug, out, gf.name)


def fixed_op_groups(plan, steps: list[tuple[str, str]]) -> dict[str, str]:
    """op target -> the name of the step (or ``<state>_next`` update) it belongs to.

    The plan lowers the steps in order; each step's operations end with the one that writes the
    step's own name. Falls back to the temporaries' names (``<target>_t<k>``) if that fails."""
    names = [n for n, _ in steps]
    out: dict[str, str] = {}
    k = 0
    for op in plan.ops:
        if k >= len(names):
            break
        out[op.target] = names[k]
        if op.target == names[k]:
            k += 1
    if k == len(names) and len(out) == len(plan.ops):
        return out
    return {op.target: re.sub(r"_t\d+$", "", op.target) for op in plan.ops}


def _step_rows(law: DiscreteLaw, strip_limits: bool, on_init, on_step) -> tuple[list[StepRow], dict, dict]:
    """One row per initial value, step and next state, and what ``trace_file`` looks for: the
    statements as the generator prints them, and the names. ``on_init(row, init, link, statements)``
    and ``on_step(step, role, key, row, statements, by_name)`` add a format's own (``float32_step_rows``,
    ``fixed_step_rows``); ``strip_limits``: the rows show the steps without the inputs' entry limits."""
    inputs = {i.name for i in law.inputs}
    rows: list[StepRow] = []
    statements: dict[tuple[str, str, str], tuple[str, str]] = {}
    by_name: dict[tuple[str, str], tuple[str, str]] = {}
    init_fn = f"{law.prefix}_init"

    def row(anchor, target, role, label, comment, lhs, expr) -> StepRow:
        keys = equation_keys(label)
        return StepRow(anchor, target, role, label, [eq_anchor(k) for k in keys],
                       [(eq_anchor(k), short_label(k)) for k in keys], comment, math(lhs, "=", rounded(expr)), "")

    for spec in law.states:      # the initial values <prefix>_init gives the states
        init = spec.init if isinstance(spec.init, sp.Basic) else sp.sympify(spec.init)
        label = getattr(spec, "init_equation", "") or "initial state"
        rw = row(f"init-{spec.name}", spec.name, "init", label, f"initial value of {spec.name}",
                 symbol(f"{spec.name}_0"), init)
        link = (rw.anchor, f"{label}: {spec.name} initial")
        on_init(rw, init, link, statements)
        by_name[(init_fn, spec.name)] = link
        rows.append(rw)
    for st, role, key in step_pairs(law):
        expr = strip_input_limits(st.expr, inputs) if strip_limits else st.expr
        lhs = symbol(f"{st.target.name}_next") if role == "update" else st.target
        rw = row(f"step-{key}", st.target.name, role, st.equation, st.comment, lhs, expr)
        on_step(st, role, key, rw, statements, by_name)
        rows.append(rw)
    return rows, statements, by_name


def step_pairs(law: DiscreteLaw) -> list[tuple]:
    """(step, role, key) of every step and state update, in the law's order (key: the update's
    ``<state>_next``)."""
    return [(st, "step", st.target.name) for st in law.steps] + \
           [(st, "update", f"{st.target.name}_next") for st in law.updates]


def float32_step_rows(law: DiscreteLaw) -> tuple[list[StepRow], dict, dict]:
    """The rows of a float32 law: each step found by its expression as the float32 printer prints it."""
    step_fn, init_fn = f"{law.prefix}_step", f"{law.prefix}_init"
    printed = float32.printed_statements(law)

    def on_init(rw, init, link, statements) -> None:
        rw.printed = float32.print_expr(init)
        statements[(init_fn, rw.target, normalise_c(rw.printed))] = link

    def on_step(st, role, key, rw, statements, by_name) -> None:
        link = (rw.anchor, f"{st.equation}: {st.target.name}" + (" (next)" if role == "update" else ""))
        stmts = printed.get((role, st.target.name)) or [(st.target.name, float32.print_expr(st.expr))]
        rw.printed = "; ".join(rhs if name == st.target.name else f"{name} = {rhs}" for name, rhs in stmts)
        for name, rhs in stmts:
            statements[(step_fn, name, normalise_c(rhs))] = link
            by_name.setdefault((step_fn, name), link)
        by_name[(step_fn, st.target.name)] = link

    return _step_rows(law, False, on_init, on_step)


def fixed_step_rows(law: DiscreteLaw, plan) -> tuple[list[StepRow], dict, dict]:
    """The rows of a fixed-point law: each step with the plan's operations, each found by its
    expression as ``FixedPrinter.rhs`` prints it (the initial values by the states' names)."""
    step_fn = f"{law.prefix}_step"
    pr = fixed.FixedPrinter(plan, law.prefix)
    groups = fixed_op_groups(plan, [(n, role) for _, role, n in step_pairs(law)])

    def on_init(rw, init, link, statements) -> None:
        return None     # printed as raw conversions: found by the state's name only (back_links)

    def on_step(st, role, key, rw, statements, by_name) -> None:
        for op in plan.ops:
            if groups.get(op.target) != key:
                continue
            rw.ops.append(OpRow(f"op-{op.target}", op.target, op.kind, pr.describe(op)))
            name = op.target[:-len("_next")] if op.is_update else op.target
            link = (f"op-{op.target}", f"{st.equation}: {op.target}")
            statements[(step_fn, name, normalise_c(pr.rhs(op)))] = link
            if not op.is_update or op.target == key:
                by_name.setdefault((step_fn, name), link)
        if role == "update" and rw.ops:     # the store writes the state's name: the update's last op
            by_name[(step_fn, rw.target)] = (rw.ops[-1].anchor, f"{st.equation}: {rw.target}")

    return _step_rows(law, True, on_init, on_step)


def back_links(steps: list[StepRow], files: list[CodeFile], init_by_name: bool) -> list[str]:
    """Give every step (and operation) its C lines; returns the steps not traced by their expression
    (``init_by_name``: the initial values are printed so that only their names can find them)."""
    owner: dict[str, tuple[StepRow, OpRow | None]] = {}
    for s in steps:
        owner[s.anchor] = (s, None)
        for o in s.ops:
            owner[o.anchor] = (s, o)
    hows: dict[str, set[str]] = {s.anchor: set() for s in steps}
    for f in files:
        for ln in f.lines:
            if ln.target in owner:
                s, o = owner[ln.target]
                ref = LineRef(f.name, ln.number, ln.anchor)
                s.lines.append(ref)
                if o is not None:
                    o.lines.append(ref)
                hows[s.anchor].add(ln.how)
    untraced = []
    for s in steps:
        s.traced = "expression" if "expression" in hows[s.anchor] else ("name" if "name" in hows[s.anchor] else "")
        # (fixed point: the initial values are printed as raw conversions, found by the state's name)
        if s.traced != "expression" and not (s.role == "init" and init_by_name and s.traced):
            untraced.append(f"{s.target} ({s.role}): " + ("found by its name only" if s.traced else "no C line"))
    return untraced
