"""benchmarks/RESULTS.md: each benchmark script replaces only its own marked section and keeps the
others; each section has the writers results_md.WRITERS names; two sections that state the same
figure agree; run.py's goal verdicts are computed; the cycle model section is the cycle model's
docstring."""
from __future__ import annotations

import re
import sys

import pytest

from helpers import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))

import results_md  # noqa: E402

RESULTS = ROOT / "benchmarks" / "RESULTS.md"

NAMES = tuple(results_md.WRITERS)


def _file(tmp_path):
    """A RESULTS.md with every script's section and text outside the markers."""
    parts = [results_md.section("run", "# esostc benchmarks\n\nold run text")]
    for name in NAMES[1:]:
        parts.append(results_md.section(name, f"## {name}\n\nold {name} text"))
    parts.insert(3, "Some hand-written note outside the markers.")
    path = tmp_path / "RESULTS.md"
    path.write_text("\n\n".join(parts) + "\n", encoding="utf-8")
    return path


@pytest.mark.parametrize("name", NAMES)
def test_a_script_replaces_only_its_section(tmp_path, name):
    path = _file(tmp_path)
    before = path.read_text(encoding="utf-8")
    results_md.write_section(path, name, f"## {name}\n\nnew text", first=name == "run")
    after = path.read_text(encoding="utf-8")
    assert results_md.read_section(after, name) == f"## {name}\n\nnew text"
    for other in NAMES:
        if other != name:
            assert results_md.read_section(after, other) == results_md.read_section(before, other)
    assert "Some hand-written note outside the markers." in after
    assert [after.count(results_md.markers(n)[0]) for n in NAMES] == [1] * len(NAMES)
    # the same again changes nothing
    results_md.write_section(path, name, f"## {name}\n\nnew text", first=name == "run")
    assert path.read_text(encoding="utf-8") == after


def test_a_missing_section_is_added_where_it_belongs(tmp_path):
    path = tmp_path / "RESULTS.md"
    results_md.write_section(path, "fixed-cost", "## fixed")
    results_md.write_section(path, "tune-goal", "## tune")
    results_md.write_section(path, "run", "# head", first=True)
    results_md.write_section(path, "cycle-model", "## cycles", after="run")
    text = path.read_text(encoding="utf-8")
    order = [text.index(results_md.markers(n)[0]) for n in ("run", "cycle-model", "fixed-cost", "tune-goal")]
    assert order == sorted(order)


def test_run_replaces_the_unmarked_head_of_an_old_file(tmp_path):
    """Before the markers, run.py's text was the file's unmarked head: it is replaced, the rest kept."""
    fixed = results_md.section("fixed-cost", "## fixed")
    tune = results_md.section("tune-goal", "## tune")
    old = f"# esostc benchmarks\n\nold head\n\n{fixed}\n\n## Monte Carlo engine\n\nunmarked\n\n{tune}\n"
    new = results_md.replace_section(old, "run", "# esostc benchmarks\n\nnew head", first=True)
    assert "old head" not in new and "new head" in new
    assert new.endswith(old[old.index(fixed):])


@pytest.mark.unicorn
def test_run_and_fixed_cost_write_their_sections(tmp_path):
    # plain imports: they need unicorn and sympy, as the benchmarks do (importorskip turned an import
    # error inside the scripts into a skip)
    import fixed_cost  # noqa: PLC0415
    import run  # noqa: PLC0415
    path = _file(tmp_path)
    before = path.read_text(encoding="utf-8")
    run.write_results(path, "# esostc benchmarks\n\nnew run text")
    fixed_cost.write_results(path, "## Fixed point\n\nnew fixed text")
    after = path.read_text(encoding="utf-8")
    assert results_md.read_section(after, "run") == "# esostc benchmarks\n\nnew run text"
    assert results_md.read_section(after, "fixed-cost") == "## Fixed point\n\nnew fixed text"
    assert results_md.read_section(after, "cycle-model") == results_md.cycle_model_section()
    for kept in ("robust-speed", "tune-goal"):
        assert results_md.read_section(after, kept) == results_md.read_section(before, kept)
    assert "Some hand-written note outside the markers." in after


