"""The identification experiment on the firmware (issue 22): the knot table of a program, the
firmware playing it (host simulation and PIL), the telemetry frames decoded into a bench log,
and the loop experiment -> pil --experiment --log -> identify recovering the config's own muscle."""
from __future__ import annotations

import dataclasses
import hashlib
import tomllib

import numpy as np
import pytest

from codegen.boards import BOARDS
from codegen.config import load_config
from codegen.errors import ConfigError
from codegen.experiment_program import ExperimentProgram, knot_table, knots, lead_in_periods
from codegen.firmware import board_values, firmware_config
from esostc.commands.pil import refuse_noise_free_lead_in
from host_sim.firmware.host_loop import FirmwareSim
from host_sim.firmware.telemetry import BODY, FRAME_SIZE, PHASE_DONE, SYNC, bench_log, crc16, decode_frames
from host_sim.identify.log import read_log
from host_sim.identify.program import read_program

from helpers import PAPER, paper_text, run_cli, tree_digest, write_config

T = 0.001


def program(column: str, values) -> ExperimentProgram:
    return ExperimentProgram(column, np.asarray(values, dtype=float), T, "test.csv", "0" * 64)


# ------------------------------------------------------------------ knot table (no C compiler)

def test_knots_keep_a_step_exact_and_every_sample_within_the_tolerance():
    rng = np.random.default_rng(3)
    levels = np.repeat(rng.uniform(0.5, 5.5, 12), 250)             # 12 held levels, 11 jumps
    idx = knots(levels, 1e-3)
    assert len(idx) == 2 * 11 + 2                                   # two knots around each jump, the ends
    assert np.array_equal(np.interp(np.arange(levels.size), idx, levels[idx]), levels)
    t = np.arange(20000) * T
    chirp = 2.0 + 1.5 * np.sin(2 * np.pi * (0.1 + 0.5 * t) * t)   # up to 20 Hz
    for tol in (1e-3, 1e-4):
        idx = knots(chirp, tol)
        rebuilt = np.interp(np.arange(chirp.size), idx, chirp[idx])
        assert np.max(np.abs(rebuilt - chirp)) <= tol * (1 + 1e-9)
        assert idx[0] == 0 and idx[-1] == chirp.size - 1 and np.all(np.diff(idx) > 0)
    assert len(knots(chirp, 1e-4)) > len(knots(chirp, 1e-3))


def test_knot_table_refuses_what_the_firmware_cannot_play():
    cfg = load_config(PAPER)
    board = BOARDS["cortex-m4f"]
    values = board_values(cfg, board)
    with pytest.raises(ConfigError, match=r"^--experiment: u = 6.5 at t = 0.001 s is outside the valve range"):
        knot_table(program("u", [1.0, 6.5, 1.0]), cfg, values, board)
    with pytest.raises(ConfigError, match=r"^--experiment: r = 0.04 at t = 0.002 s is outside the sensor's "
                                          r"plausible band below the stroke limit"):
        knot_table(program("r", [0.01, 0.02, 0.04]), cfg, values, board)
    with pytest.raises(ConfigError, match=r"^--experiment: its period is 0.002 s"):
        knot_table(ExperimentProgram("u", np.ones(10), 0.002, "x", ""), cfg, values, board)
    with pytest.raises(ConfigError, match=r"^--experiment: a non-finite u at row 2"):
        knot_table(program("u", [1.0, np.nan]), cfg, values, board)
    # a dense program larger than half the board's flash: refused with what to do instead
    m0 = BOARDS["cortex-m0plus"]
    noise = np.random.default_rng(1).uniform(0.5, 5.5, 9000)
    with pytest.raises(ConfigError, match=r"knots .* more than 50 % of the .* flash; use a shorter --duration"):
        knot_table(program("u", noise), cfg, board_values(cfg, m0), m0)


