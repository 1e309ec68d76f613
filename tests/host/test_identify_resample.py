"""esostc identify --resample: a log at another uniform period is put on the controller's grid (u held,
y, p, r interpolated) and identifies the same muscle; outside the bounds, or without the option, it is
refused in one line."""
from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from codegen.config import ConfigError, load_config
from host_sim.identify import log as bench
from host_sim.identify.estimate import identify
from host_sim.identify.log import BenchLog, read_log, write_log
from host_sim.identify.response import simulate_measured
from host_sim.loop.plant import static_equilibrium

from helpers import PAPER, run_cli, tree_digest

NOMINAL = load_config(PAPER)
T = NOMINAL.controller.sample_time
# the muscle of tests/host/test_identify.py: f1 +30 %, k0 -25 %, b0i +35 %, 10 ms valve, 2 ms delay, 3 um noise
TRUE = dataclasses.replace(NOMINAL.plant, f1=1.3 * NOMINAL.plant.f1, k0=0.75 * NOMINAL.plant.k0,
                           b0i=1.35 * NOMINAL.plant.b0i, valve_tau=0.010, delay=0.002, sensor_noise=3e-6, seed=7)
FREE = ("f1", "k0", "b0i", "valve_tau", "delay")
STEP_TIME = 0.4     # s between two levels of the staircase (a whole number of every period below)
DURATION = 6.0      # s


def _write(path: Path, period: float, n: int, u, y, p=None, r=None) -> Path:
    t = np.arange(n) * period
    write_log(path, BenchLog(t, np.asarray(u, float), np.asarray(y, float), p, r, ""))
    return path


