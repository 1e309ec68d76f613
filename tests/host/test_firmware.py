"""`esostc firmware` (cross build, figures, output policy) and the host simulation of the firmware."""
from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import re
import struct
import subprocess

import numpy as np
import pytest

from codegen import boards
from codegen.config import load_config
from esostc.cli import main
from host_sim.firmware.host_loop import (
    FLAGS,
    FirmwareSim,
    fault_flags,
    fault_names,
    max_slew,
    safe_within_one_period,
    settle_start,
)
from host_sim.firmware.image import firmware_names
from host_sim.loop.simulate import LoopModule, tracking_errors, with_load

from helpers import PAPER, paper_text, run_cli, write_config

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.cmake, pytest.mark.qemu]

needs_arm = pytest.mark.usefixtures("required_tools")  # scripts/setup.sh installs the toolchain

# the host-simulated firmware must track the paper's reference at least this well after the first
# period of the reference (measured: Error_a 4.93e-5 m, Error_b 8.72e-5 m with a 12-bit valve DAC)
ERROR_A_SETTLED = 1.0e-4
ERROR_B_SETTLED = 2.0e-4


@pytest.fixture(scope="module")
def fw_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("fw") / "out"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["firmware", "--config", str(PAPER), "--target", "cortex-m4f", "--out", str(out)])
    return rc, buf.getvalue(), out


@needs_arm
@pytest.mark.slow
def test_firmware_builds_and_prints_figures(fw_out):
    rc, text, out = fw_out
    assert rc == 0, text
    assert re.search(r"^flash \d+ B of 1048576", text, re.M)
    assert re.search(r"^RAM\s+\d+ B of 131072", text, re.M)
    m = re.search(r"worst-case stack of TIM2_IRQHandler: (\d+) B = (\d+) B call chain \+ 108 B", text)
    assert m and int(m.group(2)) > 0
    assert "control_task_step" in text
    assert "warnings: 0" in text
    for name in ("esostc.h", "esostc.c", "board_config.h", "esostc_fw.elf", "esostc_fw.bin", "esostc_fw.hex",
                 "esostc_fw.map", "stack_usage.txt", "firmware.json"):
        assert (out / name).is_file(), name
    # what ``check_firmware_out`` is given to refuse a user's file of an output name before the build
    assert {p.name for p in out.iterdir()} == {*firmware_names(load_config(PAPER), boards.BOARDS["cortex-m4f"]),
                                               ".esostc-manifest.json"}
    man = json.loads((out / "firmware.json").read_text())
    assert man["size"]["flash"] < 64 * 1024 and man["stack"]["total"] < man["size"]["stack_reserve"]


@needs_arm
def test_image_has_vector_table_at_flash_start(fw_out):
    _, _, out = fw_out
    elf = out / "esostc_fw.elf"
    sec = subprocess.run(["arm-none-eabi-objdump", "-h", str(elf)], capture_output=True, text=True).stdout
    m = re.search(r"\.isr_vector\s+([0-9a-f]+)\s+([0-9a-f]+)\s+([0-9a-f]+)", sec)
    assert m and int(m.group(2), 16) == 0x08000000 and int(m.group(1), 16) == 98 * 4
    nm = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True).stdout
    syms = {ln.split()[2]: int(ln.split()[0], 16) for ln in nm.splitlines() if len(ln.split()) == 3}
    words = struct.unpack("<98I", (out / "esostc_fw.bin").read_bytes()[:98 * 4])
    assert words[0] == 0x20000000 + 128 * 1024                 # initial SP: top of SRAM
    assert words[1] == syms["Reset_Handler"] | 1               # Thumb bit
    assert words[16 + 28] == syms["TIM2_IRQHandler"] | 1       # IRQ 28 = TIM2
    assert all(0x08000000 <= w < 0x08100000 for w in words[1:] if w)
    hexfile = (out / "esostc_fw.hex").read_text().splitlines()
    assert hexfile[0] == ":020000040800F2" and hexfile[-1] == ":00000001FF"
    # board_config.h from the paper's config: the rate and stuck window from the sample time and
    # [firmware] stuck_time, the position offset from the simulated sensor's span ([plant] sensor_min)
    board = (out / "board_config.h").read_text()
    cfg = load_config(PAPER)
    T = cfg.controller.sample_time
    macros = dict(re.findall(r"^#define (BOARD_\w+)\s+\(([-+0-9.eE]+)[Uf]\)$", board, re.M))
    assert int(macros["BOARD_SAMPLE_RATE_HZ"]) == round(1.0 / T)
    assert np.float32(macros["BOARD_SENSOR_OFFSET_M"]) == np.float32(cfg.plant.sensor_min)
    assert int(macros["BOARD_SENSOR_STUCK_SAMPLES"]) == round(cfg.firmware.stuck_time / T)


