"""The environments esostc is promised to work in: pinned test tools, tested dependency ranges.

* The test tools whose verdicts change between releases run at the versions of
  constraints/tools.txt (scripts/setup.sh installs with it).
* constraints/lowest.txt pins every runtime dependency at the lower bound pyproject.toml declares.
  The slow test installs the wheel into a clean virtual environment with exactly those versions
  and checks that it generates tests/golden byte for byte (this suite's own environment has the
  newest versions the resolver gives, and tests/test_golden.py checks the same files there), and
  that the main job (generate, verify) runs from the wheel.

The virtual environment is kept under build/envs/ (keyed by the constraints and pyproject), so a
second run only reinstalls the wheel; a fresh clone builds it once (about a minute with pip's cache).
"""
from __future__ import annotations

import hashlib
import importlib.metadata
import re
import shutil
import subprocess
import tomllib
import venv
from pathlib import Path

import pytest

from helpers import ROOT, build_wheel

TOOLS = ROOT / "constraints" / "tools.txt"
LOWEST = ROOT / "constraints" / "lowest.txt"
PYPROJECT = ROOT / "pyproject.toml"


def _pins(path: Path) -> dict[str, str]:
    pins = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = line.split("==")
            pins[_norm(name)] = version.strip()
    return pins


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _lower_bounds() -> dict[str, str]:
    deps = tomllib.loads(PYPROJECT.read_text())["project"]["dependencies"]
    out = {}
    for d in deps:
        m = re.fullmatch(r"([A-Za-z0-9_.-]+)\s*>=\s*([0-9.]+)(,.*)?", d)
        assert m, f"pyproject dependency {d!r} has no lower bound '>=X'"
        out[_norm(m.group(1))] = m.group(2)
    return out


def _same_version(a: str, b: str) -> bool:
    pa, pb = [int(x) for x in a.split(".")], [int(x) for x in b.split(".")]
    n = max(len(pa), len(pb))
    return pa + [0] * (n - len(pa)) == pb + [0] * (n - len(pb))


def test_the_test_tools_run_at_their_pinned_versions():
    pins = _pins(TOOLS)
    assert {"pytest", "ruff", "mypy", "hypothesis", "cppcheck"} <= pins.keys()
    wrong = {n: (v, importlib.metadata.version(n)) for n, v in pins.items()
             if importlib.metadata.version(n) != v}
    assert not wrong, (f"installed test tools differ from constraints/tools.txt (pinned, installed): {wrong}; "
                       "run bash scripts/setup.sh")


def test_lowest_constraints_are_the_lower_bounds_of_pyproject():
    lower, lowest = _lower_bounds(), _pins(LOWEST)
    assert lower.keys() == lowest.keys(), (sorted(lower.keys() ^ lowest.keys()),
                                           "constraints/lowest.txt and pyproject's dependencies differ")
    off = {n: (lower[n], lowest[n]) for n in lower if not _same_version(lower[n], lowest[n])}
    assert not off, f"lower bounds in pyproject vs constraints/lowest.txt: {off}"


def _lowest_env() -> Path:
    """A clean virtual environment (no system site-packages) with constraints/lowest.txt installed."""
    key = hashlib.sha256(LOWEST.read_bytes() + PYPROJECT.read_bytes()).hexdigest()[:16]
    env = ROOT / "build" / "envs" / f"lowest-{key}"
    py = env / "bin" / "python"
    if (env / ".complete").is_file() and py.exists():
        return env
    shutil.rmtree(env, ignore_errors=True)
    venv.EnvBuilder(with_pip=True, clear=True).create(env)
    proc = subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check",
                           "-r", str(LOWEST)], capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (env / ".complete").write_text("installed from constraints/lowest.txt\n")
    return env


@pytest.fixture(scope="module")
def lowest_env(tmp_path_factory) -> Path:
    env = _lowest_env()
    wheel = build_wheel(tmp_path_factory.mktemp("wheel"))
    proc = subprocess.run([str(env / "bin" / "python"), "-m", "pip", "install", "-q", "--disable-pip-version-check",
                           "--no-deps", "--force-reinstall", str(wheel)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return env


@pytest.mark.slow
def test_the_oldest_allowed_dependencies_generate_the_goldens_byte_for_byte(lowest_env, tmp_path):
    py = lowest_env / "bin" / "python"
    # outside the source tree: codegen must come from the installed wheel
    where = subprocess.run([str(py), "-c", "import codegen, numpy, sympy, scipy; print(codegen.__file__); "
                            "print(numpy.__version__, scipy.__version__, sympy.__version__)"],
                           capture_output=True, text=True, cwd=tmp_path, check=True).stdout.split("\n")
    assert where[0].startswith(str(lowest_env)), where
    lowest = _pins(LOWEST)
    assert where[1].split() == [lowest["numpy"], lowest["scipy"], lowest["sympy"]]
    proc = subprocess.run([str(py), str(ROOT / "tests" / "golden_cases.py"), "check", str(ROOT / "tests" / "golden")],
                          capture_output=True, text=True, cwd=tmp_path, env={"PATH": "/usr/bin:/bin",
                                                                            "ESOSTC_CACHE": str(tmp_path / "cache"),
                                                                            "HOME": str(tmp_path)})
    assert proc.returncode == 0, proc.stdout[-6000:] + proc.stderr[-3000:]
    assert "every golden file byte-identical" in proc.stdout


@pytest.mark.slow
def test_the_main_job_runs_from_the_wheel_with_the_oldest_dependencies(lowest_env, tmp_path):
    esostc = lowest_env / "bin" / "esostc"
    env = {"PATH": f"{lowest_env / 'bin'}:/usr/bin:/bin", "ESOSTC_CACHE": str(tmp_path / "cache"),
           "HOME": str(tmp_path)}
    config = ROOT / "examples" / "paper.toml"
    gen = subprocess.run([str(esostc), "generate", "--config", str(config), "--out", str(tmp_path / "out")],
                         capture_output=True, text=True, cwd=tmp_path, env=env)
    assert gen.returncode == 0, gen.stderr
    golden = ROOT / "tests" / "golden" / "float32"
    for name in ("esostc.c", "esostc.h"):
        assert (tmp_path / "out" / name).read_text() == (golden / name).read_text()
    ver = subprocess.run([str(esostc), "verify", "--config", str(config), "--vectors", "300"],
                         capture_output=True, text=True, cwd=tmp_path, env=env)
    assert ver.returncode == 0, ver.stdout + ver.stderr
    assert "PASS" in ver.stdout
