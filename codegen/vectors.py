"""Test vectors and error bounds of a discrete law: what `verify` and the cmocka golden tests share.

Everything here is about the law itself (no C is built or run): random states and inputs
across the declared ranges with the edge cases of each controller kind, the per-sample float32
error bound of every step, and the raw fixed-point vectors inside the proved ranges.  The golden
vectors of the cmocka test files are assembled from these in ``codegen.ctests``.
"""
from __future__ import annotations

import math

import numpy as np
import sympy as sp

from .config import Config
from .discretize import DiscreteLaw
from .formats import float32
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
