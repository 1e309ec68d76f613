"""Discretisation against independent computations, and the stability refusal."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp

from codegen import model
from codegen.config import Config, ConfigError
from codegen.discretize import discretize, observer_numeric
from host_sim.reference import Float64Reference

PAPER = Config()
T = PAPER.controller.sample_time


def _cfg(**kw) -> Config:
    return dataclasses.replace(PAPER, controller=dataclasses.replace(PAPER.controller, **kw))


def _paper_A_B():
    b1, b2, b3, g0 = 113.4, 1.4e5, 1.0e6, 100.4
    A = np.array([[-b1, 1, 0], [-b2, 0, 1], [-b3, 0, 0]], dtype=float)
    B = np.array([[0, b1], [g0, b2], [0, b3]], dtype=float)
    return A, B


def test_observer_matrices_match_eq_6_8():
    A, B = observer_numeric(PAPER)
    A_ref, B_ref = _paper_A_B()
    np.testing.assert_array_equal(A, A_ref)
    np.testing.assert_array_equal(B, B_ref)


def test_paper_observer_poles():
    """paper.md: poles about -7.2 and -53.1 +/- 369.3j."""
    A, _ = _paper_A_B()
    poles = sorted(np.linalg.eigvals(A), key=lambda z: z.imag)
    assert poles[1].real == pytest.approx(-7.2, abs=0.05)
    assert poles[0].real == pytest.approx(-53.1, abs=0.1)
    assert abs(poles[0].imag) == pytest.approx(369.3, abs=0.2)


def test_zoh_against_eigendecomposition():
    """Ad = V exp(L T) V^-1 and Bd = A^-1 (Ad - I) B, computed without expm."""
    law = discretize(PAPER)
    A, B = _paper_A_B()
    lam, V = np.linalg.eig(A)
    Ad_ref = (V @ np.diag(np.exp(lam * T)) @ np.linalg.inv(V)).real
    Bd_ref = np.linalg.solve(A, (Ad_ref - np.eye(3)) @ B)
    np.testing.assert_allclose(np.array(law.Ad), Ad_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.array(law.Bd), Bd_ref, rtol=1e-9, atol=1e-9)


def test_zoh_against_ode_integration():
    """The ZOH step equals integrating the observer ODE over one period with held inputs."""
    from scipy.integrate import solve_ivp

    law = discretize(PAPER)
    A, B = _paper_A_B()
    x0 = np.array([0.01, 0.02, -30.0])
    w = np.array([1.7, 0.012])
    sol = solve_ivp(lambda t, x: A @ x + B @ w, (0.0, T), x0, method="DOP853", rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.array(law.Ad) @ x0 + np.array(law.Bd) @ w, sol.y[:, -1], rtol=1e-8, atol=1e-10)


def test_euler_matrices():
    law = discretize(_cfg(discretization="euler", sample_time=0.0005))
    A, B = _paper_A_B()
    np.testing.assert_allclose(np.array(law.Ad), np.eye(3) + A * 0.0005, rtol=1e-15)
    np.testing.assert_allclose(np.array(law.Bd), B * 0.0005, rtol=1e-15)


def test_tustin_matrices():
    """(I - AT/2) Ad = I + AT/2, (I - AT/2) Bd = B T, and poles map by z = (1 + sT/2)/(1 - sT/2)."""
    law = discretize(_cfg(discretization="tustin"))
    A, B = _paper_A_B()
    Ad, Bd = np.array(law.Ad), np.array(law.Bd)
    left = np.eye(3) - A * T / 2
    np.testing.assert_allclose(left @ Ad, np.eye(3) + A * T / 2, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(left @ Bd, B * T, rtol=1e-12, atol=1e-9)
    s = np.linalg.eigvals(A)
    z_expected = np.sort_complex((1 + s * T / 2) / (1 - s * T / 2))
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Ad)), z_expected, rtol=1e-10)


def test_spectral_radius_zoh_maps_poles():
    law = discretize(PAPER)
    A, _ = _paper_A_B()
    assert law.spectral_radius == pytest.approx(max(abs(np.exp(np.linalg.eigvals(A) * T))), rel=1e-12)
    assert law.spectral_radius < 1.0 - PAPER.controller.stability_margin


def test_euler_at_1khz_is_refused_and_zoh_accepted():
    with pytest.raises(ConfigError) as exc:
        discretize(_cfg(discretization="euler"))
    assert exc.value.field == "controller.discretization"
    assert "1.016" in exc.value.reason        # the spectral radius paper.md quotes
    discretize(_cfg(discretization="zoh"))
    discretize(_cfg(discretization="tustin"))


def test_euler_stability_boundary_near_0p76_ms():
    """paper.md: forward Euler is unstable above about 0.76 ms."""
    discretize(_cfg(discretization="euler", sample_time=0.0007, stability_margin=0.0))
    with pytest.raises(ConfigError):
        discretize(_cfg(discretization="euler", sample_time=0.0008, stability_margin=0.0))


def test_margin_is_applied():
    rho = discretize(PAPER).spectral_radius
    with pytest.raises(ConfigError, match="spectral radius"):
        discretize(_cfg(stability_margin=1.0 - rho + 1e-6))


@pytest.mark.parametrize("method", ["zoh", "euler", "tustin"])
def test_innovation_form_equals_plain_update(method):
    """The emitted observer update (innovation form) equals Ad x + Bu u + By y."""
    cfg = _cfg(discretization=method, sample_time=0.0005)
    law = discretize(cfg)
    rng = np.random.default_rng(3)
    n = 200
    state = {"x1_hat": rng.uniform(0, 0.2, n), "x2_hat": rng.uniform(-1, 1, n),
             "d_hat": rng.uniform(-500, 500, n), "v": rng.uniform(-100, 100, n)}
    inputs = {"y": rng.uniform(0, 0.2, n), "r": rng.uniform(0, 0.2, n), "r_dot": rng.uniform(-.5, .5, n),
              "r_ddot": rng.uniform(-5, 5, n)}
    u, nxt, env = Float64Reference(law).step(state, inputs)
    X = np.vstack([state["x1_hat"], state["x2_hat"], state["d_hat"]])
    W = np.vstack([u, inputs["y"]])
    plain = np.array(law.Ad) @ X + np.array(law.Bd) @ W
    for i, k in enumerate(("x1_hat", "x2_hat", "d_hat")):
        np.testing.assert_allclose(nxt[k], plain[i], rtol=1e-9, atol=1e-9 * np.abs(plain[i]).max())


def test_step_chain_is_eq_23():
    model.check_control_steps()
    # and eq. (23) itself, written out independently here
    y, r, rd, rdd, x1, x2, d, v = sp.symbols("y r r_dot r_ddot x1_hat x2_hat d_hat v", real=True)
    c1, k1, b2, g0 = sp.symbols("c1 k1 beta2 g0", positive=True)
    s = c1 * (y - r) + (x2 - rd)
    eq23 = (rdd - c1 * (x2 - rd) - b2 * (y - x1) - k1 * sp.sqrt(sp.Abs(s)) * sp.sign(s) - v - d) / g0
    assert sp.simplify(model.control_law_paper() - eq23) == 0


def test_reference_semantics_sgn_saturation_antiwindup():
    law = discretize(PAPER)
    ref = Float64Reference(law)
    base = {"x1_hat": 0.02, "x2_hat": 0.0, "d_hat": 0.0, "v": 0.0}
    inp = {"y": 0.02, "r": 0.02, "r_dot": 0.0, "r_ddot": 0.0}
    u, nxt, env = ref.step(base, inp)
    assert env["s"] == 0.0 and env["sg"] == 0.0 and nxt["v"] == 0.0   # sgn(0) = 0
    # far below the reference: s < 0 and the command saturates high; the integral must not
    # keep decreasing (which would raise u further)
    u, nxt, env = ref.step(base, dict(inp, y=0.0))
    assert env["s"] < 0 and env["u_eq"] > PAPER.controller.u_max and u == PAPER.controller.u_max
    assert nxt["v"] == 0.0
    # s < 0 with the command inside the limits: the integral moves by -T k2
    c = PAPER.controller
    e2 = -0.001
    ssq = -np.sqrt(0.001)
    d_hat = -(c.g0 * 3.0 + c.c1 * e2 + c.k1 * ssq)      # makes u_eq = 3 bar by eq. (23)
    u, nxt, env = ref.step(dict(base, x2_hat=e2, d_hat=d_hat), inp)
    assert env["u_eq"] == pytest.approx(3.0) and u == pytest.approx(3.0)
    assert nxt["v"] == pytest.approx(-c.sample_time * c.k2)
    # NaN command maps to the lower limit
    u, nxt, env = ref.step(dict(base, d_hat=np.nan), inp)
    assert u == PAPER.controller.u_min
