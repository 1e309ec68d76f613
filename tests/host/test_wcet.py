"""The static bound on a step's cycles (issue 25 item 4): the longest path of a control-flow graph, checked on
hand-made graphs (a diamond, a call, a loop, recursion), then on every compiled step against the emulator's
estimates of traced steps: never below the costliest traced step (the same per-instruction model, so a bound
below one is a bug), and within 1.3x of it on the Cortex-M0+ and the Cortex-M4F.
"""
from __future__ import annotations

import pytest

from codegen.config import load_config
from codegen.errors import EmulateError
from host_sim.emulation.cycles import M0PLUS, M4F, Insn
from host_sim.emulation.timing import step_timing
from host_sim.emulation.wcet import function_bound
from host_sim.report.compose import wcet_rows

from helpers import PAPER


def code(*rows):
    """(table, symbols) of ``rows`` (address, mnemonic, operands) of 2-byte instructions, function "f" at 0x100
    and "g" at 0x200 (each up to the next function or the end)."""
    table = {a: Insn(m, o, 2) for a, m, o in rows}
    f_end = max([a for a in table if a < 0x200] + [0xfe]) + 2
    g_rows = [a for a in table if a >= 0x200]
    symbols = {"f": (0x101, f_end - 0x100)}
    if g_rows:
        symbols["g"] = (0x201, max(g_rows) + 2 - 0x200)
    return table, symbols


def test_a_diamond_costs_its_dearer_side():
    # cmp; bne else (taken 3 / not 1); then: 2 adds; b end (3); else: 1 ldr (2); end: bx lr (3)
    table, symbols = code((0x100, "cmp", "r0, #0"), (0x102, "bne.n", "10c <f+0xc>"),
                          (0x104, "adds", "r0, #1"), (0x106, "adds", "r0, #1"), (0x108, "b.n", "10e <f+0xe>"),
                          (0x10a, "nop", ""), (0x10c, "ldr", "r0, [r1, #0]"), (0x10e, "bx", "lr"))
    b = function_bound("f", table, symbols, M4F)
    # then: 1 + 1 (not taken) + 1 + 1 + 3 + 3 = 10; else: 1 + 3 + 2 + 3 = 9
    assert (b.cycles, b.instructions) == (10, 6)
    assert function_bound("f", table, symbols, M0PLUS).cycles == 1 + 1 + 1 + 1 + 2 + 2   # M0+ costs


def test_a_call_adds_the_callees_bound():
    table, symbols = code((0x100, "push", "{r4, lr}"), (0x102, "bl", "200 <g>"), (0x104, "pop", "{r4, pc}"),
                          (0x200, "muls", "r0, r1"), (0x202, "bx", "lr"))
    # push 1 + 2; bl 3 + g (1 + 3); pop {r4, pc} 1 + 2 + 2
    assert function_bound("f", table, symbols, M4F).cycles == 3 + 3 + 4 + 5


@pytest.mark.parametrize("rows, words", [
    (((0x100, "subs", "r0, #1"), (0x102, "bne.n", "100 <f>"), (0x104, "bx", "lr")), "loops at 0x100"),
    (((0x100, "push", "{lr}"), (0x102, "bl", "100 <f>"), (0x104, "pop", "{pc}")), "calls itself"),
    (((0x100, "bx", "r3"),), "branches through a register at 0x100"),
    (((0x100, "adds", "r0, #1"),), "leaves its code at 0x102"),
])
def test_what_has_no_bound_is_refused(rows, words):
    table, symbols = code(*rows)
    with pytest.raises(EmulateError) as exc:
        function_bound("f", table, symbols, M4F)
    assert words in str(exc.value)


@pytest.mark.cc
@pytest.mark.arm
@pytest.mark.unicorn
@pytest.mark.parametrize("target", ["cortex-m0plus", "cortex-m4f"])
@pytest.mark.parametrize("kind", ["eso-stc", "stc", "pid"])
def test_the_bound_covers_every_traced_step_within_1_3x(target, kind):
    t = step_timing(load_config(PAPER), kind, target, 300)
    lo, med, hi = t.measured
    assert lo <= med <= hi <= t.bound.cycles <= 1.3 * hi, t.line()
    assert t.within_budget and t.budget == pytest.approx(0.8 * 1e-3 * t.clock_hz)


@pytest.mark.cc
@pytest.mark.arm
@pytest.mark.unicorn
def test_the_report_shows_each_boards_bound():
    rows = wcet_rows(load_config(PAPER))
    assert [(r.target, r.number_format) for r in rows] == [("cortex-m0plus", "fixed"), ("cortex-m4f", "float32")]
    assert all(r.bound >= r.maximum and r.within for r in rows)
