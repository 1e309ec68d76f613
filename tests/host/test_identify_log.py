"""The bench log (host_sim.identify.log): exact round trip, every refusal naming its problem, and the
logs that ``esostc simulate --log`` and ``esostc pil --log`` write."""
from __future__ import annotations

import csv
import math
import re

import numpy as np
import pytest

from codegen.config import ConfigError, load_config
from codegen.errors import PilError
from esostc.commands import pil as pil_command
from host_sim.identify import log as bench
from host_sim.identify.log import BenchLog, read_log, write_log

from helpers import PAPER, run_cli, tree_digest

T = 0.001     # s, the paper config's sample time
N = 2000      # samples: the shortest log (2 s)


@pytest.fixture(scope="module")
def cfg():
    return load_config(PAPER)


def _log(n: int = N, p: bool = True, r: bool = True, seed: int = 0) -> BenchLog:
    rng = np.random.default_rng(seed)
    return BenchLog(t=np.arange(n) * T, u=rng.uniform(0.0, 6.0, n), y=rng.uniform(-0.05, 0.2, n),
                    p=rng.uniform(0.0, 6.0, n) if p else None, r=rng.normal(0.015, 0.01, n) if r else None,
                    source="")


def _rows(n: int = N, u: str = "1.5", y: str = "0.01") -> list[str]:
    return ["t,u,y"] + [f"{k * T!r},{u},{y}" for k in range(n)]


