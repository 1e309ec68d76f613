"""Emitted C: strict compilation (host and Cortex-M4F), determinism, provenance, coding rules."""
from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from codegen import __version__
from codegen.boards import BOARDS
from codegen.config import PREFIX_MAX_LEN, load_config
from codegen.constants import KINDS
from codegen.ctests import render_tests
from codegen.emit import render_cmake
from codegen.firmware import render_controller_api
from codegen.formats.float32 import literal
from codegen.pipeline import with_target
from esostc.cli import main
from host_sim.firmware.image import firmware_sources
from host_sim.loop.simulate import rendered_for

from helpers import CORTEX_M4F, PAPER, ROOT, STRICT, compile_c, paper_text, run_cli, write_config

pytestmark = [pytest.mark.cc, pytest.mark.arm]   # strict host and Cortex-M4F compilation


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    out = tmp_path_factory.mktemp("gen") / "paper"
    assert main(["generate", "--config", str(PAPER), "--out", str(out)]) == 0
    return out


def test_writes_the_pair(generated):
    assert sorted(p.name for p in generated.iterdir()) == ["CMakeLists.txt", "esostc.c", "esostc.h"]


@pytest.mark.parametrize("opt", ["-O0", "-O2", "-Os"])
def test_host_gcc_strict(generated, tmp_path, opt):
    proc = compile_c("gcc", STRICT + [opt], generated / "esostc.c", tmp_path / "h.o")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""


@pytest.mark.parametrize("opt", ["-O0", "-O2", "-Os"])
def test_arm_cortex_m4f_strict(generated, tmp_path, opt):
    proc = compile_c("arm-none-eabi-gcc", STRICT + CORTEX_M4F + [opt], generated / "esostc.c", tmp_path / "a.o")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    # hard-float code, no double-precision helpers from libgcc
    nm = subprocess.run(["arm-none-eabi-nm", str(tmp_path / "a.o")], capture_output=True, text=True).stdout
    assert not re.search(r"__aeabi_d|__adddf3|__muldf3", nm), nm


def test_header_compiles_alone(generated, tmp_path):
    src = tmp_path / "only_header.c"
    src.write_text('#include "esostc.h"\nint main(void) { esostc_state_t st; esostc_init(&st, 0.0f, 1.2f); '
                   'return (int)esostc_step(&st, 0.0f, 0.0f, 0.0f, 0.0f); }\n')
    proc = compile_c("gcc", STRICT + [f"-I{generated}"], src, tmp_path / "x.o")
    assert proc.returncode == 0, proc.stderr


def test_coding_rules(generated):
    for name in ("esostc.c", "esostc.h"):
        text = (generated / name).read_text()
        code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
        code = re.sub(r'"[^"\n]*"', '""', code)     # string literals (the header's version and hash macros)
        assert "double" not in code
        assert not re.search(r"\b(malloc|free|calloc|realloc|pow|sqrt|fabs)\s*\(", code)
        # every floating literal carries the f suffix
        for lit in re.findall(r"(?<![\w.])(\d+\.\d*(?:e[-+]?\d+)?|\d+e[-+]?\d+)(f?)", code):
            assert lit[1] == "f", lit
        # <math.h> exactly where a math function is called (the source's sqrtf/fabsf; never the header)
        calls_math = re.search(r"\b(sqrtf|fabsf|copysignf|fminf|fmaxf|floorf|ceilf|roundf)\s*\(", code) is not None
        assert ("#include <math.h>" in code) == calls_math, name
        assert calls_math == name.endswith(".c"), name
    header = (generated / "esostc.h").read_text()
    for fn in ("void esostc_init(esostc_state_t *st, float y0, float u0);",
               "float esostc_step(esostc_state_t *st, float y, float r, float r_dot, float r_ddot);"):
        assert fn in header


def test_provenance_and_equations(generated):
    text = (generated / "esostc.c").read_text()
    assert f"generator:     esostc {__version__}" in text
    assert f"config hash:   sha256:{load_config(PAPER).codegen_hash()}" in text
    for eq in ("eq. (6)-(8)", "eq. (19)", "eq. (23)", "anti-windup", "saturation"):
        assert eq in text
    assert "zoh at T = 0.001 s" in text


