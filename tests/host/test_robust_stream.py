"""The robust engine of issue 23: the metrics-only C loop (``LoopModule.run_metrics``) against the traced
run, and the study streamed into its output (``host_sim/studies/robust_stream.py``): a study SIGKILLed
halfway and resumed with ``--resume`` writes the runs.csv an uninterrupted one writes, byte for byte;
a resume that does not match is refused with one line, exit 2, nothing written.

Real processes throughout: ``python -m esostc robust`` on a local Dask cluster, killed as a process
group (the command and its workers) once rows appeared in the stage's runs.csv.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest

from codegen.config import parse_config
from codegen.errors import UsageError
from host_sim.studies.robust import (
    METRICS,
    TASKS_MAX,
    chunk_size,
    loop_module,
    run_metrics,
    run_robust,
    sample_config,
)
from host_sim.studies.robust_stream import STUDY, read_prefix, study_identity
from host_sim.studies.robust_text import runs_csv

from helpers import ROOT, paper_text_without_envelope, run_cli, write_config

pytestmark = [pytest.mark.cc, pytest.mark.dask]


@pytest.fixture(autouse=True)
def _cache(cache_env):
    yield


def _cfg(text: str):
    return parse_config(tomllib.loads(text), source="cfg.toml")


@pytest.mark.parametrize("kind", ["eso-stc", "stc", "pid"])
def test_metrics_only_loop_equals_the_traced_run(kind):
    """The five metrics bit for bit (numpy's pairwise sums reproduced in the loop), and when it diverged."""
    cfg = _cfg(paper_text_without_envelope())
    lm = loop_module(cfg, kind)
    for i in range(4):
        c = sample_config(cfg, i)
        for duration in (8.0, 4.5, 1.0):        # 1 s: shorter than the 4 s reference period, nothing settled
            run = lm.run_c(c, duration)
            metrics, diverged_at = lm.run_metrics(c, duration)
            want = run_metrics(c, run)
            assert metrics.tobytes() == want.tobytes(), (i, duration, metrics, want)
            assert diverged_at == run.diverged_at
    assert np.isnan(metrics[2:4]).all()


def test_metrics_only_loop_of_a_diverging_plant():
    """A 5 g moving mass behind a 10 ms valve lag, one RK4 step a period: stiffer than the step holds. The
    time of the first non-finite state, NaN errors."""
    data = tomllib.loads(paper_text_without_envelope())
    data["plant"].update(mass=0.005, load=0.0, valve_tau=0.01, substeps=1)
    cfg = parse_config(data, source="cfg.toml")
    lm = loop_module(cfg, "eso-stc")
    run = lm.run_c(cfg, 8.0)
    metrics, diverged_at = lm.run_metrics(cfg, 8.0)
    assert run.diverged_at is not None and diverged_at == run.diverged_at
    want = run_metrics(cfg, run)
    assert np.array_equal(metrics, want, equal_nan=True) and np.isnan(metrics[0])


# ------------------------------------------------------------------------------------------
# streamed studies, killed and resumed

SAMPLES = 640          # ten tasks of 64 runs on one worker: seconds of work, long enough to kill halfway


def _env(cache_env) -> dict:
    return dict(os.environ, PYTHONPATH=str(ROOT), ESOSTC_CACHE=str(cache_env), PYTHONUNBUFFERED="1")


def _robust(cwd, cache_env, *argv: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "esostc", "robust", *argv], cwd=cwd, env=_env(cache_env),
                          capture_output=True, text=True, timeout=timeout)


def _stage_runs(out) -> list:
    return sorted(out.parent.glob(f".{out.name}.esostc-stage-*/{out.name}/runs.csv"))


