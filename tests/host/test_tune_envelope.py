"""esostc tune over the [envelope] (issue 24): every candidate runs each sample on the [reference] and on
every case; a candidate whose p95 settled Error_b on a case exceeds the starting gains' by more than
[tune] max_regression is a constraint miss, never the result; the tuned config keeps the envelope.
"""
from __future__ import annotations

import tomllib

import numpy as np
import pytest

from codegen.config import load_config, parse_config
from host_sim.studies.robust import METRICS, SETTLED_B
from host_sim.studies.tune import Evaluation, score, tune_config
from host_sim.studies.tune_text import summary_lines

from helpers import paper_text, run_cli, write_config

pytestmark = [pytest.mark.cc, pytest.mark.dask, pytest.mark.slow]

CASES = """
[[envelope.case]]
name = "sine-1hz"
frequency = 1.0

[[envelope.case]]
name = "load-step"
force = "step"
force_amplitude = -60.0
force_at = 3.0
"""


def small_text(tune: str = "budget = 16\nsamples = 4\nseed = 3\n") -> str:
    text = paper_text().replace("duration = 8.0             # s per run", "duration = 4.5             # s per run")
    head, _, _ = text.partition("\n[tune]\n")
    return head + "\n[tune]\n" + tune + CASES


@pytest.fixture(autouse=True)
def _cache(cache_env):
    yield


def metrics_rows(blocks: list[list[float]]) -> np.ndarray:
    """Rows of METRICS with the given settled Error_b per block (the other metrics small and finite)."""
    rows = []
    for block in blocks:
        for eb in block:
            m = np.full(len(METRICS), 1e-5)
            m[SETTLED_B] = eb
            m[METRICS.index("command_rate_rms")] = 5.0
            rows.append(m)
    return np.array(rows)


def test_a_case_worse_than_the_start_is_a_constraint_naming_the_case():
    cfg = parse_config(tomllib.loads(small_text()))
    ref = [1e-4, 1e-4, 1e-4, 1e-4]
    ok = Evaluation(1, {}, {}, cfg, metrics_rows([ref, [2e-3] * 4, [4e-4] * 4]))
    score(ok, cfg, rate_max=10.0, case_max=(2e-3, 5e-4))
    assert ok.status == "feasible" and ok.objective == pytest.approx(1e-4)
    assert ok.case_p95 == (2e-3, 4e-4)
    bad = Evaluation(2, {}, {}, cfg, metrics_rows([ref, [1e-3] * 4, [6e-4] * 4]))
    score(bad, cfg, rate_max=10.0, case_max=(2e-3, 5e-4))
    assert bad.status == "constraint" and "load-step" in bad.reason and "sine-1hz" not in bad.reason
    assert bad.objective == pytest.approx(1.0 + (6e-4 / 5e-4 - 1.0))


def test_tune_keeps_every_case_within_the_starting_gains(tmp_path, capsys):
    path = write_config(tmp_path, small_text(), "env.toml")
    cfg = load_config(path)
    result = tune_config(cfg, workers=2)
    start = result.start
    assert len(start.case_p95) == 2 and len(start.metrics) == 3 * 4
    assert result.case_max == start.case_p95            # max_regression 0
    for ev in result.evaluations:
        if ev.status == "feasible":
            assert all(p <= lim for p, lim in zip(ev.case_p95, result.case_max))
    best = result.best
    assert best.status == "feasible"
    text = "\n".join(summary_lines(result))
    assert "p95 settled Error_b @ load-step" in text and "[envelope] cases" in text
    out = tmp_path / "tuned.toml"
    rc, _, err = run_cli(capsys, "tune", "--config", path, "--out", out, "--workers", "2", "--quiet")
    assert rc == 0, err
    assert load_config(out).envelope == cfg.envelope          # the tuned config keeps the envelope
