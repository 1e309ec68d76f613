"""Build the emulator's image of a target: compile ``<prefix>.c`` with the target profile's
compiler and flags and link a minimal freestanding image (own linker script, no start files,
unused sections collected). The emulator (``host_sim.emulation.emulator``) calls ``<prefix>_step``
directly, so no start-up code is needed. Also the disassembly the emulation report quotes.

Sizes of the object and of the image: ``host_sim.toolchain.elf.sizes``.
"""
from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

from codegen.errors import EmulateError
from codegen.targets import TARGETS, Target

from .cross import require_compiler

# Memory layout of the freestanding image (the emulator maps the same two regions).
ROM_BASE, ROM_SIZE = 0x00000000, 0x00100000      # .text/.rodata
RAM_BASE, RAM_SIZE = 0x20000000, 0x00040000      # .data/.bss in the first 64 KiB, then state, stack
RAM_IMAGE_SIZE = 0x10000                         # the linker script's RAM region: .data/.bss

LINKER_SCRIPT = """\
/* esostc emulator image: code and constants in ROM, data in RAM, no start-up code. */
ENTRY({entry})
MEMORY
{{
    ROM (rx)  : ORIGIN = 0x{rom:08x}, LENGTH = 0x{romlen:x}
    RAM (rwx) : ORIGIN = 0x{ram:08x}, LENGTH = 0x{ramlen:x}
}}
SECTIONS
{{
    .text : {{ KEEP(*(.text.{entry})) *(.text .text.*) *(.rodata .rodata.* .srodata .srodata.*) }} > ROM
    .ARM.exidx : {{ *(.ARM.exidx*) }} > ROM
    .data : {{ *(.data .data.* .sdata .sdata.*) }} > RAM
    .bss (NOLOAD) : {{ *(.bss .bss.* .sbss .sbss.* COMMON) }} > RAM
}}
"""


def build_target_object(c_dir: Path, prefix: str, target: str, out_dir: Path | None = None,
                        cflags: tuple[str, ...] | None = None) -> Path:
    """Compile ``<prefix>.c`` for ``target`` (its compiler and flags) and link an emulator image.

    ``cflags`` replaces the profile's flags (benchmarks build third-party code that is not
    written for the strict warning set). Returns the ELF image; the object it was linked from
    is ``<image>.o`` beside it (sizes).
    """
    t = TARGETS[target]
    flags = tuple(t.cflags) if cflags is None else tuple(cflags)
    c_dir = Path(c_dir)
    src = c_dir / f"{prefix}.c"
    if not src.is_file():
        raise EmulateError(f"{src}: generated file missing")
    require_compiler(target)
    out = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix=f"esostc-emu-{target}-"))
    out.mkdir(parents=True, exist_ok=True)
    obj = out / f"{prefix}.o"
    elf = out / f"{prefix}.elf"
    ld = out / "image.ld"
    _run([t.compiler, *flags, f"-I{c_dir}", "-c", str(src), "-o", str(obj)], f"{target} compile of {src}")
    ld.write_text(LINKER_SCRIPT.format(entry=f"{prefix}_step", rom=ROM_BASE, romlen=ROM_SIZE - 0x1000,
                                       ram=RAM_BASE, ramlen=RAM_IMAGE_SIZE), encoding="utf-8")
    _run([t.compiler, *flags, "-nostartfiles", f"-T{ld}", "-Wl,--gc-sections",
          f"-Wl,-e,{prefix}_step", f"-Wl,-u,{prefix}_init", "-Wl,--no-warn-rwx-segments" if _ld_has_rwx(t) else "",
          str(obj), "-Wl,--start-group", "-lm", "-lc", "-lgcc", "-Wl,--end-group", "-o", str(elf)],
         f"{target} link of {obj}")
    return elf


def _run(cmd: list[str], what: str) -> None:
    proc = subprocess.run([c for c in cmd if c], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise EmulateError(f"{what} failed:\n{proc.stderr.strip()}")


_RWX_CACHE: dict[str, bool] = {}


def _ld_has_rwx(t: Target) -> bool:
    """Whether the linker knows --no-warn-rwx-segments (binutils >= 2.39)."""
    if t.compiler not in _RWX_CACHE:
        proc = subprocess.run([t.compiler, "-Wl,--help"], capture_output=True, text=True, check=False)
        _RWX_CACHE[t.compiler] = "no-warn-rwx-segments" in proc.stdout
    return _RWX_CACHE[t.compiler]


def disassembly_mnemonics(elf: Path, target: str, function: str) -> list[str]:
    """The instruction mnemonics of ``function`` in ``elf`` (objdump), in address order."""
    objdump = TARGETS[target].compiler.replace("-gcc", "-objdump")
    proc = subprocess.run([objdump, "-d", f"--disassemble={function}", str(elf)],
                          capture_output=True, text=True, check=False)
    out = []
    for line in proc.stdout.splitlines():
        cols = line.split("\t")
        if len(cols) >= 3 and cols[0].strip().endswith(":") and cols[2].strip():
            out.append(cols[2].split()[0])
    return out
