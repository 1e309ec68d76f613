"""The loop-free square root of the fixed-point format (codegen/formats/fixed/isqrt.py): the generated C
routine against its bit-exact model, and the model against sqrt and the stated error bound."""
from __future__ import annotations

import ctypes
import math
import subprocess

import numpy as np
import pytest

from codegen.config import load_config
from codegen.formats.fixed import isqrt
from codegen.pipeline import with_target
from host_sim.loop.simulate import rendered_for

from helpers import PAPER, STRICT

pytestmark = [pytest.mark.cc]


def _arguments(n_random: int, seed: int) -> list[int]:
    """Edge arguments (0, 1, powers of two and their neighbours, every segment's ends at every
    normalisation shift, the largest uint32) and random ones spread over every magnitude."""
    edge = {0, 1, 2, 3, 2 ** 32 - 1}
    for b in range(32):
        edge |= {max(0, (1 << b) - 1), 1 << b, (1 << b) + 1}
    for i in range(isqrt.ENTRIES):
        lo, hi = isqrt.segment(i)
        for k in range(0, 32, 2):
            for a in (lo - 1, lo, hi, hi + 1):
                if 0 < a >> k < 2 ** 32:
                    edge.add(a >> k)
    rng = np.random.default_rng(seed)
    rand = (rng.integers(0, 2 ** 32, n_random, dtype=np.uint64) >> rng.integers(0, 32, n_random, dtype=np.uint64))
    return sorted(edge) + [int(v) for v in rand]


def test_model_is_within_the_stated_bound():
    assert 0.1135 <= isqrt.ERROR <= 0.14       # measured exhaustively 0.1135 (benchmarks/isqrt_exhaustive.py)
    for f in (0, 1, 3, isqrt.MAX_EXTRA_BITS):
        for n in _arguments(20000, f):
            got = isqrt.isqrt_newton(n, f)
            want = math.sqrt(n) * 2.0 ** f
            assert abs(got - want) <= float(isqrt.output_error(math.sqrt(n), f)) + 1e-9, (n, f, got, want)
    assert isqrt.isqrt_newton(0, 3) == 0


def test_normalised_arguments_meet_the_bound_densely():
    # every 4099th normalised argument (an odd stride: all residues of the dropped bits occur)
    a = np.arange(2 ** 30, 2 ** 32, 4099, dtype=np.int64)
    root = isqrt.normalised_root(a)
    err = np.abs(root / 2.0 ** isqrt.G - np.sqrt(a.astype(float)))
    assert err.max() <= isqrt.ERROR
    for j in range(0, len(a), len(a) // 50):      # the vectorised path agrees with the model
        assert isqrt.isqrt_newton(int(a[j]), isqrt.G - 1) == (int(root[j]) + 1) >> 1


@pytest.fixture(scope="module")
def c_sqrt(tmp_path_factory):
    """The generated routine, compiled on the host with the project's warning flags."""
    cfg = with_target(load_config(PAPER), "cortex-m0plus")
    r = rendered_for(cfg, "eso-stc")
    d = tmp_path_factory.mktemp("isqrt")
    for f in r.files:
        (d / f.name).write_text(f.text, encoding="utf-8")
    # the routine is static: a wrapper translation unit that includes the generated source
    (d / "wrap.c").write_text('#include "esostc.c"\n'
                              'int32_t isqrt_wrap(uint32_t n);\n'
                              'int32_t isqrt_wrap(uint32_t n) { return esostc_q_sqrt(n); }\n', encoding="utf-8")
    so = d / "wrap.so"
    res = subprocess.run(["gcc", "-std=c99", *STRICT, "-O2", "-shared", "-fPIC", "-I", str(d), str(d / "wrap.c"),
                          "-o", str(so)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    lib = ctypes.CDLL(str(so))
    lib.isqrt_wrap.argtypes = [ctypes.c_uint32]
    lib.isqrt_wrap.restype = ctypes.c_int32
    extra = next(op.sqrt_extra for op in r.plan.ops if op.kind == "sqrt_abs")
    return lib.isqrt_wrap, extra


def test_c_routine_is_the_model_bit_for_bit(c_sqrt):
    fn, extra = c_sqrt
    for n in _arguments(200000, 7):
        assert fn(n) == isqrt.isqrt_newton(n, extra), n
