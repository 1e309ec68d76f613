"""Test vectors and error bounds of a discrete law: what `verify` and the cmocka golden tests share.

Everything here is about the law itself (no C is built or run): random states and inputs
across the declared ranges with the edge cases of each controller kind, the per-sample float32
error bound of every step, and the raw fixed-point vectors inside the proved ranges.
"""
from __future__ import annotations

import itertools
import math

import numpy as np
import sympy as sp

from .config import Config
from .discretize import DiscreteLaw
from .formats import fixed, float32
from .formats.fixed import INT32_MAX, INT32_MIN, _to_raw
from .reference import Float64Reference
from .sampling import SampleStream
from .transform import model_name, model_states, stored_states

BOUND_FACTOR = 2.0            # float32: covers the second-order terms the first-order bound drops
FIXED_BOUND_SLACK = 1e-9      # relative slack on the (rigorous) fixed-point bound for float64 noise


def float32_bounds(law: DiscreteLaw, state: dict, inputs: dict) -> tuple[dict, dict]:
    """Per-sample error bounds of every local and next state (inputs and state exact in float32)."""
    env = {sp.Symbol(k, real=True): (np.asarray(v, float), np.zeros_like(np.asarray(v, float)))
           for k, v in {**state, **inputs}.items()}
    for st in law.steps:
        env[st.target] = float32.error_bound(st.expr, env)
    nxt = {st.target.name: float32.error_bound(st.expr, env) for st in law.updates}
    return {k.name: v for k, v in env.items()}, nxt


def state_sampling_ranges(law: DiscreteLaw, cfg: Config) -> dict[str, tuple[float, float]]:
    """Where random states are drawn from: wider than the closed loop visits, documented here.

    Positions: the declared y range widened by 10 %; velocities: +/- 4 max|r_dot|; the
    disturbance estimate: +/- 2 g0 (u_max - u_min); the STC integral: +/- g0 (u_max - u_min);
    the PID integral: the command range widened by its own width on both sides.  A state the law
    stores scaled (``DiscreteLaw.scaled_states``: d_bar = d_hat / g0, v_bar = v / g0) is drawn
    over its model state's range divided by the same factor.
    """
    rg = {i.name: i.range for i in law.inputs}
    c = cfg.controller
    span_u = c.u_max - c.u_min
    vmax = max(abs(v) for v in rg["r_dot"])
    ylo, yhi = rg["y"]
    pos = (ylo - 0.1 * (yhi - ylo), yhi + 0.1 * (yhi - ylo))
    g0 = cfg.stc.g0 if law.kind == "stc" else c.g0
    table = {"x1_hat": pos, "y_prev": pos, "x2_hat": (-4 * vmax, 4 * vmax), "x2_f": (-4 * vmax, 4 * vmax),
             "v_f": (-4 * vmax, 4 * vmax), "d_hat": (-2 * g0 * span_u, 2 * g0 * span_u),
             "v": (-g0 * span_u, g0 * span_u), "i_pid": (c.u_min - span_u, c.u_max + span_u)}
    out = {}
    for s in law.states:
        name, scale = model_name(law, s.name)
        lo, hi = table[name]
        out[s.name] = (lo / scale, hi / scale)
    return out


