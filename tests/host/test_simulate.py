"""Host simulator: C loop vs Python loop, baselines, experiments and the quality target."""
from __future__ import annotations

import csv
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest

from codegen.config import load_config
from codegen.constants import PAPER_LOADS
from host_sim.loop.simulate import LoopModule, tracking_errors, true_disturbance
from host_sim.studies import comparison as experiments

from helpers import PAPER, paper_text, run_cli, tree_digest, write_config

pytestmark = [pytest.mark.cc]


@pytest.fixture(scope="module")
def cfg():
    return load_config(PAPER)


@pytest.fixture(scope="module")
def sim(cfg, cache_env):
    return experiments.Simulator(cfg)


@pytest.mark.parametrize("kind", ["eso-stc", "stc", "pid"])
def test_c_loop_equals_python_loop(sim, cfg, kind):
    lm = sim.module(kind)
    noisy = load_config(write_config_tmp(cfg, noise=True))
    for c in (cfg, noisy):
        a, b = lm.run_c(c, 1.5), lm.run_python(c, 1.5)
        # same arithmetic in the same order: float32 tolerance, and in fact identical
        assert np.max(np.abs(a.u - b.u)) <= 1e-6
        assert np.max(np.abs(a.x - b.x)) <= 1e-9
        np.testing.assert_array_equal(a.u, b.u)
        for k in a.states:
            np.testing.assert_array_equal(a.states[k], b.states[k])


def write_config_tmp(cfg, noise: bool):
    d = Path(tempfile.mkdtemp())
    text = paper_text().replace("sensor_noise = 0.0", "sensor_noise = 5e-6" if noise else "sensor_noise = 0.0")
    return write_config(d, text)


@pytest.mark.parametrize("load", PAPER_LOADS)
def test_quality_target_at_every_load(sim, cfg, load):
    """Nominal plant, ideal valve, 3 um quantisation, paper gains, ZOH: after the first period
    ESO-STC Error_a <= 1e-4 m and Error_b <= 2e-4 m."""
    c, run = sim.run("eso-stc", load, 8.0)
    assert c.plant.load == load and c.plant.valve_tau == 0.0
    ea, eb = tracking_errors(run, start=1.0 / cfg.reference.frequency)
    assert ea <= 1e-4 and eb <= 2e-4, (ea, eb)
    # and it is tracking, not sitting still: the stroke is the reference's 30 mm
    assert np.ptp(run.x[run.t > 4.0]) == pytest.approx(0.03, rel=0.02)


def test_observer_estimates_the_lumped_disturbance(sim, cfg):
    c, run = sim.run("eso-stc", 0.0, 8.0)
    d = true_disturbance(c, run)
    late = run.t > 4.0
    # d* swings by ~150 m/s^2 over a period; the estimate follows it within a lag
    assert np.ptp(d[late]) > 100.0
    assert np.max(np.abs(run.model_state("d_hat")[late] - d[late])) < 0.25 * np.ptp(d[late])
    assert np.max(np.abs(run.states["x1_hat"][late] - run.y[late])) < 2e-4   # about 4 periods of lag


def test_heavier_load_needs_more_pressure(sim):
    _, light = sim.run("eso-stc", 0.0, 8.0)
    _, heavy = sim.run("eso-stc", 2.5, 8.0)
    late = light.t > 4.0
    # static balance of eq. (1): the extra weight needs dP = m_load g / (f1 - k1 x) more pressure
    p = sim.cfg.plant
    expected = np.mean(2.5 * p.gravity / (p.f1 - p.k1 * light.x[late]))
    assert np.mean(heavy.u[late] - light.u[late]) == pytest.approx(expected, rel=0.05)


