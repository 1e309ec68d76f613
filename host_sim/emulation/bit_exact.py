"""Compare, bit for bit, the cross-compiled controller step run in an instruction-set emulator
with the host cffi build of exactly the same C.

* ``build_pair`` writes the rendered files, builds them for the host (``host_sim.toolchain.host_module``) and
  for the target (``host_sim.toolchain.emulator_image``: compile and link a freestanding image), and loads
  the image into the emulator (``host_sim.emulation.emulator.TargetEmulator``, Unicorn; the CPU models
  and the FPSCR the step runs with are described there);
* ``compare_with_host`` steps the host build and the emulator from the same state bytes and the
  same inputs (``vectors_for``: those of ``esostc verify``) and requires identical bytes of the
  returned command and of the next state; ``EmulateReport`` holds the outcome.

The emulator and build names callers use are re-exported here (``TargetEmulator``,
``build_target_object``, ``STATE_ADDR``...).
"""
from __future__ import annotations

import shutil
import statistics
import struct
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from codegen.emit import write_output
from codegen.errors import EmulateError
from codegen.pipeline import with_target
from codegen.targets import TARGETS
from host_sim.formats import host_format
from host_sim.loop.closed_loop_module import build_closed_loop
from host_sim.loop.simulate import rendered_for
from host_sim.toolchain.elf import sizes as elf_sizes
from host_sim.toolchain.emulator_image import build_target_object, disassembly_mnemonics

from . import cycles as cycle_models
from .emulator import (
    INSN_LIMIT,
    MAGIC_RETURN,
    MODEL_NOTES,
    STACK_TOP,
    STATE_ADDR,
    UNICORN_MODELS,
    StepResult,
    TargetEmulator,
    f32_bits,
)
from .wcet import Bound, step_bound

# this module's names, and those callers import from here (from emulator, target_build)
__all__ = [
    "INSN_LIMIT", "MAGIC_RETURN", "MODEL_NOTES", "STACK_TOP", "STATE_ADDR", "UNICORN_MODELS",
    "EmulateError", "EmulateReport", "HostTargetPair", "StepResult", "TargetEmulator",
    "build_pair", "build_target_object", "compare_with_host", "emulate_report", "vectors_for",
]


@dataclass
class EmulateReport:
    target: str
    kind: str
    number_format: str
    model: str
    vectors: int
    insns: list[int]
    sizes: dict[str, int]
    mismatches: list[str] = field(default_factory=list)     # first few, described
    mismatch_count: int = 0
    init_ok: bool = True
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)
    cycles: list[int] = field(default_factory=list)     # estimated per step (host_sim.emulation.cycles), if modelled
    cycle_model: str = ""
    bound: Bound | None = None     # the static bound of the same image's step (``bound=True``; host_sim.emulation.wcet)

    @property
    def passed(self) -> bool:
        return self.mismatch_count == 0 and self.init_ok

    @property
    def insn_stats(self) -> tuple[int, float, int]:
        return min(self.insns), statistics.median(self.insns), max(self.insns)

    @property
    def cycle_stats(self) -> tuple[int, float, int] | None:
        """min, median, max of the estimated cycles per step (None without a cycle model)."""
        if not self.cycles:
            return None
        return min(self.cycles), statistics.median(self.cycles), max(self.cycles)

    def lines(self) -> list[str]:
        lo, med, hi = self.insn_stats
        out = [f"emulator: {self.target} ({self.kind}, {self.number_format}) on {self.model}",
               f"  {self.vectors} vectors, step and next state against the host build: "
               f"{'bit-identical' if self.passed else f'{self.mismatch_count} MISMATCHES'}"
               + ("" if self.init_ok else "; init MISMATCH"),
               f"  instructions per step: min {lo}  median {med:g}  max {hi}",
               *([f"  estimated cycles per step: min {self.cycle_stats[0]}  median {self.cycle_stats[1]:g}  "
                  f"max {self.cycle_stats[2]} ({self.cycle_model})"] if self.cycle_stats else []),
               f"  object size: .text {self.sizes['text']}  .data {self.sizes['data']}  .bss {self.sizes['bss']} bytes",
               f"  ({self.seconds:.1f} s)"]
        out += [f"  {n}" for n in self.notes]
        out += [f"  mismatch: {m}" for m in self.mismatches]
        return out


