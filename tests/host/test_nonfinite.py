"""Non-finite values (issue 12 item 2): a NaN (of either sign) or an infinity in any input, or in
any state member, makes every float32 controller kind return exactly <PREFIX>_U_MIN, and leaves
the state defined: its integral member (v_bar, v, i_pid) is NaN, so <prefix>_state_is_finite() is
false until <prefix>_init(). Checked through cffi on the host and on the emulated Cortex-M4F
build of the same C, for every combination of NaN, -NaN, +inf, -inf and a finite value over the
four inputs and for each special value in each state member."""
from __future__ import annotations

import itertools
import math
import struct

import numpy as np
import pytest

from codegen.config import KINDS, load_config
from codegen.discretize import discretize
from codegen.formats import FLOAT32
from codegen.pipeline import with_target
from codegen.reference import Float64Reference
from codegen.targets import TARGETS
from host_sim.emulation import bit_exact as emulate
from host_sim.loop.simulate import rendered_for

from helpers import PAPER, have

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.unicorn]

NAN_BITS = {"nan": 0x7FC00000, "-nan": 0xFFC00000}
SPECIALS = ("nan", "-nan", "inf", "-inf")
INTEGRAL = {"eso-stc": "v_bar", "stc": "v", "pid": "i_pid"}


def _value(tag: str, finite: float) -> float:
    if tag in NAN_BITS:
        return struct.unpack("<f", struct.pack("<I", NAN_BITS[tag]))[0]
    return {"inf": math.inf, "-inf": -math.inf}.get(tag, finite)


def _bits(x: float) -> int:
    return struct.unpack("<I", struct.pack("<f", x))[0]


def _cases(law, cfg):
    """(state dict, inputs) for every combination of specials over the inputs (from a finite state
    at rest), then each special value in each state member (finite inputs)."""
    mid = {i.name: float(np.float32(0.5 * (i.range[0] + i.range[1]))) for i in law.inputs}
    rest = {s.name: 0.0 for s in law.states}
    for s in law.states:
        if s.tracks_position:
            rest[s.name] = mid["y"]
    names = [i.name for i in law.inputs]
    for tags in itertools.product(("finite",) + SPECIALS, repeat=len(names)):
        if set(tags) != {"finite"}:
            yield dict(rest), [_value(t, mid[n]) for t, n in zip(tags, names)]
    for s in law.states:
        for t in SPECIALS:
            yield dict(rest, **{s.name: _value(t, 0.0)}), [mid[n] for n in names]


@pytest.fixture(scope="module")
def pairs(tmp_path_factory, cache_env):
    target = "cortex-m4f"
    assert have(TARGETS[target].compiler)
    cfg = with_target(load_config(PAPER), target)
    out = {}
    for kind in KINDS:
        r = rendered_for(cfg, kind)
        pair, _notes, _sizes = emulate.build_pair(r, target, tmp_path_factory.mktemp(kind), trace=False)
        out[kind] = (r, pair)
    return cfg, out


@pytest.mark.parametrize("kind", KINDS)
def test_nonfinite_gives_u_min_and_a_nonfinite_state(pairs, kind):
    cfg, built = pairs
    r, pair = built[kind]
    law = r.law
    lib, ffi = pair.module.lib, pair.module.ffi
    step = getattr(lib, f"{law.prefix}_step")
    finite = getattr(lib, f"{law.prefix}_state_is_finite")
    st = ffi.new(f"{law.prefix}_state_t *")
    u_min = _bits(float(np.float32(law.u_min)))
    n = 0
    for state, inputs in _cases(law, cfg):
        for k, v in state.items():
            setattr(st, k, v)
        before = bytes(ffi.buffer(st))
        u = step(st, *inputs)
        assert _bits(u) == u_min, (state, inputs, u)
        assert math.isnan(getattr(st, INTEGRAL[kind])), (state, inputs)
        assert not finite(st)
        host = bytes(ffi.buffer(st))
        res = pair.emu.step(before, tuple(_bits(x) for x in inputs))
        assert res.ret == u_min, (state, inputs)
        # the target's state: the same finite values bit for bit, NaN where the host has NaN (the
        # payload and sign of a NaN the FPU makes differ between SSE and FPv4: both are NaN)
        for i in range(len(law.states)):
            h, e = (struct.unpack_from("<f", b, 4 * i)[0] for b in (host, res.state))
            assert (math.isnan(h) and math.isnan(e)) or _bits(h) == _bits(e), (state, inputs, i, h, e)
        n += 1
    assert n == 5 ** 4 - 1 + 4 * len(law.states)


@pytest.mark.parametrize("kind", KINDS)
def test_finite_inputs_are_untouched_by_the_check(pairs, kind):
    """The finiteness check adds +0 on finite values: a finite state and finite inputs step as
    before (no spurious u_min), and the state stays finite; re-init recovers a poisoned state."""
    cfg, built = pairs
    r, pair = built[kind]
    law = r.law
    lib, ffi = pair.module.lib, pair.module.ffi
    st = ffi.new(f"{law.prefix}_state_t *")
    init, step = getattr(lib, f"{law.prefix}_init"), getattr(lib, f"{law.prefix}_step")
    finite = getattr(lib, f"{law.prefix}_state_is_finite")
    init(st, 0.015, 2.0)
    u = step(st, 0.015, 0.015, 0.0, 0.0)
    assert u == pytest.approx(2.0, rel=1e-6) and finite(st)
    step(st, float("nan"), 0.015, 0.0, 0.0)
    assert not finite(st)
    assert step(st, 0.015, 0.015, 0.0, 0.0) == law.u_min      # stays at u_min until re-init
    init(st, 0.015, 2.0)
    assert finite(st) and step(st, 0.015, 0.015, 0.0, 0.0) == pytest.approx(2.0, rel=1e-6)


def test_the_issue_case():
    """esostc_step(&s, -INFINITY, 0.015f, 0, 0) commanded 6 bar before; the float64 reference of
    every kind's law gives u_min and a NaN integral, as the C does."""
    cfg = load_config(PAPER)
    for kind in KINDS:
        law, _ = FLOAT32.lower(discretize(cfg, kind), cfg, None)
        ref = Float64Reference(law)
        st = {k: np.asarray(v) for k, v in ref.initial_state(0.015, 1.0).items()}
        with np.errstate(invalid="ignore"):
            u, nxt, _ = ref.step(st, {"y": -math.inf, "r": 0.015, "r_dot": 0.0, "r_ddot": 0.0})
        assert u == law.u_min and math.isnan(nxt[INTEGRAL[kind]]), kind
