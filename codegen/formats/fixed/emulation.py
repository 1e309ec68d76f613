"""The bit-exact Python model of the generated integer C: the step (``emulate``) and the init
(``emulate_init``, for ``FixedPlan.init_ops``), in Python integers, operation by operation."""
from __future__ import annotations

from .isqrt import isqrt_newton
from .ops import M32, FixedPlan, product


def emulate(plan: FixedPlan, state: dict, inputs: dict) -> tuple[int, dict, dict, int]:
    """The generated integer step in Python integers: (u, next state, all values, the count of
    values outside their proved raw range: 0, or the plan is wrong)."""
    env = {}
    for name in plan.inputs:
        lo, hi = plan.entry[name]
        env[name] = min(max(int(inputs[name]), lo), hi)
    for name in plan.states:
        lo, hi = plan.entry[name]
        env[name] = min(max(int(state[name]), lo), hi)
    outside = _run_ops(plan, plan.ops, env)
    nxt = {s: env[s + "_next"] for s in plan.states}
    return env[plan.output], nxt, env, outside


def emulate_init(plan: FixedPlan, y0_raw: int, u0_raw: int) -> dict:
    """The generated ``<prefix>_init(st, y0_raw, u0_raw)`` in Python integers: the raw state."""
    env = {name: min(max(int(raw), lo), hi)
           for (name, (lo, hi)), raw in zip(plan.init_limits().items(), (y0_raw, u0_raw))}
    _run_ops(plan, plan.init_ops, env)
    return {s: env[s + "_init"] for s in plan.states}


def _run_ops(plan: FixedPlan, ops, env: dict) -> int:
    """Run ``ops`` on the raw values in ``env`` (adding every result); returns how many results
    left their proved raw range."""
    outside = 0
    for op in ops:
        if op.kind == "lin":
            acc = op.const_raw
            for t in op.terms:
                p = product(t, env[t.factors[0]])
                acc = (acc + p) & M32 if t.sign > 0 else (acc - p) & M32
            if op.arith_err == 0.0:                   # a constant (an initial value)
                v = op.const_raw
            else:
                v = (acc >> op.sum_shift) + op.sum_off
                if op.base:
                    v += env[op.base]
        elif op.kind == "clamp":
            x, lo, hi = op.args
            c = min(max(env[x], lo), hi)
            k = op.out_shift
            v = c << k if k >= 0 else (((c + op.const_raw) & M32) >> -k) + op.sum_off
        elif op.kind == "gate":
            dv, ueq, usat, sense = op.args
            blocked = sense * env[dv] * (env[ueq] - env[usat]) > 0
            v = 0 if blocked else env[dv]
        elif op.kind == "sign":
            x = env[op.args[0]]
            v = (x > 0) - (x < 0)
        elif op.kind == "sign_mul":
            sg, x = env[op.args[0]], env[op.args[1]]
            v = x if sg > 0 else (-x if sg < 0 else 0)
        elif op.kind == "sqrt_abs":
            a = abs(env[op.args[0]])
            k = op.sqrt_shift
            a = a << k if k >= 0 else (a + (1 << (-k - 1))) >> -k
            v = isqrt_newton(a, op.sqrt_extra)
        else:
            raise AssertionError(op.kind)
        lo, hi = plan.raw_ranges[op.target]
        if not lo <= v <= hi:
            outside += 1
        env[op.target] = v
    return outside