def _kill_halfway(cfg_file, out, cache_env, *argv: str) -> bytes:
    """Start the study, SIGKILL it (command and workers) once a few tasks' rows are in; its stage's runs.csv."""
    p = subprocess.Popen([sys.executable, "-m", "esostc", "robust", "--config", str(cfg_file), "--workers", "1",
                          "--out", str(out), "--quiet", *argv], cwd=out.parent, env=_env(cache_env),
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        t0 = time.monotonic()
        while True:
            assert p.poll() is None, p.stderr.read().decode() if p.stderr else p.returncode
            assert time.monotonic() - t0 < 240, "no rows within 240 s"
            found = _stage_runs(out)
            if found and found[0].read_bytes().count(b"\n") > 2 * 64:
                break
            time.sleep(0.05)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        p.wait()
    found = _stage_runs(out)
    assert len(found) == 1 and not out.exists()
    return found[0].read_bytes()


@pytest.mark.slow
def test_a_killed_study_resumed_writes_the_uninterrupted_runs_csv(tmp_path, cache_env):
    cfg_file = write_config(tmp_path, paper_text_without_envelope())
    whole = tmp_path / "whole"
    r = _robust(tmp_path, cache_env, "--config", str(cfg_file), "--samples", str(SAMPLES), "--workers", "1",
                "--out", str(whole), "--quiet")
    assert r.returncode in (0, 1), r.stderr
    expected = (whole / "runs.csv").read_bytes()
    assert expected.count(b"\n") == 1 + SAMPLES

    out = tmp_path / "study"
    partial = _kill_halfway(cfg_file, out, cache_env, "--samples", str(SAMPLES))
    rows = partial.count(b"\n")
    assert 2 * 64 < rows < 1 + SAMPLES, rows
    assert expected.startswith(partial[:partial.rindex(b"\n") + 1])     # a valid prefix of complete rows

    # refusals: one line, exit 2, nothing written, the killed study's stage left as it was
    for argv, words in ((("--samples", str(SAMPLES + 1)), "sample count"), (("--samples", str(SAMPLES), "--seed", "3"),
                                                                              "seed"),
                        (("--samples", str(SAMPLES), "--controller", "pid"), "controllers")):
        r = _robust(tmp_path, cache_env, "--config", str(cfg_file), "--workers", "1", "--out", str(out), "--quiet",
                    "--resume", *argv)
        assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and words in r.stderr, (argv, r.stderr)
        assert r.stdout == "" and not out.exists() and _stage_runs(out)[0].read_bytes() == partial
    other_text, n = re.subn(r"^error_a_max = 0\.001 ", "error_a_max = 0.0011 ", paper_text_without_envelope(), count=1,
                            flags=re.M)
    assert n == 1
    other = write_config(tmp_path, other_text, "other.toml")
    r = _robust(tmp_path, cache_env, "--config", str(other), "--samples", str(SAMPLES), "--workers", "1",
                "--out", str(out), "--quiet", "--resume")
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and "another config" in r.stderr, r.stderr
    assert not out.exists() and _stage_runs(out)[0].read_bytes() == partial

    r = _robust(tmp_path, cache_env, "--config", str(cfg_file), "--samples", str(SAMPLES), "--workers", "1",
                "--out", str(out), "--resume")
    assert r.returncode in (0, 1), r.stderr
    assert (out / "runs.csv").read_bytes() == expected
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in whole.iterdir())
    assert (out / "summary.md").read_bytes() == (whole / "summary.md").read_bytes()
    assert _stage_runs(out) == []                      # the killed study's stage is gone
    assert re.search(r"runs/s", r.stderr) and f"{SAMPLES}/{SAMPLES} runs" in r.stderr   # progress: rate


def test_resume_without_an_interrupted_study_is_refused(tmp_path, capsys):
    cfg_file = write_config(tmp_path, paper_text_without_envelope())
    out = tmp_path / "study"
    rc, stdout, err = run_cli(capsys, "robust", "--config", str(cfg_file), "--samples", "3", "--workers", "1",
                              "--out", str(out), "--quiet", "--resume")
    assert rc == 2 and len(err.splitlines()) == 1 and "no interrupted study" in err and stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cfg.toml"]
    rc, stdout, err = run_cli(capsys, "robust", "--config", str(cfg_file), "--samples", "3", "--resume")
    assert rc == 2 and len(err.splitlines()) == 1 and "--out" in err


def test_metrics_columns_are_the_robust_metrics():
    assert METRICS == ("error_a", "error_b", "error_a_settled", "error_b_settled", "command_rate_rms")


def _small_cfg():
    data = tomllib.loads(paper_text_without_envelope())
    data["reference"]["frequency"] = 2.0
    data["robust"].update(samples=8, seed=7, duration=1.0)
    return parse_config(data, source="small.toml")


@pytest.mark.slow
def test_a_row_cut_by_the_kill_is_dropped_and_a_foreign_row_refused(tmp_path):
    cfg = _small_cfg()
    result = run_robust(cfg, ("eso-stc", "pid"), workers=1, progress=False)
    text = runs_csv(result).encode()
    lines = text.splitlines(keepends=True)
    stage = tmp_path / "stage"
    stage.mkdir()
    (stage / STUDY).write_text(json.dumps(study_identity(cfg, result.kinds, 8, 7)))
    (stage / "runs.csv").write_bytes(b"".join(lines[:11]) + lines[11][:20])      # 8 eso-stc rows, 2 pid, a cut one
    prefix = read_prefix(stage, cfg, result.kinds, 8, 7)
    assert prefix.rows == 10 and prefix.size == len(b"".join(lines[:11]))
    assert prefix.resumed["eso-stc"][0].tobytes() == result.metrics["eso-stc"].tobytes()
    assert prefix.resumed["pid"][0].tobytes() == result.metrics["pid"][:2].tobytes()
    (stage / "runs.csv").write_bytes(b"".join(lines[:3]) + lines[4])              # sample 2 missing
    with pytest.raises(UsageError, match="row 3 .* is not run 2 of eso-stc"):
        read_prefix(stage, cfg, result.kinds, 8, 7)
    with pytest.raises(UsageError, match="another sample count"):
        read_prefix(stage, cfg, result.kinds, 9, 7)


def test_a_large_study_makes_at_most_tasks_max_tasks():
    for runs, workers in ((10 ** 5, 2), (3 * 10 ** 5, 1), (4096, 1), (16, 2)):
        size = chunk_size(runs, workers)
        assert -(-runs // size) <= TASKS_MAX
    assert chunk_size(4096, 1) == 64 and chunk_size(10 ** 5, 2) == -(-10 ** 5 // TASKS_MAX)
