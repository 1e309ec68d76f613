"""esostc.experiment and esostc.identify return data as the other API entries do, check their
arguments by the CLI's rules, and agree with the commands (issue 22 follow-up, item 2)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import esostc
from host_sim.identify.log import BenchLog, write_log
from host_sim.identify.response import simulate_measured
from host_sim.loop.plant import static_equilibrium

from helpers import PAPER, tree_digest

pytestmark = [pytest.mark.cc]     # both run the project's C plant (a cffi module)


@pytest.fixture(scope="module")
def cfg():
    return esostc.load_config(PAPER)


@pytest.fixture(scope="module")
def valve_log(tmp_path_factory, cfg, cache_env):
    """A 3 s staircase log of the paper's muscle behind a 12 ms valve lag (3 um sensor noise)."""
    dt = cfg.controller.sample_time
    plant = dataclasses.replace(cfg.plant, valve_tau=0.012, sensor_noise=3e-6, seed=5)
    t = np.arange(int(round(3.0 / dt))) * dt
    levels = np.random.default_rng(5).uniform(0.5, 5.5, size=12)
    u = levels[(t / 0.3).astype(int)]
    u[: int(0.3 / dt)] = 2.0
    _, y = simulate_measured(plant, dt, u, static_equilibrium(plant, float(u[0])))
    path = tmp_path_factory.mktemp("logs") / "valve.csv"
    write_log(path, BenchLog(t, u, y, None, None, ""), ["simulated open loop, 12 ms valve"])
    return path


def test_identify_returns_the_estimates_and_the_fit(cfg, valve_log):
    messages: list[str] = []
    ident = esostc.identify(cfg, valve_log, free="valve_tau", stage=messages.append)
    (estimate,) = ident.estimates
    assert estimate.key == "valve_tau" and estimate.low <= 0.012 <= estimate.high
    assert ident.plant.valve_tau == pytest.approx(estimate.value)
    assert ident.validation is None and len(ident.fits) == 1 and ident.fits[0].fit >= 95.0
    assert messages                                     # the stages went to the callback, not to stderr


def test_identify_resamples_a_log_at_another_period_on_request(cfg, valve_log, tmp_path):
    """The staircase log thinned to 2 ms: refused as --log is, identified once resample=True."""
    lines = valve_log.read_text(encoding="utf-8").splitlines()
    rows = [ln for ln in lines if not ln.startswith("#")]
    slow = tmp_path / "slow.csv"
    slow.write_text("\n".join([rows[0], *rows[1::2]]) + "\n", encoding="utf-8")
    with pytest.raises(esostc.ConfigError) as info:
        esostc.identify(cfg, slow, free="valve_tau")
    assert info.value.field == "logs" and "--resample" in str(info.value)
    ident = esostc.identify(cfg, slow, free="valve_tau", resample=True)
    assert ident.estimates[0].value == pytest.approx(0.012, rel=0.05) and ident.fits[0].fit >= 95.0


@pytest.mark.parametrize("call, field", [
    (lambda c, log: esostc.identify(c, [], free="valve_tau"), "logs"),
    (lambda c, log: esostc.identify(c, 42), "logs"),
    (lambda c, log: esostc.identify(c, log, free="gain"), "free"),
    (lambda c, log: esostc.identify(c, log, free=3), "free"),
    (lambda c, log: esostc.identify(c, log, stage="loud"), "stage"),
    (lambda c, log: esostc.identify(c, log, resample="yes"), "resample"),
    (lambda c, log: esostc.identify(c, log.with_name("missing.csv")), "logs"),
    (lambda c, log: esostc.experiment(c, kind="sweep"), "kind"),
    (lambda c, log: esostc.experiment(c, duration=1.0), "duration"),
    (lambda c, log: esostc.experiment(c, seed=-1), "seed"),
    (lambda c, log: esostc.experiment(c, seed=True), "seed"),
    (lambda c, log: esostc.experiment(c, force="yes"), "force"),
])
def test_bad_arguments_are_refused_by_name(cfg, valve_log, call, field):
    with pytest.raises(esostc.ConfigError) as info:
        call(cfg, valve_log)
    assert info.value.field == field, str(info.value)


def test_experiment_returns_the_program_and_writes_only_when_asked(cfg, tmp_path, cache_env):
    designed = esostc.experiment(cfg, kind="steps", duration=2.0, seed=3)
    program, ident = designed.program, designed.identifiability
    assert program.kind == "steps" and program.t.size == round(2.0 / cfg.controller.sample_time)
    lo, hi = program.span
    assert cfg.controller.u_min <= lo < hi <= cfg.controller.u_max
    assert len(ident.keys) == len(ident.std) and all(s > 0.0 for s in ident.std)
    assert list(tmp_path.iterdir()) == []
    out = tmp_path / "exp"
    esostc.experiment(cfg, kind="steps", duration=2.0, seed=3, out=out)
    assert {"experiment.csv", "README.md", "identifiability.md"} <= set(tree_digest(out))
