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


# ----------------------------------------------------------------------------- no circle inside a package
# Module-level imports only (what runs when the module is imported), `if TYPE_CHECKING:` blocks
# included: a type-only import is still an arrow a reader follows (and the import picture draws),
# and a circle through it becomes a run-time one the day the name is needed at run time.  An
# import inside a function is left out: it runs later, so it makes no circle at import time (the
# ones kept say why in their PLC0415 exemption, and none of them may exist to dodge a circle).
def _module_names(root: Path, package: str) -> dict[str, Path]:
    """Every module of ``package`` under ``root`` by its dotted name (a package by its own name)."""
    names = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = path.relative_to(root).with_suffix("").parts
        names[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return names


def _module_level_imports(tree: ast.Module):
    """The import statements that run when the module is imported (not those inside a function)."""
    todo = list(tree.body)
    while todo:
        node = todo.pop(0)
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, (ast.If, ast.Try, ast.With, ast.ClassDef)):
            for field in ("body", "orelse", "finalbody", "handlers"):
                todo.extend(getattr(node, field, []))
        elif isinstance(node, ast.ExceptHandler):
            todo.extend(node.body)


def _import_graph(root: Path, package: str) -> dict[str, set[str]]:
    """module -> the modules of the same package it imports at module level (relative imports
    resolved; ``from pkg import name`` is an arrow to the submodule ``pkg.name`` where there is one,
    else to ``pkg``)."""
    modules = _module_names(root, package)
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        here = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in _module_level_imports(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                base = here.split(".")[:len(here.split(".")) - node.level + 1] if node.level else []
                source = ".".join(base + ([node.module] if node.module else []))
                targets = [f"{source}.{a.name}" if f"{source}.{a.name}" in modules else source for a in node.names]
            graph[name] |= {t for t in targets if t in modules and t != name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


@pytest.mark.parametrize("package", sorted(LAYERS))
def test_no_import_cycle_inside_a_package(package):
    graph = _import_graph(ROOT, package)
    cycles = _cycles(graph)
    assert not cycles, "import cycles:\n" + "\n".join(
        " <-> ".join(c) + ": " + "; ".join(f"{m} -> {', '.join(sorted(graph[m] & set(c)))}" for m in c)
        for c in cycles)


def test_the_cycle_check_sees_a_cycle(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    files = {
        "__init__.py": "from .sub import leaf\n",
        # a -> b (relative), b -> c (absolute, type-only), c -> a (from the package): one circle
        "a.py": "from .b import f\n",
        "b.py": "from typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n    from pkg.c import g\n",
        "c.py": "from . import a\n",
        # d -> e at module level, e -> d inside a function only: no circle
        "d.py": "from .e import h\n",
        "e.py": "def h():\n    from . import d\n    return d\n",
        "sub/__init__.py": "",
        "sub/leaf.py": "from .. import d\n",
    }
    for name, text in files.items():
        (pkg / name).write_text(text)
    graph = _import_graph(tmp_path, "pkg")
    assert graph["pkg"] == {"pkg.sub.leaf"} and graph["pkg.sub.leaf"] == {"pkg.d"} and graph["pkg.e"] == set()
    assert _cycles(graph) == [["pkg.a", "pkg.b", "pkg.c"]]
    (pkg / "e.py").write_text("from .sub.leaf import x\n")     # e -> leaf -> d -> e: a second circle
    assert _cycles(_import_graph(tmp_path, "pkg")) == [["pkg.a", "pkg.b", "pkg.c"], ["pkg.d", "pkg.e", "pkg.sub.leaf"]]


@pytest.mark.slow
@pytest.mark.cc
@pytest.mark.arm
@pytest.mark.riscv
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
