"""A static bound on the cycles of one step (issue 25 item 4): the longest path through the compiled step.

The step is compiled and linked for the target exactly as the emulator runs it
(``toolchain.emulator_image.build_target_object``), disassembled (``cycles.disassemble``), and cut into its
control-flow graph: each instruction's successors are the next one and, for a branch, its target (a
conditional branch has both, an unconditional one only its target; a return, ``bx lr`` or a ``pop`` with
``pc``, has none).  Each edge costs what the core's model (``cycles.CycleModel``) charges the instruction it
leaves: a branch its taken cost on the edge to its target, its not-taken cost on the edge to the next
instruction.  A call (``bl``) costs the call and the callee's own bound, computed the same way (no recursion:
a call back into a function on the stack is refused).  The bound is the costliest path from the entry to a
return, every path of the graph counted as feasible, and every instruction of an IT block as executed; it is
an upper bound for the model's per-instruction timings, so every traced step's estimate is at most it.
A loop (a back edge) has no bound here: it is refused, naming its address.
"""
from __future__ import annotations

import re
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from codegen.boards import BOARDS
from codegen.emit import write_output
from codegen.errors import EmulateError
from host_sim.loop.simulate import rendered_for
from host_sim.toolchain.elf import read_image
from host_sim.toolchain.emulator_image import build_target_object

from . import cycles
from .bit_exact import compare_with_host
from .cycles import CONDITIONS, CycleModel, Insn, _base, _writes_pc

_TARGET = re.compile(r"^\s*([0-9a-f]+)\b")


@dataclass(frozen=True)
class Bound:
    """The static bound of one function: cycles, and the instructions on the costliest path."""

    function: str
    cycles: int
    instructions: int


def _is_conditional(insn: Insn, model: CycleModel) -> bool:
    m = insn.mnemonic.split(".")[0].lower()
    return m in ("cbz", "cbnz") or (m[:1] == "b" and m[1:] in CONDITIONS and m[1:] != "al")


def _branch_target(insn: Insn) -> int | None:
    m = _TARGET.match(insn.operands)
    return int(m.group(1), 16) if m else None


def _returns(insn: Insn, model: CycleModel) -> bool:
    base = _base(insn.mnemonic, model.known)
    return (base == "bx" and "lr" in insn.operands) or (base in ("pop", "ldm", "ldmia") and _writes_pc(insn.operands))


def function_bound(name: str, table: dict[int, Insn], symbols: dict[str, tuple[int, int]], model: CycleModel,
                   stack: tuple[str, ...] = ()) -> Bound:
    """The costliest path of function ``name`` (module docstring)."""
    if name in stack:
        raise EmulateError(f"wcet: {name} calls itself (through {' -> '.join(stack)}): no bound")
    if name not in symbols:
        raise EmulateError(f"wcet: no function {name} in the image")
    value, size = symbols[name]
    start = value & ~1                       # the Thumb bit
    end = start + size
    by_addr = {v & ~1: n for n, (v, s) in symbols.items() if s > 0}
    memo: dict[int, tuple[int, int]] = {}
    on_path: set[int] = set()
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 20000))

    def cost_from(addr: int) -> tuple[int, int]:
        """(cycles, instructions) of the costliest path from ``addr`` to a return."""
        if addr in memo:
            return memo[addr]
        if addr in on_path:
            raise EmulateError(f"wcet: {name} loops at 0x{addr:x}: no bound")
        if addr not in table or not start <= addr < end:
            raise EmulateError(f"wcet: {name} leaves its code at 0x{addr:x}")
        on_path.add(addr)
        insn = table[addr]
        nxt = addr + insn.size
        base = _base(insn.mnemonic, model.known)
        if _returns(insn, model):
            best = (model.cost(insn, True), 1)
        elif base in ("bx", "blx") and _branch_target(insn) is None:
            raise EmulateError(f"wcet: {name} branches through a register at 0x{addr:x}: no bound")
        elif base in ("bl", "blx") and _branch_target(insn) is not None:
            callee = by_addr.get(_branch_target(insn))
            if callee is None:
                raise EmulateError(f"wcet: {name} calls 0x{_branch_target(insn):x}, which is no function")
            inner = function_bound(callee, table, symbols, model, stack + (name,))
            rest = cost_from(nxt)
            best = (model.cost(insn, True) + inner.cycles + rest[0], 1 + inner.instructions + rest[1])
        elif model.is_branch(insn):
            target = _branch_target(insn)
            if target is None:
                raise EmulateError(f"wcet: {name} branches through a register at 0x{addr:x}: no bound")
            taken = cost_from(target)
            best = (model.cost(insn, True) + taken[0], 1 + taken[1])
            if _is_conditional(insn, model):
                fall = cost_from(nxt)
                best = max(best, (model.cost(insn, False) + fall[0], 1 + fall[1]))
        else:
            rest = cost_from(nxt)
            best = (model.cost(insn, False) + rest[0], 1 + rest[1])
        on_path.discard(addr)
        memo[addr] = best
        return best

    cycles, n = cost_from(start)
    return Bound(name, cycles, n)