def _text(lines: list[str]) -> str:
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("p,r", [(True, True), (True, False), (False, True), (False, False)])
def test_write_then_read_gives_the_same_bits(tmp_path, cfg, p, r):
    log = _log(p=p, r=r)
    # values whose shortest decimal is long or special: the range's ends, a subnormal, -0.0
    log.u[:4] = [0.0, 6.0, 5e-324, 1.0 / 3.0]
    log.y[:3] = [-0.05, 0.2, -0.0]
    f = tmp_path / "log.csv"
    write_log(f, log, ["first line", "two\nlines"])
    back = read_log(f, cfg)
    for name in ("t", "u", "y", "p", "r"):
        a, b = getattr(log, name), getattr(back, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert a.tobytes() == b.tobytes(), name
    assert back.comments == ("first line", "two", "lines")
    assert back.source == str(f)
    text = f.read_text(encoding="utf-8").splitlines()
    assert text[:3] == ["# first line", "# two", "# lines"]
    assert text[3] == ",".join(["t", "u", "y"] + ["p"] * p + ["r"] * r)


def test_columns_in_any_order_with_spaces_crlf_and_a_bom(tmp_path, cfg):
    f = tmp_path / "log.csv"
    lines = ["# from a spreadsheet", " y , t ,u"] + [f"0.02, {k * T!r} , 2.5" for k in range(N)]
    f.write_bytes(("\ufeff" + "\r\n".join(lines) + "\r\n").encode("utf-8"))
    log = read_log(f, cfg)
    assert log.columns == ("t", "u", "y") and log.p is None and log.r is None
    assert np.all(log.y == 0.02) and np.all(log.u == 2.5) and log.t[-1] == (N - 1) * T


def test_time_accumulated_by_addition_is_uniform_enough(tmp_path, cfg):
    """t summed period by period (as a logger does) drifts in its last bits: still the sample time."""
    t, rows = 0.0, ["t,u,y"]
    for _ in range(N):
        rows.append(f"{t!r},1,0.01")
        t += T
    f = tmp_path / "log.csv"
    f.write_text(_text(rows))
    assert read_log(f, cfg).t.size == N


def _refused(path, cfg, field="--log") -> ConfigError:
    with pytest.raises(ConfigError) as exc:
        read_log(path, cfg, field)
    err = exc.value
    assert err.field == field and str(err).startswith(f"{field}: {path}: ")
    assert "\n" not in str(err)
    return err


def _with(lines: list[str], index: int, line: str | None) -> list[str]:
    """``lines`` with line ``index`` replaced (None: removed)."""
    return lines[:index] + ([] if line is None else [line]) + lines[index + 1:]


REFUSED = {
    "missing column": (["t,u"] + [f"{k * T!r},1" for k in range(N)], "missing column 'y'"),
    "unknown column": (["t,u,y,x"] + [f"{k * T!r},1,0.01,3" for k in range(N)], "unknown column 'x'"),
    "column twice": (["t,u,y,u"] + [f"{k * T!r},1,0.01,1" for k in range(N)], "column 'u' appears twice"),
    "nan": (_with(_rows(), 5, f"{4 * T!r},1.5,nan"), "line 6: y is nan"),
    "inf": (_with(_rows(), 7, f"{6 * T!r},inf,0.01"), "line 8: u is inf"),
    "not a number": (_with(_rows(), 3, f"{2 * T!r},1.5,0.0l"), "line 4: y = '0.0l' is not a number"),
    "short row": (_with(_rows(), 9, f"{8 * T!r},1.5"), "line 10: 2 values, the header names 3 columns"),
    "t going back": (_with(_rows(), 11, f"{9 * T!r},1.5,0.01"), "line 12: t = 0.009 s does not increase"),
    "a sample missing": (_with(_rows(N + 1), 100, None), "line 101: t steps by 0.002 s"),
    "other period": (["t,u,y"] + [f"{k * 2 * T!r},1,0.01" for k in range(N)],
                     "the log's period is 0.002 s, not [controller] sample_time 0.001 s (log at the control "
                     "rate, or resample it: esostc identify --resample)"),
    "period off by 1e-5": (["t,u,y"] + [f"{k * T * (1 + 1e-5)!r},1,0.01" for k in range(N)],
                           "the log's period is 0.00100001 s, not [controller] sample_time"),
    "too short": (_rows(N - 1), "1999 samples cover 1.999 s, fewer than the 2 s a log needs"),
    "u above the valve": (_with(_rows(), 20, f"{19 * T!r},6.5,0.01"),
                          "line 21: u = 6.5 bar is outside the valve's range ([plant] p_min, p_max) [0, 6] bar"),
    "u below the valve": (_with(_rows(), 2, f"{T!r},-0.1,0.01"), "line 3: u = -0.1 bar is outside"),
    "y in mm": (_rows(y="15.0"), "line 2: y = 15 m is outside the sensor span ([plant] sensor_min, "
                                 "sensor_range) [-0.05, 0.2] m; a log in mm?"),
    "no header": (["# only a comment"], "no header row"),
    "no data": (["# c", "t,u,y"], "no data rows after the header"),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_a_bad_log_is_refused_naming_its_problem(tmp_path, cfg, case):
    lines, reason = REFUSED[case]
    f = tmp_path / "log.csv"
    f.write_text(_text(lines), encoding="utf-8")
    err = _refused(f, cfg)
    assert reason in err.reason, err.reason


def test_y_outside_the_span_and_not_in_mm_gets_no_mm_hint(tmp_path, cfg):
    f = tmp_path / "log.csv"
    for lines, where in ((_rows(y="400"), "line 2: y = 400 m"),                       # not mm either
                         (_with(_rows(), 50, f"{49 * T!r},1.5,0.3"), "line 51: y = 0.3 m")):   # one spike
        f.write_text(_text(lines))
        err = _refused(f, cfg)
        assert f"{where} is outside the sensor span" in err.reason and "mm" not in err.reason


def test_a_period_within_the_tolerance_is_accepted(tmp_path, cfg):
    f = tmp_path / "log.csv"
    f.write_text(_text(["t,u,y"] + [f"{k * T * (1 + 1e-8)!r},1,0.01" for k in range(N)]))
    assert read_log(f, cfg).t.size == N


def test_unreadable_files_are_refused(tmp_path, cfg, monkeypatch):
    f = tmp_path / "log.csv"
    f.write_bytes(b"")
    assert _refused(f, cfg).reason.endswith("empty file")
    f.write_bytes(b"t,u,y\n0.0,1,0.01\n0.001,1,\xb5m\n")
    assert "not UTF-8 text (byte 25)" in _refused(f, cfg).reason
    assert _refused(tmp_path / "none.csv", cfg).reason.endswith("no such file")
    assert "is not a regular file" in _refused(tmp_path, cfg).reason
    f.write_text(_text(_rows()))
    monkeypatch.setattr(bench, "LOG_MAX_BYTES", 1 << 10)
    assert f"{f.stat().st_size} bytes is larger than" in _refused(f, cfg).reason


def test_the_field_is_the_option_the_log_came_from(tmp_path, cfg):
    f = tmp_path / "v.csv"
    f.write_text(_text(_rows(N - 1)))
    _refused(f, cfg, field="--validate")


def test_write_log_refuses_columns_of_other_lengths(tmp_path):
    log = _log()
    with pytest.raises(ValueError, match="column y"):
        write_log(tmp_path / "x.csv", BenchLog(log.t, log.u, log.y[:-1], None, None, ""))


# --- the commands that write logs -------------------------------------------------------------------

@pytest.mark.cc
def test_simulate_log_holds_the_measured_run(capsys, cache_env, tmp_path, cfg):
    f = tmp_path / "sim.csv"
    rc, out, err = run_cli(capsys, "simulate", "--config", PAPER, "--duration", "2", "--log", f, "--quiet")
    assert rc == 0, out + err
    assert f"wrote {f}" in out
    log = read_log(f, cfg)
    assert log.columns == ("t", "u", "y", "p", "r") and log.t.size == N
    assert any("as measured" in c for c in log.comments) and any(str(PAPER) in c for c in log.comments)
    plant, ref = cfg.plant, cfg.reference
    # y is the 16-bit sensor's reading (the paper's sensor has no noise): on its grid
    counts = (log.y - plant.sensor_min) / (plant.sensor_range / 2 ** plant.sensor_bits)
    assert np.all(counts == np.round(counts))
    # r is eq. (34); u within the command limits; p the pressure of the ideal valve, one period late
    assert np.allclose(log.r, ref.amplitude * np.sin(2 * math.pi * ref.frequency * log.t) + ref.offset,
                       rtol=0, atol=1e-15)
    assert np.all((log.u >= cfg.controller.u_min) & (log.u <= cfg.controller.u_max))
    assert np.array_equal(log.p[1:], log.u[:-1])
    # an existing log only with --force; it is never the --csv file too
    before = tree_digest(f)
    rc, _, err = run_cli(capsys, "simulate", "--config", PAPER, "--duration", "2", "--log", f, "--quiet")
    assert rc == 2 and err.startswith(f"esostc: error: --log: {f}") and "--force" in err
    assert tree_digest(f) == before
    rc, _, err = run_cli(capsys, "simulate", "--config", PAPER, "--duration", "2", "--log", f, "--csv", f,
                         "--force", "--quiet")
    assert rc == 2 and "is also the --csv file" in err and tree_digest(f) == before
    config = tmp_path / "cfg.toml"
    config.write_bytes(PAPER.read_bytes())
    rc, _, err = run_cli(capsys, "simulate", "--config", config, "--log", config, "--force", "--quiet")
    assert rc == 2 and err.startswith("esostc: error: --log:") and "config file" in err
    assert config.read_bytes() == PAPER.read_bytes()
    rc, out, err = run_cli(capsys, "simulate", "--config", PAPER, "--duration", "2.5", "--log", f, "--force",
                           "--quiet")
    assert rc == 0, out + err
    assert read_log(f, cfg).t.size == 2500


@pytest.mark.cc
def test_simulate_log_of_a_diverging_plant_ends_before_it(capsys, cache_env, tmp_path):
    """A 5 g mass behind a 10 ms lag diverges (tests/host/test_divergence.py): the log holds the finite run
    up to then, exit 1."""
    config = tmp_path / "cfg.toml"
    lagged = PAPER.read_text().replace("valve_tau = 0.0 ", "valve_tau = 0.01 ")
    text, n = re.subn(r"^mass = 2\.9 ", "mass = 0.005 ", lagged, count=1, flags=re.M)
    assert n == 1
    config.write_text(text)
    f = tmp_path / "sim.csv"
    rc, out, err = run_cli(capsys, "simulate", "--config", config, "--log", f, "--quiet")
    assert rc == 1 and "the plant diverged at t = " in err and f"wrote {f}" in out, out + err
    said = float(err.split("diverged at t = ")[1].split(" s")[0])
    lines = f.read_text(encoding="utf-8").splitlines()
    assert any(line.startswith(f"# the plant diverged at t = {said:g} s") for line in lines)
    data = [line for line in lines if not line.startswith("#")]
    assert data[0] == "t,u,y,p,r"
    rows = [[float(v) for v in line.split(",")] for line in data[1:]]
    assert rows and all(math.isfinite(v) for row in rows for v in row)
    assert rows[-1][0] == pytest.approx(said - T, abs=1e-12)


@pytest.mark.cc
@pytest.mark.arm
@pytest.mark.cmake
@pytest.mark.qemu
@pytest.mark.slow
def test_pil_log_holds_what_the_firmware_reported(capsys, cache_env, tmp_path, cfg):
    f, samples = tmp_path / "pil.csv", tmp_path / "samples.csv"
    rc, out, err = run_cli(capsys, "pil", "--config", PAPER, "--duration", "2", "--log", f, "--samples", samples,
                           "--quiet")
    assert rc == 0, out + err
    log = read_log(f, cfg)
    assert log.columns == ("t", "u", "y", "r") and log.t.size == N
    assert any("no p column" in c for c in log.comments)
    with open(samples, newline="") as fh:
        rows = list(csv.DictReader(fh))
    adc = np.array([int(r["adc"]) for r in rows], dtype=float)
    dac = np.array([int(r["dac"]) for r in rows], dtype=float)
    plant, fw = cfg.plant, cfg.firmware
    # y: the firmware's reading of its ADC counts; u: the bar of the DAC code the valve was sent
    assert np.array_equal(log.y, plant.sensor_min + adc * (plant.sensor_range / 2 ** plant.sensor_bits))
    # (board_config.h holds the valve's constants as float literals: the valve gets their float32 values)
    f32 = [float(np.float32(v)) for v in (fw.valve_bar_per_volt, fw.valve_amp_gain, fw.valve_vref, fw.valve_offset)]
    bar_per_count = f32[0] * f32[1] * f32[2] / (2 ** fw.valve_dac_bits - 1)
    assert np.allclose(log.u, f32[3] + bar_per_count * dac, rtol=1e-15, atol=0)


@pytest.mark.cc
@pytest.mark.arm
@pytest.mark.cmake
@pytest.mark.qemu
@pytest.mark.slow
def test_pil_log_is_written_also_when_the_run_fails(capsys, cache_env, tmp_path, cfg, monkeypatch):
    """A PIL session that fails after 300 periods still logs them (as --samples keeps them), exit 1."""
    real_run_pil = pil_command.run_pil

    def failing_run_pil(sim, elf, target, n, flags=None, timeout=10.0):
        run = real_run_pil(sim, elf, target, 300, None if flags is None else flags[:300], timeout=timeout)
        raise PilError(f"pil: qemu stopped answering; {run.n} samples received and kept", run)

    monkeypatch.setattr(pil_command, "run_pil", failing_run_pil)
    f = tmp_path / "pil.csv"
    rc, out, err = run_cli(capsys, "pil", "--config", PAPER, "--duration", "2", "--log", f, "--quiet")
    assert rc == 1 and f"(log written to {f})" in err, out + err
    text = f.read_text(encoding="utf-8").splitlines()
    assert text[-1].startswith(f"{299 * T!r},") and sum(not line.startswith("#") for line in text) == 301
