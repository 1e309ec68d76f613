"""Ctrl-C and SIGTERM keep what finished (issue 20 item 8): ``esostc robust`` writes the runs that
finished, marked PARTIAL, and exits 130; ``esostc tune`` treats SIGTERM as Ctrl-C (the best so far
written) and a second interrupt while it shuts down still exits 130 (it ended by SIGINT, -2).

Each test runs the command as its own process group on a local cluster of 127.0.0.1 workers.
"""
from __future__ import annotations

import argparse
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
from esostc.commands import robust as robust_command
from host_sim.studies import robust_output
from host_sim.studies.robust import METRICS, RobustResult, sample_values

from helpers import ROOT, paper_text_without_envelope, write_config

pytestmark = [pytest.mark.cc, pytest.mark.dask, pytest.mark.slow]   # real processes on a local Dask cluster


def _start(argv: list[str], cwd, cache_env) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT), ESOSTC_CACHE=str(cache_env), PYTHONUNBUFFERED="1")
    p = subprocess.Popen([sys.executable, "-m", "esostc", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         env=env, cwd=cwd, start_new_session=True)
    os.set_blocking(p.stdout.fileno(), False)
    os.set_blocking(p.stderr.fileno(), False)
    return p


def _read_until(p: subprocess.Popen, stream: str, ready, limit: float = 120.0) -> str:
    """What ``stream`` says until ``ready(text)`` (the process still running)."""
    text, t0 = b"", time.monotonic()
    while not ready(text.decode(errors="replace")):
        text += getattr(p, stream).read() or b""
        assert p.poll() is None, text.decode(errors="replace")
        assert time.monotonic() - t0 < limit, f"not ready within {limit} s: {text[-500:]!r}"
        time.sleep(0.05)
    return text.decode(errors="replace")


def _stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()


def test_ctrl_c_in_robust_writes_the_runs_that_finished(tmp_path, cache_env):
    cfg = write_config(tmp_path, paper_text_without_envelope())
    out_dir = tmp_path / "study"
    p = _start(["robust", "--config", str(cfg), "--samples", "4096", "--workers", "1", "--out", str(out_dir)],
               tmp_path, cache_env)
    try:
        err = _read_until(p, "stderr", lambda t: any(int(n) >= 64 for n in re.findall(r"(\d+)/4096 runs", t)))
        os.killpg(p.pid, signal.SIGINT)            # as a terminal sends it: the workers ignore it
        out, rest = p.communicate(timeout=120)
    finally:
        _stop(p)
    out, err = out.decode(), err + rest.decode()
    assert p.returncode == 130, out + err
    assert "Traceback" not in out + err and err.rstrip().endswith("esostc: interrupted")
    rows = (out_dir / "runs.csv").read_text().splitlines()
    assert rows[0].startswith("controller,sample,")
    done = len(rows) - 1
    assert 64 <= done < 4096 and done % 64 == 0, done      # whole tasks of 64 runs
    assert [int(r.split(",")[1]) for r in rows[1:]] == sorted(int(r.split(",")[1]) for r in rows[1:])
    summary = (out_dir / "summary.md").read_text()
    assert f"**PARTIAL (interrupted): {done} of 4096 runs finished.**" in summary
    assert f"PARTIAL (interrupted): {done} of 4096 runs finished" in out and f"wrote {out_dir}" in out


def test_sigterm_in_tune_writes_the_best_so_far_and_a_second_interrupt_still_exits_130(tmp_path, cache_env):
    text = paper_text_without_envelope()
    text = text.replace("budget = 240 ", "budget = 400 ").replace("samples = 48 ", "samples = 3 ")
    cfg = write_config(tmp_path, text)
    best = tmp_path / "best.toml"
    p = _start(["tune", "--config", str(cfg), "--out", str(best), "--workers", "1"], tmp_path, cache_env)
    try:
        _read_until(p, "stderr", lambda t: "best p95" in t
                    and max(map(int, re.findall(r"(\d+)/400 evaluations", t))) >= 2)
        os.kill(p.pid, signal.SIGTERM)             # to the command only, as `kill PID` or a batch system
        out = _read_until(p, "stdout", lambda t: "wrote " in t)
        os.kill(p.pid, signal.SIGINT)              # impatient: again, while the cluster closes
        rest, err = p.communicate(timeout=120)
    finally:
        _stop(p)
    out, err = out + rest.decode(), err.decode()
    assert p.returncode == 130, out + err
    assert "Traceback" not in out + err
    head = best.read_text().partition("\n\n")[0]
    k = int(head.split("INTERRUPTED after ", 1)[1].split(" ", 1)[0])
    assert 2 <= k < 400 and f"wrote {best}: the best so far (INTERRUPTED after {k} of 400 evaluations)" in out
    parse_config(tomllib.loads(best.read_text()))


def test_ctrl_c_while_the_figures_are_drawn_writes_the_runs_without_them(tmp_path, monkeypatch, capsys):
    """Every run finished, then Ctrl-C in the figures (seconds of matplotlib): runs.csv and summary.md,
    marked PARTIAL, are written all the same (once: nothing), and the interrupt goes on (exit 130)."""
    cfg = parse_config(tomllib.loads(paper_text_without_envelope()), source="cfg.toml")
    n, keys = 3, cfg.uncertainty.keys
    values = np.array([sample_values(cfg, i)[0] for i in range(n)])
    metrics = np.full((n, len(METRICS)), 1e-4)
    result = RobustResult(cfg, ("eso-stc",), keys, 0, 8.0, values, np.arange(n, dtype=np.uint64),
                          {"eso-stc": metrics}, {"eso-stc": np.ones(n, dtype=bool)}, 1, None)

    def interrupted(result):
        raise KeyboardInterrupt

    monkeypatch.setattr(robust_output, "_figures", interrupted)
    out_dir = tmp_path / "study"
    args = argparse.Namespace(out=str(out_dir), force=False)
    with pytest.raises(KeyboardInterrupt):
        robust_command._report(result, args)
    assert sorted(p.name for p in out_dir.iterdir() if not p.name.startswith(".")) == ["runs.csv", "summary.md"]
    assert len((out_dir / "runs.csv").read_text().splitlines()) == 1 + n
    assert "**PARTIAL (interrupted while the figures were drawn): 3 of 3 runs finished.**" in \
        (out_dir / "summary.md").read_text()
    assert "(PARTIAL: interrupted while the figures were drawn)" in capsys.readouterr().out
