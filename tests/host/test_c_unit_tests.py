"""The cmocka tests of tests/c, configured, built and run through CMake/CTest."""
from __future__ import annotations

import re
import subprocess

import pytest

from codegen.config import load_config
from codegen.emit import write_output
from codegen.firmware import render_controller_api
from codegen.pipeline import render_full

from helpers import PAPER, ROOT

# test_sensor, test_valve, test_trajectory, test_plausibility, test_experiment, test_telemetry,
# test_control_task, test_control_task_inject, and with
# the generated controller test_control_task_generated
EXPECTED = {"test_sensor", "test_valve", "test_trajectory", "test_control_task", "test_control_task_inject",
            "test_control_task_generated", "test_plausibility", "test_experiment", "test_telemetry",
            "test_control_task_experiment"}

pytestmark = [pytest.mark.cc, pytest.mark.cmake, pytest.mark.slow]   # CMake and CTest


def test_ctest_all_pass(tmp_path):
    r = render_full(load_config(PAPER))
    write_output([*r.files, render_controller_api(r)], tmp_path / "gen")
    build = tmp_path / "build"
    cfg = subprocess.run(["cmake", "-S", str(ROOT / "tests" / "c"), "-B", str(build),
                          f"-DESOSTC_GENERATED_DIR={tmp_path / 'gen'}"], capture_output=True, text=True)
    assert cfg.returncode == 0, cfg.stdout + cfg.stderr
    b = subprocess.run(["cmake", "--build", str(build), "-j4"], capture_output=True, text=True)
    assert b.returncode == 0, b.stdout + b.stderr
    assert "warning:" not in b.stdout + b.stderr
    listed = subprocess.run(["ctest", "--test-dir", str(build), "-N"], capture_output=True, text=True)
    names = set(re.findall(r"Test\s+#\d+:\s+(\S+)", listed.stdout))
    assert names == EXPECTED
    run = subprocess.run(["ctest", "--test-dir", str(build), "--output-on-failure"], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    m = re.search(r"(\d+)% tests passed, (\d+) tests failed out of (\d+)", run.stdout)
    assert m and m.group(1) == "100" and m.group(2) == "0" and int(m.group(3)) == len(EXPECTED), run.stdout
