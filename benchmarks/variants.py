"""The paper's discrete ESO-STC written by the alternatives a user would otherwise use.

Every variant implements exactly the DiscreteLaw esostc emits (same discrete matrices,
same saturation and anti-windup), behind the same C signature
``float <name>_step(<name>_state_t *st, float y, float r, float r_dot, float r_ddot)``,
so the emulator can run all of them on the same vectors:

* ``casadi``      CasADi's generated C of the law (``casadi_real`` = float), as emitted
                  (it calls the double ``sqrt``/``fabs``) plus a thin wrapper to the API;
* ``casadi_fix``  the same with the obvious fix of the double calls: ``sqrt -> sqrtf``,
                  ``fabs -> fabsf``, ``fmin/fmax -> fminf/fmaxf``;
* ``sympy``       SymPy's plain ``ccode`` of the same expressions in a minimal function;
* ``hand``        a straightforward hand-written float32 implementation, as an engineer
                  would write it from the equations (plain ``Ad x + Bu u + By y`` observer).
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import sympy as sp

from codegen import model
from codegen.discretize import DiscreteLaw

STATE_STRUCT = "typedef struct {{ float x1_hat; float x2_hat; float d_hat; float v; }} {name}_state_t;\n"


def _f(x: float) -> str:
    return repr(float(np.float32(x))) + "f"


def hand_written(law: DiscreteLaw, c) -> str:
    """What an engineer writes from eq. (6)-(8), (19), (23) and the discrete matrices."""
    A, B = np.array(law.Ad), np.array(law.Bd)
    a = {f"A{i}{j}": _f(A[i, j]) for i in range(3) for j in range(3)}
    b = {f"B{i}{j}": _f(B[i, j]) for i in range(3) for j in range(2)}
    return STATE_STRUCT.format(name="hand") + f"""#include <math.h>

static float sgnf(float x) {{ return (x > 0.0f) ? 1.0f : ((x < 0.0f) ? -1.0f : 0.0f); }}

float hand_step(hand_state_t *st, float y, float r, float r_dot, float r_ddot)
{{
    const float x1 = st->x1_hat, x2 = st->x2_hat, d = st->d_hat;
    const float s = {_f(c.c1)} * (y - r) + (x2 - r_dot);
    const float sg = sgnf(s);
    float u_eq = (r_ddot - {_f(c.c1)} * (x2 - r_dot) - {_f(c.beta2)} * (y - x1)
                  - {_f(c.k1)} * sqrtf(fabsf(s)) * sg - st->v - d) / {_f(c.g0)};
    float u = u_eq;
    if (!(u > {_f(c.u_min)})) {{ u = {_f(c.u_min)}; }}
    if (u > {_f(c.u_max)}) {{ u = {_f(c.u_max)}; }}
    if (!((u_eq > {_f(c.u_max)} && sg < 0.0f) || (u_eq < {_f(c.u_min)} && sg > 0.0f))) {{
        st->v += {_f(c.sample_time * c.k2)} * sg;
    }}
    st->x1_hat = {a['A00']} * x1 + {a['A01']} * x2 + {a['A02']} * d + {b['B00']} * u + {b['B01']} * y;
    st->x2_hat = {a['A10']} * x1 + {a['A11']} * x2 + {a['A12']} * d + {b['B10']} * u + {b['B11']} * y;
    st->d_hat = {a['A20']} * x1 + {a['A21']} * x2 + {a['A22']} * d + {b['B20']} * u + {b['B21']} * y;
    return u;
}}
"""


def _plain_exprs(law: DiscreteLaw):
    """The law's steps with its two special functions written with Min/Max and Piecewise."""
    def plain(e):
        e = e.replace(model.Saturate, lambda x, lo, hi: sp.Min(sp.Max(x, lo), hi))
        return e.replace(model.IntegralGate, lambda dv, ueq, u, sense, lo, hi: sp.Piecewise(
            (0, sense * dv * (ueq - u) > 0), (dv, True)))
    return [(st.target, plain(st.expr)) for st in law.steps], [(st.target, plain(st.expr)) for st in law.updates]


def sympy_ccode(law: DiscreteLaw) -> str:
    """SymPy's plain ``ccode`` of each assignment dropped into a minimal float function."""
    steps, updates = _plain_exprs(law)
    lines = [STATE_STRUCT.format(name="sympy"), "#include <math.h>\n",
             "float sympy_step(sympy_state_t *st, float y, float r, float r_dot, float r_ddot)\n{",
             "    const float x1_hat = st->x1_hat, x2_hat = st->x2_hat, d_hat = st->d_hat, v = st->v;",
             "    (void)0;"]
    for target, expr in steps:
        lines.append(f"    const float {target} = {sp.ccode(expr)};")
    for target, expr in updates:
        lines.append(f"    st->{target} = {sp.ccode(expr)};")
    lines.append("    return u;\n}\n")
    return "\n".join(lines)


