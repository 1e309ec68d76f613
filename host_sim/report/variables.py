"""The report's number tables: per variable its number format, range and error bound over the verify
vectors (float32: ``float32_variables``; fixed point: ``fixed_variables``), and the folded constants
(the fixed-point multipliers: ``fixed_constant_rows``).

``format_rows(host_format(lowered), lowered, cfg)`` gives a controller's tables and step rows in its
number format: one implementation registered per host-side format adapter (``host_sim.formats``).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import singledispatch

import numpy as np
import sympy as sp

from codegen import model
from codegen.config import Config
from codegen.discretize import DiscreteLaw
from codegen.formats import Lowered, fixed, float32
from codegen.vectors import BOUND_FACTOR, fixed_vectors, float32_bounds, open_loop_vectors, state_sampling_ranges
from host_sim.formats import FixedHost, Float32Host, HostFormat

from .records import ConstantRow, StepRow, Variable
from .tracing import fixed_step_rows, float32_step_rows, slug


@dataclass
class FormatRows:
    """What the report shows of a controller in its number format."""

    variables: list[Variable]
    bound_note: str                # under the variables: what the error bounds are
    constants: list[ConstantRow]   # the format's own, after the law's
    steps: list[StepRow]
    statements: dict               # what ``tracing.trace_file`` looks for (``tracing._step_rows``)
    by_name: dict
    init_by_name: bool             # ``<prefix>_init``'s values are found by their names only


@singledispatch
def format_rows(host: HostFormat, lowered: Lowered, cfg: Config) -> FormatRows:
    raise NotImplementedError(f"the report has no tables for the {host.name} format")


@format_rows.register
def _float32_rows(host: Float32Host, lowered: Lowered, cfg: Config) -> FormatRows:
    variables, note = float32_variables(lowered.law, cfg)
    return FormatRows(variables, note, [], *float32_step_rows(lowered.law), init_by_name=False)


@format_rows.register
def _fixed_rows(host: FixedHost, lowered: Lowered, cfg: Config) -> FormatRows:
    variables, note = fixed_variables(lowered.plan, cfg)
    return FormatRows(variables, note, fixed_constant_rows(lowered.plan), *fixed_step_rows(lowered.law, lowered.plan),
                      init_by_name=True)


def _flip_mask(names_kinds: list[tuple[str, str]], env: dict, n: int) -> np.ndarray:
    flips = np.zeros(n, dtype=bool)
    for name, kind in names_kinds:
        if kind in ("sign", "gate") and name in env:
            flips |= np.asarray(env[name][1]) * np.ones(n) >= 1.0
    return flips


def _maxes(err, flips: np.ndarray) -> tuple[float, float]:
    e = np.asarray(err, dtype=float) * np.ones(len(flips))
    smooth = e[~flips]
    return float(np.max(e)), float(np.max(smooth)) if smooth.size else float("nan")


def float32_variables(law: DiscreteLaw, cfg: Config) -> tuple[list[Variable], str]:
    n = cfg.verify.vectors
    state, inputs, m = open_loop_vectors(law, cfg, n, cfg.verify.seed)
    env, nxt = float32_bounds(law, state, inputs)
    total = n + m
    kinds = [(st.target.name, "sign" if isinstance(st.expr, sp.sign) else
              "gate" if isinstance(st.expr, model.IntegralGate) else "lin") for st in law.steps]
    flips = _flip_mask(kinds, env, total)
    sampling = state_sampling_ranges(law, cfg)
    out = []
    for i in law.inputs:
        out.append(Variable(i.name, f"var-{i.name}", "input", i.unit, "binary32", None, i.range[0], i.range[1],
                            "declared", 0.0, 0.0, description=i.description))
    for s in law.states:
        lo, hi = sampling[s.name]
        out.append(Variable(s.name, f"var-{s.name}", "state", s.unit, "binary32", None, lo, hi, "sampled",
                            0.0, 0.0, init=str(s.init), init_equation=getattr(s, "init_equation", ""),
                            description=s.description))
    for st in law.steps:
        v, e = env[st.target.name]
        v = np.asarray(v, dtype=float) * np.ones(total)
        b, bs = _maxes(e, flips)
        out.append(Variable(st.target.name, f"var-{st.target.name}", "local", "", "binary32", None,
                            float(np.nanmin(v)), float(np.nanmax(v)), "sampled", b, bs, description=st.comment))
    for st in law.updates:
        v, e = nxt[st.target.name]
        v = np.asarray(v, dtype=float) * np.ones(total)
        b, bs = _maxes(e, flips)
        out.append(Variable(f"{st.target.name}_next", f"var-{st.target.name}_next", "next state", "", "binary32",
                            None, float(np.nanmin(v)), float(np.nanmax(v)), "sampled", b, bs,
                            description=st.comment))
    note = (f"float32: first-order bound of |float32 C - float64 reference| per step (codegen.formats.float32), "
            f"largest over the {n} random + {m} edge-case verify vectors (verify allows {BOUND_FACTOR:g} times it). "
            "float32 has no proved ranges: inputs are the declared [ranges], states the sampling ranges of the "
            "verify vectors, locals the values the float64 reference takes on them.")
    return out, note


def fixed_variables(plan, cfg: Config) -> tuple[list[Variable], str]:
    law = plan.law
    n = cfg.verify.vectors
    raw_state, raw_in = fixed_vectors(plan, cfg, n, cfg.verify.seed)
    st_real = {k: np.asarray(v, dtype=float) * 2.0 ** -plan.frac[k] for k, v in raw_state.items()}
    in_real = {k: np.asarray(v, dtype=float) * 2.0 ** -plan.frac[k] for k, v in raw_in.items()}
    env = fixed.error_bound(plan, st_real, in_real)
    flips = _flip_mask([(op.target, op.kind) for op in plan.ops], env, n)
    units = {i.name: i.unit for i in law.inputs} | {s.name: s.unit for s in law.states}
    specs = {s.name: s for s in law.states}
    descr = {i.name: i.description for i in law.inputs} | {s.name: s.description for s in law.states}
    step_names = {st.target.name for st in law.steps}
    out = []
    for name in list(plan.inputs) + list(plan.states) + [op.target for op in plan.ops]:
        f = plan.frac[name]
        iv = plan.ranges[name]
        if name in plan.inputs:
            role, b, bs = "input", 0.0, 0.0
        elif name in plan.states:
            role, b, bs = "state", 0.0, 0.0
        else:
            role = ("next state" if name.endswith("_next") else "local" if name in step_names else "temporary")
            b, bs = _maxes(env[name][1], flips)
        op = next((o for o in plan.ops if o.target == name), None)
        s = specs.get(name)
        out.append(Variable(name, f"var-{name}", role, units.get(name, ""), fixed.q_name(f), 2.0 ** -f, iv.lo,
                            iv.hi, "declared" if role == "input" else "proved", b, bs,
                            init=str(s.init) if s else "", init_equation=getattr(s, "init_equation", "") if s else "",
                            description=descr.get(name, op.comment if op else "")))
    note = (f"fixed point: rigorous bound of |fixed C - float64 reference| per step from the plan "
            f"(codegen.formats.fixed.error_bound: constant rounding, half an LSB per rounding, the square root), "
            f"largest over {n} verify vectors inside the proved ranges. Ranges are proved by interval arithmetic "
            "through the lowered step (inputs: the declared [ranges], limited on entry; states: the closed-loop "
            "ranges widened, limited on entry to every step).")
    return out, note


def constant_rows(law: DiscreteLaw) -> list[ConstantRow]:
    """The law's folded constants as binary32 literals (every format's C states them)."""
    out = []
    for c in law.constants:
        f = float32.to_float32(c.value)
        out.append(ConstantRow(f"const-{slug(c.name)}", c.name, f"{c.value:.17g}", float32.literal(c.value),
                               abs(f - c.value) / abs(c.value) if c.value else 0.0, c.meaning))
    return out


def fixed_constant_rows(plan) -> list[ConstantRow]:
    """The fixed-point sums' partial-product multipliers, as the C's products apply them."""
    out = []
    for op in plan.ops:
        for i, t in enumerate(op.terms):
            if len(t.factors) != 1 or abs(t.coef) == 1.0:
                continue
            shift = op.acc_frac - plan.frac[t.factors[0]]
            c_q = t.sign * t.scale() * 2.0 ** -shift       # the constant as the C's products apply it
            out.append(ConstantRow(f"const-{slug(op.target)}-{i}", f"{op.target}: {t.coef:.6g} * {t.factors[0]}",
                                   f"{t.coef:.17g}",
                                   f"{t.form} {', '.join(map(str, t.k))} (pre-shift {t.pre}; acc "
                                   f"{fixed.q_name(op.acc_frac)})",
                                   abs(c_q - t.coef) / abs(t.coef), "partial-product multipliers of the "
                                   "fixed-point sum"))
    return out
