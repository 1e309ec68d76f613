"""Golden generated C: the output of examples/paper.toml is kept in the repository (tests/golden).

Every change to the generated C shows up as a diff of these files in review, and an unintended
change fails here with the diff. The goldens are regenerated in memory and compared byte for byte:

* ``tests/golden/float32/``: the portable float32 build (no target): ``<prefix>.h/.c`` of the
  ESO-STC, the STC and the PID, the cmocka test ``esostc_test.c`` of the ESO-STC and the folder's
  ``CMakeLists.txt`` (a library per prefix, the test target of the ESO-STC);
* ``tests/golden/fixed/``: the same with ``--target cortex-m0plus`` (Q-format fixed point; its
  state ranges come from the closed-loop simulation, ``host_sim.simulate.rendered_for``).

After an intended change, refresh them and review the diff before committing::

    scripts/update_goldens.sh        # = python3 -m pytest tests/test_golden.py --update-goldens
"""
from __future__ import annotations

import difflib
from pathlib import Path

import pytest

from codegen.config import KINDS, load_config
from codegen.ctests import render_tests
from codegen.emit import render_cmake
from codegen.pipeline import with_target
from host_sim.simulate import rendered_for

from helpers import PAPER, ROOT

GOLDEN = ROOT / "tests" / "golden"
# golden folder -> the --target the config is generated with ("" keeps [target] of the config)
CASES = {"float32": None, "fixed": "cortex-m0plus"}
TESTS_OF = ("eso-stc",)          # kinds whose cmocka test file (--tests) is kept too
MAX_DIFF_LINES = 80


def generate_case(case: str) -> dict[str, str]:
    """File name -> text of everything the golden folder ``case`` holds, generated in memory."""
    cfg = with_target(load_config(PAPER), CASES[case])
    files: dict[str, str] = {}
    laws, tested = [], set()
    for kind in KINDS:
        r = rendered_for(cfg, kind)
        laws.append(r.law)
        for f in r.files:
            files[f.name] = f.text
        if kind in TESTS_OF:
            t = render_tests(cfg, r)
            files[t.name] = t.text
            tested.add(r.law.prefix)
    cmake = render_cmake(laws, r.number_format, tested)   # the folder's CMakeLists.txt, as generate writes it
    files[cmake.name] = cmake.text
    return files


def _diff(name: str, old: str, new: str) -> str:
    lines = list(difflib.unified_diff(old.splitlines(keepends=True), new.splitlines(keepends=True),
                                      f"golden/{name}", f"generated/{name}", n=2))
    more = len(lines) - MAX_DIFF_LINES
    shown = "".join(lines[:MAX_DIFF_LINES])
    return shown + (f"\n... {more} more diff lines\n" if more > 0 else "")


def _update(folder: Path, files: dict[str, str]) -> list[str]:
    folder.mkdir(parents=True, exist_ok=True)
    changed = []
    for stale in sorted(p for p in folder.iterdir() if p.is_file() and p.name not in files):
        stale.unlink()
        changed.append(f"removed {stale.name}")
    for name, text in sorted(files.items()):
        path = folder / name
        if not path.is_file() or path.read_bytes() != text.encode("utf-8"):
            path.write_bytes(text.encode("utf-8"))
            changed.append(f"wrote {name}")
    return changed


@pytest.mark.parametrize("case", sorted(CASES))
def test_generated_c_matches_the_goldens(case, update_goldens, cache_env, capsys):
    files = generate_case(case)
    folder = GOLDEN / case
    if update_goldens:
        changed = _update(folder, files)
        with capsys.disabled():
            print(f"\n--update-goldens: {folder.relative_to(ROOT)}: "
                  + ("; ".join(changed) if changed else "unchanged"))
        return
    problems = []
    have = {p.name for p in folder.iterdir() if p.is_file()} if folder.is_dir() else set()
    for name in sorted(have - files.keys()):
        problems.append(f"{name}: in {folder.relative_to(ROOT)} but no longer generated")
    for name, text in sorted(files.items()):
        path = folder / name
        if not path.is_file():
            problems.append(f"{name}: generated but missing from {folder.relative_to(ROOT)}")
            continue
        old = path.read_bytes().decode("utf-8")
        if old != text:
            problems.append(f"{name} differs from its golden:\n{_diff(name, old, text)}")
    assert not problems, (f"generated C ({case}) differs from tests/golden/{case}; if the change is "
                          f"intended, run scripts/update_goldens.sh and review the diff\n\n"
                          + "\n".join(problems))
