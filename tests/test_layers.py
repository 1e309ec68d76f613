"""The three layers import only downward: codegen <- host_sim <- esostc (the commands)."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import PAPER, ROOT

LAYERS = {"codegen": set(), "host_sim": {"codegen"}, "esostc": {"codegen", "host_sim"}}


def _imported_packages(path: Path) -> set[tuple[str, int]]:
    """Top-level project packages a module imports (absolute imports; relative ones stay inside)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                found.add((a.name.split(".")[0], node.lineno))
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add((node.module.split(".")[0], node.lineno))
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "import_module" and node.args \
                and isinstance(node.args[0], (ast.Constant, ast.JoinedStr)):
            text = node.args[0].value if isinstance(node.args[0], ast.Constant) else \
                "".join(v.value for v in node.args[0].values if isinstance(v, ast.Constant))
            found.add((text.split(".")[0], node.lineno))
    return {(p, n) for p, n in found if p in LAYERS}


@pytest.mark.parametrize("package", sorted(LAYERS))
def test_imports_only_downward(package):
    bad = []
    for path in sorted((ROOT / package).rglob("*.py")):
        for imported, line in _imported_packages(path):
            if imported != package and imported not in LAYERS[package]:
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {imported}")
    assert not bad, "upward imports:\n" + "\n".join(bad)


def test_the_layer_check_sees_an_upward_import(tmp_path):
    bad = tmp_path / "m.py"
    bad.write_text("import numpy\nfrom host_sim.build import build_module\n")
    assert _imported_packages(bad) == {("host_sim", 2)}


def test_python_m_and_the_script_behave_the_same():
    """A usage error deep in a command is one line and exit 2 both ways (no second error class)."""
    args = ["pil", "--config", str(PAPER), "--fault", "nan", "--fault-at", "-1", "--duration", "0"]
    runs = [subprocess.run([sys.executable, "-m", "esostc", *args], capture_output=True, text=True, cwd=ROOT),
            subprocess.run(["esostc", *args], capture_output=True, text=True, cwd=ROOT)]
    for r in runs:
        assert r.returncode == 2, r.stderr
        assert r.stdout == "" and len(r.stderr.splitlines()) == 1 and "Traceback" not in r.stderr
    assert runs[0].stderr == runs[1].stderr


# what `esostc --version` and `--help` must not load (numpy alone costs 0.1 s of start-up)
HEAVY = frozenset({"numpy", "scipy", "sympy", "cffi", "matplotlib", "dask", "distributed", "jinja2", "unicorn",
                   "tomlkit", "elftools", "cma"})


@pytest.mark.parametrize("flag", ["--version", "--help"])
def test_help_and_version_do_not_import_the_heavy_packages(flag):
    """`python3 -X importtime -m esostc FLAG` lists every module the command imports: none heavy."""
    r = subprocess.run([sys.executable, "-X", "importtime", "-m", "esostc", flag], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("esostc " if flag == "--version" else "usage: esostc"), r.stdout
    imported = {line.rsplit("|", 1)[1].strip() for line in r.stderr.splitlines() if line.startswith("import time:")}
    assert "esostc.cli" in imported                                   # the listing is complete
    assert sorted(m for m in imported if m.split(".")[0] in HEAVY) == []
    assert sorted(imported & {"codegen.config", "codegen.design", "tomllib"}) == []   # nor the config parser
    # the same in process, through esostc.cli.main
    code = ("import sys, contextlib, io\nfrom esostc.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    try:\n        main([{flag!r}])\n    except SystemExit:\n        pass\n"
            f"print(sorted(m for m in sys.modules if m.split('.')[0] in {sorted(HEAVY)!r}))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"
