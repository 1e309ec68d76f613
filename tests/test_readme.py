"""The README's examples run as written (kept true by tests)."""
from __future__ import annotations

import argparse
import importlib.util
import os
import re
import subprocess
import sys

import pytest

from esostc import cli
from esostc.cli import COMMANDS

from helpers import ROOT


def _block_after(heading: str, lang: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index(heading):]
    m = re.search(rf"```{lang}\n(.*?)```", section, re.S)
    assert m, f"no {lang} block after {heading}"
    return m.group(1)


def test_python_api_example_runs(tmp_path, cache_env):
    code = _block_after("## Python API", "python")
    env = dict(os.environ, ESOSTC_CACHE=str(cache_env))
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    first = r.stdout.splitlines()[0].split()
    assert first[0] == "True" and 0.0 < float(first[1]) < 1.0 and 0.0 < float(first[2]) < 1e-3
    assert (tmp_path / "build" / "paper" / "esostc.c").is_file()


def test_readme_names_every_command():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    table = text[text.index("## Commands"):text.index("## Architecture")]
    for name in COMMANDS:
        assert f"`esostc {name} " in table, name


def test_readme_command_table_lists_each_command_s_options():
    """Each row of the Commands table names exactly the options of the command's --help (a row whose
    synopsis ends in '...' may leave some out, but names none the command lacks)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    table = text[text.index("## Commands"):text.index("## Architecture")]
    sub = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    rows = {m.group(1): m.group(2) for m in re.finditer(r"^\| `esostc ([a-z-]+)([^`]*)` \|", table, flags=re.M)}
    problems = []
    for name, parser in sub.choices.items():
        have = {o for a in parser._actions for o in a.option_strings if o.startswith("--") and o != "--help"}
        synopsis = rows[name]
        named = set(re.findall(r"--[A-Za-z][A-Za-z0-9-]*", synopsis))
        if named - have or (not synopsis.rstrip().endswith("...") and have - named):
            problems.append(f"{name}: README lacks {sorted(have - named)}, names {sorted(named - have)} it lacks")
    assert not problems, problems


def test_readme_and_examples_point_at_nothing_outside_the_repository():
    """The README and the example configs (shipped in the wheel, written by init-config) speak to users,
    who have only the repository."""
    for path in [ROOT / "README.md", *sorted((ROOT / "examples").glob("*.toml"))]:
        text = path.read_text(encoding="utf-8")
        assert "../" not in text and "shared/" not in text, path.name


def _readme_outputs():
    spec = importlib.util.spec_from_file_location("readme_outputs", ROOT / "scripts" / "readme_outputs.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_readme_quotes_what_the_tool_prints(cache_env):
    """The sample outputs in the README (scripts/readme_outputs.py regenerates them) match the tool."""
    problems = _readme_outputs().check(include_slow=False)
    assert not problems, "\n\n".join(problems) + "\n(run: python3 scripts/readme_outputs.py)"


@pytest.mark.slow
def test_readme_quotes_what_the_firmware_and_pil_print(cache_env):
    mod = _readme_outputs()
    problems = mod.check([n for n, b in mod.BLOCKS.items() if b.slow])
    assert not problems, "\n\n".join(problems) + "\n(run: python3 scripts/readme_outputs.py)"
