"""host_sim.cycles: the per-core cycle model of the emulated step (TRM timings, taken branches)."""
from __future__ import annotations

import pytest

from codegen.config import load_config
from codegen.targets import TARGETS
from host_sim.emulation import bit_exact as emulate
from host_sim.emulation import cycles
from host_sim.emulation.emulator import MAGIC_RETURN

from helpers import PAPER, have

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.riscv, pytest.mark.unicorn]


def _i(text: str, size: int = 4) -> cycles.Insn:
    mnemonic, _, operands = text.partition(" ")
    return cycles.Insn(mnemonic, operands, size)


@pytest.mark.parametrize("text,taken,want", [
    ("vldr s15, [pc, #8]", False, 2), ("vldrmi s15, [pc, #8]", False, 2), ("vstr s0, [r0]", False, 1),
    ("vldmia r0, {s0-s3}", False, 5), ("vpush {s16-s17}", False, 3), ("vmla.f32 s0, s1, s2", False, 3),
    ("vnmls.f32 s0, s1, s2", False, 3), ("vfma.f32 s0, s1, s2", False, 3), ("vsqrt.f32 s0, s1", False, 14),
    ("vmul.f32 s0, s1, s2", False, 1), ("vmls.f32 s0, s1, s2", False, 3), ("vmrs APSR_nzcv, fpscr", False, 1),
    ("bgt.n 10", True, 3), ("bgt.n 10", False, 1), ("bls.w 10", True, 3), ("b.n 10", True, 3),
    ("bx lr", True, 3), ("bl 100", True, 3), ("cbz r0, 10", False, 1), ("itet mi", False, 1),
    ("bics r0, r1", False, 1), ("movs r0, #0", False, 1), ("ldr r0, [r1]", False, 2),
    ("push {r4, r5, lr}", False, 4), ("pop {r4, pc}", True, 5),
])
def test_m4f_costs(text, taken, want):
    assert cycles.M4F.cost(_i(text), taken) == want


@pytest.mark.parametrize("text,taken,want,small", [
    ("ldr r0, [r1, #4]", False, 2, 32), ("str r0, [r1]", False, 2, 32), ("muls r0, r1", False, 1, 32),
    ("bne.n 10", True, 2, 2), ("bne.n 10", False, 1, 1), ("bl 100", True, 3, 3), ("bx lr", True, 2, 2),
    ("adds r0, #1", False, 1, 1), ("pop {r4, r5, pc}", True, 6, 6), ("ldmia r0!, {r1, r2}", False, 3, 3),
])
def test_m0plus_costs(text, taken, want, small):
    assert cycles.M0PLUS.cost(_i(text, 2), taken) == want
    got = cycles.M0PLUS_SMALL_MULTIPLIER.cost(_i(text, 2), taken)
    assert got == (32 if text.startswith("muls") else want)


@pytest.mark.parametrize("text,taken,want", [
    ("ldr r0, [r1, #4]", False, 2), ("ldr.w r0, [pc, #8]", False, 2), ("str r0, [r1, #4]", False, 1),
    ("str r0, [r1]", False, 1), ("str r0, [r1, r2]", False, 2), ("strb.w r0, [r1, r2, lsl #2]", False, 2),
    ("ldrd r0, r1, [r2]", False, 3), ("strd r0, r1, [sp, #8]", False, 3), ("push {r4, r5, lr}", False, 4),
    ("stmdb sp!, {r4, r5, r6, r7, r8, r9, sl, fp, lr}", False, 10), ("pop {r4, pc}", True, 5),
    ("ldmia.w sp!, {r4, r5, pc}", True, 6), ("bne.n 10", True, 3), ("bne.n 10", False, 1), ("b.n 10", True, 3),
    ("cbz r0, 10", True, 3), ("bl 100", True, 3), ("bx lr", True, 3), ("tbb [pc, r0]", True, 4),
    ("mul.w r0, r1, r2", False, 1), ("muls r0, r1", False, 1), ("mla r0, r1, r2, r3", False, 2),
    ("mls r0, r1, r2, r3", False, 2), ("smull r0, r1, r2, r3", False, 5), ("umlal r0, r1, r2, r3", False, 5),
    ("sdiv r0, r1, r2", False, 12), ("udiv r0, r1, r2", False, 12), ("it ge", False, 1), ("itt lt", False, 1),
    ("movge.w r5, #671088640", False, 1), ("ubfx r0, r1, #2, #3", False, 1), ("add.w r0, r1, r2, asr #3", False, 1),
])
def test_m3_costs(text, taken, want):
    assert cycles.M3.cost(_i(text), taken) == want