def test_a_program_file_is_read_and_bad_ones_are_refused(tmp_path):
    cfg = load_config(PAPER)
    good = tmp_path / "p.csv"
    good.write_text("# a comment\nt,u\n0.0,1.0\n0.001,2.0\n0.002,2.0\n", encoding="utf-8")
    p = read_program(good, cfg)
    assert p.column == "u" and p.values.tolist() == [1.0, 2.0, 2.0] and len(p.sha256) == 64
    cases = [("t,x\n0,1\n", "the header must be t,u"), ("t,u\n0,1\n0.002,1\n", "row 2: t = 0.002 s"),
             ("t,u\n0,1\n0.001,nan\n", "row 2: a non-finite value"), ("t,u\n0,1\n", "1 rows"),
             ("t,u\n0,1\n0.001,a\n", "line 3: not a number"), ("# only\n", "no header row")]
    for text, said in cases:
        bad = tmp_path / "bad.csv"
        bad.write_text(text, encoding="utf-8")
        with pytest.raises(ConfigError) as ei:
            read_program(bad, cfg)
        assert str(ei.value).startswith("--experiment: ") and said in str(ei.value), (text, str(ei.value))


# ------------------------------------------------------------------ telemetry decoding

def frame(seq: int, adc: int, dac: int, r: float, faults: int = 0, phase: int = 1, open_loop: bool = False) -> bytes:
    """A frame built here from telemetry.h's layout, independently of the decoder."""
    flags = phase | 0x80 | (0x40 if open_loop else 0)
    body = (bytes((0xE5, 0x7E)) + seq.to_bytes(2, "little") + adc.to_bytes(2, "little") + dac.to_bytes(2, "little")
            + np.float32(r).tobytes() + faults.to_bytes(2, "little") + bytes((flags, 0)))
    return body + crc16(body).to_bytes(2, "little")


def test_crc_is_the_catalogued_ccitt_false():
    assert crc16(b"123456789") == 0x29B1


def test_decode_resyncs_after_garbage_and_a_corrupt_frame_and_unwraps_the_sequence():
    frames = [frame((65534 + k) % 65536, 1000 + k, 2000 + k, 0.01 * k) for k in range(5)]
    broken = bytearray(frames[2])
    broken[5] ^= 0x40                                       # a flipped bit: the CRC rejects it
    stream = b"\x00\x7e\xe5" + frames[0] + frames[1] + bytes(broken) + frames[3] + frames[4] + b"\xe5"
    got = decode_frames(stream)
    assert got.period.tolist() == [65534, 65535, 65537, 65538] and got.gaps == 1
    assert got.adc.tolist() == [1000, 1001, 1003, 1004] and got.valve_on.all()
    assert got.rejected == 3 + FRAME_SIZE + 1
    board = board_values(load_config(PAPER), BOARDS["cortex-m4f"])
    with pytest.raises(ConfigError, match=r"^--log: 1 telemetry frames are missing"):
        bench_log(got, board, T)


def test_bench_log_drops_the_lead_in_and_stops_at_the_first_fault():
    board = board_values(load_config(PAPER), BOARDS["cortex-m4f"])
    stream = b"".join(frame(k, 20000 + k, 1000, 0.015, faults=0x80 if k >= 8 else 0, phase=0 if k < 3 else 1,
                            open_loop=True) for k in range(10))
    log, kept = bench_log(decode_frames(stream), board, T)
    assert log.t.tolist() == [0.0, T, 2 * T, 3 * T, 4 * T] and log.r is None
    assert "3 lead-in periods dropped" in kept and "first fault (0x80 in period 8)" in kept
    np.testing.assert_array_equal(log.y, board["offset"] + board["gain"] * (20003.0 + np.arange(5)))


# ------------------------------------------------------------------ the firmware playing it (host simulation)

def noisy_config(tmp_path):
    """The paper's config with a muscle worth identifying: 10 ms valve lag, 1 ms delay, 4 um noise."""
    text = paper_text()
    for old, new in (("valve_tau = 0.0 ", "valve_tau = 0.01 "), ("delay = 0.0 ", "delay = 0.001 "),
                     ("sensor_noise = 0.0 ", "sensor_noise = 4e-6 ")):
        assert old in text
        text = text.replace(old, new, 1)
    return write_config(tmp_path, text)


