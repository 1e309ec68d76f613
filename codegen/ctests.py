"""cmocka test file of a generated controller, with golden vectors of the float64 reference.

``render_tests(cfg, lowered)`` returns ``<prefix>_test.c``: ``GOLDEN_RANDOM`` random vectors drawn
like the open loop of ``esostc verify`` (``codegen.vectors.open_loop_vectors``, fixed seed
``GOLDEN_SEED``) plus that function's edge cases.  For each vector the state before the step,
the inputs, the reference's command and next state and a tolerance per value are printed as
binary32 literals.  The tolerance is ``BOUND_FACTOR`` times the float32 error bound of that
sample (``codegen.vectors.float32_bounds``, the bound ``esostc verify`` uses) plus the
rounding of the float64 expected value to binary32 (the printed literal is that rounding),
rounded up to binary32.  The file carries the same provenance block as the controller files
(rendered by ``codegen.emit``'s template environment, provenance template and content hash).
The vectors are drawn by ``codegen.vectors`` and assembled here, where each number format's
template context is built (``TEST_FILES``, by the format's name); the format names the template.

A fixed-point controller (``number_format = "fixed"``, e.g. ``--target cortex-m0plus``) gets raw
int32 vectors instead (``fixed_golden_vectors``): ``GOLDEN_RANDOM`` drawn like the fixed-point
open loop of ``esostc verify`` (``codegen.vectors.fixed_vectors``: states inside their proved
ranges, inputs across and 10 % beyond the declared ones) plus edge cases (inputs at INT32_MIN,
INT32_MAX and the declared-range corners; states at the corners of their proved ranges). Each
vector carries two expectations per output and next state:

* the float64 reference (``Float64Reference`` of ``plan.law``, from the real values the raw ones
  stand for) converted to raw (rounded to nearest) with a tolerance in raw LSBs: the per-sample
  bound ``fixed.error_bound`` (times ``1 + FIXED_BOUND_SLACK``, as ``esostc verify``) in LSBs plus
  half an LSB for the rounding of the expected value, rounded up;
* the plan's bit-exact integer model ``fixed.emulate``: the C must equal it exactly.
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from . import emit, model
from .config import Config
from .discretize import DiscreteLaw
from .formats import FIXED, FLOAT32, Lowered, fixed, float32
from .formats.fixed import INT32_MAX, INT32_MIN, to_raw
from .reference import Float64Reference
from .vectors import BOUND_FACTOR, FIXED_BOUND_SLACK, fixed_vectors, float32_bounds, open_loop_vectors

# the golden vectors of the test files: the float64 reference's expectations with tolerances
GOLDEN_RANDOM = 192
GOLDEN_SEED = 20210335
# test_init / test_first_command_is_u0: y0 in the middle of the declared y range and a held
# pressure u0 at this fraction of [u_min, u_max] (pi/16: 1.18 bar for 0..6 bar, near the paper's
# holding pressure, and no round binary number)
INIT_U0_FRACTION = math.pi / 16.0
INIT_FIXED_TOL_LSB = 2     # fixed point: |init - reference| per state and |first u - u0|, raw LSBs
INIT_FLOAT32_TOL = 1e-6    # float32: |first u - u0|, bar (a few binary32 roundings of ~1 bar)


def _up32(x: np.ndarray) -> np.ndarray:
    """Round non-negative float64 values up to binary32 (never below the float64 value)."""
    f = x.astype(np.float32)
    low = f.astype(float) < x
    f[low] = np.nextafter(f[low], np.float32(np.inf))
    return f.astype(float)


def golden_vectors(cfg: Config, law: DiscreteLaw, n: int = GOLDEN_RANDOM, seed: int = GOLDEN_SEED):
    """(columns, rows of float values, random count, edge count) for the test file."""
    state, inputs, m = open_loop_vectors(law, cfg, n, seed)
    u_ref, nxt_ref, _ = Float64Reference(law).step(state, inputs)
    env, nxt_bound = float32_bounds(law, state, inputs)
    states = [s.name for s in law.states]
    ins = [i.name for i in law.inputs]

    def tol(ref, bound):
        ref = np.asarray(ref, float)
        rep = np.abs(ref - ref.astype(np.float32).astype(float))
        return _up32(BOUND_FACTOR * np.asarray(bound, float) + rep)

    cols = [(k, state[k]) for k in states] + [(k, inputs[k]) for k in ins]
    cols += [("u", u_ref), ("u_tol", tol(u_ref, env[law.output.name][1]))]
    for k in states:
        cols += [(f"next_{k}", nxt_ref[k]), (f"tol_{k}", tol(nxt_ref[k], nxt_bound[k][1]))]
    n_all = len(inputs["y"])
    arrays = [np.broadcast_to(np.asarray(v, float), (n_all,)) for _, v in cols]
    rows = [[float(a[i]) for a in arrays] for i in range(n_all)]
    return [c for c, _ in cols], rows, n, m


def _edgefixed_vectors(plan):
    """Edge cases of raw inputs and states: (raw_state, raw_inputs) dicts of int lists."""
    ins, sts = list(plan.inputs), list(plan.states)

    def bounds(k):
        iv = plan.ranges[k]
        return to_raw(iv.lo, plan.frac[k]), to_raw(iv.hi, plan.frac[k])

    def mid(k):
        lo, hi = bounds(k)
        return (lo + hi) // 2

    rows = []
    # every corner of the declared input ranges, states at the middle of their proved ranges
    for corner in itertools.product((0, 1), repeat=len(ins)):
        rows.append(({k: mid(k) for k in sts}, {k: bounds(k)[c] for k, c in zip(ins, corner)}))
    # every corner of the proved state ranges, inputs at the middle of the declared ones
    for corner in itertools.product((0, 1), repeat=len(sts)):
        rows.append(({k: bounds(k)[c] for k, c in zip(sts, corner)}, {k: mid(k) for k in ins}))
    # inputs at the int32 extremes (limited on entry), states at their corners alternately
    for j, ext in enumerate((INT32_MIN, INT32_MAX, INT32_MIN + 1, INT32_MAX - 1)):
        for i, k in enumerate(ins + ["all"]):
            raw_in = {n: (ext if (n == k or k == "all") else mid(n)) for n in ins}
            rows.append(({s: bounds(s)[(i + j + q) % 2] for q, s in enumerate(sts)}, raw_in))
    # zero everywhere (s = 0 exactly for the sliding laws)
    rows.append(({k: 0 for k in sts}, {k: 0 for k in ins}))
    return ({k: [r[0][k] for r in rows] for k in sts}, {k: [r[1][k] for r in rows] for k in ins})


def fixed_golden_vectors(cfg: Config, plan, n: int = GOLDEN_RANDOM, seed: int = GOLDEN_SEED):
    """(columns, rows of int values, random count, edge count) for a fixed-point test file.

    Columns: states and inputs (raw int32), then ``u``, ``u_tol`` (reference, raw LSB
    tolerance), ``u_exact`` (bit-exact model), and per state ``next_<s>``, ``tol_<s>``,
    ``exact_<s>``.
    """
    rs, ri = fixed_vectors(plan, cfg, n, seed)
    es, ei = _edgefixed_vectors(plan)
    m = len(next(iter(es.values())))
    raw_state = {k: [int(x) for x in rs[k]] + es[k] for k in plan.states}
    raw_in = {k: [int(x) for x in ri[k]] + ei[k] for k in plan.inputs}
    n_all = n + m
    real = lambda raw, k: np.asarray(raw, dtype=float) * 2.0 ** -plan.frac[k]  # noqa: E731
    state_real = {k: real(v, k) for k, v in raw_state.items()}
    in_real = {k: real(v, k) for k, v in raw_in.items()}
    u_ref, nxt_ref, _ = Float64Reference(plan.law).step(state_real, in_real)
    env = fixed.error_bound(plan, state_real, in_real)
    exact = [fixed.emulate(plan, {k: raw_state[k][i] for k in plan.states},
                           {k: raw_in[k][i] for k in plan.inputs}) for i in range(n_all)]

    def expect(ref, bound, f):
        ref = np.broadcast_to(np.asarray(ref, float), (n_all,))
        bound = np.broadcast_to(np.asarray(bound, float), (n_all,))
        want = [int(round(x * 2.0 ** f)) for x in ref]
        tol = [int(math.ceil(b * (1.0 + FIXED_BOUND_SLACK) * 2.0 ** f + 0.5)) for b in bound]
        return want, tol

    def frac_of(name):
        return plan.frac.get(name, plan.frac[name.replace("_next", "")])

    cols = [(k, raw_state[k]) for k in plan.states] + [(k, raw_in[k]) for k in plan.inputs]
    want, tol = expect(u_ref, env[plan.output][1], plan.frac[plan.output])
    cols += [("u", want), ("u_tol", tol), ("u_exact", [e[0] for e in exact])]
    for k in plan.states:
        f = frac_of(k + "_next")
        if f != plan.frac[k]:
            raise AssertionError(f"{k}: next-state format Q{f} differs from the state's Q{plan.frac[k]}")
        want, tol = expect(nxt_ref[k], env[k + "_next"][1], f)
        cols += [(f"next_{k}", want), (f"tol_{k}", tol), (f"exact_{k}", [e[1][k] for e in exact])]
    rows = [[int(c[1][i]) for c in cols] for i in range(n_all)]
    return [c for c, _ in cols], rows, n, m


def _float32_test_context(cfg: Config, lowered: Lowered) -> dict:
    """The float32 test template's context: binary32 golden vectors with tolerances and the
    init checks."""
    law = lowered.law
    columns, rows, n, m = golden_vectors(cfg, law)
    y_lo, y_hi = dict((i.name, i.range) for i in law.inputs)["y"]
    y0 = float32.to_float32(0.5 * (y_lo + y_hi))
    u0 = float32.to_float32(law.u_min + INIT_U0_FRACTION * (law.u_max - law.u_min))
    ref = Float64Reference(law).initial_state(y0, u0)
    init_checks = []
    for s in law.states:
        want = float(ref[s.name])
        # exact where init copies y0 or sets a constant; else one binary32 product (a few ulp)
        tol = 0.0 if s.init.is_Number or s.init == model.y0 else 4.0 * float(np.spacing(np.float32(abs(want))))
        init_checks.append({"name": s.name, "value": "y0" if s.init == model.y0 else float32.literal(want),
                            "tol": float32.literal(tol) if tol else ""})
    return {
        "prefix": law.prefix,
        "PREFIX": law.prefix.upper(),
        "header": f"{law.prefix}.h",
        "test_file": f"{law.prefix}_test.c",
        "c_type": FLOAT32.c_type,
        "states": [s.name for s in law.states],
        "inputs": [i.name for i in law.inputs],
        "columns": ", ".join(columns),
        "rows": [", ".join(float32.literal(v) for v in row) for row in rows],
        "n_vectors": len(rows), "n_random": n, "n_edge": m, "seed": GOLDEN_SEED,
        "bound_factor": f"{BOUND_FACTOR:g}",
        "y0": float32.literal(y0), "u0": float32.literal(u0), "u0_tol": float32.literal(INIT_FLOAT32_TOL),
        "init_checks": init_checks,
    }


def _fixed_test_context(cfg: Config, lowered: Lowered) -> dict:
    """The fixed-point test template's context: raw int32 golden vectors with the reference's
    and the bit-exact model's expectations, the init checks and the first command."""
    law, plan = lowered.law, lowered.plan
    columns, rows, n, m = fixed_golden_vectors(cfg, plan)
    wide = {"u", "u_tol"} | {f"{p}_{k}" for k in plan.states for p in ("next", "tol")}
    y0_real = 0.5 * (plan.ranges["y"].lo + plan.ranges["y"].hi)
    y0_raw = plan.raw("y", y0_real)
    u0_real = law.u_min + INIT_U0_FRACTION * (law.u_max - law.u_min)
    u0_raw = plan.raw(plan.output, u0_real)
    exact = fixed.emulate_init(plan, y0_raw, u0_raw)
    ref = Float64Reference(law).initial_state(y0_raw * 2.0 ** -plan.frac["y"],
                                              u0_raw * 2.0 ** -plan.frac[plan.output])
    init_checks = []
    for s in law.states:
        want = plan.raw(s.name, float(ref[s.name]))
        if abs(exact[s.name] - want) > INIT_FIXED_TOL_LSB:
            raise AssertionError(f"{law.prefix}_init: the bit-exact {s.name} {exact[s.name]} is not within "
                                 f"{INIT_FIXED_TOL_LSB} LSB of the reference {want}")
        init_checks.append({"name": s.name, "value": fixed.int32_literal(want), "tol": INIT_FIXED_TOL_LSB,
                            "exact": fixed.int32_literal(exact[s.name])})
    # first step from there at rest on the reference: r = y0 (in r's format), r_dot = r_ddot = 0
    first_in = {"y": y0_raw, "r": plan.raw("r", y0_raw * 2.0 ** -plan.frac["y"]), "r_dot": 0, "r_ddot": 0}
    u_first = fixed.emulate(plan, exact, first_in)[0]
    if abs(u_first - u0_raw) > INIT_FIXED_TOL_LSB:
        raise AssertionError(f"{law.prefix}: the first command {u_first} is not within {INIT_FIXED_TOL_LSB} "
                             f"LSB of u0 {u0_raw}")
    return {
        "prefix": law.prefix,
        "PREFIX": law.prefix.upper(),
        "header": f"{law.prefix}.h",
        "test_file": f"{law.prefix}_test.c",
        "states": list(plan.states),
        "inputs": list(plan.inputs),
        "formats": [{"name": k, "q": fixed.q_name(plan.frac[k]), "lo": f"{plan.ranges[k].lo:g}",
                     "hi": f"{plan.ranges[k].hi:g}"}
                    for k in list(plan.states) + list(plan.inputs) + [plan.output]],
        "columns": ", ".join(columns),
        "rows": [", ".join((fixed.int64_literal if c in wide else fixed.int32_literal)(v) for c, v in zip(columns, row))
                 for row in rows],
        "n_vectors": len(rows), "n_random": n, "n_edge": m, "seed": GOLDEN_SEED,
        "slack": f"{FIXED_BOUND_SLACK:g}",
        "y0": fixed.int32_literal(y0_raw), "y0_real": f"{y0_real:g}",
        "u0": fixed.int32_literal(u0_raw), "u0_real": f"{u0_real:g}",
        "init_checks": init_checks, "init_tol": INIT_FIXED_TOL_LSB,
        "first_inputs": [fixed.int32_literal(first_in[i]) for i in plan.inputs],
        "u_first": fixed.int32_literal(u_first),
        "state_limits": [{"name": k,
                          "lo": fixed.int32_literal(max(INT32_MIN + 1, math.floor(plan.ranges[k].lo / plan.lsb(k)))),
                          "hi": fixed.int32_literal(min(INT32_MAX, math.ceil(plan.ranges[k].hi / plan.lsb(k))))}
                         for k in plan.states],
    }


# each number format's test file: (the title's tail, the template's context), by the format's name
TEST_FILES = {
    FLOAT32.name: ("cmocka test against float64 golden vectors", _float32_test_context),
    FIXED.name: ("cmocka test against float64 golden vectors and the bit-exact model", _fixed_test_context),
}


def render_tests(cfg: Config, lowered: Lowered) -> emit.GeneratedFile:
    """The cmocka test file ``<prefix>_test.c`` of one generated controller (``lowered``: a
    ``pipeline.Rendered``).  A fixed-point one gets raw int32 vectors with two expectations each
    (module docstring).
    """
    law, fmt = lowered.law, lowered.fmt
    title, context = TEST_FILES[fmt.name]
    ctx = context(cfg, lowered)
    name = f"{law.prefix}_test.c"
    env = emit.environment()
    body = env.get_template(fmt.templates.test).render(ctx)
    return emit.sealed_file(env, name, f"{law.title}: {title}", law, fmt.name, law.method_note, body)
