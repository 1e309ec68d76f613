"""Estimated cycles of an emulated call: each executed instruction weighted by the core's timing.

Unicorn executes the instructions but does not time them.  ``TargetEmulator(..., trace=True)``
records the address of every executed instruction (a code hook); this module disassembles the
image once (objdump of the target's toolchain: arm-none-eabi-objdump, riscv64-unknown-elf-objdump),
and ``model.cycles`` adds up the cost of each executed instruction from the core's documented
instruction timings.  A branch is *taken* when the next executed address is not the one after it
(the call's final return is taken).  The result is an estimate for a zero-wait-state memory: it
leaves out flash wait states, caches, bus contention and pipeline effects a model does not list
(e.g. in the M4 model the pipelining of neighbouring loads, which would only lower the count); an
instruction in an IT block whose condition fails is counted like an executed one (the TRM: 1
cycle, so only a load or a branch there is overcounted).

Cortex-M4F (``M4F``; Cortex-M4 TRM, tables 3-1 and 7-1)
    vldr 2, vstr 1; vldm, vstm, vpush, vpop 1 + N (N registers); vmla, vmls, vnmla, vnmls and
    the fused vfma family 3; vdiv, vsqrt 14; ldr* 2, str* 1 (the store's data phase overlaps the
    next instruction); ldm, stm, push, pop 1 + N; a taken branch (b, b<cc>, bl, bx, blx,
    cbz/cbnz) 3, not taken 1; pop {..., pc} 3 + N; mul, umull, smull 1, mla/mls 2, sdiv/udiv 12
    (worst case); everything else (ALU, vadd, vsub, vmul, vnmul, vabs, vneg, vcmp, vmrs, vmov,
    it) 1.
Cortex-M0+ (``M0PLUS``; Cortex-M0+ TRM, table 3-1 / ARMv6-M timing)
    loads and stores (ldr*, str*) 2; ldm, stm, push, pop 1 + N; pop {..., pc} 3 + N; a taken
    branch b/b<cc> 2, not taken 1; bl 3; bx, blx 2; muls 1 with the fast (single-cycle)
    multiplier, 32 with the small multiplier option (``M0PLUS_SMALL_MULTIPLIER``); everything
    else 1.
Cortex-M3 (``M3``; Cortex-M3 TRM r2p1, table 18-1 and section 18.3 "Load/store timings")
    P, the pipeline refill, is taken as 2 (the TRM: 1 to 3, by the target's width and alignment
    and whether the address was speculated), as in the M4 model.  ldr, ldrb, ldrh, ldrsb,
    ldrsh 2; str, strb, strh 2; one of these is 1 when it directly follows a single ldr* without
    writeback whose destination is not one of its address registers (18.3: neighbouring loads
    and stores pipeline their address and data phases; nothing pipelines after a store); a
    store with an immediate offset is always 1 (18.3: its data phase overlaps the next
    instruction); ldrd, strd 3; ldm, stm, push, pop 1 + N, pop/ldm {..., pc} 1 + N + P; a taken
    branch (b, b<cc>, cbz/cbnz, bl, bx, blx) 1 + P = 3, not taken 1; tbb, tbh 2 + P; mul, muls 1,
    mla/mls 2; umull, smull, umlal, smlal 5 (table 18-1: 3 to 5, ending early when the operands
    fit in 16 bits; the fixed-point operands do not, so the worst case); sdiv/udiv 12 (2 to 12 by
    the operands: the worst case); it 1 (its folding onto a preceding 16-bit instruction is not
    modelled); everything else (ALU, shifts, extends, saturation, mov) 1.
RV32IMAC (``RV32_E31``; SiFive E31 core, FE310-G000 Manual v2p3, sections 3.2 and 3.3)
    The core the emulator runs (Unicorn RISCV32_SIFIVE_E31): single-issue, in-order, five
    stages, fully bypassed, one instruction per cycle; it interlocks on read-after-write and
    write-after-write hazards, so a result's latency costs cycles only when a following
    instruction needs it early: the model issues each instruction when its source registers are
    ready (a register scoreboard over the trace).  Result latencies: lw 2; lh, lhu, lb, lbu 3;
    mul, mulh, mulhu, mulhsu 5; div, divu, rem, remu 33 (2 to 33 by the operands: the worst
    case); everything else 1; the multiplier/divider takes one operation at a time (a mul or div
    waits for the previous one to finish).  Control flow: the branch predictor (BTB, BHT, RAS)
    is not modelled: every taken branch or jump (b<cc>, j, jal, jr, jalr, ret) pays the
    mispredict penalty, 1 + 3 = 4, a not-taken branch costs 1 (as predicted); a correctly
    predicted taken branch on the real core costs 1, so loops with a warm predictor run faster
    than estimated.  Stores 1.
"""
from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from codegen.targets import TARGETS