def open_loop_vectors(law: DiscreteLaw, cfg: Config, n: int, seed: int) -> tuple[dict, dict, int]:
    """Random float32 states and inputs, then edge cases; returns (state, inputs, edge count)."""
    rng = SampleStream(seed)
    rg = {i.name: i.range for i in law.inputs}
    c = cfg.controller
    span_u = c.u_max - c.u_min
    inputs = {k: rng.uniform(lo, hi, n) for k, (lo, hi) in rg.items()}
    # drawn in the model's names and units (d_hat, v), stored as the law stores them at the end
    state = {model_name(law, k)[0]: rng.uniform(lo, hi, n) * model_name(law, k)[1]
             for k, (lo, hi) in state_sampling_ranges(law, cfg).items()}
    if law.kind == "eso-stc":
        # Half the vectors are placed in the operating region: the observer error small and the
        # unsaturated command spread over the limits, by solving eq. (23) for d_hat.
        half = np.arange(n) < n // 2
        state["x1_hat"] = np.where(half, inputs["y"] + rng.normal(0.0, 1e-3, n), state["x1_hat"])
        u_target = rng.uniform(c.u_min - 0.2 * span_u, c.u_max + 0.2 * span_u, n)
        state["d_hat"] = np.where(half, _d_hat_for_command(c, state, inputs, u_target), state["d_hat"])
        edges = _edge_cases(c, rg, rng)
    else:
        # Half the vectors near rest at the measured position (small differences, as in a run).
        half = np.arange(n) < n // 2
        if "y_prev" in state:
            state["y_prev"] = np.where(half, inputs["y"] + rng.normal(0.0, 1e-5, n), state["y_prev"])
        edges = _edge_cases_generic(law, cfg, rg, rng)
    m = len(edges["y"])
    for k in inputs:
        inputs[k] = np.concatenate([inputs[k], edges[k]])
    for k in state:
        state[k] = np.concatenate([state[k], edges[k]])
    state = {k: np.asarray(v, dtype=float).astype(np.float32).astype(float)
             for k, v in stored_states(law, state).items()}
    inputs = {k: v.astype(np.float32).astype(float) for k, v in inputs.items()}
    return state, inputs, m


def _edge_cases_generic(law: DiscreteLaw, cfg: Config, rg, rng) -> dict:
    """Rest, input extremes and integral states at and beyond the limits, for the baselines."""
    ranges = state_sampling_ranges(law, cfg)
    rows = []
    ylo, yhi = rg["y"]
    for y in (ylo, 0.5 * (ylo + yhi), yhi):
        for r in (rg["r"][0], y, rg["r"][1]):
            for rd in (rg["r_dot"][0], 0.0, rg["r_dot"][1]):
                for integ in ("lo", "mid", "hi"):
                    row = dict(y=y, r=r, r_dot=rd, r_ddot=float(rng.choice(rg["r_ddot"])))
                    for st in law.states:
                        lo, hi = ranges[st.name]
                        name, scale = model_name(law, st.name)
                        row[name] = y if st.tracks_position else {"lo": lo, "mid": 0.0, "hi": hi}[integ] * scale
                    rows.append(row)
    keys = list(rows[0])
    return {k: np.array([row[k] for row in rows], dtype=float) for k in keys}


def _d_hat_for_command(c, state, inputs, u_target):
    e = inputs["y"] - state["x1_hat"]
    e2 = state["x2_hat"] - inputs["r_dot"]
    s = c.c1 * (inputs["y"] - inputs["r"]) + e2
    ssq = np.sign(s) * np.sqrt(np.abs(s))
    w = c.g0 * u_target + c.c1 * e2 + c.beta2 * e + c.k1 * ssq
    return inputs["r_ddot"] - state["v"] - w


def _edge_cases(c, rg, rng) -> dict:
    rows = []
    ylo, yhi = rg["y"]
    rlo, rhi = rg["r"]
    mid = 0.5 * (ylo + yhi)
    base = dict(y=mid, r=mid, r_dot=0.0, r_ddot=0.0, x1_hat=mid, x2_hat=0.0, d_hat=0.0, v=0.0)
    rows.append(dict(base))                                           # everything at rest
    for rd in (rg["r_dot"][0], 0.0, rg["r_dot"][1]):                   # s = 0 exactly
        rows.append(dict(base, r_dot=rd, x2_hat=rd, d_hat=-c.g0 * 0.5 * (c.u_min + c.u_max)))
    for ds in (1e-7, -1e-7, 1e-3, -1e-3):                              # s just off zero
        rows.append(dict(base, x2_hat=ds))
    for dh in (-1e4, -1e3, 1e3, 1e4):                                  # saturation on both sides
        for vv in (-500.0, 0.0, 500.0):
            rows.append(dict(base, d_hat=dh, v=vv))
    for y, r in ((ylo, rhi), (yhi, rlo), (ylo, rlo), (yhi, rhi)):      # large errors
        for x1 in (ylo, yhi):
            rows.append(dict(base, y=y, r=r, x1_hat=x1, r_ddot=rg["r_ddot"][1]))
            rows.append(dict(base, y=y, r=r, x1_hat=x1, r_ddot=rg["r_ddot"][0]))
    for lim in (c.u_min, c.u_max):                                     # at the limits exactly
        for off in (-1e-4, 0.0, 1e-4):
            rows.append(dict(base, d_hat=-c.g0 * (lim + off)))
    for k in range(64):                                                # random s = 0 cases
        y = float(np.float32(rng.uniform(ylo, yhi)))
        rd = float(np.float32(rng.uniform(*rg["r_dot"])))
        rows.append(dict(base, y=y, r=y, r_dot=rd, x2_hat=rd, x1_hat=y + rng.normal(0, 1e-4),
                         d_hat=rng.uniform(-600, 600), v=rng.uniform(-300, 300)))
    return {k: np.array([row[k] for row in rows], dtype=float) for k in base}



