"""The error bound of a fixed-point plan against the float64 reference, and the feasibility check.

``error_bound`` returns, per sample, a bound on |fixed - float64 reference| from the entry limits'
rounding, the constant rounding, each product's and each rounding step's error (half an LSB) and
the square root's (``isqrt.output_error``); a limit counts only where a value can reach it; as for
float32, where a value's error can reach a sign change (sgn, the anti-windup decision) the bound
includes the jump.  ``worst_command_error`` is its largest per-step command error over the proved
region, which ``check_feasible`` holds against ``[ranges] max_command_error``.
"""
from __future__ import annotations

import itertools

import numpy as np

from ... import model
from ...config import ConfigError
from ...sampling import SampleStream
from .isqrt import output_error
from .ops import FixedPlan, Op


def worst_command_error(plan: FixedPlan, n: int = 2000, seed: int = 0) -> float:
    """Largest per-step error bound of the command before saturation over the proved region, away from
    sgn switches (saturation only removes error).

    Sampled deterministically: every corner of the inputs' and states' ranges plus ``n``
    uniform points.
    """
    names = list(plan.inputs) + list(plan.states)
    corners = np.array(list(itertools.product((0.0, 1.0), repeat=len(names))))
    rng = SampleStream(seed)
    unit = np.vstack([corners, rng.uniform(0.0, 1.0, (n, len(names)))])
    vals = {nm: plan.ranges[nm].lo + unit[:, i] * (plan.ranges[nm].hi - plan.ranges[nm].lo)
            for i, nm in enumerate(names)}
    env = error_bound(plan, {k: vals[k] for k in plan.states}, {k: vals[k] for k in plan.inputs})
    flips = np.zeros(len(unit), dtype=bool)
    for op in plan.ops:
        if op.kind in ("sign", "gate"):
            flips |= np.asarray(env[op.target][1]) * np.ones(len(unit)) >= 1.0
    # the unsaturated command's error (plus the limits' rounding): saturation makes a sample exact,
    # and a region where the command mostly saturates must not hide the error where it does not
    out = next(op for op in plan.ops if op.target == plan.output)
    if out.kind == "clamp":
        err = np.asarray(env[out.args[0]][1]) * np.ones(len(unit)) + max(_limit_errors(plan, out))
    else:
        err = np.asarray(env[plan.output][1]) * np.ones(len(unit))
    return float(err[~flips].max()) if (~flips).any() else float("inf")


def check_feasible(plan: FixedPlan, max_command_error: float) -> float:
    """Refuse a plan whose command cannot be computed to ``max_command_error`` (bar) per step."""
    worst = worst_command_error(plan)
    if not worst <= max_command_error:
        raise ConfigError("ranges.max_command_error",
                          f"fixed point: the declared ranges allow a per-step command error of {worst:.3g} bar, "
                          f"above {max_command_error:g} bar; narrow the declared ranges or use float32")
    return worst


def error_bound(plan: FixedPlan, state: dict, inputs: dict) -> dict:
    """Per-sample bound on |fixed - float64 reference| of every value (arrays of samples).

    ``state`` and ``inputs`` are the real values the fixed-point raw values stand for (so
    both sides start from identical numbers).  On entry both sides limit them: the reference to
    the proved ranges, the C to those rounded into each format (a state's inwards).
    """
    env = {}
    for name, v in {**state, **inputs}.items():
        a = np.asarray(v, dtype=float)
        env[name] = (a, np.zeros_like(a))
    # limited on entry: the C at its raw limits (an input's rounded to nearest, a state's inwards),
    # the reference at the real ones
    for name in plan.inputs + plan.states:
        iv, (lo, hi), q = plan.ranges[name], plan.entry[name], plan.lsb(name)
        a, e = env[name]
        ref = np.clip(a, iv.lo, iv.hi)
        env[name] = (ref, e + np.abs(np.clip(a, lo * q, hi * q) - ref))
    for op in plan.ops:
        env[op.target] = _op_bound(plan, op, env)
    return env