def test_a_slower_log_holds_u_and_interpolates_the_rest(tmp_path):
    n = 1200                                   # 2.4 s at 2 ms
    k = np.arange(n)
    u = (k % 7).astype(float)                  # a new command every row
    y = 0.01 + 1e-5 * k
    p = 0.5 * u
    r = 0.02 - 1e-6 * k
    log = read_log(_write(tmp_path / "slow.csv", 2 * T, n, u, y, p, r), NOMINAL, resample=True)
    assert log.resampled_from == pytest.approx(2 * T)
    assert log.t.size == 2 * n - 1 and log.t[-1] == pytest.approx((n - 1) * 2 * T)
    assert np.array_equal(log.t, np.arange(2 * n - 1) * T)
    j = np.arange(2 * n - 1)
    assert np.array_equal(log.u, u[j // 2])                       # the command sent at or before each instant
    assert np.allclose(log.y, 0.01 + 0.5e-5 * j, rtol=0, atol=1e-15)   # halfway between two rows
    assert np.allclose(log.p, np.interp(j * T, k * 2 * T, p), rtol=0, atol=1e-15)   # p interpolated, not held
    assert np.allclose(log.r, 0.02 - 0.5e-6 * j, rtol=0, atol=1e-15)


def test_a_faster_log_keeps_the_rows_on_the_grid(tmp_path):
    n = 8000                                   # 2 s at 0.25 ms
    rng = np.random.default_rng(3)
    u, y = rng.uniform(0.0, 6.0, n), rng.uniform(0.0, 0.1, n)
    log = read_log(_write(tmp_path / "fast.csv", T / 4, n, u, y), NOMINAL, resample=True)
    assert log.t.size == 2000 and log.p is None and log.r is None
    assert np.array_equal(log.u, u[::4]) and np.allclose(log.y, y[::4], rtol=0, atol=1e-15)


def test_a_log_at_the_control_rate_is_not_resampled(tmp_path):
    n = 2000
    u, y = np.full(n, 1.5), np.full(n, 0.01)
    f = _write(tmp_path / "log.csv", T, n, u, y)
    log = read_log(f, NOMINAL, resample=True)
    assert log.resampled_from is None and np.array_equal(log.t, read_log(f, NOMINAL).t)


def _rows(period: float, n: int, skip: int | None = None) -> list[str]:
    return ["t,u,y"] + [f"{k * period!r},1.5,0.01" for k in range(n) if k != skip]


RESAMPLE_REFUSED = {
    "too fast": (_rows(T / 100, 200_000), "the log's period 1e-05 s is more than 50x faster than [controller] "
                 "sample_time 0.001 s: too fast to resample"),
    "too slow": (_rows(5 * T, 500), "the log's period 0.005 s is more than 4x [controller] sample_time 0.001 s: "
                 "too slow to resample"),
    "not uniform": (_rows(2 * T, 1100, skip=300), "line 302: t steps by 0.004 s"),
    "too short": (_rows(2 * T, 999), "999 samples cover 1.998 s, fewer than the 2 s a log needs"),
}


@pytest.mark.parametrize("case", sorted(RESAMPLE_REFUSED))
def test_resample_refuses_a_log_outside_its_bounds(tmp_path, case):
    lines, reason = RESAMPLE_REFUSED[case]
    f = tmp_path / "log.csv"
    f.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(ConfigError) as exc:
        read_log(f, NOMINAL, "--log", resample=True)
    assert exc.value.field == "--log" and reason in exc.value.reason, exc.value.reason
    assert "\n" not in str(exc.value)


def test_the_bounds_are_the_documented_ones():
    assert (bench.RESAMPLE_FASTEST, bench.RESAMPLE_SLOWEST) == (50.0, 4.0)


def _staircase_log(path: Path, period: float, seed: int) -> Path:
    """The staircase of tests/host/test_identify.py played on TRUE by the C plant at ``period``."""
    n = int(round(DURATION / period))
    t = np.arange(n) * period
    levels = np.random.default_rng(seed).uniform(0.5, 5.5, size=int(DURATION / STEP_TIME) + 2)
    u = levels[np.floor(t / STEP_TIME + 1e-9).astype(int)]
    u[t < 0.5] = 2.0
    _, y = simulate_measured(dataclasses.replace(TRUE, seed=seed), period, u, static_equilibrium(TRUE, float(u[0])))
    write_log(path, BenchLog(t, u, y, None, None, ""), [f"staircase at {period} s, seed {seed}"])
    return path


def _table(out: str) -> dict[str, tuple[float, float, float]]:
    rows = re.findall(r"^(\w+) \(.*?\)\s+(\S+)\s+\[(\S+), (\S+)\]$", out, flags=re.M)
    return {k: (float(v), float(lo), float(hi)) for k, v, lo, hi in rows}


@pytest.fixture(scope="module")
def at_the_control_rate(tmp_path_factory, cache_env) -> dict[str, tuple[float, float, float]]:
    """What the 1 ms log of the same staircase gives: key -> (estimate, low, high)."""
    log = read_log(_staircase_log(tmp_path_factory.mktemp("rate") / "1ms.csv", T, 11), NOMINAL)
    return {e.key: (e.value, e.low, e.high) for e in identify(NOMINAL, [log], FREE).estimates}


def _identify(capsys, log: Path, out: Path, *extra: str) -> tuple[int, str, str]:
    return run_cli(capsys, "identify", "--config", PAPER, "--log", log, "--out", out, "--free", ",".join(FREE),
                   "--quiet", *extra)


@pytest.mark.cc
@pytest.mark.parametrize("period", [T / 2, 2 * T])
def test_a_log_at_another_rate_resampled_identifies_the_same_muscle(tmp_path, capsys, at_the_control_rate, period):
    reference = at_the_control_rate
    log = _staircase_log(tmp_path / "other.csv", period, 11)
    out = tmp_path / "id.toml"
    # without --resample: refused in one line naming the option, nothing written
    rc, _, err = run_cli(capsys, "identify", "--config", PAPER, "--log", log, "--out", out, "--quiet")
    assert rc == 2 and "--resample" in err and len(err.strip().splitlines()) == 1 and not out.exists()
    rc, resampled_out, err = _identify(capsys, log, out, "--resample")
    assert rc == 0, err
    assert f"resampled {log} from its period {period:g} s to [controller] sample_time 0.001 s" in resampled_out
    found = _table(resampled_out)
    assert set(found) == {*FREE, "g0"}
    written = load_config(out)
    ranges = {k: (lo, hi) for k, lo, hi in written.uncertainty.ranges}
    for key in FREE:
        value, low, high = found[key]
        ref_value, ref_low, ref_high = reference[key]
        truth = getattr(TRUE, key)
        lo, hi = ranges[key]
        # the written [uncertainty] (at least +-5 %) holds the 1 ms estimate and the truth
        assert lo <= ref_value <= hi and lo <= truth <= hi, (key, ranges[key], ref_value, truth)
        if period < T:
            # every grid instant is a logged row: another noise realisation of the same samples, so
            # the two 95 % intervals overlap and each holds the truth
            assert max(low, ref_low) <= min(high, ref_high), (key, found[key], reference[key])
            assert low <= truth <= high, (key, found[key], truth)
        elif key in ("valve_tau", "delay"):
            # y interpolated between 2 ms rows bends the steps' onsets: a bias of some 20 us, outside the
            # 95 % interval (which takes every interpolated sample for a measurement), far inside the goals
            assert abs(value - ref_value) <= 50e-6, (key, value, ref_value)
        else:
            assert abs(value - ref_value) <= 1e-4 * abs(ref_value), (key, value, ref_value)
    assert load_config(out).controller.sample_time == T


def test_resample_is_refused_for_an_unreadable_log_before_anything_is_written(tmp_path, capsys):
    f = tmp_path / "log.csv"
    f.write_text("\n".join(_rows(10 * T, 400)) + "\n", encoding="utf-8")
    out = tmp_path / "id.toml"
    before = tree_digest(tmp_path)
    rc, _, err = run_cli(capsys, "identify", "--config", PAPER, "--log", f, "--out", out, "--resample", "--quiet")
    assert rc == 2 and f"--log: {f}: the log's period 0.01 s is more than 4x" in err
    assert len(err.strip().splitlines()) == 1 and tree_digest(tmp_path) == before
