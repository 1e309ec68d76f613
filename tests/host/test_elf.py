"""host_sim.elf (pyelftools) reads what binutils reads: GNU ``size`` figures (Berkeley and ``-A``),
the image's loadable segments (``readelf -l``) and its symbols (``nm``), for objects and linked
images of every target profile and for both firmware images."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from codegen.config import load_config
from codegen.emit import write_output
from codegen.errors import BuildError
from codegen.pipeline import with_target
from codegen.targets import TARGETS
from host_sim.firmware import image as firmware_build
from host_sim.loop.simulate import rendered_for
from host_sim.toolchain import elf
from host_sim.toolchain.emulator_image import build_target_object

from helpers import PAPER

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.riscv, pytest.mark.cmake]

needs_tools = pytest.mark.usefixtures("required_tools")   # scripts/setup.sh installs the toolchains

# every kind of section the Berkeley totals sort: code, constants, initialised and zeroed data,
# small data (RISC-V), a constructor table (INIT_ARRAY: writable, counted as data), COMMON
SECTIONS_C = """\
const int table[64] = {1, 2, 3};
int counter = 5;
static int scratch[100];
int common_block[7];
short small = 3;
char small_zero;
static void ctor(void) __attribute__((constructor));
static void ctor(void) { scratch[1] = counter; }
int touch(int i) { scratch[i & 63] += table[i & 63] + small + small_zero + common_block[i & 3]; return scratch[i & 7]; }
"""


def _tool(target: str, name: str) -> str:
    return TARGETS[target].compiler.replace("-gcc", f"-{name}")


def _berkeley(target: str, path: Path) -> dict[str, int]:
    out = subprocess.run([TARGETS[target].size_tool, str(path)], capture_output=True, text=True, check=True).stdout
    text, data, bss = (int(x) for x in out.splitlines()[1].split()[:3])
    return {"text": text, "data": data, "bss": bss}


def _sysv(target: str, path: Path) -> dict[str, int]:
    """``size -A``: name and size of every section with SHF_ALLOC (address != 0 or in an object)."""
    out = subprocess.run([TARGETS[target].size_tool, "-A", str(path)], capture_output=True, text=True,
                         check=True).stdout
    rows = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[1].isdigit():
            rows[parts[0]] = rows.get(parts[0], 0) + int(parts[1])
    return rows


def _check_sizes(target: str, path: Path) -> dict[str, int]:
    got = elf.sizes(path)
    assert got == _berkeley(target, path), path
    sysv = _sysv(target, path)
    for name, size in elf.section_sizes(path).items():   # -A lists non-alloc sections too
        assert sysv[name] == size, (path, name)
    return got


@needs_tools
@pytest.mark.parametrize("target", sorted(TARGETS))
@pytest.mark.parametrize("common", [False, True])
def test_object_sizes_equal_gnu_size(tmp_path, target, common):
    src = tmp_path / "sections.c"
    src.write_text(SECTIONS_C, encoding="utf-8")
    obj = tmp_path / "sections.o"
    flags = [f for f in TARGETS[target].cflags if f != "-Werror"] + (["-fcommon"] if common else [])
    subprocess.run([TARGETS[target].compiler, *flags, "-c", str(src), "-o", str(obj)], check=True)
    got = _check_sizes(target, obj)
    assert got["text"] and got["data"] and got["bss"]


@pytest.fixture(scope="module")
def cfg():
    return load_config(PAPER)


@needs_tools
@pytest.mark.parametrize("target", sorted(TARGETS))
def test_controller_object_and_emulator_image(tmp_path, cfg, target):
    rendered = rendered_for(with_target(cfg, target), "eso-stc")
    prefix = rendered.law.prefix
    write_output(list(rendered.files), tmp_path / "c")
    image = build_target_object(tmp_path / "c", prefix, target, tmp_path / "img")
    _check_sizes(target, image.with_suffix(".o"))
    _check_sizes(target, image)

    img = elf.read_image(image)
    nm = subprocess.run([_tool(target, "nm"), "-S", str(image)], capture_output=True, text=True, check=True).stdout
    listed = {p[3]: (int(p[0], 16), int(p[1], 16)) for p in (ln.split() for ln in nm.splitlines()) if len(p) == 4}
    thumb = TARGETS[target].isa == "thumb"
    for fn in (f"{prefix}_step", f"{prefix}_init"):
        value, size = img.symbols[fn]
        assert value & 1 == thumb                    # st_value of a Thumb function has bit 0 set
        assert (value & ~1, size) == listed[fn]      # nm prints the address
    phdrs = subprocess.run([_tool(target, "readelf"), "-lW", str(image)], capture_output=True, text=True,
                           check=True).stdout
    loads = [(int(m[0], 16), int(m[1], 16), int(m[2], 16)) for m in
             re.findall(r"^\s*LOAD\s+0x\w+\s+(0x\w+)\s+0x\w+\s+(0x\w+)\s+(0x\w+)", phdrs, re.M)]
    assert [(v, len(data), mem) for v, data, mem in img.segments] == [x for x in loads if x[2]]
    assert img.machine == ("EM_RISCV" if TARGETS[target].isa == "riscv32" else "EM_ARM")


@needs_tools
@pytest.mark.parametrize("board", ["cortex-m4f", "cortex-m0plus"])
@pytest.mark.slow
def test_firmware_image_sizes_equal_gnu_size(tmp_path, cfg, board):
    res = firmware_build.build(cfg, board, tmp_path / "out")
    image = next((tmp_path / "out").glob("*.elf"))
    profile = "cortex-m0plus" if board == "cortex-m0plus" else "cortex-m4f"   # the size tool of its toolchain
    got = _check_sizes(profile, image)
    assert got["data"] and got["bss"]
    assert {k: res.size[k] for k in ("text", "data", "bss")} == got
    assert res.size["stack_reserve"] == _sysv(profile, image)[".stack_reserve"] > 0
    print(board, got, "stack_reserve", res.size["stack_reserve"])


def test_not_an_elf_file(tmp_path):
    bad = tmp_path / "x.o"
    bad.write_bytes(b"not an object")
    with pytest.raises(BuildError, match="not an ELF file"):
        elf.sizes(bad)
    with pytest.raises(BuildError):
        elf.read_image(tmp_path / "missing.elf")
