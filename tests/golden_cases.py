"""The golden generated C (tests/golden): what each golden folder holds, generated in memory, and
its manifest. Used by tests/host/test_golden.py, and run as a program by tests/commands/test_environments.py
in a virtual environment of other library versions (it imports only the installed esostc):

    python tests/golden_cases.py check tests/golden  # exit 0 when every file is byte-identical

* ``float32/``: the portable float32 build (no target): ``<prefix>.h/.c`` of the ESO-STC, the
  STC and the PID, the cmocka test ``esostc_test.c`` of the ESO-STC and the folder's
  ``CMakeLists.txt`` (a library per prefix, the test target of the ESO-STC);
* ``fixed/``: the same with ``--target cortex-m0plus`` (Q-format fixed point; its state ranges
  come from the closed-loop simulation, ``host_sim.simulate.rendered_for``);
* ``MANIFEST``: the generator version that made them and the sha256 of each file.
"""
from __future__ import annotations

import difflib
import hashlib
import sys
from pathlib import Path

from codegen import GENERATOR
from codegen.config import KINDS, load_config
from codegen.ctests import render_tests
from codegen.emit import render_cmake
from codegen.pipeline import with_target
from host_sim.loop.simulate import rendered_for

PAPER = Path(__file__).resolve().parent.parent / "examples" / "paper.toml"
# golden folder -> the --target the config is generated with (None keeps [target] of the config)
CASES = {"float32": None, "fixed": "cortex-m0plus"}
TESTS_OF = ("eso-stc",)          # kinds whose cmocka test file (--tests) is kept too
MANIFEST = "MANIFEST"
MAX_DIFF_LINES = 80


def generate_case(case: str, config: Path = PAPER) -> dict[str, str]:
    """File name -> text of everything the golden folder ``case`` holds, generated in memory."""
    cfg = with_target(load_config(config), CASES[case])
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


def generate_all() -> dict[str, str]:
    """``<case>/<name>`` -> text of every golden file."""
    return {f"{case}/{name}": text for case in sorted(CASES) for name, text in generate_case(case).items()}


def digest(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def manifest_text(files: dict[str, str], generator: str = GENERATOR) -> str:
    lines = ["# tests/golden: the generator version that made these files and the sha256 of each.",
             "# Written by scripts/update_goldens.sh, which refuses to change a digest without a new",
             "# generator version (codegen.__version__ and its CHANGELOG.md entry).",
             f"generator: {generator}"]
    lines += [f"{digest(text)}  {name}" for name, text in sorted(files.items())]
    return "\n".join(lines) + "\n"


def parse_manifest(text: str) -> tuple[str, dict[str, str]]:
    """(generator, name -> sha256) of a MANIFEST."""
    generator, digests = "", {}
    for line in text.splitlines():
        if not line or line.startswith("#"):
            continue
        if line.startswith("generator: "):
            generator = line[len("generator: "):]
        else:
            sha, name = line.split("  ", 1)
            digests[name] = sha
    return generator, digests


def diff(name: str, old: str, new: str) -> str:
    lines = list(difflib.unified_diff(old.splitlines(keepends=True), new.splitlines(keepends=True),
                                      f"golden/{name}", f"generated/{name}", n=2))
    more = len(lines) - MAX_DIFF_LINES
    shown = "".join(lines[:MAX_DIFF_LINES])
    return shown + (f"\n... {more} more diff lines\n" if more > 0 else "")


def compare(folder: Path, files: dict[str, str]) -> list[str]:
    """One message per golden file that is missing, stale or not byte-identical to ``files``."""
    problems = []
    have = {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file() and p.name != MANIFEST}
    for name in sorted(have - files.keys()):
        problems.append(f"{name}: in {folder} but no longer generated")
    for name, text in sorted(files.items()):
        path = folder / name
        if not path.is_file():
            problems.append(f"{name}: generated but missing from {folder}")
            continue
        old = path.read_bytes().decode("utf-8")
        if old != text:
            problems.append(f"{name} differs from its golden:\n{diff(name, old, text)}")
    return problems


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] != "check":
        print("usage: golden_cases.py check GOLDEN_DIR", file=sys.stderr)
        return 2
    problems = compare(Path(argv[1]), generate_all())
    for p in problems:
        print(p)
    versions = {m: __import__(m).__version__ for m in ("numpy", "scipy", "sympy", "mpmath", "cffi", "jinja2")}
    print(f"{GENERATOR} with " + ", ".join(f"{k} {v}" for k, v in versions.items()) + ": "
          + (f"{len(problems)} golden files differ" if problems else "every golden file byte-identical"))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
