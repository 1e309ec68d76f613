"""A non-default prefix end to end (issue 14 item 1): generate, verify, firmware (both targets),
PIL and MISRA with ``prefix = "pma_ctl"``. The firmware reaches the generated controller through
the generated ``controller_api.h`` only, so no hand-written file names the prefix."""
from __future__ import annotations

import re
import subprocess

import pytest

from codegen.boards import BOARDS
from codegen.config import PREFIX_MAX_LEN, ConfigError, load_config, prefix_names, validate_prefix
from codegen.firmware import API_HEADER, firmware_config, render_controller_api
from codegen.pipeline import render_full
from host_sim.loop.simulate import closed_loop_state_ranges

from helpers import ROOT, paper_text, run_cli, write_config

PREFIX = "pma_ctl"
pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.cmake, pytest.mark.qemu, pytest.mark.cppcheck]


@pytest.fixture(scope="module")
def pma_config(tmp_path_factory):
    text = paper_text()
    assert 'prefix = "esostc"' in text
    return write_config(tmp_path_factory.mktemp("prefix"), text.replace('prefix = "esostc"', f'prefix = "{PREFIX}"'))


GENERATED_NAME = re.compile(r"\besostc_(init|step|state_t|state_is_finite)\b|\bESOSTC_(U_MIN|U_MAX|SAMPLE_TIME"
                            r"|[A-Z_]*_FRAC_BITS)|\besostc\.[ch]\b")


def test_no_hand_written_firmware_code_names_the_default_prefix():
    for path in sorted((ROOT / "firmware").rglob("*")):
        comment = {".c": r"/\*.*?\*/|//[^\n]*", ".h": r"/\*.*?\*/|//[^\n]*", ".txt": r"#[^\n]*",
                   ".cmake": r"#[^\n]*"}.get(path.suffix)
        if comment:
            code = re.sub(comment, "", path.read_text(encoding="utf-8"), flags=re.S)
            assert not GENERATED_NAME.search(code), (path, GENERATED_NAME.search(code))


@pytest.mark.parametrize("target", [None, "cortex-m0plus"])
def test_controller_api_maps_the_prefix(pma_config, target):
    cfg = firmware_config(load_config(pma_config), BOARDS[target or "cortex-m4f"])
    if target:   # the fixed-point header needs closed-loop ranges: any will do for the mapping
        r = render_full(cfg, "eso-stc", closed_loop_state_ranges(cfg, "eso-stc"))
    else:
        r = render_full(cfg)
    api = render_controller_api(r)
    assert api.name == API_HEADER
    assert f'#include "{PREFIX}.h"' in api.text
    assert f"typedef {PREFIX}_state_t controller_state_t;" in api.text
    assert f"#define CONTROLLER_API_STEP {PREFIX}_step" in api.text
    # the format is the one the header states, read by the preprocessor, not decided here
    assert f"#if {PREFIX.upper()}_NUMBER_FORMAT == {PREFIX.upper()}_NUMBER_FORMAT_FIXED" in api.text
    number_format = "FIXED" if target else "FLOAT32"
    assert f"#define {PREFIX.upper()}_NUMBER_FORMAT ({PREFIX.upper()}_NUMBER_FORMAT_{number_format})" in r.files[0].text
    assert "esostc_" not in api.text.split("*/", 1)[1]


@pytest.mark.slow
def test_generate_and_verify(pma_config, tmp_path, capsys, cache_env):
    rc, out, err = run_cli(capsys, "generate", "--config", pma_config, "--out", tmp_path / "gen", "--tests")
    assert rc == 0, err
    assert {p.name for p in (tmp_path / "gen").iterdir()} >= {f"{PREFIX}.h", f"{PREFIX}.c", f"{PREFIX}_test.c"}
    rc, out, err = run_cli(capsys, "verify", "--config", pma_config, "--vectors", "200")
    assert rc == 0, out + err
    assert PREFIX in out and "PASS" in out


