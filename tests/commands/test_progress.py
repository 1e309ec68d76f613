"""Progress of the long commands (issue 14 item 5): one line per stage on stderr
(``esostc: <stage>...``), none with --quiet, and none before a refused input's one error line."""
from __future__ import annotations

import re

import pytest

from esostc import cli, progress

from helpers import PAPER, paper_text, run_cli, write_config

# every command's progress lines, each command run
pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.riscv, pytest.mark.cmake,
              pytest.mark.qemu, pytest.mark.cppcheck, pytest.mark.dask, pytest.mark.frama_c]

STAGE = re.compile(r"^esostc: [a-z].*\.\.\.$")


@pytest.mark.usefixtures("required_tools")
@pytest.mark.slow
def test_firmware_says_what_it_is_doing(tmp_path, capsys, cache_env):
    rc, out, err = run_cli(capsys, "firmware", "--config", PAPER, "--out", tmp_path / "fw")
    assert rc == 0, err
    lines = err.splitlines()
    assert lines and all(STAGE.match(line) for line in lines), err
    assert [line.split(" ")[1] for line in lines] == ["generating", "building", "measuring", "writing"]
    assert "esostc: building the firmware (cmake" in err
    assert "flash" in out and "esostc:" not in out          # the results stay on stdout
    rc, out, err = run_cli(capsys, "firmware", "--config", PAPER, "--out", tmp_path / "fw", "--quiet")
    assert rc == 0 and err == "" and "flash" in out


@pytest.mark.slow
def test_verify_and_simulate_stage_lines_and_quiet(capsys, cache_env):
    rc, _, err = run_cli(capsys, "verify", "--config", PAPER, "--vectors", "200")
    assert rc == 0 and len(err.splitlines()) == 1 and STAGE.match(err.strip()), err
    rc, _, err = run_cli(capsys, "verify", "--config", PAPER, "--vectors", "200", "--quiet")
    assert rc == 0 and err == ""
    rc, _, err = run_cli(capsys, "simulate", "--config", PAPER, "--duration", "0.5", "--quiet")
    assert rc == 0 and err == ""


def test_experiment_stage_lines_and_quiet(tmp_path, capsys, cache_env):
    argv = ("experiment", "--config", PAPER, "--kind", "steps", "--duration", "2")
    rc, out, err = run_cli(capsys, *argv, "--out", tmp_path / "e")
    assert rc == 0, err
    lines = err.splitlines()
    assert [line.split(" ")[1] for line in lines] == ["designing", "computing"], err
    assert all(STAGE.match(line) for line in lines) and "esostc:" not in out
    rc, out, err = run_cli(capsys, *argv, "--out", tmp_path / "q", "--quiet")
    assert rc == 0 and err == "" and "expected std" in out


def test_a_refused_input_prints_no_stage_line(tmp_path, capsys):
    cfg = write_config(tmp_path, paper_text().replace("stuck_time = 0.5", "stuck_time = -1.0"))
    rc, _, err = run_cli(capsys, "firmware", "--config", cfg, "--out", tmp_path / "o")
    assert rc == 2 and err.count("\n") == 1 and err.startswith("esostc: error: firmware.stuck_time:"), err


def test_every_long_command_takes_quiet():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in ("verify", "simulate", "reproduce", "design", "firmware", "pil", "misra", "robust", "report",
                 "experiment", "identify"):
        assert "--quiet" in sub.choices[name].format_help(), name


def test_stage_helper(capsys):
    progress.stage("doing a thing")
    progress.silent("nothing")
    assert capsys.readouterr().err == "esostc: doing a thing...\n"
    assert progress.stages(type("A", (), {"quiet": True})()) is progress.silent
    assert progress.stages(type("A", (), {"quiet": False})()) is progress.stage
