"""Every attack of tests/attacks.py: the expected exit, one line on stderr, no traceback, nothing written."""
from __future__ import annotations

import os
import re
import sys
import tomllib
import warnings
from pathlib import Path
from typing import Callable

import pytest

from codegen.config import C_STD_HEADERS, PROJECT_FILE_NAMES, ConfigError, parse_config
from codegen.errors import OutputError, UsageError

from attacks import APPEND, ATTACKS, Attack
from helpers import PAPER, ROOT, paper_text, run_cli, tree_digest

# rows for every command
pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.cmake, pytest.mark.qemu, pytest.mark.cppcheck,
              pytest.mark.dask, pytest.mark.frama_c]


def mutate(text: str, config) -> str:
    """examples/paper.toml with an attack's mutation applied (see tests/attacks.py)."""
    if callable(config):
        return config(text)
    for pattern, repl in config:
        if pattern == APPEND:
            text += repl
            continue
        text, n = re.subn(pattern, lambda m, r=repl: r, text, count=1, flags=re.M)
        assert n == 1, f"pattern {pattern!r} does not match examples/paper.toml"
    return text


def _hide_matplotlib(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)   # import matplotlib raises ImportError
    figures = ("host_sim.studies.plots", "host_sim.studies.reproduce_output", "host_sim.identify.figure")
    for name in [m for m in sys.modules if m.startswith("matplotlib.") or m in figures]:
        monkeypatch.delitem(sys.modules, name)


def _hide_unicorn(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "unicorn", None)      # import unicorn raises ImportError
    for name in [m for m in sys.modules if m.startswith("unicorn.")]:
        monkeypatch.delitem(sys.modules, name)


def _cache_is_a_file(monkeypatch) -> None:
    Path("afile").write_text("not a folder\n")     # in {tmp}/cwd: ESOSTC_CACHE names a regular file
    monkeypatch.setenv("ESOSTC_CACHE", str(Path("afile").resolve()))


def _no_tools(monkeypatch) -> None:
    os.mkdir("emptybin")                           # a PATH with no compiler, qemu, cppcheck or frama-c
    monkeypatch.setenv("PATH", str(Path("emptybin").resolve()))


def _fifo(monkeypatch) -> None:
    os.mkfifo("ctl.fifo")                          # in the current folder, {tmp}/cwd


def _foreign_esostc_c(monkeypatch) -> None:
    """{tmp}/cwd/proj: the user's own esostc.c (no provenance) beside their notes."""
    os.mkdir("proj")
    Path("proj/esostc.c").write_text("int mine(void) { return 1; }\n")
    Path("proj/notes.txt").write_text("my notes\n")


def _foreign_runs_csv(monkeypatch) -> None:
    """{tmp}/cwd/proj: the user's own runs.csv, where a robust study writes its own."""
    os.mkdir("proj")
    Path("proj/runs.csv").write_text("sample,mine\n")


def _foreign(name: str) -> Callable:
    """{tmp}/cwd/proj: the user's own ``name``, where a report, reproduce or firmware writes its own."""
    def setup(monkeypatch) -> None:
        os.mkdir("proj")
        Path("proj", name).write_text("mine\n")
    return setup


SETUPS = {"": lambda monkeypatch: None, "no-matplotlib": _hide_matplotlib, "no-unicorn": _hide_unicorn,
          "cache-is-a-file": _cache_is_a_file, "no-tools": _no_tools,
          "fifo": _fifo,
          "foreign-esostc-c": _foreign_esostc_c, "foreign-runs-csv": _foreign_runs_csv,
          "foreign-index-html": _foreign("index.html"), "foreign-report-md": _foreign("report.md"),
          "foreign-esostc-fw-elf": _foreign("esostc_fw.elf")}


@pytest.mark.parametrize("attack", ATTACKS, ids=[a.name for a in ATTACKS])
@pytest.mark.slow
def test_attack(attack: Attack, tmp_path, capsys, monkeypatch, cache_env):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(mutate(paper_text(), attack.config) if attack.config else paper_text(), encoding="utf-8")
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    SETUPS[attack.setup](monkeypatch)
    argv = [a.format(config=cfg, paper=PAPER, tmp=tmp_path) for a in attack.argv]
    before = tree_digest(tmp_path)
    with warnings.catch_warnings():   # a numerical warning would print lines before the one error line
        warnings.simplefilter("error", RuntimeWarning)
        rc, out, err = run_cli(capsys, *argv)
    assert "Traceback" not in out + err
    assert rc == attack.exit, (rc, out, err)
    assert tree_digest(tmp_path) == before, "an attack wrote a file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cfg.toml", "cwd"], "an attack left a folder"
    if attack.exit == 0:
        assert attack.fragment in out, out
        return
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("esostc: error: "), err
    assert attack.fragment in lines[0], lines[0]
    assert len(lines[0]) <= 1100, "an error message echoes a long value"
    assert out == ""


def test_every_attack_has_a_unique_name():
    names = [a.name for a in ATTACKS]
    assert len(names) == len(set(names))


def test_reserved_file_names_cover_the_sources_built_beside_the_generated_files():
    """A prefix may not name <prefix>.h/.c after a source of firmware/ or host_sim/*/csrc (see codegen.config)."""
    stems = {p.stem.lower() for folder in ("firmware", "host_sim")
             for p in (ROOT / folder).rglob("*") if p.suffix in (".c", ".h")}
    assert stems <= PROJECT_FILE_NAMES | C_STD_HEADERS, sorted(stems - PROJECT_FILE_NAMES)


@pytest.mark.slow
def test_a_40_mb_value_is_cut_in_the_message():
    """The one helper of codegen.errors cuts every echoed value (here a 40 MB string, a 40 MB key)."""
    for section, key, value in (("controller", "beta1", "v" * 40_000_000), ("plant", "k" * 40_000_000, 1.0),
                                ("controller", "prefix", "p" * 40_000_000)):
        data = tomllib.loads(paper_text())
        data[section][key] = value
        with pytest.raises(ConfigError) as exc:
            parse_config(data)
        assert len(str(exc.value)) < 400 and "..." in str(exc.value), str(exc.value)[:1000]


def test_message_helper_keeps_paths_and_one_line():
    path = "/tmp/" + "p" * 150 + "/notes.txt"
    assert path in str(OutputError("--out", f"{path} is not an esostc-generated file"))
    msg = str(UsageError("--x: a\nb " + "9" * 10_000))
    assert "\n" not in msg and len(msg) < 400


def test_reserved_file_names_are_lowercase():
    assert all(n == n.lower() for n in C_STD_HEADERS | PROJECT_FILE_NAMES)
    assert Path(PAPER).is_file()
