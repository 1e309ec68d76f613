"""Builds that break the generated C's contract are refused at compile time (issue 25 item 5): the float32
source under -ffast-math or -ffinite-math-only (its non-finite handling needs IEEE-754 arithmetic), the
fixed-point source where unsigned int is wider than 32 bits (uint32_t operands would promote to a signed
int); the project's own flags build both, with host gcc and with arm-none-eabi-gcc.
"""
from __future__ import annotations

import subprocess

import pytest

from codegen.config import load_config
from codegen.emit import write_output
from host_sim.loop.simulate import rendered_for

from helpers import PAPER, STRICT

pytestmark = [pytest.mark.cc]

ARM = ["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]


def sources(tmp_path, number_format: str) -> list:
    cfg = load_config(PAPER).with_changes(controller={"number_format": number_format})
    out = []
    for kind in ("eso-stc", "stc", "pid"):
        r = rendered_for(cfg, kind)
        folder = tmp_path / f"{number_format}-{kind}"
        write_output(list(r.files), folder)
        out.append(folder / f"{r.law.prefix}.c")
    return out


def compile_c(cc: list[str], path, *flags: str) -> subprocess.CompletedProcess:
    return subprocess.run([*cc, *STRICT, *flags, "-c", str(path), "-o", "/dev/null"], capture_output=True,
                          text=True, cwd=path.parent)


@pytest.mark.parametrize("cc", [["gcc"], pytest.param(ARM, marks=pytest.mark.arm)], ids=["gcc", "arm"])
def test_the_float32_source_refuses_value_unsafe_math(tmp_path, cc):
    for src in sources(tmp_path, "float32"):
        assert compile_c(cc, src).returncode == 0
        for flag in ("-ffast-math", "-ffinite-math-only"):
            got = compile_c(cc, src, flag)
            assert got.returncode != 0
            assert f'#error "{src.name} needs IEEE-754 semantics: not with {flag}"' in got.stderr


@pytest.mark.parametrize("cc", [["gcc"], pytest.param(ARM, marks=pytest.mark.arm)], ids=["gcc", "arm"])
def test_the_fixed_point_source_checks_its_integer_semantics(tmp_path, cc):
    wide = tmp_path / "wide_int.h"      # a platform whose unsigned int is 64 bits wide, as far as limits.h says
    wide.write_text("#include <limits.h>\n#undef UINT_MAX\n#define UINT_MAX 18446744073709551615U\n")
    for src in sources(tmp_path, "fixed"):
        assert compile_c(cc, src).returncode == 0
        assert compile_c(cc, src, "-ffast-math").returncode == 0            # no float in it
        got = compile_c(cc, src, "-include", str(wide))
        assert got.returncode != 0 and "needs an unsigned int of at most 32 bits" in got.stderr