class HostTargetPair:
    """The host cffi build and the emulated target build of the same controller, stepped alike."""

    def __init__(self, module, emu: TargetEmulator, prefix: str, names: list[str], fixed: bool):
        self.module, self.emu, self.prefix, self.names, self.fixed = module, emu, prefix, names, fixed
        ffi, lib = module.ffi, module.lib
        stype = f"{prefix}_state_t"
        self.size = ffi.sizeof(stype)
        self.offsets = {k: ffi.offsetof(stype, k) for k in names}
        if self.size != 4 * len(names) or sorted(self.offsets.values()) != list(range(0, self.size, 4)):
            raise EmulateError(f"{stype}: {self.size} bytes for {len(names)} 32-bit members (padding?)")
        self._step = getattr(lib, f"{prefix}_step")
        self._init = getattr(lib, f"{prefix}_init")
        self.st = ffi.new(f"{stype} *")
        self.buf = ffi.buffer(self.st)
        self.cycle_model = None          # with a traced emulator: host_sim.emulation.cycles model and the image's code
        self.code: dict = {}
        self.image: Path | None = None   # the linked target image ``build_pair`` built
        self.cycles: list[int] = []      # estimated cycles of every step ``run`` made

    def _bits(self, x) -> int:
        return int(x) & 0xFFFFFFFF if self.fixed else f32_bits(x)

    def run(self, states: dict, inputs: list) -> tuple[int, list[str], list[int]]:
        """Step both from each state (column lists by name) and inputs (four columns y, r, r_dot,
        r_ddot of Python ints or float32-exact floats); returns (mismatches, first few, insns)."""
        st, buf, step = self.st, self.buf, self._step
        bits = [[self._bits(x) for x in col] for col in inputs]
        insns, shown, count = [], [], 0
        for i in range(len(inputs[0])):
            for k in self.names:
                setattr(st, k, states[k][i])
            before = bytes(buf)
            u_h = self._bits(step(st, inputs[0][i], inputs[1][i], inputs[2][i], inputs[3][i]))
            after = bytes(buf)
            res = self.emu.step(before, (bits[0][i], bits[1][i], bits[2][i], bits[3][i]))
            insns.append(res.insns)
            if res.trace is not None and self.cycle_model is not None:
                self.cycles.append(self.cycle_model.cycles(res.trace, self.code, MAGIC_RETURN))
            if res.ret != u_h or res.state != after:
                count += 1
                if len(shown) < 5:
                    shown.append(self._describe(i, u_h, res.ret, after, res.state))
        return count, shown, insns

    def init_matches(self, y0, u0) -> bool:
        self.buf[:] = bytes(self.size)
        self._init(self.st, y0, u0)
        return self.emu.init(self.size, self._bits(y0), self._bits(u0)) == bytes(self.buf)

    def _describe(self, i, u_h, u_e, host, emu) -> str:
        def val(b: int) -> str:
            if self.fixed:
                return str(b - (1 << 32) if b & 0x80000000 else b)
            return f"{struct.unpack('<f', struct.pack('<I', b))[0]!r} (0x{b:08x})"

        parts = [f"vector {i}:"]
        if u_h != u_e:
            parts.append(f"u host {val(u_h)} target {val(u_e)}")
        for k in self.names:
            h = struct.unpack_from("<I", host, self.offsets[k])[0]
            e = struct.unpack_from("<I", emu, self.offsets[k])[0]
            if h != e:
                parts.append(f"{k} host {val(h)} target {val(e)}")
        return " ".join(parts)


