"""The checks ``esostc verify`` makes of the generated C of each number format, against the float64
reference of the same law (which format runs which: ``host_sim.formats``).

float32:
(a) open loop: random states and inputs across the declared ranges plus edge cases; one C step and
    one reference step from the same float32 state; every output and next state must lie within
    the float32 error bound of ``codegen.formats.float32.error_bound`` (times ``BOUND_FACTOR``,
    which covers the second-order terms the first-order bound drops);
(b) closed loop on the nominal plant following the paper's reference: the same per-step check
    along the C's own trajectory ("shadow" reference), and an independent float64 closed loop
    whose tracking metrics must agree with the C's within ``METRIC_RTOL`` (relative) plus one
    sensor quantum (absolute).
fixed point: the same from raw values against the plan's error bound, the C bit-exactly against
the plan's integer model, and the closed loop's Error_a within ``FIXED_METRIC_RTOL`` of the float32
build's.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from codegen.config import Config
from codegen.discretize import DiscreteLaw
from codegen.formats import Lowered, fixed
from codegen.pipeline import as_float32
from codegen.reference import Float64Reference
from codegen.vectors import BOUND_FACTOR, FIXED_BOUND_SLACK, fixed_vectors, float32_bounds, open_loop_vectors
from host_sim.loop.simulate import LoopModule, Run, run_reference, tracking_errors

METRIC_RTOL = 0.02


@dataclass
class Check:
    name: str
    value: float
    limit: float
    ok: bool
    note: str = ""


@dataclass
class VerifyResult:
    checks: list[Check] = field(default_factory=list)
    lines: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(c.ok for c in self.checks)


# ----------------------------------------------------------------------------- C stepping
class CController:
    """Thin wrapper around the cffi module of one generated controller."""

    def __init__(self, module, law: DiscreteLaw):
        self.module = module
        self.ffi, self.lib = module.ffi, module.lib
        self.prefix = law.prefix
        self.state_names = [s.name for s in law.states]
        self._step = getattr(self.lib, f"{law.prefix}_step")
        self._init = getattr(self.lib, f"{law.prefix}_init")
        self.st = self.ffi.new(f"{law.prefix}_state_t *")

    def init(self, y0: float, u0: float) -> None:
        """``<prefix>_init(st, y0, u0)``: at rest at y0, the muscle held by the pressure u0."""
        self._init(self.st, y0, u0)

    def get_state(self) -> dict:
        return {n: getattr(self.st, n) for n in self.state_names}

    def set_state(self, values: dict) -> None:
        for n in self.state_names:
            setattr(self.st, n, float(values[n]))

    def step(self, y: float, r: float, r_dot: float, r_ddot: float) -> float:
        return self._step(self.st, y, r, r_dot, r_ddot)

    def step_batch(self, state: dict, inputs: dict) -> tuple[np.ndarray, dict]:
        n = len(inputs["y"])
        u = np.empty(n)
        nxt = {k: np.empty(n) for k in self.state_names}
        cols = [np.asarray(state[k], dtype=np.float32).tolist() for k in self.state_names]
        ins = [np.asarray(inputs[k], dtype=np.float32).tolist() for k in ("y", "r", "r_dot", "r_ddot")]
        st, step = self.st, self._step
        for i in range(n):
            for k, col in zip(self.state_names, cols):
                setattr(st, k, col[i])
            u[i] = step(st, ins[0][i], ins[1][i], ins[2][i], ins[3][i])
            for k in self.state_names:
                nxt[k][i] = getattr(st, k)
        return u, nxt


def _compare(name: str, c_val: np.ndarray, ref: np.ndarray, bound: np.ndarray, res: VerifyResult,
             prefix: str) -> None:
    tol = BOUND_FACTOR * bound
    err = np.abs(c_val - ref)
    bad = ~(err <= tol)
    # relative to |ref|, floored at 0.1 % of the largest |ref| so values near 0 do not dominate
    rel = err / np.maximum(np.abs(ref), 1e-3 * max(float(np.max(np.abs(ref))), 1e-30))
    ratio = np.where(tol > 0, err / np.where(tol > 0, tol, 1.0), np.where(err > 0, np.inf, 0.0))
    worst = int(np.argmax(ratio))
    res.checks.append(Check(f"{prefix} {name}", float(ratio[worst]), 1.0, not bad.any(),
                            f"{int(bad.sum())} samples over the bound" if bad.any() else ""))
    res.lines.append(f"  {name:7s} max abs err {err.max():.3e}  max rel err {rel.max():.3e}  "
                     f"worst err/bound {ratio[worst]:.3f}" + (f"  FAIL: {int(bad.sum())} samples" if bad.any() else ""))


def verify_open_loop(law: DiscreteLaw, cfg: Config, ctrl: CController, res: VerifyResult) -> None:
    n = cfg.verify.vectors
    state, inputs, m = open_loop_vectors(law, cfg, n, cfg.verify.seed)
    ref = Float64Reference(law)
    u_ref, nxt_ref, _ = ref.step(state, inputs)
    env, nxt_bound = float32_bounds(law, state, inputs)
    u_c, nxt_c = ctrl.step_batch(state, inputs)
    sat_hi = int(np.sum(u_ref >= law.u_max))
    sat_lo = int(np.sum(u_ref <= law.u_min))
    s_zero = f", {int(np.sum(env['s'][0] == 0.0))} with s = 0" if "s" in env else ""
    res.lines.append(f"open loop: {n} random + {m} edge-case vectors ({sat_lo} saturated low, "
                     f"{sat_hi} saturated high{s_zero})")
    _compare("u", u_c, u_ref, env[law.output.name][1], res, "open-loop")
    for k in ctrl.state_names:
        _compare(k, nxt_c[k], nxt_ref[k], nxt_bound[k][1], res, "open-loop")


# ----------------------------------------------------------------------------- closed loop
def _two_loops(res: VerifyResult, title: str, first: tuple[str, Run], second: tuple[str, Run],
               percent: bool = False) -> tuple[float, float, float, float]:
    """The tracking metrics of two closed loops side by side in ``res.lines`` (``percent``: Error_a's
    relative difference too); returns Error_a and Error_b of the first, then of the second."""
    (a, run_a), (b, run_b) = first, second
    ea, eb = tracking_errors(run_a)
    ea_o, eb_o = tracking_errors(run_b)
    res.lines.append(f"closed loop, {title}:")
    res.lines.append(f"  Error_a  {a} {ea:.4e} m   {b} {ea_o:.4e} m"
                     + (f"   ({100 * (ea - ea_o) / ea_o:+.2f} %)" if percent else ""))
    res.lines.append(f"  Error_b  {a} {eb:.4e} m   {b} {eb_o:.4e} m")
    res.lines.append(f"  largest difference: u {np.max(np.abs(run_a.u - run_b.u)):.3e} bar, "
                     f"x {np.max(np.abs(run_a.x - run_b.x)):.3e} m")
    return ea, eb, ea_o, eb_o


def verify_closed_loop(lowered: Lowered, cfg: Config, ctrl: CController, res: VerifyResult) -> None:
    law, dur = lowered.law, cfg.verify.duration
    run_c = LoopModule(ctrl.module, lowered).run_c(cfg, dur)
    # the C saw float32 inputs: compare the reference on exactly those
    run_c.inputs = {k: v.astype(np.float32).astype(float) for k, v in run_c.inputs.items()}
    # shadow: the reference from the C's own state at every step
    ref = Float64Reference(law)
    u_ref, nxt_ref, _ = ref.step(run_c.states, run_c.inputs)
    env, nxt_bound = float32_bounds(law, run_c.states, run_c.inputs)
    res.lines.append(f"closed loop: {len(run_c.t)} steps ({dur:g} s) on the configured plant, "
                     f"step-by-step against the reference from the C's state")
    _compare("u", run_c.u, u_ref, env[law.output.name][1], res, "closed-loop")
    for k in ctrl.state_names:   # the last step's successor is not recorded
        _compare(k, run_c.states[k][1:], nxt_ref[k][:-1], nxt_bound[k][1][:-1], res, "closed-loop")

    q = cfg.plant.sensor_range / 2 ** cfg.plant.sensor_bits
    ea_c, eb_c, ea_r, eb_r = _two_loops(res, "independent float32 C and float64 reference loops",
                                        ("C", run_c), ("reference", run_reference(cfg, law, dur)))
    for name, a, b in (("Error_a", ea_c, ea_r), ("Error_b", eb_c, eb_r)):
        lim = METRIC_RTOL * abs(b) + q
        res.checks.append(Check(f"closed-loop {name}", abs(a - b), lim, abs(a - b) <= lim))


# ----------------------------------------------------------------------------- fixed point
FIXED_METRIC_RTOL = 0.05      # closed loop: Error_a within 5 % of the float32 build's


def _fixed_real(plan, raw: dict, suffix: str = "") -> dict:
    return {k: np.asarray(v, dtype=float) * 2.0 ** -plan.frac[k + suffix] for k, v in raw.items()}


def _fixed_compare(plan, name, c_raw, ref, bound, res, prefix):
    c_val = np.asarray(c_raw, dtype=float) * 2.0 ** -plan.frac[name if name in plan.frac else name]
    tol = bound * (1.0 + FIXED_BOUND_SLACK) + 1e-300
    err = np.abs(c_val - ref)
    bad = ~(err <= tol)
    ratio = err / tol
    worst = int(np.argmax(ratio))
    label = name.replace("_next", "")
    res.checks.append(Check(f"{prefix} {label}", float(ratio[worst]), 1.0, not bad.any(),
                            f"{int(bad.sum())} samples over the bound" if bad.any() else ""))
    res.lines.append(f"  {label:7s} max abs err {err.max():.3e}  bound (max) {bound.max():.3e}  "
                     f"worst err/bound {ratio[worst]:.3f}" + (f"  FAIL: {int(bad.sum())} samples" if bad.any() else ""))


def verify_fixed_open_loop(plan, cfg: Config, module, res: VerifyResult) -> None:
    n = cfg.verify.vectors
    raw_state, raw_in = fixed_vectors(plan, cfg, n, cfg.verify.seed)
    lib, ffi = module.lib, module.ffi
    p = plan.law.prefix
    step = getattr(lib, f"{p}_step")
    st = ffi.new(f"{p}_state_t *")
    u_c = np.empty(n, dtype=np.int64)
    nxt_c = {k: np.empty(n, dtype=np.int64) for k in plan.states}
    mismatches = 0
    sats = 0
    cols = {k: v.tolist() for k, v in raw_state.items()}
    ins = [raw_in[k].tolist() for k in ("y", "r", "r_dot", "r_ddot")]
    for i in range(n):
        for k in plan.states:
            setattr(st, k, cols[k][i])
        u_c[i] = step(st, ins[0][i], ins[1][i], ins[2][i], ins[3][i])
        for k in plan.states:
            nxt_c[k][i] = getattr(st, k)
        ue, ne, _, s_count = fixed.emulate(plan, {k: cols[k][i] for k in plan.states},
                                           {k: raw_in[k][i] for k in raw_in})
        sats += s_count
        if ue != u_c[i] or any(ne[k] != nxt_c[k][i] for k in plan.states):
            mismatches += 1
    res.lines.append(f"open loop: {n} vectors, states inside their proved ranges, inputs across and 10 % "
                     f"beyond the declared ranges (limited on entry)")
    res.lines.append(f"  C step vs the plan's bit-exact integer model: {mismatches} mismatches; "
                     f"internal saturations: {sats}")
    res.checks.append(Check("open-loop bit-exact model", mismatches, 0, mismatches == 0))
    res.checks.append(Check("open-loop no internal saturation", sats, 0, sats == 0))
    state_real = _fixed_real(plan, raw_state)
    in_real = _fixed_real(plan, raw_in)
    u_ref, nxt_ref, _ = Float64Reference(plan.law).step(state_real, in_real)
    env = fixed.error_bound(plan, state_real, in_real)
    flips = np.zeros(n, dtype=bool)
    for name in ("sg", "sgi", "e_g"):
        if name in env:
            flips |= np.asarray(env[name][1]) >= 1.0
    smooth = ~flips
    ub = np.asarray(env[plan.output][1]) * np.ones(n)
    res.lines.append(f"  per-step error bound of u against float64: {ub[smooth].max():.3e} bar "
                     f"({int(flips.sum())} samples next to a sgn switch excluded, where the jump is allowed)")
    _fixed_compare(plan, plan.output, u_c, u_ref, ub, res, "open-loop")
    for k in plan.states:
        b = np.asarray(env[k + "_next"][1]) * np.ones(n)
        _fixed_compare(plan, k + "_next", nxt_c[k], nxt_ref[k], b, res, "open-loop")


def verify_fixed_closed_loop(lowered: Lowered, cfg: Config, module, float32_loop: LoopModule,
                             res: VerifyResult) -> None:
    """Step by step against the reference from the C's state, and the tracking metrics against
    ``float32_loop``, the float32 build of the same law."""
    plan, dur = lowered.plan, cfg.verify.duration
    lm = LoopModule(module, lowered)
    run = lm.run_c(cfg, dur)
    inputs = {k: _fixed_real(plan, {k: np.array([lm.to_c(k, x) for x in v])})[k]
              for k, v in run.inputs.items()}
    u_ref, nxt_ref, _ = Float64Reference(plan.law).step(run.states, inputs)
    env = fixed.error_bound(plan, run.states, inputs)
    res.lines.append(f"closed loop: {len(run.t)} steps ({dur:g} s), step-by-step against the reference "
                     f"from the C's state")
    n = len(run.t)
    _fixed_compare(plan, plan.output, np.rint(run.u * 2.0 ** plan.frac[plan.output]), u_ref,
                   np.asarray(env[plan.output][1]) * np.ones(n), res, "closed-loop")
    for k in plan.states:
        b = np.asarray(env[k + "_next"][1]) * np.ones(n)
        _fixed_compare(plan, k + "_next", np.rint(run.states[k][1:] * 2.0 ** plan.frac[k]), nxt_ref[k][:-1],
                       b[:-1], res, "closed-loop")
    ea_q, _, ea_f, _ = _two_loops(res, "fixed-point C and float32 C of the same law", ("fixed", run),
                                  ("float32", float32_loop.run_c(as_float32(cfg), dur)), percent=True)
    res.checks.append(Check("closed-loop Error_a within 5 % of float32", abs(ea_q - ea_f),
                            FIXED_METRIC_RTOL * ea_f, abs(ea_q - ea_f) <= FIXED_METRIC_RTOL * ea_f))