CONDITIONS = ("eq", "ne", "cs", "hs", "cc", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt", "gt",
              "le", "al")
# objdump -d: "addr:  hex  mnemonic operands"; Thumb prints a 32-bit instruction as two halfwords
# ("f1b5 5f20"), RISC-V as one word ("00e7d463") or a compressed halfword ("832a")
_LINE_RE = re.compile(r"^\s*([0-9a-f]+):\s+([0-9a-f]{8}|[0-9a-f]{4}(?: [0-9a-f]{4})?)\s+(\S+)\s*(.*)$")


@dataclass(frozen=True)
class Insn:
    mnemonic: str       # as objdump prints it (condition and qualifiers included)
    operands: str
    size: int           # bytes


def _base(mnemonic: str, known: frozenset[str]) -> str:
    """The mnemonic without width/type qualifiers (.n, .w, .f32) and without a condition suffix
    (vldrpl -> vldr, bgt -> b), where what remains is a mnemonic of ``known``."""
    m = mnemonic.split(".")[0].lower()
    if m in known:
        return m
    if len(m) > 2 and m[-2:] in CONDITIONS and m[:-2] in known:
        return m[:-2]
    return m


def _registers(operands: str) -> int:
    """Registers in a register list {r4, r5, lr} or {s16-s19}."""
    m = re.search(r"\{([^}]*)\}", operands)
    if not m:
        return 1
    n = 0
    for part in m.group(1).split(","):
        part = part.strip()
        r = re.fullmatch(r"([a-z]+)(\d+)-[a-z]+(\d+)", part)
        n += int(r.group(3)) - int(r.group(2)) + 1 if r else 1
    return n


def _writes_pc(operands: str) -> bool:
    return bool(re.search(r"\bpc\b", operands.split("[")[0]))


_ARM_REG_RE = re.compile(r"\b(r\d{1,2}|sb|sl|fp|ip|sp|lr|pc)\b")
_SINGLE_LOADS = ("ldr", "ldrb", "ldrh", "ldrsb", "ldrsh")
_SINGLE_STORES = ("str", "strb", "strh")


def _address_registers(operands: str) -> set[str]:
    """The registers of a load's or store's address: those inside [...]."""
    m = re.search(r"\[([^\]]*)\]", operands)
    return set(_ARM_REG_RE.findall(m.group(1))) if m else set()