def build_pair(rendered, target: str, work: Path, host_c_edit=None, fpscr: int = 0,
               count: bool = True, trace: bool | None = None) -> tuple[HostTargetPair, list[str], dict]:
    """Write the rendered files into ``work``, build them for the host and for ``target``.

    Returns the pair, notes (image size, sqrtf lowering) and the object's sizes. ``trace``
    (default: where ``host_sim.emulation.cycles`` has a model of the target) records every step's executed
    addresses, and the pair estimates its cycles (``HostTargetPair.cycles``).
    """
    fixed = rendered.fmt.integer     # values cross the C interface as raw integers
    model = cycle_models.model_for(target)
    trace = (model is not None and count) if trace is None else trace
    prefix = rendered.law.prefix
    c_dir = work / "c"
    write_output(list(rendered.files), c_dir)
    host_dir = c_dir
    if host_c_edit is not None:
        host_dir = work / "host_c"
        shutil.copytree(c_dir, host_dir, dirs_exist_ok=True)
        src = host_dir / f"{prefix}.c"
        text = src.read_text(encoding="utf-8")
        edited = host_c_edit(text)
        if edited == text:
            raise EmulateError("host_c_edit changed nothing")
        src.write_text(edited, encoding="utf-8")
    module = build_closed_loop(host_dir, prefix, fixed=fixed)
    elf = build_target_object(c_dir, prefix, target, work / f"target-{target}")
    sizes = elf_sizes(elf.with_suffix(".o"))
    emu = TargetEmulator(elf, prefix, target, float_args=not fixed, fpscr=fpscr, count=count, trace=trace)
    names = rendered.state_names
    notes = []
    if fpscr:
        notes.append(f"FPSCR = 0x{fpscr:08x} (deliberately not the IEEE default)")
    image = elf_sizes(elf)
    notes.append(f"linked image (step, init and any library helpers): .text {image['text']}  "
                 f".data {image['data']}  .bss {image['bss']} bytes")
    if "sqrtf(" in (c_dir / f"{prefix}.c").read_text(encoding="utf-8") and TARGETS[target].isa == "thumb":
        mn = disassembly_mnemonics(elf, target, f"{prefix}_step")
        calls = any(m in ("bl", "blx") for m in mn)
        notes.append(f"sqrtf -> {'vsqrt.f32 (inline)' if 'vsqrt.f32' in mn else 'library call'}"
                     f"{'; the step calls functions' if calls else '; the step calls nothing'}")
    pair = HostTargetPair(module, emu, prefix, names, fixed)
    pair.image = elf
    if trace and model is not None:
        pair.cycle_model, pair.code = model, cycle_models.disassemble(elf, target)
    return pair, notes, sizes


def vectors_for(rendered, cfg, n: int, seed: int) -> tuple[dict, list]:
    """The verification vectors of ``esostc verify`` as the C of ``rendered`` takes them (float32
    open-loop or raw int32 fixed-point; ``host_sim.formats``)."""
    return host_format(rendered).vectors(rendered, cfg, n, seed)


def compare_with_host(cfg, kind: str, target: str, n: int, *, seed: int | None = None,
                      host_c_edit=None, keep: Path | None = None, fpscr: int = 0, bound: bool = False) -> EmulateReport:
    """Step the host cffi build and the emulated target build of the same files on ``n`` vectors.

    ``host_c_edit`` (text -> text) edits the host's copy of ``<prefix>.c`` only: tests use it to
    show that a difference is detected; so does ``fpscr`` (the target's FPSCR, e.g. flush-to-zero
    or another rounding mode). ``keep`` keeps the C and the image there. ``bound``: also the static
    bound of the emulated image's step (``EmulateReport.bound``; a target with an instruction cycle model).
    """
    t0 = time.perf_counter()
    tcfg = with_target(cfg, target)
    rendered = rendered_for(tcfg, kind)
    seed = cfg.verify.seed if seed is None else seed
    with tempfile.TemporaryDirectory(prefix="esostc-emu-") as tmp:
        work = Path(keep) if keep is not None else Path(tmp)
        pair, notes, sizes = build_pair(rendered, target, work, host_c_edit, fpscr)
        states, inputs = vectors_for(rendered, tcfg, n, seed)
        count, shown, insns = pair.run(states, inputs)
        y = inputs[0]
        law = rendered.law    # u0: both limits and the middle of the command range
        u0s = [rendered.to_c(law.output.name, x) for x in (law.u_min, 0.5 * (law.u_min + law.u_max), law.u_max)]
        init_ok = all(pair.init_matches(y0, u0) for y0, u0 in zip((y[0], y[len(y) // 2], y[-1]), u0s))
        if bound and not isinstance(pair.cycle_model, cycle_models.CycleModel):
            raise EmulateError(f"wcet: no instruction cycle model of {target}")
        step = step_bound(pair.image, rendered.law.prefix, pair.code, pair.cycle_model) if bound else None
    return EmulateReport(target, kind, rendered.number_format, MODEL_NOTES[target], len(y), insns, sizes,
                         shown, count, init_ok, time.perf_counter() - t0, notes, list(pair.cycles),
                         pair.cycle_model.name if pair.cycle_model is not None else "", step)


def emulate_report(cfg, kind: str, target: str, n: int) -> list[str]:
    """Lines for ``esostc verify --target T``: the emulated target step against the host build."""
    if target not in UNICORN_MODELS:
        return [f"emulator: no model for target {target}"]
    try:
        rep = compare_with_host(cfg, kind, target, n)
    except EmulateError as exc:
        return [f"emulator: {target}: {exc}"]
    return rep.lines()
