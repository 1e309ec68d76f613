"""The tuning build of ``esostc tune`` (host_sim/studies/tuning_build.py): the generated C with its
numbers as run-time coefficients, one compile per study, bit-identical to the folded build."""
from __future__ import annotations

import dataclasses
import re
import tomllib

import numpy as np
import pytest

from codegen.config import load_config, parse_config
from codegen.discretize import discretize
from codegen.formats.float32 import literal
from codegen.pipeline import render_full, with_target
from host_sim.studies.robust import run_chunk
from host_sim.studies.tune import revalidated, tune_config
from host_sim.studies.tune_space import candidate_gains, search_space, with_gains
from host_sim.studies.tune_text import summary_lines, tuned_text
from host_sim.studies.tuning_build import (
    TuningMismatch,
    run_samples,
    same_metrics,
    tunable,
    tuning_module,
    tuning_source,
)

from helpers import PAPER, paper_text_without_envelope

KIND = "eso-stc"


def _short(text: str) -> str:
    """examples/paper.toml with 4.5 s robust runs (one reference period and half a second)."""
    out = text.replace("duration = 8.0             # s per run", "duration = 4.5             # s per run")
    assert "duration = 4.5" in out
    return out


def _config(text: str):
    return parse_config(tomllib.loads(text), source="small.toml")


def _gain_sets(cfg, n: int, seed: int = 5):
    """The starting config and ``n`` candidates drawn in the default search space."""
    variables = search_space(cfg)
    rng = np.random.default_rng(seed)
    return [cfg] + [revalidated(with_gains(cfg, candidate_gains(variables, rng.random(len(variables)))[1]))
                    for _ in range(n)]


def test_source_is_the_same_for_any_gains_and_its_coefficients_are_the_literals():
    cfg = load_config(PAPER)
    sources = []
    for c in _gain_sets(cfg, 2):
        law = discretize(c, KIND)
        src, values = tuning_source(law, c)
        sources.append(src)
        assert values.dtype == np.float32 and len(values) > 10
        assert f"float coefficients[{len(values)}];" in src.header
        assert f"void {law.prefix}_set_coefficients({law.prefix}_state_t *st, const float *c);" in src.header
        assert f"st->coefficients[{len(values) - 1}]" in src.source
        # no number of the step is a literal any more, e.g. c1 (the sliding slope) of this candidate
        assert literal(c.controller.c1) not in src.source.split("_step(")[1]
        # each coefficient put back as its literal gives the folded build's step, character for character
        folded = next(f.text for f in render_full(c, KIND).files if f.name.endswith(".c"))
        step = re.sub(r"st->coefficients\[(\d+)\]", lambda m: literal(float(values[int(m.group(1))])),
                      src.source.split(f"{law.prefix}_step(")[1])
        assert step == folded.split(f"{law.prefix}_step(")[1]
    assert len({s.key for s in sources}) == 1
    assert sources[0].source == sources[1].source and sources[0].header == sources[2].header


def test_only_float32_has_a_tuning_build():
    cfg = load_config(PAPER)
    assert tunable(cfg)
    assert tunable(with_target(cfg, "cortex-m4f"))
    assert not tunable(with_target(cfg, "cortex-m0plus"))     # fixed point: Q formats follow the gains


def test_same_metrics_is_bit_for_bit():
    a = np.array([[1.0, np.nan, 3.0, 4.0, 5.0], [6.0, 7.0, 8.0, 9.0, 10.0]])
    same_metrics(1, {"k1": 2.0}, a, a.copy())                  # NaN where NaN: the same
    b = a.copy()
    b[1, 3] = np.nextafter(b[1, 3], np.inf)                    # one unit in the last place
    with pytest.raises(TuningMismatch, match=r"candidate 7 \(k1 = 2\): sample 1 error_b_settled .* generator bug"):
        same_metrics(7, {"k1": 2.0}, a, b)
    with pytest.raises(TuningMismatch, match="did not run"):
        same_metrics(7, {"k1": 2.0}, a, None, "refused")


@pytest.mark.cc
def test_tuning_build_metrics_equal_the_folded_builds(cache_env):
    """Three gain sets, four plants each: the tuning build (one compile) and each folded build give
    the same metrics, bit for bit."""
    cfg = _config(_short(paper_text_without_envelope()))
    keys = set()
    for c in _gain_sets(cfg, 2, seed=11):
        law = discretize(c, KIND)
        src, values = tuning_source(law, c)
        keys.add(src.key)
        lm = tuning_module(src, law, c)
        got_values, tuned = run_samples(lm, c, 0, 4, 3, 4.5, lm.coefficients(values))
        _, folded_values, folded, _ = run_chunk(c, KIND, 0, 4, 3, 4.5)
        assert np.array_equal(got_values, folded_values)
        assert np.isfinite(tuned).all()
        assert tuned.tobytes() == folded.tobytes()
    assert len(keys) == 1


@pytest.mark.cc
@pytest.mark.dask
@pytest.mark.slow
def test_tune_writes_the_same_config_as_with_a_compile_per_candidate(cache_env):
    """The smallest tune, on one worker, in the tuning build and with a compile per candidate: the same
    evaluations and the same TUNED.toml; the folded build checked the best and three others."""
    head, _, _ = _short(paper_text_without_envelope()).partition("\n[tune]\n")
    text = head + "\n[tune]\nbudget = 10\nsamples = 4\nseed = 1\n"
    cfg = _config(text)
    fast = tune_config(cfg, workers=1)
    slow = tune_config(cfg, workers=1, tuning_build=False)
    assert fast.tuning and not slow.tuning
    assert len(fast.builds) == 1 and not slow.builds
    assert fast.checked[0] == fast.best.index and len(fast.checked) == 4
    assert [(e.index, e.objective, e.status) for e in fast.evaluations] == \
        [(e.index, e.objective, e.status) for e in slow.evaluations]
    assert tuned_text(fast, text, "small.toml") == tuned_text(slow, text, "small.toml")
    assert dataclasses.replace(fast.config, source="") == dataclasses.replace(slow.config, source="")


@pytest.mark.cc
@pytest.mark.dask
@pytest.mark.slow
def test_fixed_point_tune_compiles_each_candidate(cache_env):
    """A fixed-point law has no tuning build (its Q formats follow the gains): each candidate's C is
    built as it ships, and the printout says so."""
    head, _, _ = _short(paper_text_without_envelope()).partition("\n[tune]\n")
    cfg = with_target(_config(head + "\n[tune]\nbudget = 3\nsamples = 2\nseed = 3\n"), "cortex-m0plus")
    result = tune_config(cfg, workers=1)
    assert not result.tuning and not result.builds and not result.checked
    assert len(result.evaluations) == 3 and all(e.metrics is not None for e in result.evaluations)
    assert "builds: each candidate's C compiled (fixed point" in "\n".join(summary_lines(result))
