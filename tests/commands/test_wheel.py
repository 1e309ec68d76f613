"""The wheel works on its own: installed with pip (not editable, no source tree), it runs every command.

The wheel of the source tree (conftest.py's ``wheel_file``: ``helpers.build_wheel``) is installed
into a clean virtual environment (no system site-packages) with the oldest dependency versions
pyproject allows (``lowest_env``: constraints/lowest.txt; the rest of the suite runs on the newest
versions the resolver gives, through the editable install). A test checks that ``codegen``,
``host_sim`` and ``esostc`` import from the environment and not from the source tree. Every
command then runs through the environment's ``bin/esostc`` script, in a working folder outside the
source tree, on the config ``esostc init-config`` writes there, with an empty build cache (every
host and cross build from the installed files), at the smallest sizes the commands take. About
two minutes, half of it the MISRA check.
"""
from __future__ import annotations

import os
import subprocess
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from codegen import __version__, resources
from codegen.config import load_config
from codegen.pipeline import render
from esostc.cli import COMMANDS

from helpers import ROOT, source_files

# builds a wheel and a virtual environment, runs every command
pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.riscv, pytest.mark.cmake,
              pytest.mark.qemu, pytest.mark.cppcheck, pytest.mark.dask, pytest.mark.slow, pytest.mark.frama_c]

# where the wheel puts a source-tree folder (pyproject.toml: [tool.setuptools.package-dir])
SHIPPED_AS = {"firmware": "codegen/data/firmware", "misra": "codegen/data/misra",
              "examples": "codegen/data/examples", "templates": "codegen/templates"}


@dataclass(frozen=True)
class Installed:
    venv: Path
    site: Path          # the environment's site-packages
    work: Path          # the working folder of every command, outside the source tree
    env: dict

    def esostc(self, *args: str, rc: int = 0) -> subprocess.CompletedProcess:
        """``bin/esostc ARGS`` in the working folder; checks the exit status."""
        proc = subprocess.run([str(self.venv / "bin" / "esostc"), *args], cwd=self.work, env=self.env,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == rc, f"esostc {' '.join(args)}: exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
        return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory, lowest_env) -> Installed:
    """The clean environment of conftest.py's lowest_env (the wheel with the oldest dependency
    versions pyproject allows), a working folder outside the source tree and an empty build cache."""
    work = tmp_path_factory.mktemp("work")
    venv = lowest_env
    assert not work.is_relative_to(ROOT) and not venv.is_relative_to(ROOT)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                               capture_output=True, text=True, check=True).stdout.strip())
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    env.update(VIRTUAL_ENV=str(venv), PATH=f"{venv / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}",
               ESOSTC_CACHE=str(tmp_path_factory.mktemp("cache")))
    inst = Installed(venv, site, work, env)
    out = inst.esostc("init-config", "--out", "paper.toml").stdout   # the config every command below runs on
    assert out.startswith("wrote paper.toml (examples/paper.toml)")
    return inst


def test_the_wheel_ships_every_file(wheel_file):
    names = set(zipfile.ZipFile(wheel_file).namelist())
    expected = set()
    for name in source_files("codegen", "host_sim", "esostc", *SHIPPED_AS):
        top, rest = name.split("/", 1)
        expected.add(f"{SHIPPED_AS[top]}/{rest}" if top in SHIPPED_AS else name)
    assert sorted(expected - names) == [], "not in the wheel"
    extra = sorted(n for n in names - expected if ".dist-info/" not in n)
    assert extra == [], "in the wheel but not in the source tree (a stale or generated file)"
    # nested folders of the firmware and every file type there
    for n in ("ports/stm32f405/stm32f405.ld", "ports/cortex_m/cortex_m_cpu.S", "cmake/arm-none-eabi.cmake",
              "CMakeLists.txt", "README.md", "include/hal.h", "src/control_task.c"):
        assert f"codegen/data/firmware/{n}" in names, n