@pytest.mark.slow
@pytest.mark.parametrize("target,isr", [("cortex-m4f", "TIM2_IRQHandler"), ("cortex-m0plus", "TIM3_IRQHandler")])
def test_firmware_builds(pma_config, tmp_path, capsys, cache_env, target, isr):
    out = tmp_path / "fw"
    rc, text, err = run_cli(capsys, "firmware", "--config", pma_config, "--target", target, "--out", out)
    assert rc == 0, err
    assert "warnings: 0" in text and f"worst-case stack of {isr}" in text
    for name in (f"{PREFIX}.h", f"{PREFIX}.c", API_HEADER, "board_config.h", "esostc_fw.elf"):
        assert (out / name).is_file(), name
    assert not (out / "esostc.h").exists()


@pytest.mark.slow
def test_pil_short_run(pma_config, capsys, cache_env):
    rc, text, err = run_cli(capsys, "pil", "--config", pma_config, "--duration", "0.3")
    assert rc == 0, text + err
    assert "PASS" in text and "300 of 300 controller outputs" in text


@pytest.mark.slow
def test_misra(pma_config, capsys):
    rc, text, err = run_cli(capsys, "misra", "--config", pma_config)
    assert rc == 0, text + err
    assert "0 unjustified" in text and "UNJUSTIFIED" not in text


# C11 and POSIX headers a build beside the generated files may include
LIBRARY_HEADERS = """assert complex ctype errno fenv float inttypes limits locale math setjmp signal stdalign stdarg
    stdatomic stdbool stddef stdint stdio stdlib stdnoreturn string tgmath threads time uchar wchar wctype pthread
    semaphore sched mqueue aio fcntl sys/stat sys/select sys/mman dirent regex unistd spawn""".split()


def test_no_accepted_prefix_gives_a_name_the_c_library_declares(tmp_path):
    """Independent of the rules of codegen.config: every name of a generated form (``<p>_init``, ``<p>_step``,
    ``<p>_state_t``, ``<P>_H``, ``<P>_U_MIN``, ...) that the host's C library headers declare or define names a
    prefix the config refuses (issue 20 item 6: sem_init, mtx_init, pthread_mutex_init, atomic_init, ...)."""
    src = tmp_path / "all.c"
    src.write_text("#define _POSIX_C_SOURCE 200809L\n" + "".join(f"#include <{h}.h>\n" for h in LIBRARY_HEADERS))
    decls = subprocess.run(["gcc", "-std=c11", "-E", str(src)], capture_output=True, text=True, check=True).stdout
    macros = subprocess.run(["gcc", "-std=c11", "-E", "-dM", str(src)], capture_output=True, text=True,
                            check=True).stdout
    found = {m.group(1): m.group(0) for m in
             re.finditer(r"\b([A-Za-z]\w*?)_(?:init|step|state_t|state_is_finite)\b", decls + macros)}
    found.update({m.group(1).lower(): m.group(0) for m in
                  re.finditer(r"(?m)^#define ([A-Za-z]\w*?)_(?:H|U_MIN|U_MAX|SAMPLE_TIME_S)\b", macros)})
    assert {"sem", "mtx", "cnd", "pthread_mutex", "atomic"} <= set(found), sorted(found)
    for prefix, name in sorted(found.items()):
        if len(prefix) <= PREFIX_MAX_LEN and not prefix.endswith("_"):
            with pytest.raises(ConfigError, match="reserves|keyword|header"):
                validate_prefix("controller.prefix", prefix)
    for prefix in ("esostc", "esostc_stc", "esostc_pid", PREFIX, "ctl", "muscle", "Esostc2"):
        validate_prefix("controller.prefix", prefix)   # ordinary prefixes stay valid


@pytest.mark.parametrize("target", ["", "cortex-m0plus"])
def test_the_reserved_name_check_knows_every_macro_the_header_defines(target):
    """``prefix_names`` is what the reserved-name rules are checked on: every macro a generated header
    defines must be among its names (the state members' ``_FRAC_BITS`` follow the member names)."""
    cfg = load_config(ROOT / "examples" / "paper.toml")
    cfg = cfg.with_changes(target={"name": target}) if target else cfg
    header = next(f for f in render_full(cfg, "eso-stc", ranges=closed_loop_state_ranges).files
                  if f.name.endswith(".h"))
    defined = set(re.findall(r"#define\s+(\w+)", header.text))
    _, macros = prefix_names("esostc")
    assert defined - set(macros) == {m for m in defined if m.endswith("_FRAC_BITS")}
    assert bool(target) == any(m.endswith("_FRAC_BITS") for m in defined)
