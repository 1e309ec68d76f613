"""Values that must be written in more than one file agree with their one Python definition.

* the strict warning flags: ``codegen.targets.STRICT_FLAGS`` (host_sim.toolchain and tests/helpers.py
  import it); the CMake lists and the fuzz build scripts repeat them and must list the same;
* the firmware's hand-written ``firmware/include/board_config.h`` (the defaults a build without
  ``esostc firmware`` uses) has the numeric values the generator writes for examples/paper.toml
  on the board it describes (STM32F405, the cortex-m4f firmware target).
"""
from __future__ import annotations

import re
import shlex
import subprocess

import pytest

from codegen import boards, firmware
from codegen.config import load_config
from codegen.errors import BuildError
from codegen.targets import STRICT_FLAGS, TARGETS
from host_sim.toolchain import host_module as build
from host_sim.toolchain.cross import compile_for_target

from helpers import PAPER, ROOT, STRICT, compile_c

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.riscv]

FW = ROOT / "firmware"


def _cmake_list(text: str, var: str) -> list[str]:
    m = re.search(rf"set\(\s*{var}\s+(.*?)\)", text, re.S)
    assert m, f"no set({var} ...)"
    body = "\n".join(line.split("#", 1)[0] for line in m.group(1).splitlines())
    # a list of words, or one quoted string of flags (the toolchain file's CMAKE_C_FLAGS_INIT part)
    return [flag for word in shlex.split(body) for flag in word.split()]


# One C fragment per strict flag: accepted by a plain ``gcc -c``, refused with the given diagnostic
# once that flag (with -Werror) is in force. Written from GCC's documentation of each flag, not
# from STRICT_FLAGS, so a build that drops a flag lets its fragment through.
FORBIDDEN_BY_FLAG = {
    "-std=c99": ('#if __STDC_VERSION__ == 199901L\n#error "compiled as C99"\n#endif\nint f(void);\n',
                 '#error "compiled as C99"'),
    "-Wall": ("int f(void) { int unused = 0; return 0; }\n", "[-Werror=unused-variable]"),
    "-Wextra": ("int f(int unused) { return 0; }\n", "[-Werror=unused-parameter]"),
    "-Wpedantic": ("struct s { int n; int a[0]; };\nint f(struct s *p) { return p->n; }\n", "[-Werror=pedantic]"),
    "-Wconversion": ("float f(double x) { return x; }\n", "[-Werror=float-conversion]"),
    "-Wsign-conversion": ("unsigned f(int x) { return x; }\n", "[-Werror=sign-conversion]"),
    "-Wdouble-promotion": ("double f(float x) { return x * 2.0; }\n", "[-Werror=double-promotion]"),
    "-Wshadow": ("int f(int x) { { int x = 1; return x; } }\n", "[-Werror=shadow]"),
}


@pytest.mark.parametrize("flag", sorted(FORBIDDEN_BY_FLAG))
def test_python_copies_are_the_one_definition(flag, tmp_path, cache_env):
    """Every Python place that compiles C applies each strict flag: the host build
    (host_sim.toolchain.host_module), every target profile's cross build and the tests' own STRICT
    refuse the fragment that flag forbids, with that flag's diagnostic."""
    fragment, diagnostic = FORBIDDEN_BY_FLAG[flag]
    src = tmp_path / "fragment.c"
    src.write_text(fragment, encoding="utf-8")
    plain = compile_c("gcc", [], src, tmp_path / "plain.o")
    assert plain.returncode == 0, plain.stderr          # the fragment is refused for the flag alone
    with pytest.raises(BuildError) as host:
        build.build_module("fragment", "int f(void);", [src], [tmp_path], "")
    assert diagnostic in str(host.value)
    for target in TARGETS:
        with pytest.raises(BuildError) as cross:
            compile_for_target(src, target, tmp_path / f"{target}.o")
        assert diagnostic in str(cross.value), target
    helper = compile_c("gcc", STRICT, src, tmp_path / "helper.o")
    assert helper.returncode != 0 and diagnostic in helper.stderr


@pytest.mark.parametrize("path,var", [
    ("firmware/cmake/strict_flags.cmake", "FW_STRICT_C_FLAGS"),
    ("firmware/cmake/arm-none-eabi.cmake", "FW_TOOLCHAIN_WARNINGS"),
])
def test_cmake_lists_the_strict_flags(path, var):
    assert _cmake_list((ROOT / path).read_text(encoding="utf-8"), var) == list(STRICT_FLAGS)


@pytest.mark.parametrize("script", ["build.sh", "build_fixed.sh", "build_firmware.sh"])
def test_fuzz_scripts_list_the_strict_flags(script):
    text = (ROOT / "tests" / "fuzz" / script).read_text(encoding="utf-8")
    m = re.search(r"^STRICT=\((.*)\)$", text, re.M)
    assert m, f"{script}: no STRICT=(...) array"
    assert shlex.split(m.group(1)) == list(STRICT_FLAGS)


# ------------------------------------------------------------------------ board_config.h

def _numeric_macros(header_dir, names: list[str], tmp_path) -> dict[str, float]:
    """Each macro's value as the C compiler computes it (suffixes, integer arithmetic, float
    rounding), printed exactly: a program including ``header_dir``'s board_config.h."""
    src = tmp_path / "print_macros.c"
    src.write_text("#include <stdio.h>\n#include \"board_config.h\"\nint main(void)\n{\n"
                   + "".join(f'    printf("{n} %.17g\\n", (double)({n}));\n' for n in names)
                   + "    return 0;\n}\n", encoding="utf-8")
    exe = tmp_path / "print_macros"
    proc = subprocess.run(["gcc", "-std=c99", f"-I{header_dir}", f"-I{FW / 'include'}", str(src), "-o", str(exe)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return {name: float(value) for name, value in (line.split() for line in out.splitlines())}


def test_hand_written_board_config_defaults_equal_the_generated_ones(tmp_path):
    board = boards.BOARDS["cortex-m4f"]
    assert board.board.startswith("STM32F405")          # the board the hand-written header describes
    generated = firmware.render_board_config(load_config(PAPER), board).text
    hand = (FW / "include" / "board_config.h").read_text(encoding="utf-8")

    def defined(text: str) -> list[str]:
        return sorted(n for n in re.findall(r"^#define (BOARD_\w+)[ \t]+\S", text, re.M) if not n.endswith("_INIT"))

    names = defined(generated)
    assert defined(hand) == names
    # the experiment program is a pointer: none in either (normal operation), compared as text
    pointer = re.compile(r"^#define BOARD_EXPERIMENT_PROGRAM[ \t]+(\S+)", re.M)
    assert pointer.findall(generated) == pointer.findall(hand) == ["(NULL)"]
    names.remove("BOARD_EXPERIMENT_PROGRAM")
    gen_dir = tmp_path / "generated"
    gen_dir.mkdir()
    (gen_dir / "board_config.h").write_text(generated, encoding="utf-8")
    want = _numeric_macros(gen_dir, names, gen_dir)
    got = _numeric_macros(FW / "include", names, tmp_path)
    differ = {n: (got[n], want[n]) for n in names if got[n] != want[n]}
    assert not differ, f"firmware/include/board_config.h (hand-written, generated): {differ}"
