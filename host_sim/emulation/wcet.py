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
from dataclasses import dataclass
from pathlib import Path

from codegen.errors import EmulateError
from host_sim.toolchain.elf import read_image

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


def _edges(name: str, addr: int, insn: Insn, model: CycleModel, table: dict[int, Insn],
           symbols: dict[str, tuple[int, int]], stack: tuple[str, ...]) -> list[tuple[int, int, int | None]]:
    """The edges leaving ``addr``: (cycles, instructions, next address; None: the function returns)."""
    nxt = addr + insn.size
    base = _base(insn.mnemonic, model.known)
    target = _branch_target(insn)
    if _returns(insn, model):
        return [(model.cost(insn, True), 1, None)]
    if base in ("bx", "blx") and target is None:
        raise EmulateError(f"wcet: {name} branches through a register at 0x{addr:x}: no bound")
    if base in ("bl", "blx"):
        callee = next((n for n, (v, size) in symbols.items() if size > 0 and v & ~1 == target), None)
        if callee is None:
            raise EmulateError(f"wcet: {name} calls 0x{target:x}, which is no function")
        inner = function_bound(callee, table, symbols, model, stack + (name,))
        return [(model.cost(insn, True) + inner.cycles, 1 + inner.instructions, nxt)]
    if model.is_branch(insn):
        if target is None:
            raise EmulateError(f"wcet: {name} branches through a register at 0x{addr:x}: no bound")
        out = [(model.cost(insn, True), 1, target)]
        return out + ([(model.cost(insn, False), 1, nxt)] if _is_conditional(insn, model) else [])
    return [(model.cost(insn, False), 1, nxt)]


def function_bound(name: str, table: dict[int, Insn], symbols: dict[str, tuple[int, int]], model: CycleModel,
                   stack: tuple[str, ...] = ()) -> Bound:
    """The costliest path of function ``name`` (module docstring): a depth-first walk of its graph with an
    explicit stack (a step's graph is hundreds of instructions deep), each address's costliest path to a
    return memoised once all its successors have theirs."""
    if name in stack:
        raise EmulateError(f"wcet: {name} calls itself (through {' -> '.join(stack)}): no bound")
    if name not in symbols:
        raise EmulateError(f"wcet: no function {name} in the image")
    value, size = symbols[name]
    start = value & ~1                       # the Thumb bit
    end = start + size
    best: dict[int, tuple[int, int]] = {}    # address -> (cycles, instructions) of its costliest path
    edges: dict[int, list[tuple[int, int, int | None]]] = {}
    on_path: set[int] = set()
    todo = [start]
    while todo:
        addr = todo[-1]
        if addr not in edges:                # first visit: its edges, then its successors
            if addr not in table or not start <= addr < end:
                raise EmulateError(f"wcet: {name} leaves its code at 0x{addr:x}")
            edges[addr] = _edges(name, addr, table[addr], model, table, symbols, stack)
            on_path.add(addr)
            for _, _, nxt in edges[addr]:
                if nxt is not None and nxt not in best:
                    if nxt in on_path:
                        raise EmulateError(f"wcet: {name} loops at 0x{nxt:x}: no bound")
                    todo.append(nxt)
            continue
        todo.pop()
        if addr in best:
            continue
        best[addr] = max((c + (best[n][0] if n is not None else 0), k + (best[n][1] if n is not None else 0))
                         for c, k, n in edges[addr])
        on_path.discard(addr)
    cycles, n = best[start]
    return Bound(name, cycles, n)


def step_bound(elf: Path, prefix: str, table: dict[int, Insn], model: CycleModel) -> Bound:
    """The static bound of ``<prefix>_step`` in the linked image ``elf``."""
    return function_bound(f"{prefix}_step", table, read_image(elf).symbols, model)
