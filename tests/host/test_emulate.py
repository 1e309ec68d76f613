"""The cross-compiled step, run in Unicorn, is bit-identical to the host cffi build of the same C."""
from __future__ import annotations

import re
import struct

import numpy as np
import pytest
import unicorn  # noqa: F401  (installed by scripts/setup.sh with the test extras)

from codegen.config import load_config
from codegen.pipeline import with_target
from codegen.targets import TARGETS
from codegen.transform import stored_states
from host_sim.emulation import bit_exact as emulate
from host_sim.loop.simulate import rendered_for

from helpers import PAPER, have

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.riscv, pytest.mark.unicorn]

N = 1000

CASES = [("cortex-m4f", "eso-stc"), ("cortex-m7", "eso-stc"), ("cortex-m3", "eso-stc"),
         ("cortex-m0plus", "eso-stc"), ("rv32imac", "eso-stc"),
         ("cortex-m4f", "stc"), ("cortex-m4f", "pid"), ("cortex-m3", "stc"), ("cortex-m3", "pid")]


def _needs(target: str) -> None:
    # scripts/setup.sh installs every cross compiler: a missing one is a set-up defect, not a skip
    assert have(TARGETS[target].compiler), f"{TARGETS[target].compiler} not installed: run scripts/setup.sh"


@pytest.fixture(scope="module")
def cfg():
    return load_config(PAPER)


@pytest.mark.parametrize("target,kind", CASES)
@pytest.mark.slow
def test_bit_identical_to_host(cache_env, cfg, target, kind):
    _needs(target)
    rep = emulate.compare_with_host(cfg, kind, target, N)
    print("\n".join(rep.lines()))
    assert rep.number_format == TARGETS[target].number_format      # "auto" in the paper config
    assert rep.vectors >= N
    assert rep.mismatch_count == 0, rep.mismatches
    assert rep.init_ok
    lo, med, hi = rep.insn_stats
    assert 20 < lo <= med <= hi < 5000
    assert rep.sizes["text"] > 0 and rep.sizes["bss"] == 0
    if TARGETS[target].fpu and kind != "pid":
        assert any("vsqrt.f32 (inline)" in n and "calls nothing" in n for n in rep.notes), rep.notes


def _nudge(pattern: str, bump):
    """An edit of the host's copy of the C: the number matched by group 1 of ``pattern`` changed."""
    def edit(text: str) -> str:
        m = re.search(pattern, text)
        assert m, pattern
        return text[:m.start(1)] + bump(m.group(1)) + text[m.end(1):]
    return edit