@needs_arm
@pytest.mark.slow
def test_rerun_replaces_own_output_and_refuses_foreign(fw_out, capsys):
    rc, _, out = fw_out
    assert rc == 0
    rc, text, err = run_cli(capsys, "firmware", "--config", PAPER, "--out", out)
    assert rc == 0, err
    (out / "notes.txt").write_text("mine")
    rc, text, err = run_cli(capsys, "firmware", "--config", PAPER, "--out", out)
    assert rc == 2 and err.count("\n") == 1 and err.startswith("esostc: error: --out:") and "notes.txt" in err
    (out / "notes.txt").unlink()


@pytest.mark.parametrize("edit,field", [
    (("sensor_bits = 16", "sensor_bits = 20"), "plant.sensor_bits"),
    (("sample_time = 0.001 ", "sample_time = 0.0007 "), "controller.sample_time"),
    (("u_max = 6.0", "u_max = 6.5"), "controller.u_max"),
    (("amplitude = 0.015", "amplitude = 0.09"), "reference.amplitude"),
])
def test_bad_config_exit_2(tmp_path, capsys, edit, field):
    text = paper_text()
    assert edit[0] in text
    cfg = write_config(tmp_path, text.replace(edit[0], edit[1]))
    rc, out, err = run_cli(capsys, "firmware", "--config", cfg, "--out", tmp_path / "o")
    assert rc == 2 and err.count("\n") == 1 and err.startswith(f"esostc: error: {field}: "), err
    assert not (tmp_path / "o").exists()