@pytest.mark.slow
def test_byte_identical_regeneration(tmp_path):
    """Same config, same bytes: in-process twice and in a fresh interpreter with another hash seed."""
    outs = []
    for i, seed in enumerate(("0", "12345")):
        out = tmp_path / f"o{i}"
        env = dict(os.environ, PYTHONHASHSEED=seed)
        proc = subprocess.run([sys.executable, "-m", "esostc.cli", "generate", "--config", str(PAPER),
                               "--out", str(out)], capture_output=True, text=True, env=env, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr
        outs.append({p.name: p.read_bytes() for p in out.iterdir()})
    assert outs[0] == outs[1]
    # regenerating into the same folder is allowed (it holds esostc's own files) and keeps bytes
    proc = subprocess.run([sys.executable, "-m", "esostc.cli", "generate", "--config", str(PAPER),
                           "--out", str(tmp_path / "o0")], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert {p.name: p.read_bytes() for p in (tmp_path / "o0").iterdir()} == outs[0]


def test_gain_change_changes_code(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert run_cli(capsys, "generate", "--config", PAPER, "--out", a)[0] == 0
    cfg = write_config(tmp_path, paper_text().replace("k1 = 7.97", "k1 = 9.5"))
    assert run_cli(capsys, "generate", "--config", cfg, "--out", b)[0] == 0
    ca, cb = (a / "esostc.c").read_text(), (b / "esostc.c").read_text()
    assert ca != cb
    # k1/g0 = 9.5/100.4 appears as the binary32 literal of the new gain
    assert literal(9.5 / 100.4) in cb and literal(9.5 / 100.4) not in ca


def test_prefix_renames_everything(tmp_path, capsys):
    cfg = write_config(tmp_path, paper_text().replace('prefix = "esostc"', 'prefix = "pma_left"'))
    out = tmp_path / "p"
    assert run_cli(capsys, "generate", "--config", cfg, "--out", out)[0] == 0
    assert sorted(p.name for p in out.iterdir()) == ["CMakeLists.txt", "pma_left.c", "pma_left.h"]
    text = (out / "pma_left.h").read_text()
    assert "pma_left_step(" in text and "PMA_LEFT_H" in text and "esostc_" not in text
    cmake = (out / "CMakeLists.txt").read_text()
    assert "add_library(pma_left STATIC" in cmake and "esostc_" not in cmake
    proc = compile_c("gcc", STRICT, out / "pma_left.c", tmp_path / "p.o")
    assert proc.returncode == 0, proc.stderr


EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))
MAX_LINE = 120     # columns: every generated line reads without scrolling in review
LONGEST_PREFIXES = "longest-prefixes"   # the paper's config, each prefix PREFIX_MAX_LEN characters long


def _longest_prefixes_text() -> str:
    """The paper's config with every prefix ([controller], [stc], [pid]) padded to the longest
    the config accepts."""
    text = paper_text()
    for prefix in ("esostc", "esostc_stc", "esostc_pid"):
        longest = (prefix + "_").ljust(PREFIX_MAX_LEN, "x")
        assert f'prefix = "{prefix}"' in text and len(longest) == PREFIX_MAX_LEN
        text = text.replace(f'prefix = "{prefix}"', f'prefix = "{longest}"')
    return text


@pytest.mark.parametrize("target", [None, "cortex-m0plus"], ids=["float32", "fixed"])
@pytest.mark.parametrize("example", [*EXAMPLES, LONGEST_PREFIXES],
                         ids=lambda p: p if p == LONGEST_PREFIXES else p.stem)
def test_no_generated_line_exceeds_120_columns(example, target, cache_env, tmp_path):
    """Every file esostc writes for a controller (header, source, cmocka test, CMakeLists.txt and the
    firmware's controller_api.h), for every example config and for the longest prefixes, every
    controller kind, in both formats; the float32 case also takes what ``esostc firmware`` renders
    for each board (its controller in the board's format, controller_api.h, CMakeLists.txt and
    board_config.h)."""
    path = (write_config(tmp_path, _longest_prefixes_text(), PAPER.name) if example == LONGEST_PREFIXES
            else example)
    cfg = load_config(path)
    if target:
        cfg = with_target(cfg, target)
    rendered = [rendered_for(cfg, kind) for kind in KINDS]
    files = [f for r in rendered for f in (*r.files, render_tests(cfg, r), render_controller_api(r))]
    files.append(render_cmake([r.law for r in rendered], rendered[0].number_format,
                              {r.law.prefix for r in rendered}))
    if target is None:
        files += [f for board in BOARDS.values() for f in firmware_sources(load_config(path), board)]
    assert rendered[0].number_format == ("fixed" if target else "float32")
    long_lines = [f"{f.name}:{n}: {len(line)} columns" for f in files
                  for n, line in enumerate(f.text.split("\n"), 1) if len(line) > MAX_LINE]
    assert not long_lines, long_lines