@pytest.mark.cc
def test_the_valve_follows_a_program_and_the_frames_say_so(tmp_path):
    cfg = load_config(noisy_config(tmp_path))
    rng = np.random.default_rng(7)
    u = np.repeat(rng.uniform(0.5, 2.0, 8), 400)                    # below the stroke limit
    u = np.convolve(u, np.ones(20) / 20, mode="full")[:u.size]      # within the firmware's slew
    u[:20] = u[20]
    prog = program("u", u)
    sim = FirmwareSim.build(cfg, "cortex-m4f", prog)
    lead = lead_in_periods(T)
    run = sim.run((lead + u.size) * T)
    assert not run.faults.any()
    b = sim.board
    full = 2 ** b["dac_bits"] - 1
    bar_per_code = b["bar_per_volt"] * b["amp"] * b["vref"] / full
    want = np.clip(np.rint((u - b["valve_offset"]) / bar_per_code), 0, full)
    dac = run.dac[lead:].astype(float)
    assert np.max(np.abs(dac - want)) <= 1 and np.mean(dac == want) > 0.95
    log, kept = bench_log(decode_frames(run.telemetry.tobytes()), b, T)
    assert log.r is None                                                # open loop: no reference followed
    assert log.t.size == u.size and f"{lead} lead-in periods dropped" in kept
    np.testing.assert_allclose(log.u, run.pressure[lead:], rtol=0, atol=1e-12)   # the valve's bar, per frame
    assert np.std(log.y) > 1e-3                                         # the muscle moved with the program


@pytest.mark.cc
def test_the_controller_follows_a_reference_program(tmp_path):
    cfg = load_config(noisy_config(tmp_path))
    t = np.arange(6000) * T
    r = 0.015 + 0.008 * np.sin(2 * np.pi * 0.7 * t) * np.sin(2 * np.pi * 0.1 * t)
    sim = FirmwareSim.build(cfg, "cortex-m4f", program("r", r))
    lead = lead_in_periods(T)
    run = sim.run((lead + r.size) * T)
    assert not run.faults.any()
    log, _ = bench_log(decode_frames(run.telemetry.tobytes()), sim.board, T)
    tol = 0.25 * sim.board["gain"]
    assert np.max(np.abs(log.r - r)) <= tol + 1e-9                      # the firmware's reference is the program
    assert np.mean(np.abs(run.x[lead + 1000:] - r[1000:])) < 2e-4        # and the muscle follows it


# ------------------------------------------------------------------ commands

@pytest.mark.cc
@pytest.mark.arm
@pytest.mark.cmake
def test_firmware_experiment_writes_the_program_and_builds(tmp_path, capsys, cache_env):
    cfg_path = noisy_config(tmp_path)
    rc, out, err = run_cli(capsys, "experiment", "--config", cfg_path, "--out", tmp_path / "exp", "--kind", "steps",
                           "--duration", "6", "--quiet")
    assert rc == 0, err
    program = tmp_path / "exp" / "experiment.csv"
    rc, out, err = run_cli(capsys, "firmware", "--config", cfg_path, "--experiment", program, "--out", tmp_path / "fw",
                           "--quiet")
    assert rc == 0, out + err
    assert "experiment mode: plays" in out and "valve program of 6000 periods after a 2 s lead-in" in out
    text = (tmp_path / "fw" / "experiment_program.c").read_text(encoding="utf-8")
    assert hashlib.sha256((tmp_path / "exp" / "experiment.csv").read_bytes()).hexdigest() in text
    assert "#define BOARD_EXPERIMENT_PROGRAM (&board_experiment_program)" in \
        (tmp_path / "fw" / "board_config.h").read_text(encoding="utf-8")
    assert (tmp_path / "fw" / "esostc_fw.elf").is_file()


@pytest.mark.parametrize("body,said", [
    (None, "no such file"), ("t,q\n0,1\n0.001,1\n", "the header must be t,u"),
    ("t,u\n0,1\n0.001,9\n", "u = 9 at t = 0.001 s is outside the valve range"),
    ("t,u\n0,1\n0.003,1\n", "row 2: t = 0.003 s")])
@pytest.mark.parametrize("command", ["firmware", "pil"])
def test_a_bad_program_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, body, said, command):
    prog = tmp_path / "prog.csv"
    if body is not None:
        prog.write_text(body, encoding="utf-8")
    before = tree_digest(tmp_path)
    extra = ["--out", str(tmp_path / "fw")] if command == "firmware" else ["--log", str(tmp_path / "log.csv")]
    rc, out, err = run_cli(capsys, command, "--config", PAPER, "--experiment", prog, *extra, "--quiet")
    assert rc == 2 and out == "" and err.count("\n") == 1 and "--experiment: " in err and said in err, err
    assert tree_digest(tmp_path) == before


