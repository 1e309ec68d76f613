"""benchmarks/nonlinear_muscle.py, the identify goal's muscle outside the model: with k2 = 0 it is the
project's plant (open loop to the bit, closed loop to rounding), and with k2 != 0 it rests where its
quadratic stiffness balances the forces."""
from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

from codegen.config import load_config
from host_sim.identify import experiment
from host_sim.identify.response import simulate_measured
from host_sim.loop.plant import static_equilibrium
from host_sim.loop.simulate import LoopModule

from helpers import PAPER, ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))

import nonlinear_muscle  # noqa: E402

pytestmark = [pytest.mark.cc]

CFG = load_config(PAPER)
T = CFG.controller.sample_time
MUSCLE = dataclasses.replace(CFG.plant, valve_tau=0.015, delay=0.0013, sensor_noise=4e-6, seed=5)


def test_without_curvature_it_is_the_c_plant_to_the_bit(cache_env):
    program = experiment.design(CFG, "prbs", 3.0, 5)
    y = nonlinear_muscle.open_loop_log(MUSCLE, 0.0, T, program.u, program.p0)
    _, y_c = simulate_measured(MUSCLE, T, program.u, static_equilibrium(MUSCLE, program.p0))
    assert y.tobytes() == y_c.tobytes()


@pytest.mark.parametrize("k2", [-380.0, 200.0])
def test_it_rests_where_its_quadratic_stiffness_balances_the_forces(k2):
    muscle = nonlinear_muscle.QuadraticStiffnessPlant(MUSCLE, T, k2)
    m = MUSCLE.mass + MUSCLE.load
    for p in (0.5, 3.0, 6.0):
        x = muscle.rest_position(p)
        assert muscle.acceleration(x, 0.0, p) == pytest.approx(0.0, abs=1e-9)
        stiffness = MUSCLE.k0 + MUSCLE.k1 * p + k2 * p * p
        assert MUSCLE.f0 + MUSCLE.f1 * p - m * MUSCLE.gravity == pytest.approx(stiffness * x)
        assert muscle.holding_pressure(x) == pytest.approx(p, abs=1e-9)


def test_the_straight_line_misses_a_curved_stiffness_only():
    assert nonlinear_muscle.straight_line_miss(4600.0, 4600.0, 0.0, 6.0)[0] == pytest.approx(0.0, abs=1e-6)
    miss, rel = nonlinear_muscle.straight_line_miss(4600.0, 4600.0, -380.0, 6.0)
    assert miss == pytest.approx(380.0 * 36.0 / 6.0, rel=0.01) and 0.1 < rel < 0.2   # k2 L^2 / 6 at the ends


def test_without_curvature_the_closed_loop_is_the_simulator_s(cache_env):
    cfg = dataclasses.replace(CFG, plant=MUSCLE)
    loop = LoopModule.build(cfg)
    ours = nonlinear_muscle.closed_loop(cfg, 0.0, loop, 2.0)
    theirs = loop.run_python(cfg, 2.0)
    assert not ours.diverged
    np.testing.assert_allclose(ours.x, theirs.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.u, theirs.u, rtol=0, atol=1e-6)
