"""The environments esostc is promised to work in: pinned test tools, tested dependency ranges.

* The test tools whose verdicts change between releases run at the versions of
  constraints/tools.txt (scripts/setup.sh installs with it).
* constraints/lowest.txt pins every runtime dependency at the lower bound pyproject.toml declares.
  The slow test installs the wheel into a clean virtual environment with exactly those versions
  (the ``lowest_env`` fixture of conftest.py) and checks that it generates tests/golden byte for
  byte; this suite's own environment has the newest versions the resolver gives, and
  tests/host/test_golden.py checks the same files there. tests/commands/test_wheel.py runs every command in
  that environment too.
"""
from __future__ import annotations

import importlib.metadata
import re
import subprocess
import tomllib

import pytest
from packaging.version import Version

from helpers import LOWEST, ROOT, TOOLS, normalise_name, pinned

PYPROJECT = ROOT / "pyproject.toml"


def _lower_bounds() -> dict[str, str]:
    deps = tomllib.loads(PYPROJECT.read_text())["project"]["dependencies"]
    out = {}
    for d in deps:
        m = re.fullmatch(r"([A-Za-z0-9_.-]+)\s*>=\s*([0-9.]+)(,.*)?", d)
        assert m, f"pyproject dependency {d!r} has no lower bound '>=X'"
        out[normalise_name(m.group(1))] = m.group(2)
    return out


def test_the_test_tools_run_at_their_pinned_versions():
    pins = pinned(TOOLS)
    assert {"pytest", "ruff", "mypy", "hypothesis", "cppcheck"} <= pins.keys()
    wrong = {n: (v, importlib.metadata.version(n)) for n, v in pins.items()
             if importlib.metadata.version(n) != v}
    assert not wrong, (f"installed test tools differ from constraints/tools.txt (pinned, installed): {wrong}; "
                       "run bash scripts/setup.sh")


def test_lowest_constraints_are_the_lower_bounds_of_pyproject():
    lower, lowest = _lower_bounds(), pinned(LOWEST)
    assert lower.keys() == lowest.keys(), (sorted(lower.keys() ^ lowest.keys()),
                                           "constraints/lowest.txt and pyproject's dependencies differ")
    off = {n: (lower[n], lowest[n]) for n in lower if Version(lower[n]) != Version(lowest[n])}
    assert not off, f"lower bounds in pyproject vs constraints/lowest.txt: {off}"


@pytest.mark.slow
@pytest.mark.cc
@pytest.mark.arm
@pytest.mark.riscv
def test_the_oldest_allowed_dependencies_generate_the_goldens_byte_for_byte(lowest_env, tmp_path):
    py = lowest_env / "bin" / "python"
    # outside the source tree: codegen must come from the installed wheel
    where = subprocess.run([str(py), "-c", "import codegen, numpy, sympy, scipy; print(codegen.__file__); "
                            "print(numpy.__version__, scipy.__version__, sympy.__version__)"],
                           capture_output=True, text=True, cwd=tmp_path, check=True).stdout.split("\n")
    assert where[0].startswith(str(lowest_env)), where
    lowest = pinned(LOWEST)
    assert where[1].split() == [lowest["numpy"], lowest["scipy"], lowest["sympy"]]
    proc = subprocess.run([str(py), str(ROOT / "tests" / "golden_cases.py"), "check", str(ROOT / "tests" / "golden")],
                          capture_output=True, text=True, cwd=tmp_path, env={"PATH": "/usr/bin:/bin",
                                                                            "ESOSTC_CACHE": str(tmp_path / "cache"),
                                                                            "HOME": str(tmp_path)})
    assert proc.returncode == 0, proc.stdout[-6000:] + proc.stderr[-3000:]
    assert "every golden file byte-identical" in proc.stdout
