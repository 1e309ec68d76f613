"""Processor-in-the-loop: the firmware in qemu-system-arm against the host plant, bit for bit."""
from __future__ import annotations

import numpy as np
import pytest
from elftools.elf.constants import SH_FLAGS
from elftools.elf.elffile import ELFFile

from codegen.boards import BOARDS as TARGETS
from codegen.config import load_config
from host_sim.firmware.host_loop import FirmwareSim, fault_flags, fault_names
from host_sim.firmware.pil import PilError, build_image, compare, run_pil

from helpers import PAPER, run_cli

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.cmake, pytest.mark.qemu, pytest.mark.slow]

TARGET = TARGETS["cortex-m4f"]


@pytest.fixture(scope="module")
def sim(cache_env):
    return FirmwareSim.build(load_config(PAPER))


@pytest.fixture(scope="module")
def elf(sim):
    return build_image(sim.cfg, TARGET)


def test_pil_short_run_bit_identical(sim, elf):
    n = 600
    host = sim.run(n * sim.cfg.controller.sample_time)
    pil = run_pil(sim, elf, TARGET, n, timeout=10.0)
    assert pil.n == n
    c = compare(host, pil)
    assert c.ok and c.identical_u == n and c.identical_dac == n and c.max_du == 0.0, c
    pr = pil.arrays(sim.cfg)
    assert pr.errors() == host.errors()
    assert np.all(pr.faults == 0)


@pytest.mark.parametrize("kind", ["nan", "sensor-range", "overrun"])
def test_pil_fault_vents_within_one_period(sim, elf, kind):
    n, start = 300, 200
    flags = fault_flags(n, kind, start)
    host = sim.run(0.0, flags)
    pil = run_pil(sim, elf, TARGET, n, flags, timeout=10.0)
    c = compare(host, pil)
    assert c.ok, c
    faults = np.asarray(pil.faults)
    dac = np.asarray(pil.dac)
    assert np.all(faults[:start] == 0) and faults[start] != 0
    assert np.all(dac[start:] == 0) and np.all(dac[start - 5:start] > 0)
    assert fault_names(int(faults[start])) == {"nan": "CONTROLLER", "sensor-range": "SENSOR",
                                               "overrun": "OVERRUN"}[kind]


def test_pil_qemu_hang_times_out_and_keeps_samples(sim, elf):
    with pytest.raises(PilError) as ei:
        run_pil(sim, elf, TARGET, 400, timeout=0.5, hang_at=150)
    msg = str(ei.value)
    assert "qemu did not answer within 0.5 s (the reply of period 150)" in msg
    assert "150 samples received and kept" in msg
    assert ei.value.run.n == 150 and len(ei.value.run.dac) == 150


def test_pil_image_that_never_answers(sim, cache_env):
    prod = build_image(sim.cfg, TARGET, port="stm32f405", fault_injection=False)   # no semihosting at all
    with pytest.raises(PilError) as ei:
        run_pil(sim, prod, TARGET, 10, timeout=0.5)
    assert "did not answer within 0.5 s (the hello frame)" in str(ei.value)
    assert ei.value.run.n == 0


def test_pil_cli(capsys, cache_env, tmp_path):
    csv = tmp_path / "s.csv"
    rc, out, err = run_cli(capsys, "pil", "--config", PAPER, "--duration", "0.5", "--timeout", "10",
                           "--samples", csv)
    assert rc == 0, out + err
    assert "periods/s" in out and "host sim: Error_a" in out and "PIL     : Error_a" in out
    assert "500 of 500 controller outputs and 500 of 500 DAC codes bit-identical" in out
    assert "PASS" in out
    assert len(csv.read_text().splitlines()) == 501


def test_pil_cli_bad_arguments(capsys):
    rc, _, err = run_cli(capsys, "pil", "--config", PAPER, "--timeout", "0")
    assert rc == 2 and err.startswith("esostc: error: --timeout:")


def test_pil_qemu_dies(sim, tmp_path):
    bad = tmp_path / "missing.elf"
    with pytest.raises(PilError) as ei:
        run_pil(sim, bad, TARGET, 10, timeout=5.0)
    msg = str(ei.value)
    assert msg.startswith("pil: qemu exited (status 1) while waiting for the hello frame")
    assert "0 samples received and kept" in msg


# ---- Cortex-M0+ (fixed-point controller, soft float) on qemu's microbit (Cortex-M0): port pil_m0

M0 = TARGETS["cortex-m0plus"]


@pytest.fixture(scope="module")
def sim_m0(cache_env):
    return FirmwareSim.build(load_config(PAPER), "cortex-m0plus")


@pytest.fixture(scope="module")
def elf_m0(sim_m0):
    return build_image(sim_m0.cfg, M0)


