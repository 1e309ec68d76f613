"""Property: whatever the config or the command line, esostc exits 0, or 2 with one line on
stderr and nothing written; never a traceback.

Configs are examples/paper.toml mutated at random (values replaced by numbers, strings, huge
integers, nested arrays; keys and sections deleted, added, misspelt; deep nesting appended),
run through ``generate`` for real.  Command lines of generate, verify, simulate and design draw
their options from awkward values; the work after the checks (``api.generate``, ``api.verify``,
``api.simulate``, design's closed loop) is replaced by a stub that stops the run, so each example
tests the validation only and stays fast.
"""
from __future__ import annotations

import contextlib
import json
import math
import re
import tempfile
import tomllib
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import esostc.api
import esostc.commands.design

from helpers import PAPER, paper_text_without_envelope, run_cli, tree_digest

PAPER_DATA = tomllib.loads(paper_text_without_envelope())
SETTINGS = settings(max_examples=80, deadline=5000, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


# ---------------------------------------------------------------- TOML text of a mutated document

def _toml_str(s: str) -> str:
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(type(v))


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _toml_str(k)


def to_toml(data: dict) -> str:
    top = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    tables = [f"[{_toml_key(k)}]\n" + "\n".join(f"{_toml_key(kk)} = {_toml_value(vv)}" for kk, vv in v.items())
              for k, v in data.items() if isinstance(v, dict)]
    return "\n".join(top) + "\n\n" + "\n\n".join(tables) + "\n"


# ---------------------------------------------------------------- mutations

AWKWARD_NUMBERS = (0, -1, 0.0, -0.0, 1e-300, 1e300, 5e-324, 1.7e308, 10 ** 400, -(10 ** 400), 2 ** 64, 2 ** 63 - 1,
                   1e-9, 1e18, 1e-18, 3.5e38, 0.5, 7, 100, 10_000_000, 99999999999999999999)
AWKWARD_STRINGS = ("", "zoh", "tustin", "euler", "fixed", "float32", "auto", "esostc", "esostc_stc", "esostc_pid",
                   "math", "Math", "stdint", "while", "9x", "a-b", "x" * 300, "ctl\n", "ÿ", "cortex-m4f")

scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(),
    st.integers(min_value=-(10 ** 400), max_value=10 ** 400),
    st.sampled_from(AWKWARD_NUMBERS),
    st.text(max_size=20),
    st.sampled_from(AWKWARD_STRINGS),
    st.booleans(),
)
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=3), max_leaves=6)
names = st.one_of(st.text(min_size=1, max_size=12), st.sampled_from(
    ("beta1", "beta_1", "betal", "sample_tme", "prefix", "k1", "mass", "seed", "duration", "y", "name", "x0")))


@st.composite
def mutated_config(draw) -> str:
    data = json.loads(json.dumps(PAPER_DATA))   # a deep copy
    sections = list(data)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(("replace", "replace", "replace", "delete", "add", "drop-section",
                                   "add-section", "section-value")))
        section = draw(st.sampled_from(sections))
        table = data.get(section)
        if op in ("replace", "delete") and isinstance(table, dict) and table:
            key = draw(st.sampled_from(sorted(table)))
            if op == "replace":
                table[key] = draw(values)
            else:
                del table[key]
        elif op == "add" and isinstance(table, dict):
            table[draw(names)] = draw(values)
        elif op == "drop-section":
            data.pop(section, None)
        elif op == "add-section":
            data[draw(st.sampled_from(("gains", "plnat", "controler", "robust", "uncertainty")))] = {
                draw(names): draw(values)}
        elif op == "section-value":
            data[section] = draw(scalars)
    text = to_toml(data)
    if draw(st.integers(0, 9)) == 0:   # deep nesting, as tomllib parses it recursively
        depth = draw(st.sampled_from((10, 500, 5000, 100_000)))
        text += "\n[verify]\n" if "[verify]" not in text else ""
        text += "nested = " + "[" * depth + "]" * depth + "\n"
    return text