@pytest.mark.parametrize("prev,text,want", [
    ("ldr r0, [r1]", "ldr r1, [r2]", 1),              # TRM 18.3: LDR R0,[R1]; LDR R1,[R2]: 3 cycles
    ("ldr r0, [r1, r2]", "str r0, [r3, #20]", 1),     # the store writes what the load loaded: 3 cycles
    ("ldr r0, [r1, r2]", "str r1, [r3, r2]", 1),      # 3 cycles
    ("ldr r0, [r1]", "ldr r2, [r0, #4]", 2),          # the load feeds the next address: not pipelined
    ("ldr r0, [r1]", "str r2, [r3, r0]", 2),
    ("ldr r0, [r1], #4", "ldr r2, [r3]", 2),          # writeback: not pipelined
    ("ldr r0, [r1, #4]!", "ldr r2, [r3]", 2),
    ("str r0, [r1]", "ldr r2, [r3]", 2),              # nothing pipelines after a store
    ("ldmia r0!, {r1, r2}", "ldr r3, [r4]", 2),       # nor after ldm
    ("adds r0, #1", "ldr r1, [r2]", 2),
])
def test_m3_neighbouring_loads_pipeline(prev, text, want):
    assert cycles.M3.cost(_i(text), False, _i(prev)) == want
    trace_cost = cycles.M3.cycles([0, 4], {0: _i(prev), 4: _i(text)}, 8)
    assert trace_cost == cycles.M3.cost(_i(prev), False) + want
    assert cycles.M4F.cost(_i(text), False, _i(prev)) == cycles.M4F.cost(_i(text), False)   # M4: not modelled


@pytest.mark.parametrize("text,dest,srcs", [
    ("add a5,a5,-820", "a5", ("a5",)), ("lui a5,0x28000", "a5", ()), ("mv t1,a0", "t1", ("a0",)),
    ("sw s0,12(sp)", None, ("s0", "sp")), ("lw t0,0(t1)", "t0", ("t1",)), ("bge a5,a4,16 <esostc_step+0x16>", None,
                                                                           ("a5", "a4")),
    ("beqz a5,30 <esostc_step+0x30>", None, ("a5",)), ("j 42 <esostc_step+0x42>", None, ()), ("ret", None, ("ra",)),
    ("jal 1a4 <memcpy>", "ra", ()), ("jalr a5", "ra", ("a5",)), ("mul s11,s10,a1", "s11", ("s10", "a1")),
    ("li zero,1", None, ()), ("add a0,zero,a1", "a0", ("a1",)), ("sll a6,a6,0x2", "a6", ("a6",)),
])
def test_rv32_registers(text, dest, srcs):
    assert cycles.RV32_E31.registers(_i(text)) == (dest, srcs)


