"""cmocka test file of a generated controller, with golden vectors of the float64 reference.

``render_tests(cfg, law)`` returns ``<prefix>_test.c``: ``GOLDEN_RANDOM`` random vectors drawn
like the open loop of ``esostc verify`` (``host_sim.verify.open_loop_vectors``, fixed seed
``GOLDEN_SEED``) plus that function's edge cases.  For each vector the state before the step,
the inputs, the reference's command and next state and a tolerance per value are printed as
binary32 literals.  The tolerance is ``BOUND_FACTOR`` times the float32 error bound of that
sample (``host_sim.verify.float32_bounds``, the bound ``esostc verify`` uses) plus the
rounding of the float64 expected value to binary32 (the printed literal is that rounding),
rounded up to binary32.  The file carries the same provenance block as the controller files
(rendered by ``codegen.emit``'s template environment, provenance template and content hash).
"""
from __future__ import annotations

import numpy as np

from . import emit
from .config import Config, ConfigError
from .discretize import DiscreteLaw
from .formats import float32

GOLDEN_RANDOM = 192
GOLDEN_SEED = 20210335


def _up32(x: np.ndarray) -> np.ndarray:
    """Round non-negative float64 values up to binary32 (never below the float64 value)."""
    f = x.astype(np.float32)
    low = f.astype(float) < x
    f[low] = np.nextafter(f[low], np.float32(np.inf))
    return f.astype(float)


def golden_vectors(cfg: Config, law: DiscreteLaw, n: int = GOLDEN_RANDOM, seed: int = GOLDEN_SEED):
    """(columns, rows of float values, random count, edge count) for the test file."""
    from host_sim.reference import Float64Reference
    from host_sim.verify import BOUND_FACTOR, float32_bounds, open_loop_vectors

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


def render_tests(cfg: Config, rendered) -> emit.GeneratedFile:
    """The cmocka test file ``<prefix>_test.c`` of one generated controller.

    ``rendered`` is a ``pipeline.Rendered`` (or a float32 ``DiscreteLaw``).  Only float32
    controllers have golden vectors so far: a fixed-point one is refused (ConfigError).
    """
    from host_sim.verify import BOUND_FACTOR

    law = getattr(rendered, "law", rendered)
    fmt = getattr(rendered, "number_format", float32.NAME)
    if fmt != float32.NAME:
        raise ConfigError("--tests", f"golden-vector tests exist for float32 controllers only, not {fmt}")

    columns, rows, n, m = golden_vectors(cfg, law)
    lit = float32.literal
    name = f"{law.prefix}_test.c"
    y_lo, y_hi = dict((i.name, i.range) for i in law.inputs)["y"]
    y0 = float32.to_float32(0.5 * (y_lo + y_hi))
    ctx = {
        "prefix": law.prefix,
        "PREFIX": law.prefix.upper(),
        "header": f"{law.prefix}.h",
        "test_file": name,
        "c_type": float32.C_TYPE,
        "states": [s.name for s in law.states],
        "inputs": [i.name for i in law.inputs],
        "columns": ", ".join(columns),
        "rows": [", ".join(lit(v) for v in row) for row in rows],
        "n_vectors": len(rows), "n_random": n, "n_edge": m, "seed": GOLDEN_SEED,
        "bound_factor": f"{BOUND_FACTOR:g}",
        "y0": lit(y0),
        "init_checks": [{"name": s.name, "value": "y0" if s.init == "y0" else lit(0.0)} for s in law.states],
    }
    env = emit._environment()
    body = env.get_template("controller_test.c.j2").render(ctx)
    prov = env.get_template("provenance.j2").render(
        filename=name, title=f"{law.title}: cmocka test against float64 golden vectors",
        generator=law.generator, config_hash=law.config_hash, content_hash=emit._content_hash(body),
        number_format=float32.NAME, method_note=law.method_note)
    return emit.GeneratedFile(name, prov + "\n" + body)
