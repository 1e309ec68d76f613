"""A plant whose state goes non-finite (issue 20 item 2) is a result: recorded with when it diverged,
drawn up to then, the study written, exit 1; never a matplotlib traceback or a silent ``nan``.

A moving mass of 5 g on the paper's muscle (``mass = 0.005``, no load) behind a 10 ms valve lag is
stiffer than the plant's RK4 steps hold (at most ``substeps`` a period where the pressure varies; an
ideal valve is solved exactly and cannot diverge); 60 g is not.  Which samples diverge is checked
against the runs themselves (re-run here, the first non-finite sample of the plant state found by
numpy), not against the code under test.
"""
from __future__ import annotations

import csv
import math
import re
import tomllib

import numpy as np
import pytest

from codegen.config import parse_config
from host_sim.loop.simulate import divergence_time, first_nonfinite
from host_sim.studies.robust import loop_module, sample_config

from helpers import paper_text_without_envelope, run_cli, write_config

pytestmark = [pytest.mark.cc, pytest.mark.dask]

UNCERTAIN = re.compile(r"^\[uncertainty\]\n(?:#.*\n)*(?:\w+ = \[.*\n)+", re.M)


def _text(mass: float | None = None, uncertainty: str | None = None, samples: int = 8) -> str:
    text = paper_text_without_envelope().replace("samples = 256 ", f"samples = {samples} ")
    text = text.replace("valve_tau = 0.0 ", "valve_tau = 0.01 ")
    if mass is not None:
        text, n = re.subn(r"^mass = 2\.9 ", f"mass = {mass} ", text, count=1, flags=re.M)
        assert n == 1
    if uncertainty is not None:
        text, n = UNCERTAIN.subn(f"[uncertainty]\n{uncertainty}\n", text, count=1)
        assert n == 1
    return text


@pytest.fixture(autouse=True)
def _cache(cache_env):
    yield


def test_first_nonfinite_sample():
    t = np.arange(5) * 0.5
    x = np.array([0.0, 1.0, 2.0, np.inf, np.nan])
    v = np.array([0.0, 1.0, np.nan, 1.0, 1.0])
    assert first_nonfinite(x, v, None) == 2 and divergence_time(t, x, v, None) == 1.0
    assert first_nonfinite(x[:3]) == 3 and divergence_time(t[:3], x[:3]) is None


def test_a_5_g_mass_diverges_and_simulate_says_when(tmp_path, capsys):
    cfg_file = write_config(tmp_path, _text(mass=0.005))
    plot, table = tmp_path / "run.png", tmp_path / "run.csv"
    rc, out, err = run_cli(capsys, "simulate", "--config", str(cfg_file), "--plot", str(plot), "--csv", str(table),
                           "--quiet")
    assert "Traceback" not in out + err and rc == 1, (rc, out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("esostc: error: simulate ESO-STC: the plant diverged at t = ")
    said = float(lines[0].split("diverged at t = ")[1].split(" s")[0])
    assert "nan" not in out
    # the figure and the CSV of the run up to then (written, as asked), and the CSV agrees on when
    assert plot.stat().st_size > 0 and f"wrote {plot}" in out
    with open(table, newline="") as fh:
        rows = list(csv.DictReader(fh))
    first = next(r for r in rows if not math.isfinite(float(r["x_m"])))
    assert float(first["t_s"]) == pytest.approx(said, abs=1e-9)
    assert all(math.isfinite(float(r["x_m"])) for r in rows[:rows.index(first)])


@pytest.mark.slow
def test_a_robust_study_with_diverging_samples_is_written(tmp_path, capsys):
    """`mass = [0.005, 0.06]` without load: some runs diverge; the study is written, exit 1."""
    text = _text(uncertainty="mass = [0.005, 0.06]")
    cfg_file = write_config(tmp_path, text)
    out_dir = tmp_path / "study"
    rc, out, err = run_cli(capsys, "robust", "--config", str(cfg_file), "--workers", "1", "--out", str(out_dir),
                           "--quiet")
    assert "Traceback" not in out + err and err == "" and rc == 1, (rc, out, err)
    with open(out_dir / "runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["sample"]) for r in rows] == list(range(8))
    # each sample re-run here: it diverged exactly where its row says so
    cfg = parse_config(tomllib.loads(text))
    lm = loop_module(cfg, "eso-stc")
    diverged = 0
    for r in rows:
        c = sample_config(cfg, int(r["sample"]))
        assert float(r["mass"]) == c.plant.mass
        run = lm.run_c(c, cfg.robust.duration)
        bad = ~(np.isfinite(run.x) & np.isfinite(run.xdot) & np.isfinite(run.pressure))
        if bad.any():
            diverged += 1
            assert r["reason"] == f"diverged at t = {run.t[np.argmax(bad)]:g} s" and r["ok"] == "false"
        else:
            assert not r["reason"].startswith("diverged")
    assert 0 < diverged < len(rows), "the study should hold diverging and finite runs"
    assert f"{diverged} diverged" in out and f"wrote {out_dir}" in out
    summary = (out_dir / "summary.md").read_text()
    assert "diverged at t = " in summary and "nan" not in summary.split("## ESO-STC")[1].split("Worst")[0]
    for name in ("hist_error_b_settled.png", "error_b_vs_parameters.png", "worst_eso-stc.png"):
        assert (out_dir / name).stat().st_size > 0