@dataclass(frozen=True)
class CycleModel:
    """Per-instruction cycle costs of one Arm core (see the module docstring)."""

    name: str
    core: str
    costs: tuple[tuple[str, int], ...]       # fixed cost by base mnemonic
    multi: tuple[str, ...]                   # 1 + N register-list transfers
    branches: tuple[str, ...]                # taken/not taken
    taken: int
    calls: tuple[tuple[str, int], ...]       # always taken: bl, bx, blx
    pc_load_extra: int                       # pop {..., pc}: 1 + N + this
    # Cortex-M3 (TRM 18.3): a single load or store right after a single load that does not
    # feed its address costs one cycle less; a store with an immediate offset always costs 1
    pipelined_loads: bool = False

    @property
    def known(self) -> frozenset[str]:
        return frozenset(dict(self.costs)) | frozenset(self.multi) | frozenset(self.branches) | \
            frozenset(dict(self.calls))

    def cost(self, insn: Insn, taken: bool, prev: Insn | None = None) -> int:
        """Cycles of ``insn``; ``taken`` whether the flow did not continue after it, ``prev`` the
        instruction executed before it (for the models whose costs depend on it)."""
        base = _base(insn.mnemonic, self.known)
        if base in self.branches:
            return self.taken if taken else 1
        calls = dict(self.calls)
        if base in calls:
            return calls[base]
        if base in self.multi:
            n = 1 + _registers(insn.operands)
            return n + self.pc_load_extra if base in ("pop", "ldm", "ldmia") and _writes_pc(insn.operands) else n
        c = dict(self.costs).get(base, 1)
        if self.pipelined_loads and base in _SINGLE_LOADS + _SINGLE_STORES:
            if base in _SINGLE_STORES and not re.search(r"\[[^\]]*,\s*[a-z]", insn.operands):
                return 1                    # STR Rx, [Ry, #imm] (or [Ry]): always one cycle
            if prev is not None and self._feeds_pipeline(prev, insn):
                return c - 1
        return c

    def _feeds_pipeline(self, prev: Insn, insn: Insn) -> bool:
        """Whether ``prev`` is a single load (no writeback) that ``insn`` pipelines after: its
        destination is not one of ``insn``'s address registers."""
        if _base(prev.mnemonic, self.known) not in _SINGLE_LOADS or "!" in prev.operands or \
                re.search(r"\],", prev.operands):
            return False
        dest = _ARM_REG_RE.findall(prev.operands.split(",")[0])
        return not (set(dest) & _address_registers(insn.operands))

    def is_branch(self, insn: Insn) -> bool:
        """Whether the instruction can change the flow (its cost depends on being taken)."""
        return _base(insn.mnemonic, self.known) in self.branches

    def cycles(self, trace, table: dict[int, Insn], end: int) -> int:
        """Estimated cycles of one call: ``trace`` the executed addresses in order, ``table`` the
        image's instructions by address, ``end`` the address the call returned to."""
        total = 0
        prev = None
        for i, addr in enumerate(trace):
            insn = table[addr]
            nxt = trace[i + 1] if i + 1 < len(trace) else end
            total += self.cost(insn, nxt != addr + insn.size, prev)
            prev = insn
        return total


_M4_COSTS = (("vldr", 2), ("vmla", 3), ("vmls", 3), ("vnmla", 3), ("vnmls", 3), ("vfma", 3),
             ("vfms", 3), ("vfnma", 3), ("vfnms", 3), ("vdiv", 14), ("vsqrt", 14), ("mla", 2), ("mls", 2),
             ("sdiv", 12), ("udiv", 12)) + tuple((m, 2) for m in (
                 "ldr", "ldrb", "ldrh", "ldrsb", "ldrsh", "ldrd"))
_LOADS_STORES = ("ldr", "ldrb", "ldrh", "ldrsb", "ldrsh", "str", "strb", "strh")

M4F = CycleModel(
    "Cortex-M4F (TRM timings)", "cortex-m4f", _M4_COSTS,
    ("vldm", "vldmia", "vldmdb", "vstm", "vstmia", "vstmdb", "vpush", "vpop", "ldm", "ldmia", "ldmdb",
     "stm", "stmia", "stmdb", "push", "pop"),
    ("b", "cbz", "cbnz"), 3, (("bl", 3), ("blx", 3), ("bx", 3)), 2)
M0PLUS = CycleModel(
    "Cortex-M0+ (TRM timings, fast multiplier)", "cortex-m0plus",
    tuple((m, 2) for m in _LOADS_STORES) + (("muls", 1), ("mul", 1)),
    ("ldm", "ldmia", "stm", "stmia", "push", "pop"), ("b",), 2, (("bl", 3), ("blx", 2), ("bx", 2)), 2)