def test_pil_refuses_a_program_on_a_noise_free_sensor(tmp_path, capsys):
    """The paper's plant has no sensor noise: through the program's lead-in its count never moves, the
    firmware's stuck-sensor check would vent before the program plays (it did, and --log then had
    nothing to decode): refused up front, naming the key and the remedy, nothing written."""
    prog = tmp_path / "prog.csv"
    prog.write_text("t,u\n0,1\n0.001,1\n", encoding="utf-8")
    before = tree_digest(tmp_path)
    rc, out, err = run_cli(capsys, "pil", "--config", PAPER, "--experiment", prog, "--log", tmp_path / "log.csv")
    assert rc == 2 and out == "" and err.count("\n") == 1, err
    assert "plant.sensor_noise: 0 m" in err and "firmware.stuck_time (0.5 s)" in err and "SENSOR" in err, err
    assert tree_digest(tmp_path) == before
    # the rule: a noise-free sensor and a stuck window shorter than the lead-in; off (0 s), or noise: not refused
    cfg = load_config(PAPER)
    values = board_values(firmware_config(cfg, BOARDS["cortex-m4f"]), BOARDS["cortex-m4f"])
    assert 0 < values["stuck"] < lead_in_periods(cfg.controller.sample_time)
    with pytest.raises(ConfigError):
        refuse_noise_free_lead_in(cfg, values)
    refuse_noise_free_lead_in(cfg, dict(values, stuck=0))
    noisy = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, sensor_noise=4e-6))
    refuse_noise_free_lead_in(noisy, values)


# ------------------------------------------------------------------ the loop on the emulated board

@pytest.mark.cc
@pytest.mark.arm
@pytest.mark.cmake
@pytest.mark.qemu
@pytest.mark.slow
def test_experiment_pil_identify_recovers_the_configs_muscle(tmp_path, capsys, cache_env):
    """experiment -> pil --experiment --log (the firmware in qemu, logging by its telemetry) ->
    identify: the config's own plant inside every written interval, validation fit >= 98 %."""
    cfg_path = noisy_config(tmp_path)
    logs = {}
    for kind, seed in (("prbs", "1"), ("steps", "2")):
        rc, out, err = run_cli(capsys, "experiment", "--config", cfg_path, "--out", tmp_path / kind, "--kind", kind,
                               "--seed", seed, "--quiet")
        assert rc == 0, err
        logs[kind] = tmp_path / f"{kind}.csv"
        rc, out, err = run_cli(capsys, "pil", "--config", cfg_path, "--experiment", tmp_path / kind / "experiment.csv",
                               "--log", logs[kind], "--quiet")
        assert rc == 0, out + err
        assert "PASS" in out and "22000 of 22000 telemetry frames byte-identical" in out
        assert read_log(logs[kind], load_config(cfg_path)).t.size == 20000
    id_path = tmp_path / "id.toml"
    rc, out, err = run_cli(capsys, "identify", "--config", cfg_path, "--log", logs["prbs"], "--validate",
                           logs["steps"], "--out", id_path, "--quiet")
    assert rc == 0, out + err
    fits = [float(line.split("NRMSE fit ")[1].split(" %")[0]) for line in out.splitlines() if "NRMSE fit" in line]
    assert len(fits) == 2 and min(fits) >= 98.0, out
    truth = load_config(cfg_path).plant
    written = tomllib.loads(id_path.read_text(encoding="utf-8"))
    for key, (low, high) in written["uncertainty"].items():
        if key in ("f0", "f1", "k0", "k1", "b0i", "b0d", "valve_tau", "delay"):
            assert low <= getattr(truth, key) <= high, (key, getattr(truth, key), (low, high))
    g0 = load_config(id_path).controller.g0
    assert g0 == pytest.approx(truth.f1 / (truth.mass + truth.load), rel=0.02)


