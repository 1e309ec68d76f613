"""The super-twisting condition k2 > |rho'| (issue 24), measured on the closed loop: rho = c1 (x2 - x2_hat)
is the perturbation of the sliding dynamics the generated law leaves (checked against s' + k1 |s|^(1/2) sgn s
+ v of the same run), a force step's figure scales with the step, and tune reports the condition for the
starting and the tuned gains and, with [tune] rho_margin, imposes it.
"""
from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest

from codegen.config import ConfigError, load_config, parse_config
from host_sim.loop.excitation import excitation
from host_sim.studies.robust import METRICS, loop_module
from host_sim.studies.super_twisting import PerturbationRates, perturbation_rate, perturbation_rates
from host_sim.studies.tune import Evaluation, score, tune_config
from host_sim.studies.tune_text import header_lines, summary_lines, twisting_line

from helpers import PAPER, paper_text, paper_text_without_envelope, write_config

pytestmark = [pytest.mark.cc]

CASES = """
[[envelope.case]]
name = "step-20"
force = "step"
force_amplitude = -20.0
force_at = 5.0

[[envelope.case]]
name = "step-60"
force = "step"
force_amplitude = -60.0
force_at = 5.0
"""


@pytest.fixture(autouse=True)
def _cache(cache_env):
    yield


def test_rho_is_what_the_sliding_dynamics_leave():
    """rho = c1 (x2 - x2_hat) is the continuous-time perturbation of s' = -k1 |s|^(1/2) sgn s - v + rho. The
    discrete loop's, (s[k+1] - s[k]) / T + k1 |s|^(1/2) sgn(s) + v from the C's own s and v (its sample-to-sample
    dither of the discrete sign averaged out over 10 ms), follows it and tends to it as T shrinks: a least-
    squares gain of about 1 + 0.7 T / 1 ms (the observer's discretisation)."""
    gains = []
    for T in (1e-3, 5e-4, 2e-4):
        cfg = load_config(PAPER).with_changes(controller={"sample_time": T})
        c = cfg.controller
        run = loop_module(cfg, "eso-stc").run_c(cfg, 8.0)
        ex = excitation(cfg, 8.0)
        s = c.c1 * (run.y - run.r) + run.states["x2_hat"] - ex.r_dot
        left = (np.diff(s) / T + c.k1 * np.sqrt(np.abs(s[:-1])) * np.sign(s[:-1])
                + c.g0 * run.states["v_bar"][:-1])
        rho = c.c1 * (run.xdot - run.states["x2_hat"])[:-1]
        k = np.ones(int(round(0.01 / T))) / round(0.01 / T)
        a, b = (np.convolve(v, k, mode="valid")[ex.settled_from:] for v in (left, rho))
        assert np.corrcoef(a, b)[0, 1] > 0.99
        gains.append(float(np.dot(a, b) / np.dot(b, b)))
    assert gains[0] > gains[1] > gains[2] and 1.0 < gains[2] < 1.2 and gains[0] < 2.0


def test_a_force_steps_figure_scales_with_the_step():
    """The observer's error is linear in the disturbance: a 60 N step's |rho'| is three times a 20 N one's."""
    cfg = parse_config(tomllib.loads(paper_text_without_envelope() + CASES))
    lm = loop_module(cfg, "eso-stc")
    r20, r60 = (perturbation_rate(lm, cfg, 8.0, case=case) for case in cfg.envelope.cases)
    assert r60 / r20 == pytest.approx(3.0, rel=0.02)
    rates = perturbation_rates(lm, cfg, 8.0)
    assert rates.columns == ("reference", "step-20", "step-60") and rates.largest == ("step-60", r60)
    # the [reference]'s figure is far below: the paper's sine is a slow motion
    assert rates.rates[0] < 0.1 * r60


def test_the_measurement_runs_without_sensor_noise():
    cfg = parse_config(tomllib.loads(paper_text_without_envelope()))
    noisy = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, sensor_noise=5e-6))
    lm = loop_module(cfg, "eso-stc")
    assert perturbation_rate(lm, noisy, 8.0) == perturbation_rate(lm, cfg, 8.0)


