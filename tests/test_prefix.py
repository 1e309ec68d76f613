"""A non-default prefix end to end (issue 14 item 1): generate, verify, firmware (both targets),
PIL and MISRA with ``prefix = "pma_ctl"``. The firmware reaches the generated controller through
the generated ``controller_api.h`` only, so no hand-written file names the prefix."""
from __future__ import annotations

import re

import pytest

from codegen.boards import BOARDS
from codegen.config import load_config
from codegen.firmware import API_HEADER, firmware_config, render_controller_api
from codegen.pipeline import render_full
from host_sim.simulate import closed_loop_state_ranges

from helpers import ROOT, paper_text, run_cli, write_config

PREFIX = "pma_ctl"
pytestmark = pytest.mark.usefixtures("required_tools")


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
    assert ("#define CONTROLLER_FIXED_POINT (1)" in api.text) == bool(target)
    assert "esostc_" not in api.text.split("*/", 1)[1]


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