def test_pid_anti_windup_recovers_from_saturation(cfg, cache_env, tmp_path):
    """A reference far out of reach saturates the PID; back in reach it must recover fast."""
    text = paper_text().replace("amplitude = 0.015", "amplitude = 0.06").replace("offset = 0.015", "offset = 0.06")
    c = load_config(write_config(tmp_path, text))
    lm = LoopModule.build(c, "pid")
    run = lm.run_c(c, 8.0)
    sat = run.u >= c.controller.u_max
    assert sat.mean() > 0.3                                  # above ~48 mm the muscle cannot follow
    # conditional integration: the integral never winds past the command range (without it,
    # ki * error * time would reach hundreds of bar during each saturated half-period); it starts
    # at u_max (bumpless start from the held 6 bar) and, unsaturated, may exceed it by what the
    # P and D terms take off (u = kp e + i + kd e' <= u_max), here 0.02 bar
    assert run.states["i_pid"].max() <= c.controller.u_max + 0.1
    # and 0.3 s after leaving saturation the PID tracks again
    last_sat = np.maximum.accumulate(np.where(sat, run.t, -1.0))
    sel = (run.r < 0.035) & (run.t - last_sat > 0.3) & (run.t > 2.0)
    assert sel.sum() > 1000
    assert np.max(np.abs(run.r[sel] - run.x[sel])) < 5e-3


def test_simulate_cli_prints_metrics_and_writes_files(tmp_path, capsys, cache_env, sim):
    rc, out, err = run_cli(capsys, "simulate", "--config", PAPER, "--controller", "pid", "--load", "1.5",
                           "--duration", "5", "--plot", tmp_path / "p.png", "--csv", tmp_path / "r.csv")
    assert rc == 0, err
    ea = float(re.search(r"Error_a = ([0-9.e+-]+) m .*whole run", out).group(1))
    _, run = sim.run("pid", 1.5, 5.0)
    assert ea == pytest.approx(tracking_errors(run)[0], rel=1e-3)
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.reader(open(tmp_path / "r.csv")))
    assert rows[0][:5] == ["t_s", "r_m", "x_m", "y_m", "u_bar"] and len(rows) == 5001


def test_simulate_cli_bad_arguments(tmp_path, capsys):
    for args, word in ((["--load", "-1"], "--load"), (["--duration", "0"], "--duration"),
                       (["--controller", "lqr"], "invalid choice"), (["--plot", tmp_path], "--plot"),
                       (["--csv", tmp_path / "no" / "such" / "dir.csv"], "--csv")):
        rc, out, err = run_cli(capsys, "simulate", "--config", PAPER, *args)
        assert rc == 2 and word in err and len(err.strip().splitlines()) == 1, (args, err)


@pytest.mark.slow
def test_reproduce_short_run(tmp_path, capsys, cache_env, sim):
    out = tmp_path / "rep"
    rc, stdout, err = run_cli(capsys, "reproduce", "--out", out, "--duration", "4.5")
    assert rc == 0, err
    for name in ("fig1_observer.png", "fig2_tracking.png", "fig4_controllers.png", "fig5_loads.png",
                 "valve_command.png", "report.md"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    report = (out / "report.md").read_text()
    for name in ("fig1_observer.png", "fig2_tracking.png", "fig4_controllers.png", "fig5_loads.png"):
        assert f"]({name})" in report
    # the table's numbers are the ones `simulate` prints
    for kind, label in experiments.LABELS.items():
        row = re.search(rf"^\| {label} \| ([0-9.e+-]+) \| ([0-9.e+-]+) \|", report, re.M)
        rc, s_out, _ = run_cli(capsys, "simulate", "--config", PAPER, "--controller", kind, "--duration", "4.5")
        m = re.search(r"Error_a = ([0-9.e+-]+) m   Error_b = ([0-9.e+-]+) m   \(whole run\)", s_out)
        assert float(row.group(1)) == pytest.approx(float(m.group(1)), rel=2e-3)
        assert float(row.group(2)) == pytest.approx(float(m.group(2)), rel=2e-3)
    assert "| 0.000463 | 0.0016 |" in report and "| 0.0013 | 0.0026 |" in report  # the paper's column
    # a rerun may replace its own report, but not a folder with someone else's files
    rc, _, err = run_cli(capsys, "reproduce", "--out", out, "--duration", "4.5")
    assert rc == 0, err
    (out / "mine.txt").write_text("x")
    before = tree_digest(out)
    rc, _, err = run_cli(capsys, "reproduce", "--out", out, "--duration", "4.5")
    assert rc == 2 and "mine.txt" in err
    assert tree_digest(out) == before
