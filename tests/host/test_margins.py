"""Margins of the linearised loop (issue 24): the describing functions against their Fourier integrals, the
quasi-linear law against the law's own gains, the sampled plant against the nonlinear plant's small-signal
response, and each margin found two independent ways (the frequency response and the eigenvalues of the
closed loop).
"""
from __future__ import annotations

import csv
import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import quad

from codegen.config import load_config
from codegen.linearise import half_power_gain, linearise, sign_gain
from host_sim.loop.margins import (
    closed_loop_radius,
    controller_margins,
    loop_margins,
    plant_model,
    sample_plant,
)
from host_sim.loop.plant import PmaPlant, static_equilibrium
from host_sim.studies.robust import loop_module

from helpers import PAPER, run_cli

pytestmark = [pytest.mark.cc]


@pytest.fixture(autouse=True)
def _cache(cache_env):
    yield


@pytest.mark.parametrize("amplitude", [1e-4, 3e-3, 0.2])
def test_the_describing_functions_are_the_first_harmonics(amplitude):
    def first_harmonic(f):
        return quad(lambda th: f(amplitude * math.sin(th)) * math.sin(th), 0.0, 2.0 * math.pi, limit=200)[0] / (
            math.pi * amplitude)
    assert sign_gain(amplitude) == pytest.approx(first_harmonic(np.sign), rel=1e-7)
    assert half_power_gain(amplitude) == pytest.approx(
        first_harmonic(lambda s: math.sqrt(abs(s)) * np.sign(s)), rel=1e-7)


def test_the_quasi_linear_law_has_the_laws_gains():
    """At a zero state the ESO-STC's du/dy is -beta2 / g0 - (k1 / g0) N c1 (eq. 23: the observer's innovation
    and the STC's proportional term on s = c1 y + ...), and its integral moves by T k2 / g0 N_sgn c1 per metre;
    the PID's is -kp - kd (1 - a) / T with a = exp(-T / derivative_tau)."""
    cfg = load_config(PAPER)
    c, T, A = cfg.controller, cfg.controller.sample_time, 2e-3
    eso = linearise(loop_module(cfg, "eso-stc").law, A)
    assert eso.D == pytest.approx(-c.beta2 / c.g0 - c.k1 / c.g0 * half_power_gain(A) * c.c1, rel=1e-12)
    v = eso.states.index("v_bar")
    assert eso.B[v, 0] == pytest.approx(T * c.k2 / c.g0 * sign_gain(A) * c.c1, rel=1e-12)
    pid = linearise(loop_module(cfg, "pid").law)
    a = math.exp(-T / cfg.pid.derivative_tau)
    assert pid.D == pytest.approx(-cfg.pid.kp - cfg.pid.kd * (1.0 - a) / T, rel=1e-12)
    with pytest.raises(ValueError):
        linearise(loop_module(cfg, "stc").law)          # super-twisting terms need the amplitude


@pytest.mark.parametrize("tau, delay", [(0.0, 0.0), (0.01, 0.0013), (0.004, 0.002)])
def test_the_sampled_plant_is_the_muscles_small_signal_response(tau, delay):
    """A 1 mbar command step from rest on the muscle (one damping branch, so that it is linear to first order):
    the nonlinear plant's position against the sampled model's step response, within the step's own
    second-order effect."""
    cfg = load_config(PAPER)
    cfg = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, b0d=cfg.plant.b0i, valve_tau=tau,
                                                             delay=delay, sensor_noise=0.0))
    model = plant_model(cfg)
    T = cfg.controller.sample_time
    plant = sample_plant(model, T)
    du, n = 1e-3, 400
    mus = PmaPlant(cfg.plant, T)
    x0 = static_equilibrium(cfg.plant, model.pressure)
    assert x0 == pytest.approx(model.position, abs=1e-12)
    mus.reset(x0=x0, p0=model.pressure)
    xs = np.empty(n)
    for k in range(n):
        xs[k] = mus.x - x0
        mus.step(model.pressure + du)
    state = np.zeros((len(plant.Phi), 1))
    lin = np.empty(n)
    for k in range(n):
        lin[k] = (plant.C @ state).item()
        u_now = du if k - plant.lag >= 0 else 0.0
        u_before = du if k - plant.lag - 1 >= 0 else 0.0
        state = plant.Phi @ state + plant.G0 * u_now + plant.G1 * u_before
    assert np.max(np.abs(xs - lin)) < 2e-3 * np.max(np.abs(lin))
    assert lin[plant.lag] == 0.0 and lin[-1] > 0.0


