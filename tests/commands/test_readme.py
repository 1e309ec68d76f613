"""README.md and docs/*.md are true: their examples run, their quotes match what produced them, and
every path, module, command and option they name exists (kept true by tests)."""
from __future__ import annotations

import argparse
import functools
import importlib
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from esostc import cli
from esostc.cli import COMMANDS

from helpers import ROOT

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
TOP = ("codegen", "host_sim", "esostc", "firmware", "tests", "benchmarks", "scripts", "examples", "misra",
       "templates", "constraints", "docs", ".ci")
REPO_PATH = re.compile(rf"^(?:{'|'.join(re.escape(t) for t in TOP)})/[\w./-]*$")
MODULE = re.compile(r"^(?:codegen|host_sim|esostc)(?:\.\w+)+$")
FILE_SUFFIXES = (".h", ".c", ".toml", ".md", ".py", ".txt", ".json", ".csv", ".png", ".elf")


def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def _spans(text: str) -> list[str]:
    """The inline code spans of a page, fenced blocks left out."""
    prose = re.sub(r"^```.*?^```", "", text, flags=re.M | re.S)
    return [s.strip() for s in re.findall(r"`([^`]+)`", prose)]


def _fenced(text: str, lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", text, flags=re.M | re.S)


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _options(parser: argparse.ArgumentParser) -> set[str]:
    return {o for a in parser._actions for o in a.option_strings if o.startswith("--")}


@functools.cache
def _script_options(script: str) -> frozenset[str]:
    """The long options a benchmark or helper script declares (read from its source: running a script
    without an argument parser, even with --help, would run it)."""
    source = (ROOT / script).read_text(encoding="utf-8")
    return frozenset(re.findall(r"add_argument\(\s*\"(--[a-z][\w-]*)\"", source))


@pytest.mark.cc
@pytest.mark.dask
@pytest.mark.slow
def test_python_api_example_runs(tmp_path, cache_env):
    code = _fenced(_text(ROOT / "docs" / "python-api.md"), "python")[0]
    env = dict(os.environ, ESOSTC_CACHE=str(cache_env))
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    first = r.stdout.splitlines()[0].split()
    assert first[0] == "True" and 0.0 < float(first[1]) < 1.0 and 0.0 < float(first[2]) < 1e-3
    assert (tmp_path / "build" / "paper" / "esostc.c").is_file()


def _command_table() -> str:
    text = _text(ROOT / "README.md")
    return text[text.index("## Commands"):text.index("\n## ", text.index("## Commands") + 1)]


def test_readme_names_every_command():
    table = _command_table()
    for name in COMMANDS:
        assert f"`esostc {name} " in table, name


def test_readme_command_table_lists_each_command_s_options():
    """Each row of the Commands table names exactly the options of the command's --help (a row whose
    synopsis ends in '...' may leave some out, but names none the command lacks)."""
    rows = {m.group(1): m.group(2)
            for m in re.finditer(r"^\| `esostc ([a-z-]+)([^`]*)` \|", _command_table(), flags=re.M)}
    problems = []
    for name, parser in _subparsers().items():
        have = _options(parser) - {"--help"}
        synopsis = rows[name]
        named = set(re.findall(r"--[A-Za-z][A-Za-z0-9-]*", synopsis))
        if named - have or (not synopsis.rstrip().endswith("...") and have - named):
            problems.append(f"{name}: README lacks {sorted(have - named)}, names {sorted(named - have)} it lacks")
    assert not problems, problems


def test_the_pages_and_examples_point_at_nothing_outside_the_repository():
    """The README, docs/ and the example configs (shipped in the wheel, written by init-config) speak to
    users, who have only the repository: no shared/ notes, every relative link inside the repository."""
    for path in [*PAGES, *sorted((ROOT / "examples").glob("*.toml"))]:
        text = _text(path)
        assert "shared/" not in text, path.name
        links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text)
        outside = [t for t in links if not t.startswith("http")
                   and not (path.parent / t).resolve().is_relative_to(ROOT)]
        assert not outside, (path.name, outside)
        bare = re.sub(r"\]\([^)]*\)", "]", text)          # what is left once links are taken out
        assert "../" not in bare, path.name


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_path_a_page_names_exists(page):
    """Paths in code spans are from the repository's root; link targets from the page's folder."""
    text = _text(page)
    missing = [s for s in _spans(text) if REPO_PATH.match(s) and "<" not in s and not (ROOT / s).exists()]
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):
        if not target.startswith("http") and not (page.parent / target).exists():
            missing.append(target)
    assert not missing, missing


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:          # a parent is a module, not a package
        return False


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_module_a_page_names_exists(page):
    """A dotted name (`host_sim.xxx.yyy`) is a module, or an attribute of the longest module prefix."""
    missing = []
    for name in {s for s in _spans(_text(page)) if MODULE.match(s) and not s.endswith(FILE_SUFFIXES)}:
        parts = name.split(".")
        k = len(parts)
        while k > 1 and not _is_module(".".join(parts[:k])):
            k -= 1
        obj = importlib.import_module(".".join(parts[:k]))
        for attr in parts[k:]:
            if not hasattr(obj, attr):
                missing.append(name)
                break
            obj = getattr(obj, attr)
    assert not missing, missing