@pytest.mark.parametrize("target,pattern,bump,member", [
    # float32: the coefficient of e in the update of d_bar = d_hat / g0 changed in its 7th digit
    ("cortex-m4f", r"st->d_bar = .*?\(([0-9.]+)f\*e\)", lambda s: f"{float(s) * (1 + 1e-6):.9g}", "d_bar"),
    # fixed point: the first raw multiplier written in the d_bar update (one term a line) off by 1 ppm (at least 1)
    ("cortex-m3", r"(?s)st->d_bar = d_bar \+ .*? \* ([0-9]+)U", lambda s: str(int(s) + max(1, int(s) // 1_000_000)),
     "d_bar"),
])
@pytest.mark.slow
def test_a_difference_is_detected(cache_env, cfg, target, pattern, bump, member):
    _needs(target)
    rep = emulate.compare_with_host(cfg, "eso-stc", target, 300, host_c_edit=_nudge(pattern, bump))
    print("\n".join(rep.lines()))
    assert not rep.passed
    assert rep.mismatch_count > 10
    assert f"{member} host" in rep.mismatches[0]


def test_rounding_mode_of_the_target_is_detected(cache_env, cfg):
    _needs("cortex-m4f")
    rep = emulate.compare_with_host(cfg, "eso-stc", "cortex-m4f", 300, fpscr=3 << 22)   # round toward zero
    assert rep.mismatch_count > 250


def _pair(cfg, target, kind, tmp_path, fpscr=0):
    rendered = rendered_for(with_target(cfg, target), kind)
    pair, _notes, _sizes = emulate.build_pair(rendered, target, tmp_path, fpscr=fpscr)
    return rendered, pair


def test_flush_to_zero_matters_only_for_subnormals(cache_env, cfg, tmp_path):
    """FZ = 1 changes no verification vector, but does change a step from a subnormal state:
    x2_hat = 1e-40 with y = r and r_dot = 0 makes s subnormal, flushed to 0, so sgn(s) = 0."""
    _needs("cortex-m4f")
    rendered, pair = _pair(cfg, "cortex-m4f", "eso-stc", tmp_path / "ieee")
    _r, pair_fz = _pair(cfg, "cortex-m4f", "eso-stc", tmp_path / "fz", fpscr=1 << 24)
    tiny = struct.unpack("<f", struct.pack("<f", 1e-40))[0]
    assert 0.0 < tiny < 1.2e-38
    y = struct.unpack("<f", struct.pack("<f", 0.1))[0]
    model = {"x1_hat": [y], "x2_hat": [tiny], "d_hat": [-300.0], "v": [0.0]}
    states = {k: np.asarray(v, dtype=np.float32).tolist() for k, v in stored_states(rendered.law, model).items()}
    inputs = [[y], [y], [0.0], [0.0]]
    assert pair.run(states, inputs)[0] == 0
    count, shown, _ = pair_fz.run(states, inputs)
    integral = rendered.law.states[3].name       # v, or v_bar = v / g0 (codegen.transform)
    assert count == 1 and f"{integral} host" in shown[0], shown
    vec_states, vec_inputs = emulate.vectors_for(rendered, with_target(cfg, "cortex-m4f"), 300, 7)
    assert pair_fz.run(vec_states, vec_inputs)[0] == 0


def test_models_enforce_the_instruction_set(cache_env, cfg, tmp_path):
    """The Unicorn model really is the requested one: ARMv7-M code faults on the M0 model, FPU
    code on the M3 model (so the M0+ and M3 results were not obtained on a larger core)."""
    for t in ("cortex-m3", "cortex-m4f"):
        _needs(t)
    m3 = rendered_for(with_target(cfg, "cortex-m3"), "eso-stc")
    m4 = rendered_for(with_target(cfg, "cortex-m4f"), "eso-stc")
    _p3, _, _ = emulate.build_pair(m3, "cortex-m3", tmp_path / "m3")
    _p4, _, _ = emulate.build_pair(m4, "cortex-m4f", tmp_path / "m4")
    elf3 = tmp_path / "m3" / "target-cortex-m3" / "esostc.elf"
    elf4 = tmp_path / "m4" / "target-cortex-m4f" / "esostc.elf"
    st = bytes(16)
    with pytest.raises(emulate.EmulateError, match="fault"):
        emulate.TargetEmulator(elf3, "esostc", "cortex-m0plus", float_args=False).step(st, (0, 0, 0, 0))
    with pytest.raises(emulate.EmulateError, match="fault"):
        emulate.TargetEmulator(elf4, "esostc", "cortex-m3", float_args=False).step(st, (0, 0, 0, 0))
    # and each image runs on its own model
    emulate.TargetEmulator(elf3, "esostc", "cortex-m3", float_args=False).step(st, (0, 0, 0, 0))
    emulate.TargetEmulator(elf4, "esostc", "cortex-m4f", float_args=True).step(st, (0, 0, 0, 0))


def test_instruction_count_is_exact(cache_env, cfg, tmp_path):
    """The code hook's count N is exact: the call returns after N instructions, not after N - 1."""
    _needs("cortex-m0plus")
    rendered, pair = _pair(cfg, "cortex-m0plus", "eso-stc", tmp_path)
    states, inputs = emulate.vectors_for(rendered, with_target(cfg, "cortex-m0plus"), 3, 11)
    emu = pair.emu
    for i in range(3):
        st = struct.pack("<4i", *(states[k][i] for k in pair.names))
        args = tuple(col[i] for col in inputs)
        n = emu.step(st, args).insns
        for budget, returns in ((n - 1, False), (n, True)):
            emu._prepare()
            emu.uc.mem_write(emulate.STATE_ADDR, st)
            emu.uc.reg_write(emu._reg("r0"), emulate.STATE_ADDR)
            for j, x in enumerate(args[:3]):
                emu.uc.reg_write(emu._reg(f"r{j + 1}"), x & 0xFFFFFFFF)
            emu.uc.mem_write(emulate.STACK_TOP, struct.pack("<i", args[3]))
            emu.uc.emu_start(emu.step_addr | 1, emulate.MAGIC_RETURN, count=budget)
            assert (emu.uc.reg_read(emu._reg("pc")) == emulate.MAGIC_RETURN) is returns


def test_emulate_report_lines(cache_env, cfg):
    _needs("cortex-m4f")
    lines = emulate.emulate_report(cfg, "eso-stc", "cortex-m4f", 200)
    assert "bit-identical" in lines[1] and "instructions per step" in lines[2]
    assert emulate.emulate_report(cfg, "eso-stc", "no-such-target", 10)[0].startswith("emulator: no model")