def test_pil_m0_image_fits_the_microbit(elf_m0):
    assert M0.qemu_machine == "microbit" and M0.pil_port == "pil_m0"
    with open(elf_m0, "rb") as fh:
        elf = ELFFile(fh)
        alloc = {s.name: s for s in elf.iter_sections() if s["sh_flags"] & SH_FLAGS.SHF_ALLOC and s["sh_size"]}
        symbols = {sym.name: sym["st_value"] for sym in elf.get_section_by_name(".symtab").iter_symbols()}
        vectors = alloc[".isr_vector"]
        initial_sp = int.from_bytes(vectors.data()[:4], "little")
    ram = {n: s["sh_size"] for n, s in alloc.items() if s["sh_addr"] >= 0x20000000}
    flash = sum(s["sh_size"] for s in alloc.values() if s["sh_addr"] < 0x20000000)
    # nRF51 memory map: 256 KiB flash from 0x0 (the vector table first), 16 KiB RAM at 0x20000000;
    # the RAM holds the static data and the reserved stack
    assert vectors["sh_addr"] == 0 and initial_sp == 0x20000000 + 16 * 1024
    assert flash < 256 * 1024 and sum(ram.values()) <= 16 * 1024 and ram[".stack_reserve"] >= 4096
    # the STM32G071 vector table and startup of the production image, the HAL of ports/pil, soft float
    assert symbols["Reset_Handler"] < 256 * 1024
    assert {"TIM3_IRQHandler", "hal_pil_read", "esostc_step", "__aeabi_fadd"} <= set(symbols)


def test_pil_m0_cli_bit_identical(capsys, cache_env):
    rc, out, err = run_cli(capsys, "pil", "--config", PAPER, "--target", "cortex-m0plus", "--duration", "2",
                           "--timeout", "10")
    assert rc == 0, out + err
    assert "esostc_fw_pil.elf on qemu-system-arm -M microbit" in out and "periods/s" in out
    assert "2000 of 2000 controller outputs and 2000 of 2000 DAC codes bit-identical" in out
    assert "PASS" in out


@pytest.mark.parametrize("kind", ["stuck", "nan"])
def test_pil_m0_fault_latches_as_host(sim_m0, elf_m0, kind):
    n, start = 1200, 400
    flags = fault_flags(n, kind, start)
    host = sim_m0.run(0.0, flags)
    pil = run_pil(sim_m0, elf_m0, M0, n, flags, timeout=10.0)
    c = compare(host, pil)
    assert c.ok and c.identical_u == n and c.identical_dac == n, c
    faults, dac = np.asarray(pil.faults), np.asarray(pil.dac)
    first = int(np.flatnonzero(faults)[0])
    assert first == int(np.flatnonzero(host.faults)[0]) and faults[-1] == host.faults[-1]
    # stuck: the plausibility monitor first (STUCK), then the sensor's window of identical counts
    assert fault_names(int(faults[-1])) == {"stuck": "SENSOR|STUCK", "nan": "CONTROLLER"}[kind]
    assert (first == start) if kind == "nan" else (first > start)   # stuck: once the command has moved
    assert np.all(dac[first:] == 0) and np.all(dac[first - 5:first] > 0)


# ---- plausibility monitor on target: a stuck sensor vents within 50 ms, bit-identical to the host

@pytest.mark.parametrize("at", [2.0, 3.0, 3.6, 5.0])
@pytest.mark.parametrize("which", ["cortex-m4f", "cortex-m0plus"])
def test_pil_stuck_vents_within_50_ms_as_host(request, which, at):
    """The sensor freezes at the paper's operating point (2 s, the `esostc pil --fault-at` default), at the
    reference's turning points (3 s, 5 s: the command hardly moves) and between (3.6 s): on both targets
    the monitor latches STUCK and vents within 50 periods, in the same period as the host simulation,
    every command, DAC code and fault word bit-identical to it."""
    sim_, elf_, target = ((request.getfixturevalue("sim"), request.getfixturevalue("elf"), TARGET)
                          if which == "cortex-m4f" else
                          (request.getfixturevalue("sim_m0"), request.getfixturevalue("elf_m0"), M0))
    start = int(round(at / sim_.cfg.controller.sample_time))
    n = start + 300
    flags = fault_flags(n, "stuck", start)
    host = sim_.run(0.0, flags)
    pil = run_pil(sim_, elf_, target, n, flags, timeout=10.0)
    c = compare(host, pil)
    assert c.ok and c.identical_u == n and c.identical_dac == n, c
    faults, dac = np.asarray(pil.faults), np.asarray(pil.dac)
    first = int(np.flatnonzero(faults)[0])
    assert first == int(np.flatnonzero(host.faults)[0]) and np.array_equal(faults, host.faults)
    assert start < first <= start + 50, first - start
    assert fault_names(int(faults[first])) == "STUCK" and np.all(faults[first:] == faults[first])
    assert np.all(dac[first:] == 0) and np.all(dac[start - 5:first] > 0)