def step_bound(elf: Path, prefix: str, table: dict[int, Insn], model: CycleModel) -> Bound:
    """The static bound of ``<prefix>_step`` in the linked image ``elf``."""
    return function_bound(f"{prefix}_step", table, read_image(elf).symbols, model)


@dataclass(frozen=True)
class StepTiming:
    """One controller's step on one target: the static bound beside the emulated steps' estimates."""

    kind: str
    target: str
    number_format: str
    bound: Bound
    measured: tuple[int, float, int]         # min, median, max estimated cycles over ``vectors`` steps
    vectors: int
    budget: float                            # cycles: [firmware] cycle_budget of a period at the core clock
    clock_hz: int

    @property
    def within_budget(self) -> bool:
        return self.bound.cycles <= self.budget

    def line(self) -> str:
        lo, med, hi = self.measured
        verdict = "within" if self.within_budget else "OVER"
        return (f"wcet {self.target} {self.kind} ({self.number_format}): bound {self.bound.cycles} cycles over every "
                f"path of the compiled step ({self.bound.instructions} instructions on the costliest); measured "
                f"median {med:g}, max {hi} over {self.vectors} vectors (bound / max {self.bound.cycles / hi:.3f}); "
                f"budget {self.budget:.0f} cycles ({verdict})")


def step_timing(cfg, kind: str, target: str, vectors: int = 300) -> StepTiming:
    """``step_bound`` of ``kind`` for ``target`` in the target's number format, beside the emulator's estimates
    of ``vectors`` steps (``bit_exact.compare_with_host``) and the budget of ``[firmware] cycle_budget``."""
    one = cfg.with_changes(target={"name": target})
    r = rendered_for(one, kind)
    model = cycles.model_for(target)
    if not isinstance(model, CycleModel):
        raise EmulateError(f"wcet: no instruction cycle model of {target}")
    with tempfile.TemporaryDirectory(prefix="esostc-wcet-") as tmp:
        c = Path(tmp) / "c"
        write_output(list(r.files), c)
        elf = build_target_object(c, r.law.prefix, target, Path(tmp) / "target")
        bound = step_bound(elf, r.law.prefix, cycles.disassemble(elf, target), model)
    rep = compare_with_host(one, kind, target, vectors)
    if rep.cycle_stats is None:
        raise EmulateError(f"wcet: the emulator estimated no cycles on {target}")
    clock = cfg.firmware.core_clock_hz or BOARDS[target].core_hz
    budget = cfg.firmware.cycle_budget * cfg.controller.sample_time * clock
    return StepTiming(kind, target, r.fmt.name, bound, rep.cycle_stats, vectors, budget, clock)