def _command_mentions(text: str) -> list[str]:
    """Every `esostc ...` a page shows: code spans, and lines of its shell blocks."""
    lines = [ln.strip() for block in _fenced(text, "sh") for ln in block.splitlines()]
    mentions = [s for s in _spans(text) + lines if s.startswith("esostc ")]
    return [part.strip() for m in mentions for part in re.split(r"&&|\|\|(?= )", m) if part.strip()]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_command_and_option_a_page_names_exists(page):
    """`esostc NAME --opt ...` names a command and options it has; a lone `--opt` is an option of some
    command or of a script the page runs; `python3 SCRIPT --opt` is an option of that script."""
    text = _text(page)
    parsers = _subparsers()
    every = set().union(_options(cli.build_parser()), *(_options(p) for p in parsers.values()))
    scripts = set(re.findall(r"python3 ((?:benchmarks|scripts)/\w+\.py)", text))
    problems = []
    for mention in _command_mentions(text):
        words = mention.split()
        if words[1] in ("COMMAND", "--version", "--help"):
            continue
        if words[1] not in parsers:
            problems.append(f"no command: {mention}")
            continue
        unknown = set(re.findall(r"--[A-Za-z][\w-]*", mention)) - _options(parsers[words[1]])
        if unknown:
            problems.append(f"{mention}: {sorted(unknown)}")
    for script in scripts:
        for m in re.finditer(rf"python3 {re.escape(script)}([^`\n]*)", text):
            unknown = set(re.findall(r"--[a-z][\w-]*", m.group(1))) - _script_options(script)
            if unknown:
                problems.append(f"python3 {script}: {sorted(unknown)}")
    known = every.union(*(_script_options(s) for s in scripts))
    for span in _spans(text):
        m = re.match(r"--[a-z][\w-]*", span)
        if m and m.group(0) not in known:
            problems.append(f"no such option: {span}")
    assert not problems, problems


def _readme_outputs():
    spec = importlib.util.spec_from_file_location("readme_outputs", ROOT / "scripts" / "readme_outputs.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_every_quote_names_a_source_and_the_pages_are_short():
    """Each marked quote names a source scripts/readme_outputs.py knows (a RESULTS.md section that
    exists); the README stays an overview."""
    mod = _readme_outputs()
    sys.path.insert(0, str(ROOT / "benchmarks"))
    outputs = mod.Outputs()
    for page in PAGES:
        text = _text(page)
        for m in mod.OUTPUT.finditer(text):
            assert m["name"] in mod.SOURCES, (page.name, m["name"])
        for pattern in (mod.TABLE, mod.FIGURES):
            for m in pattern.finditer(text):
                name = m["name"]
                assert name in mod.SOURCES or name.startswith("results:"), (page.name, name)
                if name.startswith("results:"):
                    outputs.text(name)           # raises when RESULTS.md lacks the section
    assert len(_text(ROOT / "README.md").splitlines()) <= 230


def test_readme_and_docs_quote_benchmarks_results_as_it_is():
    """The tables and figures quoted from benchmarks/RESULTS.md match its sections (no tool runs)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    mod = _readme_outputs()
    names = sorted({m["name"] for page in PAGES for pattern in (mod.TABLE, mod.FIGURES)
                    for m in pattern.finditer(_text(page)) if m["name"].startswith("results:")})
    assert names
    problems = mod.check(names)
    assert not problems, "\n\n".join(problems) + "\n(run: python3 scripts/readme_outputs.py)"


# the tools every quoted output runs: the C builds of each target and the emulated step cost
QUOTE_TOOLS = [pytest.mark.slow, pytest.mark.cc, pytest.mark.arm, pytest.mark.riscv, pytest.mark.unicorn,
               pytest.mark.cmake]


def _with_marks(marks):
    """Apply each of ``marks`` to a test function."""
    def apply(fn):
        for m in marks:
            fn = m(fn)
        return fn
    return apply


@_with_marks(QUOTE_TOOLS)
def test_readme_and_docs_quote_what_the_tool_prints(cache_env):
    """The sample outputs, tables and figures (scripts/readme_outputs.py regenerates them) match their
    sources: the quick commands here, the firmware, PIL, studies and benchmarks in the test below."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    problems = _readme_outputs().check(include_slow=False)
    assert not problems, "\n\n".join(problems) + "\n(run: python3 scripts/readme_outputs.py)"


@_with_marks([*QUOTE_TOOLS, pytest.mark.qemu, pytest.mark.cppcheck, pytest.mark.dask])
def test_readme_and_docs_quote_what_the_firmware_pil_studies_and_benchmarks_print(cache_env):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    mod = _readme_outputs()
    problems = mod.check([n for n, s in mod.SOURCES.items() if s.slow])
    assert not problems, "\n\n".join(problems) + "\n(run: python3 scripts/readme_outputs.py)"