def test_rv32_pipeline():
    """E31: one instruction a cycle; lw 2, mul 5 cycles of result latency; interlocks; taken 1 + 3."""
    m = cycles.RV32_E31
    assert m.cost(_i("add a0,a0,a1"), False) == 1 and m.cost(_i("bnez a0,10"), True) == 4
    assert m.cost(_i("ret", 2), True) == 4 and m.cost(_i("bnez a0,10"), False) == 1

    def run(*texts):
        table = {4 * k: _i(t) for k, t in enumerate(texts)}
        return m.cycles(list(table), table, 4 * len(texts))          # falls through to the end: not taken
    assert run("add a0,a0,a1", "add a0,a0,a1", "add a0,a0,a1") == 3     # fully bypassed
    assert run("lw a5,0(a0)", "add a4,a5,a5") == 3                       # load-use: one stall
    assert run("lw a5,0(a0)", "add a4,a3,a3") == 2                       # independent: none
    assert run("lh a5,0(a0)", "add a4,a5,a5") == 4
    assert run("mul a5,a0,a1", "add a4,a5,a5") == 6                      # 5-cycle multiply
    assert run("mul a5,a0,a1", "add a3,a1,a1", "add a2,a1,a1", "add a4,a5,a5") == 6   # latency hidden
    assert run("mul a5,a0,a1", "mul a4,a2,a3") == 6                      # one multiply at a time
    assert run("div a5,a0,a1", "add a4,a5,a5") == 34                     # worst-case divide
    assert run("sw a5,0(a0)", "sw a4,4(a0)") == 2
    assert run("mul a5,a0,a1", "li a5,1") == 6                           # write-after-write interlock
    table = {0: _i("beqz a0,8"), 4: _i("add a0,a0,a1"), 8: _i("ret", 2)}
    assert m.cycles([0, 8], table, MAGIC_RETURN) == 4 + 4               # taken branch, return
    assert m.cycles([0, 4, 8], table, MAGIC_RETURN) == 1 + 1 + 4


def test_the_docstring_documents_every_model():
    doc = cycles.documentation()
    bullets = [line for line in doc if line.startswith("- ")]
    assert [b.split(" (")[0] for b in bullets] == ["- Cortex-M4F", "- Cortex-M0+", "- Cortex-M3", "- RV32IMAC"]
    for model in {*cycles.MODELS.values(), cycles.M0PLUS_SMALL_MULTIPLIER}:
        name = next(k for k, v in vars(cycles).items() if v is model)
        assert f"`{name}`" in "\n".join(doc), name


def test_taken_is_read_from_the_trace():
    """A branch is taken when the next executed address is not the one after it; the last
    instruction's successor is the return address."""
    table = {0: _i("vcmpe.f32 s0, #0.0"), 4: _i("vmrs APSR_nzcv, fpscr"), 8: _i("bgt.n 14", 2),
             10: _i("vldr s0, [pc, #4]"), 14: _i("bx lr", 2)}
    assert cycles.M4F.cycles([0, 4, 8, 14], table, MAGIC_RETURN) == 1 + 1 + 3 + 3          # taken
    assert cycles.M4F.cycles([0, 4, 8, 10, 14], table, MAGIC_RETURN) == 1 + 1 + 1 + 2 + 3  # not taken


def test_models_per_target():
    assert cycles.model_for("cortex-m4f") is cycles.M4F
    assert cycles.model_for("cortex-m0plus") is cycles.M0PLUS
    assert cycles.model_for("cortex-m0plus", small_multiplier=True) is cycles.M0PLUS_SMALL_MULTIPLIER
    assert cycles.model_for("cortex-m3") is cycles.M3 and cycles.model_for("rv32imac") is cycles.RV32_E31
    assert cycles.model_for("cortex-m7") is None


@pytest.mark.parametrize("target", ["cortex-m4f", "cortex-m0plus", "cortex-m3", "rv32imac"])
@pytest.mark.slow
def test_the_emulated_step_reports_estimated_cycles(cache_env, target):
    assert have(TARGETS[target].compiler)
    rep = emulate.compare_with_host(load_config(PAPER), "eso-stc", target, 60)
    assert rep.passed and len(rep.cycles) == len(rep.insns) == rep.vectors
    # every instruction costs at least one cycle, loads, the square root and the return more
    assert all(c > n for c, n in zip(rep.cycles, rep.insns))
    assert rep.cycle_model and any("estimated cycles per step" in line for line in rep.lines())