def test_the_commands_run_from_the_environment_not_the_source_tree(installed):
    code = ("import sys, codegen, host_sim, esostc, esostc.cli\nfrom codegen import resources\n"
            "print(sys.prefix)\nfor m in (codegen, host_sim, esostc, esostc.cli): print(m.__file__)\n"
            "print(resources.firmware_dir()); print(resources.misra_dir()); print(resources.example_config())")
    proc = subprocess.run([str(installed.venv / "bin" / "python"), "-c", code], cwd=installed.work,
                          env=installed.env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    prefix, *paths = proc.stdout.splitlines()
    assert Path(prefix) == installed.venv
    assert len(paths) == 7
    for p in paths:
        assert Path(p).is_relative_to(installed.site) and not Path(p).is_relative_to(ROOT), p
    script = (installed.venv / "bin" / "esostc").read_text().splitlines()[0]
    assert script == f"#!{installed.venv / 'bin' / 'python'}", script


def test_version_and_help(installed):
    assert installed.esostc("--version").stdout == f"esostc {__version__}\n"
    text = installed.esostc("--help").stdout
    for name in COMMANDS:
        assert f"    {name}" in text, name


def test_init_config(installed):
    work = installed.work
    assert (work / "paper.toml").read_bytes() == (ROOT / "examples" / "paper.toml").read_bytes()
    err = installed.esostc("init-config", "--out", "paper.toml", rc=2).stderr
    assert err == "esostc: error: --out: paper.toml exists (use --force to overwrite)\n"
    installed.esostc("init-config", "--out", "tuned.toml", "--example", "tuned")
    assert (work / "tuned.toml").read_bytes() == (ROOT / "examples" / "tuned.toml").read_bytes()
    installed.esostc("init-config", "--out", "tuned.toml", "--force")
    assert (work / "tuned.toml").read_bytes() == (work / "paper.toml").read_bytes()
    (work / "tuned.toml").unlink()     # reproduce would take it for a tuned config beside paper.toml


def test_generate(installed):
    """The templates ship: the same bytes as the source tree renders."""
    out = installed.esostc("generate", "--config", "paper.toml", "--out", "gen").stdout
    assert out == "wrote gen/esostc.h\nwrote gen/esostc.c\nwrote gen/CMakeLists.txt\n"
    _, files = render(load_config(installed.work / "paper.toml"))
    for f in files:
        assert (installed.work / "gen" / f.name).read_text() == f.text, f.name


def test_verify(installed):
    out = installed.esostc("verify", "--config", "paper.toml", "--vectors", "200").stdout
    assert out.splitlines()[-1].startswith("PASS: "), out


def test_simulate(installed):
    out = installed.esostc("simulate", "--config", "paper.toml", "--duration", "0.5", "--csv", "sim.csv").stdout
    assert "Error_a = " in out and "wrote sim.csv" in out
    assert (installed.work / "sim.csv").read_text().startswith("t_s,r_m,x_m,y_m,u_bar,")


def test_reproduce(installed):
    out = installed.esostc("reproduce", "--config", "paper.toml", "--out", "rep", "--duration", "1").stdout
    assert "wrote rep/report.md and its figures" in out
    for name in ("report.md", "fig1_observer.png", "fig4_controllers.png", "lag_sweep.csv"):
        assert (installed.work / "rep" / name).is_file(), name


def test_robust(installed):
    out = installed.esostc("robust", "--config", "paper.toml", "--samples", "2", "--workers", "1",
                           "--out", "rob").stdout
    assert "ESO-STC: 0 of 2 samples fail the spec" in out
    assert (installed.work / "rob" / "runs.csv").is_file() and (installed.work / "rob" / "summary.md").is_file()


def test_tune(installed):
    out = installed.esostc("tune", "--config", "paper.toml", "--out", "tuned_gains.toml", "--budget", "2",
                           "--samples", "2", "--workers", "1").stdout
    assert "wrote tuned_gains.toml" in out
    text = (installed.work / "tuned_gains.toml").read_text()
    assert text.startswith("# esostc tune: ")
    load_config(installed.work / "tuned_gains.toml")


def test_report(installed):
    """Without its MISRA check and firmware builds (their commands run below)."""
    out = installed.esostc("report", "--config", "paper.toml", "--out", "html", "--no-misra", "--no-firmware").stdout
    assert out.startswith("wrote html/index.html (verify PASS; MISRA skipped;"), out
    assert (installed.work / "html" / "index.html").read_text().lstrip().lower().startswith("<!doctype html")


def test_design(installed):
    out = installed.esostc("design", "--base", "paper.toml", "--k1", "9.5", "--k2", "200", "--robust-samples", "0",
                           "--out", "designed.toml").stdout
    assert "verdict: settles" in out and out.endswith("wrote designed.toml\n")
    assert load_config(installed.work / "designed.toml").controller.k1 == 9.5


def test_misra(installed):
    """The shipped firmware (every port) and misra/suppressions.txt are found and used."""
    out = installed.esostc("misra", "--config", "paper.toml").stdout
    ports = sorted(p.name for p in (resources.firmware_dir() / "ports").iterdir() if any(p.glob("*.c")))
    for port in ports:
        assert f"  firmware ({port}): " in out, port
    last = out.splitlines()[-1]
    assert last.startswith("PASS: ") and last.endswith("justified (misra/deviations.md), 0 unjustified"), out


def test_firmware(installed):
    out = installed.esostc("firmware", "--config", "paper.toml", "--target", "cortex-m4f", "--out", "fw").stdout
    assert out.startswith("firmware STM32F405") and "\nflash " in out and "worst-case stack of TIM2_IRQHandler" in out
    for name in ("esostc_fw.elf", "esostc_fw.bin", "esostc_fw.hex", "esostc_fw.map", "firmware.json",
                 "stack_usage.txt", "board_config.h", "esostc.c"):
        assert (installed.work / "fw" / name).is_file(), name


def test_pil(installed):
    out = installed.esostc("pil", "--config", "paper.toml", "--duration", "0.3").stdout
    assert out.splitlines()[-1] == "PASS: PIL commands are bit-identical to the host simulation of the same firmware"