def _rows(m0_insns=340.0, m0_cycles=470.0, m0_text=1150, helpers=(), f32_insns=67.0, f32_cycles=125.0):
    def row(target, fmt, variant, median, cycles=None, text=500, helpers=()):
        return {"target": target, "format": fmt, "variant": variant, "median": median,
                "cycles": None if cycles is None else (cycles - 5, cycles, cycles + 5), "text": text,
                "helpers": list(helpers)}
    return [row("cortex-m4f", "float32 (FPU)", "esostc", f32_insns, f32_cycles, 512),
            row("cortex-m4f", "float32 (FPU)", "casadi", 1242.0),
            row("cortex-m0plus", "fixed point", "esostc", m0_insns, m0_cycles, m0_text, helpers),
            row("cortex-m0plus", "soft float", "esostc", 3734.5, 4892.5, 760)]


@pytest.mark.unicorn
def test_the_goal_verdicts_are_computed_from_the_measurement():
    import run  # noqa: PLC0415
    host = {"generate": 0.9}
    goals = run.goal_rows(_rows(), host)
    text = "\n".join(f"{g} | {m} | {v}" for g, m, v in goals)
    assert "<= 350 instructions" in text and "<= 480 estimated cycles" in text and "<= 1152 B" in text
    assert "no int64 helper calls" in text and "<= 70 instructions" in text and "<= 125 estimated cycles" in text
    assert "200 instructions" not in text and "1 KiB" not in text
    assert all(v.startswith("met") for _g, _m, v in goals), goals

    def verdict(rows, goal):
        return next(v for g, _m, v in run.goal_rows(rows, host) if goal in g)
    assert verdict(_rows(m0_insns=351.0), "350 instructions") == "missed"
    assert verdict(_rows(m0_cycles=481.0), "480 estimated cycles") == "missed"
    assert verdict(_rows(m0_text=1153), "1152 B") == "missed"
    assert verdict(_rows(helpers=("__aeabi_lmul",)), "int64 helper") == "missed"
    assert verdict(_rows(f32_insns=71.0), "70 instructions").startswith("missed")
    assert verdict(_rows(f32_cycles=126.0), "125 estimated cycles") == "missed"


def test_the_committed_results_document_the_cycle_models():
    """RESULTS.md's "Cycle model" section is the text host_sim.cycles' docstring gives (regenerate it
    with `python3 benchmarks/fixed_cost.py --results benchmarks/RESULTS.md`), and every section is
    there once."""
    text = (ROOT / "benchmarks" / "RESULTS.md").read_text(encoding="utf-8")
    assert results_md.read_section(text, "cycle-model") == results_md.cycle_model_section()
    for core in ("Cortex-M4F", "Cortex-M0+", "Cortex-M3", "RV32IMAC"):
        assert f"- {core} (" in results_md.read_section(text, "cycle-model")
    assert [text.count(results_md.markers(n)[0]) for n in NAMES] == [1] * len(NAMES)


def test_every_section_is_written_by_the_scripts_that_own_it():
    """The committed file holds exactly the sections WRITERS names, in that order, and each writer
    script names its section (so a renamed section or a new script cannot leave a stale one)."""
    text = RESULTS.read_text(encoding="utf-8")
    found = re.findall(r"<!-- ([a-z0-9-]+):begin -->", text)
    assert found == list(results_md.WRITERS)
    for name, scripts in results_md.WRITERS.items():
        for script in scripts:
            source = (ROOT / "benchmarks" / script).read_text(encoding="utf-8")
            assert f'"{name}"' in source or (name == "cycle-model" and "cycle_model_section()" in source), \
                (name, script)


def _row(table: str, *cells: str) -> list[str]:
    """The cells of the first table row that starts with ``cells``."""
    for line in table.splitlines():
        row = [c.strip() for c in line.strip().strip("|").split("|")]
        if row[:len(cells)] == list(cells):
            return row
    raise AssertionError(f"no row {cells}")


def test_the_run_and_fixed_cost_sections_agree_on_the_fixed_point_step():
    """run.py and fixed_cost.py both measure the Cortex-M0+ fixed-point ESO-STC step: the two
    sections give the same instructions, estimated cycles and object .text (README and docs quote
    either; a stale one of the two is how "536 instructions" stood beside "344")."""
    text = RESULTS.read_text(encoding="utf-8")
    run = _row(results_md.read_section(text, "run"), "cortex-m0plus", "fixed point", "esostc")
    fixed = _row(results_md.read_section(text, "fixed-cost"), "cortex-m0plus", "eso-stc", "after")
    # run: instructions, cycles, x esostc, x lower bound, object .text; fixed-cost: insns, cycles, step, object
    assert (run[3], run[4], run[7]) == (fixed[3], fixed[4], fixed[6])