def test_out_is_a_file_exit_2(tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("x")
    rc, _, err = run_cli(capsys, "firmware", "--config", PAPER, "--out", f)
    assert rc == 2 and err.startswith("esostc: error: --out:")


def test_unknown_target_exit_2(tmp_path, capsys):
    rc, _, err = run_cli(capsys, "firmware", "--config", PAPER, "--target", "riscv", "--out", tmp_path / "o")
    assert rc == 2 and "--target" in err


@needs_arm
def test_build_failure_exit_1(tmp_path, capsys, monkeypatch):
    t = boards.BOARDS["cortex-m4f"]
    monkeypatch.setitem(boards.BOARDS, "cortex-m4f", dataclasses.replace(t, toolchain="cmake/missing.cmake"))
    rc, _, err = run_cli(capsys, "firmware", "--config", PAPER, "--out", tmp_path / "o")
    # the stage lines (esostc.progress), then the error
    assert rc == 1 and err.startswith("esostc: generating the controller")
    assert "\nesostc: error: firmware build failed at cmake configure" in err
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------- host simulation of the firmware

@pytest.fixture(scope="module")
def sim(cache_env):
    return FirmwareSim.build(load_config(PAPER))


@pytest.mark.slow
def test_host_sim_tracks_paper_reference(sim):
    cfg = sim.cfg
    run = sim.run(8.0)
    assert np.all(run.faults == 0)
    ea, eb = run.errors(settle_start(cfg))
    assert ea < ERROR_A_SETTLED and eb < ERROR_B_SETTLED, (ea, eb)
    # the plain generated-C loop (no firmware, ideal valve, exact reference): same tracking within 5 %
    ref = LoopModule.build(cfg).run_c(cfg, 8.0)
    ra, _ = tracking_errors(ref)
    wa, _ = run.errors()
    assert abs(wa - ra) < 0.05 * ra, (wa, ra)
    # the valve slew limit is never active, so the observer sees the applied command
    assert max_slew(run, cfg.controller.sample_time) < cfg.firmware.valve_slew
    assert np.all((run.dac >= 0) & (run.dac <= 4095))


@pytest.mark.parametrize("kind", ["sensor-range", "stuck", "nan", "overrun", "adc-fail"])
def test_host_sim_fault_vents_within_one_period(sim, kind):
    start, n = 2000, 3000
    run = sim.run(0.0, fault_flags(n, kind, start))
    k, safe = safe_within_one_period(run, start)
    assert np.all(run.faults[:k] == 0) and np.all(run.dac[start - 10:start] > 0)
    if kind == "stuck":
        # the plausibility monitor: the reading stands still while the command moves (31 periods
        # here), long before the run of identical counts reaches the sensor's window
        assert start < k <= start + STUCK_DEADLINE < start + sim.board["stuck"] - 2
    else:
        assert k == start                               # detected in the faulty period itself
    assert safe, run.dac[k:k + 5]                         # vent code from that very period on
    want = {"sensor-range": "SENSOR", "stuck": "STUCK", "nan": "CONTROLLER", "overrun": "OVERRUN",
            "adc-fail": "ADC_READ"}[kind]
    assert fault_names(int(run.faults[k])) == want


# ---------------------------------------------- plausibility monitor: stuck reading, stroke limit

STUCK_DEADLINE = 50          # periods (50 ms at 1 kHz) from the sensor freezing to the vent
# plants around the paper's, [plant] keys replaced (the [uncertainty] ranges' ends and middles)
PLAUSIBILITY_PLANTS = [{}, {"sensor_noise": 5e-6}, {"valve_tau": 0.02, "delay": 0.002},
                       {"valve_tau": 0.02, "delay": 0.002, "sensor_noise": 5e-6},
                       {"valve_tau": 0.01, "delay": 0.001, "sensor_noise": 2.5e-6}]


def frozen_while_moving(run, board) -> int:
    """The reference rule (firmware/include/plausibility.h) replayed on a run: the longest run of identical
    counts (periods after its first) over which the reference travelled more than the rule's path."""
    counts, r = run.adc.astype(np.int64), run.r
    limit = board["plaus_reference"]
    longest, same, path = 0, 0, 0.0
    for k in range(1, len(counts)):
        if counts[k] == counts[k - 1]:
            same += 1
            path += abs(r[k] - r[k - 1])
            if path > limit:
                longest = max(longest, same)
        else:
            same, path = 0, 0.0
    return longest


def still_command_change(run, board) -> float:
    """The monitor's rule (firmware/include/plausibility.h) replayed on a run's counts and commands:
    the largest |u - u at the anchor| once the reading had stood within +/- plaus_band counts of the
    anchor for plaus_response periods (it trips above plaus_command)."""
    band, response = board["plaus_band"], board["plaus_response"]
    counts, u = run.adc.astype(np.int64), run.u.astype(np.float64)
    anchor, anchor_u, still, worst = None, 0.0, 0, 0.0
    for c, uk in zip(counts, u):
        if anchor is None or abs(c - anchor) > band:
            anchor, anchor_u, still = c, uk, 0
        else:
            still += 1
            if still >= response:
                worst = max(worst, abs(uk - anchor_u))
    return worst


@pytest.fixture(scope="module")
def load_sims(cache_env):
    """The firmware generated for the paper's config with each of its loads (0, 1.5, 2.5 kg)."""
    return {load: FirmwareSim.build(with_load(load_config(PAPER), load)) for load in (0.0, 1.5, 2.5)}


def _with_plant(sim, **plant):
    sim.cfg = dataclasses.replace(sim.cfg, plant=dataclasses.replace(sim.cfg.plant, **plant))


@pytest.mark.parametrize("load", [0.0, 1.5, 2.5])
@pytest.mark.slow
def test_host_sim_plausibility_no_false_trip(load_sims, load):
    """Nominal and uncertain plants (sensor noise up to 5 um, the [uncertainty] valve lag and delay)
    run 8 s without a fault, with the command moving by at most 75 % of the monitor's threshold while
    the reading stands still, and below the stroke limit; also after a vent and a fault clear."""

    sim = load_sims[load]
    base = sim.cfg
    try:
        for plant in PLAUSIBILITY_PLANTS:
            _with_plant(sim, **plant)
            run = sim.run(8.0)
            assert not run.faults.any(), (plant, int(np.flatnonzero(run.faults)[0]))
            assert still_command_change(run, sim.board) < 0.75 * sim.board["plaus_command"], plant
            # identical counts while the reference moves: never 25 periods (the rule trips at 30)
            assert frozen_while_moving(run, sim.board) < 25, plant
            assert run.x.max() < sim.board["stroke_limit"] - 0.002, plant
        # a broken wire for 0.1 s vents the valve; 2 s later, the muscle at rest at about -42 mm, the
        # fault is cleared at the reference's minimum and the controller restarts from 0 bar with the
        # slowest valve: no monitor fault. (Cleared where the reference is high, the restart's
        # overshoot of the 45-72 mm step reaches 35.0-36.2 mm and the stroke limit vents again.)
        _with_plant(sim, valve_tau=0.02, delay=0.002, sensor_noise=5e-6)
        flags = fault_flags(8000, "sensor-range", 1000)
        flags[1100:] = 0
        flags[3000] |= FLAGS["clear"]
        run = sim.run(0.0, flags)
        assert np.all(run.faults[1000:3000] != 0) and not run.faults[3000:].any()
        assert run.x[2990] < -0.04 and still_command_change(run, sim.board) < sim.board["plaus_command"]
    finally:
        sim.cfg = base


def test_host_sim_plausibility_uncertain_plants(sim):
    """Plants drawn from the whole [uncertainty] box of the paper's config (every key, fixed seed),
    run by the firmware generated for the nominal plant: no fault."""
    cfg = sim.cfg
    rng = np.random.default_rng(2024)
    try:
        for i in range(6):
            plant = {key: float(rng.uniform(lo, hi)) for key, lo, hi in cfg.uncertainty.ranges}
            _with_plant(sim, seed=100 + i, **plant)
            run = sim.run(8.0)
            assert not run.faults.any(), plant
            assert still_command_change(run, sim.board) < sim.board["plaus_command"], plant
            assert frozen_while_moving(run, sim.board) < 25, plant
            sim.cfg = cfg
    finally:
        sim.cfg = cfg


@pytest.mark.slow
def test_host_sim_plausibility_no_false_trip_m0(cache_env):
    """The fixed-point M0+ firmware (paper config) on the plants with the largest still-reading
    command changes (the slowest valve, 5 um of noise) at each load: no fault either."""

    sim = FirmwareSim.build(load_config(PAPER), "cortex-m0plus")
    for load in (0.0, 1.5, 2.5):
        _with_plant(sim, load=load, valve_tau=0.02, delay=0.002, sensor_noise=5e-6)
        run = sim.run(8.0)
        assert not run.faults.any(), load
        assert still_command_change(run, sim.board) < 0.75 * sim.board["plaus_command"], load


@pytest.mark.parametrize("at", [2.0, 0.5, 4.0])
def test_host_sim_stuck_vents_within_50_ms(sim, at):
    """A sensor freezing at the paper's operating point (2 s, the `esostc pil --fault-at` default:
    mid-stroke, moving down) or mid-stroke moving up (0.5 s, 4 s, where the old 0.5 s window let the
    command climb to 6 bar and the muscle to 46-48 mm) vents within 50 ms, with the command and the
    true position near where they were."""

    start = int(round(at / sim.cfg.controller.sample_time))
    run = sim.run(0.0, fault_flags(start + 600, "stuck", start))
    k = int(np.flatnonzero(run.faults)[0])
    assert start < k <= start + STUCK_DEADLINE, k - start
    assert fault_names(int(run.faults[k])) == "STUCK" and np.all(run.faults[k:] & 0x80)   # latched
    # (the sensor's window of identical counts still latches SENSOR later, 0.5 s after the onset)
    assert fault_names(int(run.faults[start + sim.board["stuck"]])) == "SENSOR|STUCK"
    assert np.all(run.dac[k:] == 0) and np.all(run.dac[start - 5:k] > 0)
    assert run.u[start:k].max() < run.u[start - 1] + 1.0                  # no climb to u_max
    assert run.x[start:].max() < run.x[start] + 0.002 < sim.board["stroke_limit"]


def test_host_sim_stuck_vents_within_50_ms_at_any_onset(sim):
    """Frozen at every 25 ms of a reference period (3 s and 5 s are its turning points, where the command
    hardly moves): the monitor vents within 50 ms every time, by the command rule or, at the turns, by the
    reference rule (identical counts for 30 periods while the reference travelled more than 3 counts)."""
    T = sim.cfg.controller.sample_time
    delays = []
    for at in np.arange(1.0, 5.0, 0.025):
        start = int(round(at / T))
        run = sim.run(0.0, fault_flags(start + 120, "stuck", start))
        hit = np.flatnonzero(run.faults[start:] & 0x80)
        delays.append(int(hit[0]) if hit.size else 10 ** 6)
    assert max(delays) <= STUCK_DEADLINE, (max(delays), 1.0 + 0.025 * int(np.argmax(delays)))


def test_host_sim_stroke_limit(sim):
    """board_config.h: the stroke limit is the reference's maximum + 5 mm (35 mm for the paper),
    the monitor's thresholds as documented; the paper's run peaks 5 mm below it."""
    ref = sim.cfg.reference
    b = sim.board
    assert b["stroke_limit"] == pytest.approx(ref.offset + abs(ref.amplitude) + sim.cfg.firmware.STROKE_MARGIN)
    assert b["stroke_limit"] == pytest.approx(0.035)
    assert (b["plaus_band"], b["plaus_response"]) == (2, 10) and b["plaus_command"] == pytest.approx(0.6)