@pytest.mark.cc
@pytest.mark.arm
@pytest.mark.cmake
@pytest.mark.qemu
@pytest.mark.slow
def test_the_m0_firmware_plays_a_program_bit_identically(tmp_path, capsys, cache_env):
    cfg_path = noisy_config(tmp_path)
    rc, out, err = run_cli(capsys, "experiment", "--config", cfg_path, "--out", tmp_path / "exp", "--kind", "steps",
                           "--duration", "4", "--quiet")
    assert rc == 0, err
    rc, out, err = run_cli(capsys, "pil", "--config", cfg_path, "--target", "cortex-m0plus", "--experiment",
                           tmp_path / "exp" / "experiment.csv", "--log", tmp_path / "log.csv", "--quiet")
    assert rc == 0, out + err
    assert "6000 of 6000 telemetry frames byte-identical" in out and "PASS" in out
    assert read_log(tmp_path / "log.csv", load_config(cfg_path)).t.size == 4000



@pytest.mark.cc
def test_telemetry_command_decodes_a_capture(tmp_path, capsys):
    """`esostc telemetry`: the bytes a board streamed (here the host simulation's frames, the capture
    starting mid-frame) become the log of the program's periods; a lost frame is refused."""
    cfg_path = noisy_config(tmp_path)
    cfg = load_config(cfg_path)
    u = np.repeat([1.2, 1.6, 1.0, 1.4], 500)
    sim = FirmwareSim.build(cfg, "cortex-m4f", program("u", u))
    lead = lead_in_periods(T)
    run = sim.run((lead + u.size) * T)
    capture = tmp_path / "capture.bin"
    capture.write_bytes(run.telemetry.tobytes()[7:])
    rc, out, err = run_cli(capsys, "telemetry", "--config", cfg_path, "--capture", capture, "--log", tmp_path / "l.csv")
    assert rc == 0, err
    assert f"{lead + u.size - 1} frames" in out and f"{lead - 1} lead-in periods dropped" in out
    log = read_log(tmp_path / "l.csv", cfg)
    assert log.columns == ("t", "u", "y") and log.t.size == u.size
    np.testing.assert_allclose(log.u, run.pressure[lead:], rtol=0, atol=1e-12)
    lost = bytearray(run.telemetry.tobytes())
    del lost[FRAME_SIZE * 2500:FRAME_SIZE * 2501]
    capture.write_bytes(bytes(lost))
    before = tree_digest(tmp_path)
    rc, out, err = run_cli(capsys, "telemetry", "--config", cfg_path, "--capture", capture, "--log", tmp_path / "m.csv")
    assert rc == 2 and err.count("\n") == 1 and "--capture: 1 telemetry frames are missing" in err, err
    rc, out, err = run_cli(capsys, "telemetry", "--config", cfg_path, "--capture", capture, "--log", capture, "--force")
    assert rc == 2 and f"--log: {capture} is the --capture file {capture}; refusing" in err, err
    assert tree_digest(tmp_path) == before
    # a frame sent twice (its sequence number repeated), not a negative count of missing ones
    doubled = bytearray(run.telemetry.tobytes())
    doubled[FRAME_SIZE * 2500:FRAME_SIZE * 2500] = doubled[FRAME_SIZE * 2500:FRAME_SIZE * 2501]
    capture.write_bytes(bytes(doubled))
    rc, out, err = run_cli(capsys, "telemetry", "--config", cfg_path, "--capture", capture, "--log", tmp_path / "m.csv")
    assert rc == 2 and err.count("\n") == 1 and "--capture: frame 2501 repeats the sequence number" in err, err
    # closed loop (an r column): a frame whose reference is NaN, with a good CRC, is not written into the log
    frames = [BODY.pack(SYNC, k, 30000 + k, 2000, float("nan") if k == 7 else 0.015, 0, PHASE_DONE, 0)
              for k in range(20)]
    capture.write_bytes(b"".join(f + crc16(f).to_bytes(2, "little") for f in frames))
    rc, out, err = run_cli(capsys, "telemetry", "--config", cfg_path, "--capture", capture, "--log", tmp_path / "m.csv")
    assert rc == 2 and err.count("\n") == 1 and "the frame of period 7 carries the reference r = nan" in err, err
    rc, out, err = run_cli(capsys, "telemetry", "--config", cfg_path, "--capture", tmp_path, "--log",
                           tmp_path / "m.csv")
    assert rc == 2 and "is not a regular file; give the capture of the telemetry UART" in err, err
    assert not (tmp_path / "m.csv").exists()
