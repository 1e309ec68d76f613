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
from host_sim.studies.tune import Evaluation, row_rate_limits, score, tune_config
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
    limits = ((2e-3, 2e-3, 2e-3, 8.0), (5e-4, 5e-4, 5e-4, 8.0))      # (p10, p50, p95, command rate) per case
    ok = Evaluation(1, {}, {}, cfg, metrics_rows([ref, [2e-3] * 4, [4e-4] * 4]))
    score(ok, cfg, rate_max=10.0, case_max=limits)
    assert ok.status == "feasible" and ok.objective == pytest.approx(1e-4)
    assert ok.case_p95 == (2e-3, 4e-4) and ok.case_stats[1] == (4e-4, 4e-4, 4e-4, 5.0)
    bad = Evaluation(2, {}, {}, cfg, metrics_rows([ref, [1e-3] * 4, [6e-4] * 4]))
    score(bad, cfg, rate_max=10.0, case_max=limits)
    assert bad.status == "constraint" and "load-step" in bad.reason and "sine-1hz" not in bad.reason
    # p10, p50 and p95 of the case are all 6e-4 against 5e-4
    assert bad.objective == pytest.approx(1.0 + 3 * (6e-4 / 5e-4 - 1.0))
    # the median worse while the p95 is not (a few samples hide a regression from the p95): a miss too
    median = Evaluation(3, {}, {}, cfg, metrics_rows([ref, [1e-3] * 4, [6e-4, 6e-4, 6e-4, 4e-4]]))
    score(median, cfg, rate_max=10.0, case_max=((2e-3, 2e-3, 2e-3, 8.0), (5e-4, 5e-4, 7e-4, 8.0)))
    assert median.status == "constraint" and "load-step: p50" in median.reason
    # a case's own command rate over its limit
    noisy = Evaluation(4, {}, {}, cfg, metrics_rows([ref, [1e-3] * 4, [4e-4] * 4]))
    score(noisy, cfg, rate_max=10.0, case_max=((2e-3, 2e-3, 2e-3, 4.0), (5e-4, 5e-4, 5e-4, 8.0)))
    assert noisy.status == "constraint" and "sine-1hz: command rate" in noisy.reason



def test_no_run_may_pay_for_the_others_command_rate():
    """The default rate limit holds on every run too: 1.5x the starting gains' rate on that plant and motion,
    however low the RMS over the runs."""
    cfg = parse_config(tomllib.loads(small_text()))
    start = Evaluation(0, {}, {}, cfg, metrics_rows([[1e-4] * 4, [4e-4] * 4, [4e-4] * 4]))
    limits = row_rate_limits(start)
    assert np.array_equal(limits, np.full(12, 1.5 * 5.0))
    rate = METRICS.index("command_rate_rms")
    even = Evaluation(1, {}, {}, cfg, metrics_rows([[1e-4] * 4, [4e-4] * 4, [4e-4] * 4]))
    even.metrics[:, rate] = 7.4                        # every run 1.48x its start's
    score(even, cfg, rate_max=10.0, row_rate_max=limits)
    assert even.status == "feasible"
    one = Evaluation(2, {}, {}, cfg, metrics_rows([[1e-4] * 4, [4e-4] * 4, [4e-4] * 4]))
    one.metrics[:, rate] = 1.0
    one.metrics[9, rate] = 8.0                         # one run 1.6x its start's: the RMS is far below 10
    score(one, cfg, rate_max=10.0, row_rate_max=limits)
    assert one.rate < 10.0 and one.status == "constraint"
    assert "command rate on one run 1.6x the starting gains' there (> 1.5x)" in one.reason
    assert one.objective == pytest.approx(1.0 + (8.0 / 7.5 - 1.0))
    # a run the start did not finish (no rate) holds the candidate to nothing there
    start.metrics[9, rate] = np.nan
    score(one, cfg, rate_max=10.0, row_rate_max=row_rate_limits(start))
    assert one.status == "feasible"

def test_tune_keeps_every_case_within_the_starting_gains(tmp_path, capsys):
    path = write_config(tmp_path, small_text(), "env.toml")
    cfg = load_config(path)
    result = tune_config(cfg, workers=2)
    start = result.start
    assert len(start.case_stats) == 2 and len(start.metrics) == 3 * 4
    assert [m[:-1] for m in result.case_max] == [c[:-1] for c in start.case_stats]     # max_regression 0
    assert [m[-1] for m in result.case_max] == pytest.approx([1.5 * c[-1] for c in start.case_stats])
    for ev in result.evaluations:
        if ev.status == "feasible":
            assert all(f <= lim for got, lims in zip(ev.case_stats, result.case_max) for f, lim in zip(got, lims))
    best = result.best
    assert best.status == "feasible"
    text = "\n".join(summary_lines(result))
    assert "p10/p50/p95 settled Error_b @ load-step" in text and "[envelope] cases" in text
    out = tmp_path / "tuned.toml"
    rc, _, err = run_cli(capsys, "tune", "--config", path, "--out", out, "--workers", "2", "--quiet")
    assert rc == 0, err
    assert load_config(out).envelope == cfg.envelope          # the tuned config keeps the envelope