def _assert_refused_in_one_line(rc: int, out: str, err: str) -> None:
    assert "Traceback" not in out + err
    assert rc == 2, (rc, out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("esostc: error: "), err
    assert len(lines[0]) <= 1100


@SETTINGS
@given(text=mutated_config(), controller=st.sampled_from(("eso-stc", "stc", "pid", "all")))
@pytest.mark.slow
@pytest.mark.cc
@pytest.mark.arm
@pytest.mark.riscv
def test_generate_takes_any_mutated_config(capsys, cache_env, text, controller):
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "cfg.toml"
        cfg.write_text(text, encoding="utf-8")
        out = Path(tmp) / "out"
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            rc, o, e = run_cli(capsys, "generate", "--config", cfg, "--out", out, "--controller", controller)
        assert "Traceback" not in o + e
        if rc == 0:
            assert e == "" and out.is_dir()
        else:
            _assert_refused_in_one_line(rc, o, e)
            assert not out.exists(), "a refused config wrote its output"
            assert sorted(p.name for p in Path(tmp).iterdir()) == ["cfg.toml"]


# ---------------------------------------------------------------- command lines

class _ReachedWork(Exception):
    """Raised by the stubs: every argument passed its checks and the command began its work."""


def _stop(*args, **kwargs):
    raise _ReachedWork


NUMBER_ARGS = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers().map(str),
                        st.sampled_from(("nan", "inf", "-inf", "-0", "0", "1e-9", "1e300", "1e110", "3e4", "abc", "",
                                         "0x10", "99999999999999999999", "1e-300", "8", "2", "0.001", "5", "100")))
PATH_ARGS = st.sampled_from((".", "..", "/", "/proc/esostc-x", "/nonexistent/x", "out", "a" * 300, "x.png", "x.pdf",
                             "x.csv", "sub/x.csv", "d.toml", "cfg.toml", "", "out/..", "b" * 300 + ".png"))
CONFIG_ARGS = st.sampled_from(("cfg.toml", str(PAPER), "missing.toml", ".", "/proc/self/mem", "c" * 300))

COMMAND_OPTIONS = {
    "generate": {"--config": CONFIG_ARGS, "--out": PATH_ARGS, "--controller": st.sampled_from(
        ("eso-stc", "stc", "pid", "all", "lqr")), "--target": st.sampled_from(("cortex-m4f", "cortex-m0plus", "z80")),
        "--tests": None},
    "verify": {"--config": CONFIG_ARGS, "--vectors": NUMBER_ARGS, "--keep": PATH_ARGS,
               "--emulate-vectors": NUMBER_ARGS, "--controller": st.sampled_from(("eso-stc", "pid", "x")),
               "--target": st.sampled_from(("rv32imac", "z"))},
    "simulate": {"--config": CONFIG_ARGS, "--load": NUMBER_ARGS, "--duration": NUMBER_ARGS, "--plot": PATH_ARGS,
                 "--csv": PATH_ARGS, "--controller": st.sampled_from(("stc", "x"))},
    "design": {"--out": PATH_ARGS, "--base": CONFIG_ARGS, "--duration": NUMBER_ARGS, "--force": None,
               **{f"--{n}": NUMBER_ARGS for n in ("w-o", "beta1", "beta2", "beta3", "L", "chi", "alpha", "beta",
                                                  "gamma", "k1", "k2", "c1", "g0", "sample-time")}},
}
REQUIRED = {"generate": ("--config", "--out"), "verify": ("--config",), "simulate": ("--config",),
            "design": ("--out",)}


@st.composite
def command_line(draw) -> list[str]:
    command = draw(st.sampled_from(sorted(COMMAND_OPTIONS)))
    options = COMMAND_OPTIONS[command]
    chosen = set(draw(st.lists(st.sampled_from(sorted(options)), max_size=5)))
    if draw(st.integers(0, 9)):   # mostly with the required options, so the checks behind them run
        chosen |= set(REQUIRED[command])
    argv = [command]
    for opt in sorted(chosen):
        argv.append(opt)
        if options[opt] is not None:
            argv.append(draw(options[opt]))
    return argv


@SETTINGS
@given(argv=command_line())
@pytest.mark.slow
@pytest.mark.cc
@pytest.mark.arm
@pytest.mark.riscv
def test_any_command_line_is_checked_before_work(capsys, monkeypatch, cache_env, argv):
    for name in ("generate", "verify", "simulate"):
        monkeypatch.setattr(esostc.api, name, _stop)
    monkeypatch.setattr(esostc.commands.design, "closed_loop_check", _stop)
    with tempfile.TemporaryDirectory() as tmp, contextlib.chdir(tmp):
        Path("cfg.toml").write_text(paper_text_without_envelope(), encoding="utf-8")
        before = tree_digest(Path(tmp))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", RuntimeWarning)
                rc, o, e = run_cli(capsys, *argv)
        except _ReachedWork:
            capsys.readouterr()
        else:
            _assert_refused_in_one_line(rc, o, e)
        assert tree_digest(Path(tmp)) == before, "the checks wrote a file"
        assert sorted(p.name for p in Path(tmp).iterdir()) == ["cfg.toml"]


@pytest.mark.parametrize("depth", (10, 100_000))
def test_deeply_nested_value_is_one_line(tmp_path, capsys, depth):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(paper_text_without_envelope() + "\n[more]\nx = " + "[" * depth + "]" * depth + "\n")
    rc, o, e = run_cli(capsys, "generate", "--config", cfg, "--out", tmp_path / "out")
    _assert_refused_in_one_line(rc, o, e)