@pytest.mark.parametrize("kind", ["eso-stc", "stc", "pid"])
def test_each_margin_is_where_the_closed_loop_loses_stability(kind):
    cfg = load_config(PAPER)
    cfg = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, valve_tau=0.005, delay=0.001))
    lm = loop_module(cfg, kind)
    m = controller_margins(lm, cfg, kind, 8.0)
    assert m.stable and m.phase_margin > 0.0
    law = linearise(lm.law, m.amplitude)
    model = plant_model(cfg)
    T = cfg.controller.sample_time
    plant = sample_plant(model, T)
    assert closed_loop_radius(law, plant, 0.99 * m.gain_margin) < 1.0 < closed_loop_radius(
        law, plant, 1.01 * m.gain_margin)
    # the gain margin is 1 / |L| where the loop's phase crosses -180 degrees: the frequency response agrees
    w = np.linspace(1.0, math.pi / T, 50001)
    z = np.exp(1j * w * T)
    loop = -law.response(z) * plant.response(z)
    cross = np.nonzero((np.diff(np.sign(np.imag(loop))) != 0) & (np.real(loop[:-1]) < 0.0))[0]
    nyquist = min(1.0 / abs(loop[i]) for i in cross if 1.0 / abs(loop[i]) > 1.0)
    assert m.gain_margin == pytest.approx(nyquist, rel=1e-3)
    assert loop_margins(kind, law, model, T) == m
    assert closed_loop_radius(law, sample_plant(model, T, 0.98 * m.delay_margin)) < 1.0
    assert closed_loop_radius(law, sample_plant(model, T, 1.02 * m.delay_margin)) > 1.0
    # the continuous-time estimate PM / w_c is close to the sampled loop's delay margin
    assert m.delay_margin == pytest.approx(math.radians(m.phase_margin) / m.crossover, rel=0.1)


@pytest.mark.dask
@pytest.mark.arm
@pytest.mark.frama_c
def test_robust_design_and_report_show_each_controllers_margins(tmp_path, capsys):
    cfg = load_config(PAPER)
    want = {k: controller_margins(loop_module(cfg, k), cfg, k, 8.0) for k in ("eso-stc", "stc", "pid")}
    rc, stdout, err = run_cli(capsys, "robust", "--config", PAPER, "--controller", "all", "--samples", "2",
                              "--workers", "1", "--out", tmp_path / "study", "--quiet")
    rows = list(csv.DictReader((tmp_path / "study" / "runs.csv").open()))
    assert rows and rc == (0 if all(r["ok"] == "true" for r in rows) else 1), err   # 1 iff a run misses its spec
    for kind, label in (("eso-stc", "ESO-STC"), ("stc", "STC"), ("pid", "PID")):
        assert f"{label} linearised loop on the nominal plant: {want[kind].text()}" in stdout.splitlines()
    summary = (tmp_path / "study" / "summary.md").read_text()
    assert "## Linearised loop on the nominal plant" in summary
    assert f"| PID | yes | {want['pid'].gain_margin_db:.3g} | {want['pid'].phase_margin:.3g} |" in summary
    out = tmp_path / "designed.toml"
    rc, stdout, err = run_cli(capsys, "design", "--base", PAPER, "--w-o", "150", "--robust-samples", "0",
                              "--out", out, "--quiet")
    assert rc == 0, err
    designed = load_config(out)
    mine = controller_margins(loop_module(designed, "eso-stc"), designed, "eso-stc", 8.0)
    line = f"linearised loop on [plant]: {mine.text()}"
    assert f"# {line}" in out.read_text()
    rc, rep_out, err = run_cli(capsys, "report", "--config", PAPER, "--out", tmp_path / "rep", "--no-misra",
                         "--no-firmware", "--quiet")
    assert rc == 0, rep_out + err
    page = (tmp_path / "rep" / "index.html").read_text()
    assert 'id="margins-table"' in page
    assert f'<td>ESO-STC</td><td><span class="badge pass">stable</span></td><td class="num">' \
           f'{want["eso-stc"].gain_margin_db:.3g}</td>' in page


def test_a_fixed_point_laws_range_clamps_pass_through():
    """The fixed-point law clamps its inputs and states to their proved ranges (Saturate): within them it is
    the float32 law, so its quasi-linear law is the same."""
    cfg = load_config(PAPER)
    fixed = cfg.with_changes(controller={"number_format": "fixed"})
    a, b = (linearise(loop_module(c, "eso-stc").law, 1e-3) for c in (cfg, fixed))
    for m1, m2 in ((a.A, b.A), (a.B, b.B), (a.C, b.C)):
        assert np.allclose(m1, m2, rtol=1e-12, atol=0.0)
    assert a.D == pytest.approx(b.D, rel=1e-12)
