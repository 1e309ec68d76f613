"""The generated folder's CMakeLists.txt (issue 14 item 3): ``add_subdirectory(<dir>)`` and
``target_link_libraries(app PRIVATE <prefix>)`` in a user project, with the host compiler (built
and run) and with arm-none-eabi through the project's toolchain file (built)."""
from __future__ import annotations

import re
import subprocess

import pytest

from codegen import emit
from codegen.boards import BOARDS
from codegen.config import load_config
from codegen.firmware import render_sources
from esostc.cli import main

from helpers import PAPER, ROOT, run_cli

pytestmark = [pytest.mark.cc, pytest.mark.cmake, pytest.mark.arm, pytest.mark.slow]   # CMake projects, host and ARM
TOOLCHAIN = ROOT / "firmware" / "cmake" / "arm-none-eabi.cmake"

APP_CMAKE = """cmake_minimum_required(VERSION 3.16)
project(user_app C)
add_subdirectory({gen} generated)
add_executable(app main.c)
target_link_libraries(app PRIVATE esostc)
if(CMAKE_CROSSCOMPILING)   # bare metal: the application has no startup code here; keep main as the entry
    target_link_options(app PRIVATE -Wl,--entry=main)
endif()
"""

APP_MAIN = r"""#include <stdio.h>
#include "esostc.h"

int main(void)
{
    esostc_state_t st;
    float u = 0.0f;
    int k;
    esostc_init(&st, 0.015f, 1.0f);
    for (k = 0; k < 1000; ++k) {
        u = esostc_step(&st, 0.015f, 0.015f, 0.0f, 0.0f);
    }
    printf("u %.6f finite %d\n", (double)u, esostc_state_is_finite(&st) ? 1 : 0);
    return (u >= ESOSTC_U_MIN && u <= ESOSTC_U_MAX) ? 0 : 1;
}
"""


def _run(cmd, **kw):
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    assert proc.returncode == 0, " ".join(map(str, cmd)) + "\n" + proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout + proc.stderr


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    gen = tmp_path_factory.mktemp("cmake") / "gen"
    assert main(["generate", "--config", str(PAPER), "--out", str(gen)]) == 0
    return gen


@pytest.fixture
def app(tmp_path, generated):
    src = tmp_path / "app"
    src.mkdir()
    (src / "CMakeLists.txt").write_text(APP_CMAKE.format(gen=generated.as_posix()), encoding="utf-8")
    (src / "main.c").write_text(APP_MAIN, encoding="utf-8")
    return src


def test_generated_cmake_lists_is_ours(generated):
    text = (generated / "CMakeLists.txt").read_text(encoding="utf-8")
    assert text.startswith("# CMakeLists.txt -- ") and "# content hash:  sha256:" in text
    assert emit.is_pristine_generated(generated / "CMakeLists.txt")
    assert re.search(r"^add_library\(esostc STATIC ", text, re.M)
    assert "esostc_test" not in text   # no --tests: no test target


def test_host_user_project_builds_and_runs(app, tmp_path):
    build = tmp_path / "build-host"
    _run(["cmake", "-S", app, "-B", build])
    log = _run(["cmake", "--build", build])
    assert "warning" not in log.lower()
    out = _run([build / "app"])
    m = re.search(r"u ([-0-9.]+) finite 1", out)
    assert m and abs(float(m.group(1)) - 1.0) < 0.2, out   # bumpless start at the held pressure


def test_arm_user_project_builds_with_the_toolchain_file(app, tmp_path):
    build = tmp_path / "build-arm"
    _run(["cmake", "-S", app, "-B", build, f"-DCMAKE_TOOLCHAIN_FILE={TOOLCHAIN}"])
    _run(["cmake", "--build", build])
    elf = build / "app"
    assert elf.is_file()
    head = _run(["arm-none-eabi-readelf", "-h", elf])
    assert "ARM" in head
    syms = _run(["arm-none-eabi-nm", elf])
    assert re.search(r" T esostc_step$", syms, re.M) and re.search(r" T main$", syms, re.M)


def test_all_controllers_with_tests_one_library_each(tmp_path, capsys):
    gen = tmp_path / "gen"
    rc, _, err = run_cli(capsys, "generate", "--config", PAPER, "--out", gen, "--controller", "all", "--tests")
    assert rc == 0, err
    text = (gen / "CMakeLists.txt").read_text(encoding="utf-8")
    libs = re.findall(r"^add_library\((\w+) STATIC", text, re.M)
    assert libs == ["esostc", "esostc_stc", "esostc_pid"]
    assert not any("_test.c" in line for line in text.splitlines() if line.startswith("add_library"))
    # the folder on its own: the libraries and the test targets, run by ctest
    build = tmp_path / "build"
    _run(["cmake", "-S", gen, "-B", build, "-DCMAKE_C_FLAGS=-Werror"])
    _run(["cmake", "--build", build, "-j2"])
    for lib in libs:
        assert (build / f"lib{lib}.a").is_file(), lib
    out = _run(["ctest", "--test-dir", build, "--output-on-failure"])
    assert re.search(r"100% tests passed, 0 tests failed out of 3", out), out


def test_firmware_sources_carry_the_controller_cmake_lists():
    files = {f.name: f.text for f in render_sources(load_config(PAPER), BOARDS["cortex-m4f"])}
    assert "CMakeLists.txt" in files
    assert re.findall(r"^add_library\((\w+) STATIC", files["CMakeLists.txt"], re.M) == ["esostc"]


def test_an_edited_cmake_lists_makes_generate_refuse(tmp_path, capsys):
    gen = tmp_path / "gen"
    assert run_cli(capsys, "generate", "--config", PAPER, "--out", gen)[0] == 0
    assert run_cli(capsys, "generate", "--config", PAPER, "--out", gen)[0] == 0   # its own output: replaced
    path = gen / "CMakeLists.txt"
    path.write_text(path.read_text(encoding="utf-8") + "add_compile_options(-O0)\n", encoding="utf-8")
    rc, _, err = run_cli(capsys, "generate", "--config", PAPER, "--out", gen)
    assert rc == 2 and "CMakeLists.txt was edited since esostc generated it" in err, err
    assert "add_compile_options(-O0)" in path.read_text(encoding="utf-8")     # left as the user made it