def casadi_sources(law: DiscreteLaw, workdir: Path) -> tuple[str, str]:
    """CasADi's C of the law (as emitted, and with sqrt/fabs -> sqrtf/fabsf), each with the wrapper."""
    import casadi as ca  # noqa: PLC0415 -- optional benchmark dependency (benchmarks/run.sh installs it)

    steps, updates = _plain_exprs(law)
    syms = {n: ca.SX.sym(n) for n in ("x1_hat", "x2_hat", "d_hat", "v", "y", "r", "r_dot", "r_ddot")}

    def conv(e):
        if isinstance(e, sp.Symbol):
            return syms[e.name]
        if e.is_Number:
            return float(e)
        if isinstance(e, sp.Piecewise):
            (v0, c0), (v1, _) = e.args
            return ca.if_else(conv(c0), conv(v0), conv(v1))
        args = [conv(a) for a in e.args]
        if isinstance(e, sp.Add):
            out = args[0]
            for a in args[1:]:
                out = out + a
            return out
        if isinstance(e, sp.Mul):
            out = args[0]
            for a in args[1:]:
                out = out * a
            return out
        if isinstance(e, sp.Pow) and e.exp == sp.Rational(1, 2):
            return ca.sqrt(args[0])
        if isinstance(e, sp.Abs):
            return ca.fabs(args[0])
        if isinstance(e, sp.sign):
            return ca.sign(args[0])
        if isinstance(e, sp.Min):
            return ca.fmin(args[0], args[1])
        if isinstance(e, sp.Max):
            return ca.fmax(args[0], args[1])
        if isinstance(e, sp.Or):
            return ca.logic_or(args[0], args[1])
        if isinstance(e, sp.And):
            return ca.logic_and(args[0], args[1])
        if isinstance(e, sp.StrictGreaterThan):
            return args[0] > args[1]
        if isinstance(e, sp.StrictLessThan):
            return args[0] < args[1]
        raise NotImplementedError(type(e))

    for target, expr in steps:
        syms[target.name] = conv(expr)
    nxt = [conv(expr) for _, expr in updates]
    inputs = [syms[n] for n in ("x1_hat", "x2_hat", "d_hat", "v", "y", "r", "r_dot", "r_ddot")]
    f = ca.Function("bench_casadi", inputs, [syms["u"]] + nxt)
    gen = ca.CodeGenerator("bench_casadi.c", {"casadi_real": "float", "with_header": False, "main": False,
                                              "mex": False, "verbose": False})
    gen.add(f)
    workdir.mkdir(parents=True, exist_ok=True)
    gen.generate(str(workdir) + "/")
    emitted = (workdir / "bench_casadi.c").read_text()
    body = """
float {name}_step({name}_state_t *st, float y, float r, float r_dot, float r_ddot)
{{
    const casadi_real in[8] = {{ st->x1_hat, st->x2_hat, st->d_hat, st->v, y, r, r_dot, r_ddot }};
    const casadi_real *arg[8] = {{ &in[0], &in[1], &in[2], &in[3], &in[4], &in[5], &in[6], &in[7] }};
    casadi_real out[5];
    casadi_real *res[5] = {{ &out[0], &out[1], &out[2], &out[3], &out[4] }};
    casadi_int iw[1];
    casadi_real w[64];
    (void)bench_casadi(arg, res, iw, w, 0);
    st->x1_hat = out[1]; st->x2_hat = out[2]; st->d_hat = out[3]; st->v = out[4];
    return out[0];
}}
"""
    def wrapper(name: str) -> str:
        return STATE_STRUCT.format(name=name) + body.format(name=name)

    as_emitted = emitted + wrapper("casadi")
    fixed = re.sub(r"\bsqrt\(", "sqrtf(", emitted)
    fixed = re.sub(r"\bfabs\(", "fabsf(", fixed)
    fixed = re.sub(r"\bfmin\(", "fminf(", fixed)
    fixed = re.sub(r"\bfmax\(", "fmaxf(", fixed)
    return as_emitted, fixed + wrapper("casadi_fix")


def op_count(law: DiscreteLaw) -> dict[str, int]:
    """Arithmetic the law needs, counted on the DiscreteLaw's own expressions.

    +/- and * count one each (a product with -1 counts 0, a sum of n terms n - 1), sqrt, fabs,
    each comparison of sgn, the saturation and the anti-windup gate one each; loads and stores
    of the state and arguments are not counted.  This is the lower bound in the table: a step
    cannot execute fewer instructions than operations it must perform.
    """
    counts = {"add": 0, "mul": 0, "sqrt": 0, "abs": 0, "compare": 0}

    def walk(e):
        if isinstance(e, sp.Add):
            counts["add"] += len(e.args) - 1
        elif isinstance(e, sp.Mul):
            counts["mul"] += sum(1 for a in e.args if a != -1) - 1
        elif isinstance(e, sp.Pow):
            counts["sqrt"] += 1
        elif isinstance(e, sp.Abs):
            counts["abs"] += 1
        elif isinstance(e, sp.sign):
            counts["compare"] += 2
        elif isinstance(e, model.Saturate):
            counts["compare"] += 2
        elif isinstance(e, model.NonFinite):
            counts["add"] += 2 * len(e.args) - 1   # x - x of each, summed (the finiteness check)
        elif isinstance(e, model.IntegralGate):
            counts["add"] += 1       # the excess u_eq - u
            counts["mul"] += 1       # times the increment
            counts["compare"] += 1
        for a in e.args:
            if isinstance(e, model.IntegralGate) and a is not e.args[0]:
                continue
            walk(a)

    for st in law.steps + law.updates:
        walk(st.expr)
    counts["total"] = sum(counts.values())
    return counts