def fixed_vectors(plan, cfg: Config, n: int, seed: int):
    """Raw int32 states inside their proved ranges, inputs across (and 10 % beyond) the declared ones."""
    rng = SampleStream(seed)
    state = {k: rng.uniform(plan.ranges[k].lo, plan.ranges[k].hi, n) for k in plan.states}
    inputs = {}
    for k in plan.inputs:
        lo, hi = plan.ranges[k].lo, plan.ranges[k].hi
        pad = 0.1 * (hi - lo)
        inputs[k] = rng.uniform(lo - pad, hi + pad, n)
    if plan.law.kind == "eso-stc":   # half in the operating region, as for float32
        half = np.arange(n) < n // 2
        state["x1_hat"] = np.where(half, np.clip(inputs["y"] + rng.normal(0, 1e-3, n), plan.ranges["x1_hat"].lo,
                                                 plan.ranges["x1_hat"].hi), state["x1_hat"])
        c = cfg.controller
        u_t = rng.uniform(c.u_min - 1.0, c.u_max + 1.0, n)
        # solved in the model's names (d_hat, v), stored as the law stores d_hat (d_bar = d_hat / g0)
        sd, g = next(((st, gg) for st, name, gg in plan.law.scaled_states if name == "d_hat"), ("d_hat", 1.0))
        d = _d_hat_for_command(c, model_states(plan.law, state), {k: np.clip(v, plan.ranges[k].lo, plan.ranges[k].hi)
                                                                 for k, v in inputs.items()}, u_t) / g
        state[sd] = np.where(half & (d > plan.ranges[sd].lo) & (d < plan.ranges[sd].hi), d, state[sd])
        zero = np.arange(n) % 50 == 0          # s = 0 exactly: y = r and x2_hat = r_dot
        inputs["r"] = np.where(zero, inputs["y"], inputs["r"])
    raw_state = {k: np.array([plan.raw(k, x) for x in v], dtype=np.int64) for k, v in state.items()}
    raw_in = {k: np.clip(np.array([plan.raw(k, x) for x in v], dtype=np.int64), -(2**31 - 1), 2**31 - 1)
              for k, v in inputs.items()}
    if plan.law.kind == "eso-stc":
        fx, fr = plan.frac["x2_hat"], plan.frac["r_dot"]
        zero = np.arange(n) % 50 == 0
        # r_dot = x2_hat: inside x2_hat's proved range too (in r_dot's format), so the state stays there
        x2 = plan.ranges["x2_hat"]
        rd = np.clip(raw_in["r_dot"], max(-(2 ** min(30, fx)), math.ceil(x2.lo * 2.0 ** fr)),
                     min(2 ** min(30, fx), math.floor(x2.hi * 2.0 ** fr)))
        common = (rd >> max(0, fr - fx)) << max(0, fr - fx) if fr > fx else rd
        raw_in["r_dot"] = np.where(zero, common, raw_in["r_dot"])
        raw_state["x2_hat"] = np.where(zero, common * 2 ** (fx - fr) if fx >= fr else common >> (fr - fx),
                                       raw_state["x2_hat"])
    return raw_state, raw_in


# ----------------------------------------------------------------------------- golden vectors
# of the cmocka test files (codegen.ctests): the float64 reference's expectations with tolerances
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
        return _to_raw(iv.lo, plan.frac[k]), _to_raw(iv.hi, plan.frac[k])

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
