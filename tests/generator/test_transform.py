"""codegen.transform: the merged observer input is detected from the discrete law, is the same
controller in other state units, saves three products, and falls back where the identity fails."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp

from codegen import model, transform
from codegen.config import load_config
from codegen.discretize import discretize
from codegen.reference import Float64Reference

from helpers import PAPER


def _cfg(method="zoh", T=0.001, **gains):
    cfg = load_config(PAPER)
    c = dataclasses.replace(cfg.controller, discretization=method, sample_time=T, **gains)
    return dataclasses.replace(cfg, controller=c)


CASES = [("zoh", 0.0005), ("zoh", 0.001), ("zoh", 0.002), ("tustin", 0.0005), ("tustin", 0.001),
         ("tustin", 0.002), ("euler", 0.0005)]


def _products(law) -> int:
    """Products by a constant other than +/-1 in the observer updates."""
    n = 0
    for up in law.updates[:3]:
        for term in sp.Add.make_args(up.expr):
            c, _ = term.as_coeff_Mul()
            n += abs(float(c)) != 1.0
    return n


@pytest.mark.parametrize("method,T", CASES)
def test_identity_detected_and_the_law_unchanged(method, T):
    law = discretize(_cfg(method, T))
    g = transform.input_gain(law)
    assert g == pytest.approx(100.4, rel=1e-12)
    new = transform.merge_observer_input(law)
    assert [s.name for s in new.states] == ["x1_hat", "x2_hat", "d_bar", "v_bar"]
    assert new.scaled_states == (("d_bar", "d_hat", g), ("v_bar", "v", g))
    assert [s.unit for s in new.states[2:]] == ["bar", "bar"]
    # the same controller: from random states (in the model's units) both give the same command and
    # next state, to float64 noise of the coefficients
    rng = np.random.default_rng(3)
    n = 500
    st = {"x1_hat": rng.uniform(-0.05, 0.2, n), "x2_hat": rng.uniform(-2, 2, n),
          "d_hat": rng.uniform(-1200, 1200, n), "v": rng.uniform(-600, 600, n)}
    inp = {"y": st["x1_hat"] + rng.normal(0, 1e-3, n), "r": rng.uniform(0, 0.2, n),
           "r_dot": rng.uniform(-0.5, 0.5, n), "r_ddot": rng.uniform(-10, 10, n)}
    u0, nxt0, _ = Float64Reference(law).step(st, inp)
    u1, nxt1, _ = Float64Reference(new).step(transform.stored_states(new, st), inp)
    np.testing.assert_allclose(u1, u0, rtol=1e-11, atol=1e-11)
    back = transform.model_states(new, nxt1)
    for k in ("x1_hat", "x2_hat", "d_hat", "v"):
        np.testing.assert_allclose(back[k], nxt0[k], rtol=1e-11, atol=1e-9 * np.abs(nxt0[k]).max())


def test_products_and_exact_initial_values():
    law = discretize(_cfg())
    new = transform.merge_observer_input(law)
    assert _products(law) == 12 and _products(new) == 9
    q = next(st for st in new.steps if st.target.name == "q")
    assert q.expr == transform.d_bar + model.u
    # the command's d and v terms need no product
    w = next(st for st in new.steps if st.target.name == "w_bar")
    assert w.expr.coeff(transform.d_bar) == -1 and w.expr.coeff(transform.v_bar) == -1
    # bumpless start in bar: d_bar = -u0 exactly, v_bar = 0
    inits = {s.name: s.init for s in new.states}
    assert str(inits["d_bar"]) == "-Saturate(u0, 0.0, 6.0)" and inits["v_bar"] == 0
    # the d_bar row carries d_bar with exactly 1 and q with Ad[2][2] - 1
    d_up = next(up for up in new.updates if up.target.name == "d_bar")
    assert d_up.expr.coeff(transform.d_bar) == 1
    assert float(d_up.expr.coeff(transform.q)) == pytest.approx(law.Ad[2][2] - 1.0, rel=1e-9)


def test_a_law_without_the_identity_is_left_as_it_is():
    law = discretize(_cfg())
    Bd = np.array(law.Bd)
    Bd[1, 0] *= 1.0 + 1e-6              # u no longer enters exactly where d_hat does
    bad = dataclasses.replace(law, Bd=tuple(map(tuple, Bd)))
    assert transform.input_gain(bad) is None
    assert transform.merge_observer_input(bad) is bad
    # within the tolerance it is still detected
    Bd = np.array(law.Bd)
    Bd[1, 0] *= 1.0 + 1e-12
    assert transform.input_gain(dataclasses.replace(law, Bd=tuple(map(tuple, Bd)))) is not None


@pytest.mark.parametrize("kind", ["stc", "pid"])
def test_baselines_have_no_observer_and_stay(kind):
    law = discretize(load_config(PAPER), kind)
    assert transform.input_gain(law) is None
    assert transform.merge_observer_input(law) is law


def test_other_gains_are_detected_too():
    law = discretize(_cfg(beta1=150.0, beta2=9000.0, beta3=120000.0, g0=80.0))
    assert transform.input_gain(law) == pytest.approx(80.0, rel=1e-12)
    assert transform.merge_observer_input(law).scaled_states[0][2] == pytest.approx(80.0, rel=1e-12)


def test_a_constant_beyond_float32_documents_without_a_numpy_warning():
    """g0 = 1e-18 (in range) makes the constants over g0 overflow float32: the folded-constant table keys them
    as inf; its RuntimeWarning reached stderr beside the command's own lines."""
    law = discretize(_cfg(g0=1e-18))
    import warnings  # noqa: PLC0415
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        new = transform.merge_observer_input(law)
    assert new is not law and any(k.name.endswith("/g0") for k in new.constants)

