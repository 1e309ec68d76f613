"""The report's tables: per variable its number format, range and error bound; the folded constants; the
verify result; the MISRA summary with its deviations; object sizes per target; the firmware's
flash, RAM and worst-case stack."""
from __future__ import annotations

import tempfile
from collections import Counter
from pathlib import Path

import numpy as np
import sympy as sp

from codegen import model
from codegen.boards import BOARDS
from codegen.config import Config
from codegen.discretize import DiscreteLaw
from codegen.emit import GeneratedFile
from codegen.errors import EsostcError
from codegen.formats import fixed, float32
from codegen.vectors import BOUND_FACTOR, fixed_vectors, float32_bounds, open_loop_vectors, state_sampling_ranges
from host_sim.checks import misra
from host_sim.checks.verify import verify_config
from host_sim.firmware import image as firmware_image
from host_sim.toolchain.cross import build_sizes

from .records import (
    REPORT_KIND,
    CheckRow,
    ConstantRow,
    DeviationRow,
    FirmwareRow,
    MisraInfo,
    SizeRow,
    Variable,
    VerifyInfo,
)
from .tracing import slug

SIZE_TARGETS = {"float32": ("cortex-m4f",), "fixed": ("cortex-m4f", "cortex-m0plus")}


# ----------------------------------------------------------------------------- numbers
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


def constant_rows(law: DiscreteLaw, plan) -> list[ConstantRow]:
    out = []
    for c in law.constants:
        f = float32.to_float32(c.value)
        out.append(ConstantRow(f"const-{slug(c.name)}", c.name, f"{c.value:.17g}", float32.literal(c.value),
                               abs(f - c.value) / abs(c.value) if c.value else 0.0, c.meaning))
    if plan is not None:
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


# ----------------------------------------------------------------------------- tools
def verify_info(cfg: Config) -> VerifyInfo:
    try:
        res, _ = verify_config(cfg, REPORT_KIND)
    except EsostcError as exc:
        return VerifyInfo(False, [], [], str(exc))
    return VerifyInfo(res.passed, [CheckRow(c.name, float(c.value), float(c.limit), bool(c.ok), c.note)
                                   for c in res.checks], list(res.lines))


def _deviation_table(path: Path | None = None) -> list[tuple[str, str, str, str]]:
    """The rows of misra/deviations.md (``path``: by default the shipped one)."""
    path = misra.deviations_file() if path is None else path
    rows = []
    try:
        text = path.read_text(encoding="utf-8")
    except OSError:
        return rows
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and len(cells) == 4 and cells[0] != "Rule" and not cells[0].startswith("-"):
            rows.append(tuple(cells))
    return rows


def misra_info(cfg: Config) -> MisraInfo:
    try:
        rep = misra.check(cfg)
        lines = misra.summary(rep)
    except EsostcError as exc:
        return MisraInfo(True, f"MISRA check failed: {exc}", ok=False)
    sups = misra.load_suppressions()
    table = _deviation_table()
    matched = Counter(str(s) for _, s in rep.justified)
    devs = []
    for i, s in enumerate(sups):
        rule, cat, where, why = table[i] if len(table) == len(sups) else (s.id, "", s.file, "")
        devs.append(DeviationRow(rule, cat, where, why, str(s), matched[str(s)]))
    return MisraInfo(True, "", rep.ok, lines, devs,
                     [f"{f.where()}: {f.id} {f.message}" for f in rep.unjustified], len(rep.findings),
                     len(rep.justified))


def size_rows(files: list[GeneratedFile], fmt: str) -> tuple[list[SizeRow], list[str]]:
    rows, errors = [], []
    with tempfile.TemporaryDirectory(prefix="esostc-report-sizes-") as tmp:
        for f in files:
            (Path(tmp) / f.name).write_text(f.text, encoding="utf-8", newline="\n")
        for target in SIZE_TARGETS[fmt]:
            try:
                rows += [SizeRow(target, o.source, o.text, o.data, o.bss) for o in build_sizes(Path(tmp), target)]
            except EsostcError as exc:
                errors.append(f"{target}: {exc}")
    return rows, errors


def firmware_row(cfg: Config, target: str) -> FirmwareRow:
    with tempfile.TemporaryDirectory(prefix="esostc-report-fw-") as tmp:
        res = firmware_image.build(cfg, target, Path(tmp) / "fw")
    st, sz = res.stack, res.size
    return FirmwareRow(target, BOARDS[target].board, int(sz["flash"]), int(sz["flash_size"]), int(sz["ram"]),
                       int(sz["ram_size"]), int(st["total"]), int(st["call_chain"]), int(st["exception_frame"]),
                       str(st.get("frame_note", "")), [tuple(p) for p in st["path"]])
