"""The habits of the Python code, as configured in pyproject.toml: ruff on the packages, scripts, tests and
benchmarks, mypy on codegen."""
from __future__ import annotations

import shutil
import subprocess
import sys

from helpers import ROOT


def test_ruff_is_clean():
    exe = shutil.which("ruff")
    assert exe, "ruff is installed by scripts/setup.sh (test extra)"
    r = subprocess.run([exe, "check", "--no-cache", "codegen", "host_sim", "esostc", "scripts", "tests", "benchmarks"],
                       cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_mypy_is_clean_on_codegen():
    r = subprocess.run([sys.executable, "-m", "mypy", "--no-incremental", "--cache-dir", "/dev/null"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