def _limit_errors(plan: FixedPlan, clamp: Op) -> tuple[float, float]:
    """How far a clamp's raw limits (rounded inwards into its operand's format) lie from the law's."""
    q = 2.0 ** -plan.frac[clamp.args[0]]
    return abs(clamp.args[1] * q - clamp.limits[0]), abs(clamp.args[2] * q - clamp.limits[1])


def _near(x, e):
    return (np.abs(x) <= e) & (e > 0.0)


def _op_bound(plan: FixedPlan, op: Op, env: dict):
    ft = plan.frac[op.target]
    if op.kind == "lin":
        val = np.float64(op.const_value)
        err = np.float64(op.arith_err * 2.0 ** -op.acc_frac)
        if op.base:
            bv, be = env[op.base]
            val, err = val + bv, err + be
        for t in op.terms:
            xv, xe = env[t.factors[0]]
            val = val + t.coef * xv
            err = err + abs(t.coef) * xe
        if op.sum_shift > 0:
            err = err + 0.5 * 2.0 ** -ft
        return val, err
    if op.kind == "clamp":
        xv, xe = env[op.args[0]]
        lo_t, hi_t = op.limits
        val = np.where(xv > lo_t, np.where(xv < hi_t, xv, hi_t), lo_t)
        rounding = 0.5 * 2.0 ** -ft if op.out_shift < 0 else 0.0
        lo_e, hi_e = _limit_errors(plan, op)
        near = xe + max(lo_e, hi_e) + rounding
        # past a limit by more than x's error (and the limit's rounding) both sides give that limit
        past = np.where(xv - xe > hi_t + hi_e, hi_e + rounding, np.where(xv + xe < lo_t - lo_e, lo_e + rounding, near))
        # inside both sides' limits by more than x's error, neither side limits
        return val, np.where((xv - xe > lo_t + lo_e) & (xv + xe < hi_t - hi_e), xe + rounding, past)
    if op.kind == "gate":
        dv, ueq, usat, sense = op.args
        (dvv, dve), (uv, ue), (usv, _) = env[dv], env[ueq], env[usat]
        val = model.IntegralGate.numpy_impl(dvv, uv, usv, sense)
        lo_t, hi_t = op.limits
        # the C clamps at the limits rounded inwards: within that of a limit the excess is unsure
        lim_err = max(_limit_errors(plan, next(o for o in plan.ops if o.target == usat)))
        unsure = _near(uv - lo_t, ue + lim_err) | _near(uv - hi_t, ue + lim_err) | _near(dvv, dve)
        return val, np.where(unsure, np.abs(dvv) + dve, dve)
    if op.kind == "sign":
        xv, xe = env[op.args[0]]
        return np.sign(xv), np.where(_near(xv, xe), 2.0, 0.0)
    if op.kind == "sign_mul":
        (sv, se), (xv, xe) = env[op.args[0]], env[op.args[1]]
        return sv * xv, np.abs(sv) * xe + np.abs(xv) * se + se * xe
    if op.kind == "sqrt_abs":
        xv, xe = env[op.args[0]]
        a = np.abs(xv)
        fq = plan.frac[op.target] - op.sqrt_extra     # the argument's scale: a = |x| 2^(2 fq)
        ae = xe + (0.5 * 2.0 ** -(2 * fq) if op.sqrt_shift < 0 else 0.0)
        ra = np.sqrt(a)
        # |sqrt(a') - sqrt(a)| = |a' - a| / (sqrt(a') + sqrt(a)), and a' >= a - ae
        den = ra + np.sqrt(np.maximum(a - ae, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            lin = np.where(den > 0.0, ae / den, np.inf)
        # the routine's own error on the argument it sees (|x| + its error, as a raw root)
        own = output_error(np.sqrt(a + ae) * 2.0 ** fq, op.sqrt_extra) * 2.0 ** -plan.frac[op.target]
        return ra, np.minimum(lin, np.sqrt(ae)) + own
    raise AssertionError(op.kind)