M0PLUS_SMALL_MULTIPLIER = CycleModel(
    "Cortex-M0+ (TRM timings, small multiplier: muls 32)", "cortex-m0plus",
    tuple((m, 2) for m in _LOADS_STORES) + (("muls", 32), ("mul", 32)),
    M0PLUS.multi, M0PLUS.branches, M0PLUS.taken, M0PLUS.calls, M0PLUS.pc_load_extra)
_M3_P = 2                                    # pipeline refill (TRM: 1 to 3)
M3 = CycleModel(
    "Cortex-M3 (TRM timings, P = 2)", "cortex-m3",
    tuple((m, 2) for m in _LOADS_STORES) + (("ldrd", 3), ("strd", 3), ("mul", 1), ("muls", 1), ("mla", 2),
                                            ("mls", 2), ("umull", 5), ("smull", 5), ("umlal", 5), ("smlal", 5),
                                            ("sdiv", 12), ("udiv", 12), ("tbb", 2 + _M3_P), ("tbh", 2 + _M3_P)),
    ("ldm", "ldmia", "ldmdb", "stm", "stmia", "stmdb", "push", "pop"), ("b", "cbz", "cbnz"), 1 + _M3_P,
    (("bl", 1 + _M3_P), ("blx", 1 + _M3_P), ("bx", 1 + _M3_P)), _M3_P, pipelined_loads=True)


_RV_REG_RE = re.compile(r"\b(zero|ra|sp|gp|tp|fp|t[0-6]|s1[01]|s[0-9]|a[0-7]|x[0-9]{1,2})\b")
_RV_BRANCHES = frozenset(("beq", "bne", "blt", "bge", "bltu", "bgeu", "beqz", "bnez", "blez", "bgez", "bltz", "bgtz",
                          "bgt", "ble", "bgtu", "bleu"))
_RV_JUMPS = frozenset(("j", "jal", "jr", "jalr", "ret", "call", "tail"))
_RV_STORES = frozenset(("sb", "sh", "sw"))


@dataclass(frozen=True)
class PipelineModel:
    """An in-order single-issue pipeline with result latencies and interlocks (RISC-V cores: see
    the module docstring): each instruction issues one cycle after the previous one, or later
    when a source register is not ready or the multiplier/divider is busy."""

    name: str
    core: str
    latencies: tuple[tuple[str, int], ...]   # result latency by mnemonic (default 1)
    muldiv: frozenset[str]                   # one at a time on the multiplier/divider
    penalty: int                             # extra cycles of a taken branch or a jump

    def cost(self, insn: Insn, taken: bool, prev: Insn | None = None) -> int:
        """Cycles of ``insn`` alone (no stalls on earlier results): 1, plus the penalty when the
        flow did not continue after it."""
        del prev
        return 1 + (self.penalty if taken else 0)

    def is_branch(self, insn: Insn) -> bool:
        m = insn.mnemonic.split(".")[0].lower()
        return m in _RV_BRANCHES or m in _RV_JUMPS

    @staticmethod
    def registers(insn: Insn) -> tuple[str | None, tuple[str, ...]]:
        """(the register ``insn`` writes or None, the registers it reads); ``zero`` left out."""
        m = insn.mnemonic.split(".")[0].lower()
        regs = _RV_REG_RE.findall(insn.operands.split("<")[0].split("#")[0])
        if m in _RV_STORES or m in _RV_BRANCHES or m in ("j", "jr", "tail"):
            dest, srcs = None, regs
        elif m == "ret":
            dest, srcs = None, ["ra"]
        elif m in ("jal", "jalr", "call"):
            dest, srcs = "ra", (regs[1:] if len(regs) > 1 or (m == "jal" and regs) else regs)
        else:
            dest, srcs = (regs[0], regs[1:]) if regs else (None, [])
        return (None if dest in ("zero", "x0") else dest), tuple(r for r in srcs if r not in ("zero", "x0"))

    def cycles(self, trace, table: dict[int, Insn], end: int) -> int:
        """Estimated cycles of one call (arguments as ``CycleModel.cycles``): the cycle after the
        last instruction issued (the caller stalls on a late result as the next instruction would)."""
        lat = dict(self.latencies)
        ready: dict[str, int] = {}
        now = muldiv_free = 0
        for i, addr in enumerate(trace):
            insn = table[addr]
            m = insn.mnemonic.split(".")[0].lower()
            dest, srcs = self.registers(insn)
            latency = lat.get(m, 1)
            issue = max([now, *(ready.get(r, 0) for r in srcs)])
            if dest is not None:                                   # write-after-write interlock
                issue = max(issue, ready.get(dest, 0) - latency + 1)
            if m in self.muldiv:
                issue = max(issue, muldiv_free)
                muldiv_free = issue + latency
            if dest is not None:
                ready[dest] = issue + latency
            nxt = trace[i + 1] if i + 1 < len(trace) else end
            now = issue + self.cost(insn, nxt != addr + insn.size)
        return now