def test_rho_margin_makes_a_low_k2_a_constraint_naming_the_column():
    text = paper_text_without_envelope().replace("rho_margin = 1.0 ", "rho_margin = 1.5 ")
    cfg = parse_config(tomllib.loads(text))
    assert cfg.tune.rho_margin == 1.5 and cfg.controller.k2 == 193.6
    rows = np.full((4, len(METRICS)), 1e-5)
    low = Evaluation(1, {}, {}, cfg, rows.copy())
    low.rho = PerturbationRates(("reference",), (150.0,))           # 1.5 x 150 = 225 > 193.6
    score(low, cfg, rate_max=10.0, rho_held=("reference",))
    assert low.status == "constraint" and "k2 193.6 < 1.5 x |rho'| 150 m/s^3 (reference)" in low.reason
    assert low.objective == pytest.approx(1.0 + (225.0 / 193.6 - 1.0))
    high = Evaluation(2, {}, {}, cfg, rows.copy())
    high.rho = PerturbationRates(("reference",), (100.0,))          # 150 <= 193.6
    score(high, cfg, rate_max=10.0, rho_held=("reference",))
    assert high.status == "feasible"
    # a column the starting gains do not hold is not imposed
    score(low, cfg, rate_max=10.0, rho_held=())
    assert low.status == "feasible"
    assert parse_config(tomllib.loads(paper_text())).tune.rho_margin == 1.0          # the default
    with pytest.raises(ConfigError) as exc:
        parse_config(tomllib.loads(paper_text().replace("rho_margin = 1.0 ", "rho_margin = -1.0 ")))
    assert exc.value.field == "tune.rho_margin"


@pytest.mark.dask
@pytest.mark.slow
def test_tune_imposes_the_condition_where_the_start_meets_it(tmp_path):
    """A small tune over the [reference], a 1 Hz sine and a 60 N force step: the starting gains' figures are
    those of the folded build run directly (the tuning build's traced runs equal it bit for bit); the
    condition is imposed on the sines, where the paper's gains meet it, and not on the step; every feasible
    candidate meets it there, by its own measured |rho'|; at rho_margin 0 it is only reported."""
    base = paper_text_without_envelope().replace("duration = 8.0             # s per run",
                                                 "duration = 4.5             # s per run")
    head, _, _ = base.partition("\n[tune]\n")
    cases = ('[[envelope.case]]\nname = "sine-1hz"\nfrequency = 1.0\n'
             '[[envelope.case]]\nname = "step-60"\nforce = "step"\nforce_amplitude = -60.0\nforce_at = 4.2\n')
    cfg = load_config(write_config(tmp_path, head + "\n[tune]\nbudget = 12\nsamples = 3\nseed = 3\n" + cases))
    assert cfg.tune.rho_margin == 1.0
    result = tune_config(cfg, workers=1)
    direct = perturbation_rates(loop_module(cfg, "eso-stc"), cfg, 4.5)
    assert result.start.rho == direct
    assert result.rho_held_names == ("reference", "sine-1hz")
    assert direct.rates[2] > cfg.controller.k2 >= max(direct.rates[:2])
    line = twisting_line(result)
    assert "imposed on reference, sine-1hz, where the starting gains meet it; not on step-60" in line
    assert line in summary_lines(result) and line in header_lines(result, "cfg.toml")
    simulated = [ev for ev in result.evaluations if ev.metrics is not None and ev.index > 0]
    assert simulated and all(ev.rho is not None for ev in simulated)
    for ev in simulated:
        held = dict(zip(ev.rho.columns, ev.rho.rates))
        assert set(held) >= {"reference", "sine-1hz"}
        meets = all(ev.cfg.controller.k2 >= held[c] for c in ("reference", "sine-1hz"))
        assert meets or ev.status != "feasible"
        if not meets:
            assert "|rho'|" in ev.reason
    assert result.best.rho.columns == ("reference", "sine-1hz", "step-60")      # the report's: every column
    quiet = dataclasses.replace(cfg, tune=dataclasses.replace(cfg.tune, rho_margin=0.0))
    result = tune_config(quiet, workers=1)
    assert result.rho_held == () and "reported, not imposed" in twisting_line(result)
    assert all(ev.rho is None for ev in result.evaluations if ev.index not in (0, result.best.index))
