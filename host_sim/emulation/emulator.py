"""The target image in an instruction-set emulator (Unicorn): ``TargetEmulator`` loads the ELF's
PT_LOAD segments (``host_sim.toolchain.elf.read_image``) into one Unicorn instance per target and calls
the step once per vector by setting the argument registers of the target's ABI (Arm AAPCS
hard-float or soft-float/integer, RISC-V ilp32), returning to a magic address where the
emulation stops. Executed instructions are counted by a code hook; with ``trace=True`` it also
records their addresses (``StepResult.trace``), from which ``host_sim.emulation.cycles`` estimates the
cycles. The image is the one
``host_sim.toolchain.emulator_image.build_target_object`` links (its memory layout is defined there).

Emulator models (Unicorn 2.1 = QEMU 5 CPU models):

=============  =====================  ===================================================
target         Unicorn model          why
=============  =====================  ===================================================
cortex-m4f     ``CORTEX_M4``          the same core (ARMv7E-M + FPv4-SP)
cortex-m7      ``CORTEX_M7``          ARMv7E-M; QEMU's M7 has FPv5 with double precision,
                                      a superset of fpv5-sp-d16 (the code is compiled
                                      for the single-precision unit only)
cortex-m3      ``CORTEX_M3``          the same core (ARMv7-M, no FPU)
cortex-m0plus  ``CORTEX_M0``          M0 and M0+ implement the same ISA (ARMv6-M: Thumb-1
                                      plus BL/DMB/DSB/ISB/MRS/MSR); they differ in pipeline,
                                      MPU/VTOR and I/O port, none of which changes what an
                                      instruction computes or how many execute. QEMU's M0
                                      model faults on ARMv7-M-only encodings, so it also
                                      checks the compiler kept to ARMv6-M.
rv32imac       ``RISCV32_SIFIVE_E31`` SiFive E31 = RV32IMAC, exactly the target's ISA
=============  =====================  ===================================================

The engine is opened in ``UC_MODE_THUMB`` without ``UC_MODE_MCLASS``: with MCLASS, Unicorn
2.1.4 builds a Cortex-M33 whatever ``ctl_set_cpu_model`` asked for (``ctl_get_cpu_model``
answers 11); the M models chosen here are M-profile CPUs by themselves (``mrs r0, msp`` runs,
the M0 model rejects ``smull``, the M3 model rejects VFP; tests/host/test_emulate.py checks both).

The M-profile system control space (CPACR at 0xE000ED88) is not emulated by Unicorn (the address
is unmapped); its reset of the FPU models already grants CP10/CP11 access (a VFP instruction
runs without a NOCP fault, ``_probe_fpu`` checks it). FPSCR is written before every call:
0 = round to nearest, FZ = 0 (subnormals kept), DN = 0 -- the IEEE default the host (SSE, MXCSR
default) computes with. On a chip, the step matches the host only if the FPSCR it runs with has
FZ, DN and RMode at 0 (check the startup code, and FPDSCR, whose mode bits a handler's FP
context starts from): any other rounding mode changes nearly every vector, and FZ = 1 changes a
step from a subnormal state (x2_hat = 1e-40 with y = r, r_dot = 0: sgn(s) = 0 instead of 1).
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen.errors import BuildError, EmulateError, MissingPackageError
from codegen.targets import TARGETS
from host_sim.toolchain.elf import read_image
from host_sim.toolchain.emulator_image import RAM_BASE, RAM_IMAGE_SIZE, RAM_SIZE, ROM_BASE, ROM_SIZE

STATE_ADDR = RAM_BASE + RAM_IMAGE_SIZE           # the caller's state struct (after .data/.bss)
STACK_TOP = RAM_BASE + RAM_SIZE - 0x100          # 8- and 16-byte aligned
MAGIC_RETURN = ROM_BASE + ROM_SIZE - 0x100       # return address: emulation stops here
INSN_LIMIT = 2_000_000                           # a runaway step is an error, not a hang

UNICORN_MODELS = {
    "cortex-m4f": "UC_CPU_ARM_CORTEX_M4",
    "cortex-m7": "UC_CPU_ARM_CORTEX_M7",
    "cortex-m3": "UC_CPU_ARM_CORTEX_M3",
    "cortex-m0plus": "UC_CPU_ARM_CORTEX_M0",
    "rv32imac": "UC_CPU_RISCV32_SIFIVE_E31",
}
MODEL_NOTES = {
    "cortex-m4f": "Unicorn CORTEX_M4 (same core, FPv4-SP)",
    "cortex-m7": "Unicorn CORTEX_M7 (ARMv7E-M; its FPv5 also has double precision, a superset of fpv5-sp-d16)",
    "cortex-m3": "Unicorn CORTEX_M3 (same core)",
    "cortex-m0plus": "Unicorn CORTEX_M0 (ARMv6-M, the same ISA as the M0+; faults on ARMv7-M encodings)",
    "rv32imac": "Unicorn RISCV32_SIFIVE_E31 (RV32IMAC, the same ISA)",
}


@dataclass
class StepResult:
    ret: int                    # raw 32 bits of the return value
    state: bytes                # the state struct after the call
    insns: int                  # instructions executed by the call
    trace: tuple[int, ...] | None = None   # their addresses in order (TargetEmulator(trace=True))


def require_unicorn():
    """The unicorn module, or a one-line refusal: unicorn is an optional (test) extra, imported only when an
    emulation is asked for (importing this module, for esostc verify or --help, must not need it)."""
    try:
        import unicorn  # noqa: PLC0415
    except ImportError as exc:
        raise MissingPackageError(f"the instruction-set emulator needs unicorn, which is not installed ({exc}): "
                                  "pip install unicorn (the test extra; scripts/setup.sh installs it)") from None
    return unicorn


class TargetEmulator:
    """One Unicorn instance holding one target image; ``step`` calls ``<prefix>_step`` once."""

    def __init__(self, elf: Path, prefix: str, target: str, float_args: bool, count: bool = True,
                 fpscr: int = 0, trace: bool = False):
        unicorn = require_unicorn()
        from unicorn import arm_const, riscv_const  # noqa: PLC0415

        self._uc_error = unicorn.UcError
        self.fpscr = fpscr                    # written before every call (FPU targets)

        self.target = target
        self.t = TARGETS[target]
        self.prefix = prefix
        self.float_args = float_args          # float32 args/return (else int32 or pointer)
        self.hard_float = float_args and self.t.isa == "thumb" and self.t.fpu
        try:
            self.image = read_image(elf)
        except BuildError as exc:
            raise EmulateError(str(exc)) from None
        for fn in (f"{prefix}_step", f"{prefix}_init"):
            if fn not in self.image.symbols:
                raise EmulateError(f"{elf}: no symbol {fn}")
        self.step_addr = self.image.symbols[f"{prefix}_step"][0]
        self.init_addr = self.image.symbols[f"{prefix}_init"][0]
        self.model = UNICORN_MODELS[target]
        if self.t.isa == "thumb":
            rc = self.rc = arm_const
            # Not UC_MODE_MCLASS: with it Unicorn 2.1 always builds a Cortex-M33 and silently
            # ignores the model set here. The M models below are M-profile CPUs by themselves.
            self.uc = unicorn.Uc(unicorn.UC_ARCH_ARM, unicorn.UC_MODE_THUMB)
            self.uc.ctl_set_cpu_model(getattr(rc, self.model))
        elif self.t.isa == "riscv32":
            rc = self.rc = riscv_const
            self.uc = unicorn.Uc(unicorn.UC_ARCH_RISCV, unicorn.UC_MODE_RISCV32)
            self.uc.ctl_set_cpu_model(getattr(rc, self.model))
        else:
            raise EmulateError(f"{target}: no emulator for ISA {self.t.isa!r}")
        got = self.uc.ctl_get_cpu_model()
        if got != getattr(rc, self.model):
            raise EmulateError(f"{target}: Unicorn built CPU model {got}, not {self.model}")
        self.uc.mem_map(ROM_BASE, ROM_SIZE, unicorn.UC_PROT_READ | unicorn.UC_PROT_EXEC)
        self.uc.mem_map(RAM_BASE, RAM_SIZE, unicorn.UC_PROT_ALL)
        for vaddr, data, memsz in self.image.segments:
            if not (ROM_BASE <= vaddr < ROM_BASE + ROM_SIZE or RAM_BASE <= vaddr < RAM_BASE + RAM_SIZE):
                raise EmulateError(f"{elf}: segment at 0x{vaddr:08x} outside the emulator's maps")
            self.uc.mem_write(vaddr, data + bytes(memsz - len(data)))
        self._ram_image = bytes(self.uc.mem_read(RAM_BASE, RAM_IMAGE_SIZE))   # .data/.bss as loaded
        self.insns = 0
        self.elf = Path(elf)
        self.trace: list[int] | None = [] if trace else None
        if trace:
            executed = self.trace

            def on_code_traced(_uc, addr, _size, _ud):
                self.insns += 1
                executed.append(addr)
            self.uc.hook_add(unicorn.UC_HOOK_CODE, on_code_traced)
        elif count:
            def on_code(_uc, _addr, _size, _ud):
                self.insns += 1
            self.uc.hook_add(unicorn.UC_HOOK_CODE, on_code)
        if self.hard_float:
            self._probe_fpu()

    # -- registers of the ABI
    def _reg(self, name: str) -> int:
        return getattr(self.rc, ("UC_ARM_REG_" if self.t.isa == "thumb" else "UC_RISCV_REG_") + name.upper())

    def _prepare(self) -> None:
        uc = self.uc
        uc.mem_write(RAM_BASE, self._ram_image)        # every call starts from the loaded .data/.bss
        if self.t.isa == "thumb":
            uc.reg_write(self._reg("sp"), STACK_TOP)
            uc.reg_write(self._reg("lr"), MAGIC_RETURN | 1)
            if self.t.fpu:
                uc.reg_write(self._reg("fpscr"), self.fpscr)   # 0: RN, FZ = 0, DN = 0, as the host
        else:
            uc.reg_write(self._reg("sp"), STACK_TOP)
            uc.reg_write(self._reg("ra"), MAGIC_RETURN)

    def _run(self, addr: int) -> int:
        self.insns = 0
        if self.trace is not None:
            self.trace.clear()
        start = addr | 1 if self.t.isa == "thumb" else addr
        try:
            self.uc.emu_start(start, MAGIC_RETURN, count=INSN_LIMIT)
        except self._uc_error as exc:
            pc = self.uc.reg_read(self._reg("pc"))
            raise EmulateError(f"{self.target}: emulation fault at pc=0x{pc:08x}: {exc}") from None
        pc = self.uc.reg_read(self._reg("pc"))
        if pc != MAGIC_RETURN:
            raise EmulateError(f"{self.target}: the call did not return (pc=0x{pc:08x} after {INSN_LIMIT} "
                               f"instructions at most)")
        return self.insns

    def _probe_fpu(self) -> None:
        """The step's VFP instructions run only if CP10/CP11 are enabled: check on a vsqrt.f32."""
        code = bytes.fromhex("b1eec00a7047")        # vsqrt.f32 s0, s0 ; bx lr
        at = MAGIC_RETURN - 0x40
        self.uc.mem_write(at, code)
        self._prepare()
        self.uc.reg_write(self._reg("s0"), f32_bits(2.0))
        self._run(at)
        got = self.uc.reg_read(self._reg("s0"))
        if got != f32_bits(float(np.sqrt(np.float32(2.0)))):
            raise EmulateError(f"{self.target}: FPU probe returned 0x{got:08x}")

    # -- calls
    def step(self, state: bytes, args: tuple[int, int, int, int]) -> StepResult:
        """``<prefix>_step(st, a1..a4)``; ``args`` are the raw 32-bit patterns (float or int32)."""
        uc = self.uc
        self._prepare()
        uc.mem_write(STATE_ADDR, state)
        a = [x & 0xFFFFFFFF for x in args]
        if self.t.isa == "thumb":
            uc.reg_write(self._reg("r0"), STATE_ADDR)
            if self.hard_float:                      # AAPCS-VFP: floats in s0-s3, result in s0
                for i, x in enumerate(a):
                    uc.reg_write(self._reg(f"s{i}"), x)
            else:                                    # AAPCS base: r1-r3, the fifth at [sp]
                for i, x in enumerate(a[:3]):
                    uc.reg_write(self._reg(f"r{i + 1}"), x)
                uc.mem_write(STACK_TOP, struct.pack("<I", a[3]))
        else:                                        # ilp32: a0 = st, a1..a4, result in a0
            uc.reg_write(self._reg("a0"), STATE_ADDR)
            for i, x in enumerate(a):
                uc.reg_write(self._reg(f"a{i + 1}"), x)
        n = self._run(self.step_addr)
        if self.hard_float:
            ret = uc.reg_read(self._reg("s0"))
        else:
            ret = uc.reg_read(self._reg("r0" if self.t.isa == "thumb" else "a0"))
        return StepResult(ret & 0xFFFFFFFF, bytes(uc.mem_read(STATE_ADDR, len(state))), n,
                          tuple(self.trace) if self.trace is not None else None)

    def init(self, size: int, y0_bits: int, u0_bits: int) -> bytes:
        """``<prefix>_init(st, y0, u0)``; returns the state bytes."""
        uc = self.uc
        self._prepare()
        uc.mem_write(STATE_ADDR, bytes(size))
        if self.t.isa == "thumb":
            uc.reg_write(self._reg("r0"), STATE_ADDR)
            uc.reg_write(self._reg("s0" if self.hard_float else "r1"), y0_bits & 0xFFFFFFFF)
            uc.reg_write(self._reg("s1" if self.hard_float else "r2"), u0_bits & 0xFFFFFFFF)
        else:
            uc.reg_write(self._reg("a0"), STATE_ADDR)
            uc.reg_write(self._reg("a1"), y0_bits & 0xFFFFFFFF)
            uc.reg_write(self._reg("a2"), u0_bits & 0xFFFFFFFF)
        self._run(self.init_addr)
        return bytes(uc.mem_read(STATE_ADDR, size))


def f32_bits(x: float) -> int:
    """The IEEE single-precision bit pattern of ``x``."""
    return struct.unpack("<I", struct.pack("<f", x))[0]