RV32_E31 = PipelineModel(
    "RV32IMAC (SiFive E31 pipeline; taken branches mispredicted)", "rv32imac",
    (("lw", 2), ("lh", 3), ("lhu", 3), ("lb", 3), ("lbu", 3), ("mul", 5), ("mulh", 5), ("mulhu", 5), ("mulhsu", 5),
     ("div", 33), ("divu", 33), ("rem", 33), ("remu", 33)),
    frozenset(("mul", "mulh", "mulhu", "mulhsu", "div", "divu", "rem", "remu")), 3)

MODELS: dict[str, CycleModel | PipelineModel] = {"cortex-m4f": M4F, "cortex-m0plus": M0PLUS, "cortex-m3": M3,
                                                 "rv32imac": RV32_E31}


def model_for(target: str, small_multiplier: bool = False) -> CycleModel | PipelineModel | None:
    """The cycle model of a target (None where there is none: Cortex-M7)."""
    if target == "cortex-m0plus" and small_multiplier:
        return M0PLUS_SMALL_MULTIPLIER
    return MODELS.get(target)


def documentation() -> list[str]:
    """The models as Markdown (one bullet per core), from this module's docstring: what
    benchmarks/RESULTS.md's "Cycle model" section says."""
    doc = __doc__ or ""
    intro, _, cores = doc.partition("\n\n")[2].partition("\n\n")
    lines = [" ".join(intro.split()).replace("``", "`"), ""]
    for m in re.finditer(r"^(\S.*)\n((?:    .*\n?)+)", cores, re.M):
        head, text = m.group(1).replace("``", "`"), " ".join(m.group(2).split()).replace("``", "`")
        name, _, source = head.partition(" (")
        lines.append(f"- {name} ({source}: {text}")
    return lines


@lru_cache(maxsize=32)
def _disassemble(elf: str, mtime: float, objdump: str, comment: str) -> dict[int, Insn]:
    proc = subprocess.run([objdump, "-d", elf], capture_output=True, text=True, check=True)
    table = {}
    for line in proc.stdout.splitlines():
        m = _LINE_RE.match(line)
        if not m or m.group(3).startswith("."):
            continue
        size = len(m.group(2).replace(" ", "")) // 2
        table[int(m.group(1), 16)] = Insn(m.group(3), m.group(4).split(comment)[0].strip(), size)
    return table


def disassemble(elf: Path, target: str) -> dict[int, Insn]:
    """Every instruction of the image by address (objdump -d of the target's toolchain)."""
    t = TARGETS[target]
    objdump = t.compiler.replace("-gcc", "-objdump")
    elf = Path(elf)
    # the comment objdump appends: "@ 0x38" on Arm ("#" is an immediate there), "# <sym>" on RISC-V
    return _disassemble(str(elf), elf.stat().st_mtime, objdump, " #" if t.isa == "riscv32" else "@")
