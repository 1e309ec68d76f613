"""Discretisation against independent computations, and the stability refusal."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

from codegen import model
from codegen.config import Config, ConfigError
from codegen.discretize import discretize, observer_numeric
from codegen.reference import Float64Reference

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
    """The paper: poles about -7.2 and -53.1 +/- 369.3j."""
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
    """The realisation is similar to the bilinear state matrix: poles map by z = (1 + sT/2)/(1 - sT/2);
    the output equation feeds y through and never the command u."""
    law = discretize(_cfg(discretization="tustin"))
    A, B = _paper_A_B()
    Ad, Cd, Dd = np.array(law.Ad), np.array(law.Cd), np.array(law.Dd)
    s = np.linalg.eigvals(A)
    z_expected = np.sort_complex((1 + s * T / 2) / (1 - s * T / 2))
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Ad)), z_expected, rtol=1e-10)
    left = np.eye(3) - A * T / 2
    np.testing.assert_allclose(left @ Dd[:, 1], B[:, 1] * T / 2, rtol=1e-12)
    assert np.all(Dd[:, 0] == 0.0)
    # current-observer form: estimate = xi + Dd_y (y - xi1)
    np.testing.assert_array_equal(Cd, np.eye(3) - np.outer(Dd[:, 1], [1.0, 0.0, 0.0]))


def test_zoh_and_euler_states_are_the_estimates():
    for cfg in (PAPER, _cfg(discretization="euler", sample_time=0.0005)):
        law = discretize(cfg)
        np.testing.assert_array_equal(np.array(law.Cd), np.eye(3))
        np.testing.assert_array_equal(np.array(law.Dd), np.zeros((3, 2)))


def _bilinear(T_s=T):
    A, B = _paper_A_B()
    return cont2discrete((A, B, np.eye(3), np.zeros((3, 2))), T_s, method="bilinear")[:4]


def _responses(Ad, Bd, Cd, Dd, col, n=50, step=False):
    """Impulse (or step) response from input column ``col`` (0: u, 1: y) to the three estimates."""
    x, out = np.zeros(Ad.shape[0]), []
    for k in range(n):
        w = np.zeros(2)
        w[col] = 1.0 if (step or k == 0) else 0.0
        out.append(Cd @ x + Dd @ w)
        x = Ad @ x + Bd @ w
    return np.array(out)


def _law_matrices(law):
    return tuple(np.array(m) for m in (law.Ad, law.Bd, law.Cd, law.Dd))


@pytest.mark.parametrize("T_s", [T, 0.0005])
@pytest.mark.parametrize("step", [False, True])
def test_tustin_from_y_is_scipy_bilinear(T_s, step):
    """y -> (x1, x2, d) estimates: the impulse and step responses equal scipy's bilinear transform
    with its output matrices Cd, Dd (in scipy's own realisation)."""
    law = discretize(_cfg(discretization="tustin", sample_time=T_s))
    ours = _responses(*_law_matrices(law), col=1, step=step)
    ref = _responses(*_bilinear(T_s), col=1, step=step)
    assert np.abs(ref[0]).min() > 0.0          # the feed-through of y the old "tustin" dropped
    for i in range(3):
        np.testing.assert_allclose(ours[:, i], ref[:, i], rtol=1e-9, atol=1e-10 * np.abs(ref[:, i]).max())


@pytest.mark.parametrize("step", [False, True])
def test_tustin_from_u_is_bilinear_with_the_command_held(step):
    """u -> estimates: the held command enters as the bilinear map times 2/(z+1), i.e.
    (z+1)/2 applied to ours gives scipy's, and never feeds through (scipy's Dd_u != 0 would put
    u[k] into the estimates u[k] is computed from)."""
    law = discretize(_cfg(discretization="tustin"))
    Ad_s, Bd_s, Cd_s, Dd_s = _bilinear()
    assert np.abs(Dd_s[1, 0]) > 0.0
    ours = _responses(*_law_matrices(law), col=0, n=51, step=step)
    ref = _responses(Ad_s, Bd_s, Cd_s, Dd_s, col=0, n=50, step=step)
    np.testing.assert_array_equal(ours[0], 0.0)
    for i in range(3):
        np.testing.assert_allclose(0.5 * (ours[1:, i] + ours[:-1, i]), ref[:, i], rtol=1e-9,
                                   atol=1e-10 * np.abs(ref[:, i]).max())


def _estimates(env, inputs, state):
    """The estimates the law used, read back from its own locals (independent of their names)."""
    return np.vstack([inputs["y"] - env["e"], env["e2"] + inputs["r_dot"], inputs["r_ddot"] - state["v"] - env["w"]])


def _random_step(law, seed: int):
    """One reference step of ``law`` from 200 random states and inputs: (state, inputs, next state,
    the step's locals, X = the observer state, W = [u, y])."""
    rng = np.random.default_rng(seed)
    n = 200
    state = {"x1_hat": rng.uniform(0, 0.2, n), "x2_hat": rng.uniform(-1, 1, n),
             "d_hat": rng.uniform(-500, 500, n), "v": rng.uniform(-100, 100, n)}
    inputs = {"y": rng.uniform(0, 0.2, n), "r": rng.uniform(0, 0.2, n), "r_dot": rng.uniform(-.5, .5, n),
              "r_ddot": rng.uniform(-5, 5, n)}
    u, nxt, env = Float64Reference(law).step(state, inputs)
    X = np.vstack([state["x1_hat"], state["x2_hat"], state["d_hat"]])
    return state, inputs, nxt, env, X, np.vstack([u, inputs["y"]])


@pytest.mark.parametrize("method", ["zoh", "euler", "tustin"])
def test_emitted_estimates_are_Cd_xi_plus_Dd_w(method):
    """The estimates the emitted steps use equal Cd xi + Dd [u, y] of the law's matrices."""
    law = discretize(_cfg(discretization=method, sample_time=0.0005))
    state, inputs, nxt, env, X, W = _random_step(law, 5)
    expected = np.array(law.Cd) @ X + np.array(law.Dd) @ W
    got = _estimates(env, inputs, state)
    for i in range(3):
        np.testing.assert_allclose(got[i], expected[i], rtol=1e-9, atol=1e-9 * np.abs(expected[i]).max())


def test_tustin_estimates_obey_the_trapezoidal_rule_in_closed_loop():
    """Along a run of the emitted law (u from the law, y a noisy measurement), the estimates obey
    x[k+1] - x[k] = T/2 (A (x[k] + x[k+1]) + B_y (y[k] + y[k+1])) + T B_u u[k]."""
    law = discretize(_cfg(discretization="tustin"))
    A, B = _paper_A_B()
    ref = Float64Reference(law)
    rng = np.random.default_rng(7)
    n = 60
    t = np.arange(n) * T
    ys = 0.02 + 0.01 * np.sin(2 * np.pi * 3 * t) + rng.normal(0, 1e-4, n)
    st = {k: float(v) for k, v in ref.initial_state(ys[0], 0.0).items()}
    xs, us = [], []
    for k in range(n):
        inp = {"y": ys[k], "r": 0.025, "r_dot": 0.0, "r_ddot": 0.0}
        u, nxt, env = ref.step(st, inp)
        xs.append(_estimates(env, inp, st)[:, 0])
        us.append(float(u))
        st = {kk: float(v) for kk, v in nxt.items()}
    xs, us = np.array(xs), np.array(us)
    assert len(set(np.round(us, 6))) > 5                      # the command moves
    np.testing.assert_allclose(xs[0], [ys[0], 0.0, 0.0], atol=1e-15)
    lhs = xs[1:] - xs[:-1]
    rhs = (T / 2) * ((xs[1:] + xs[:-1]) @ A.T + np.outer(ys[1:] + ys[:-1], B[:, 1])) + T * np.outer(us[:-1], B[:, 0])
    for i in range(3):
        np.testing.assert_allclose(lhs[:, i], rhs[:, i], rtol=0, atol=1e-9 * np.abs(lhs[:, i]).max())


def _phase_y_to_x2(law, f):
    Ad, Bd, Cd, Dd = _law_matrices(law)
    z = np.exp(2j * np.pi * f * law.sample_time)
    return (Cd @ np.linalg.solve(z * np.eye(3) - Ad, Bd) + Dd)[1, 1]


def _continuous_y_to_x2(omega):
    A, B = _paper_A_B()
    return np.linalg.solve(1j * omega * np.eye(3) - A, B)[1, 1]


@pytest.mark.parametrize("f", [5.0, 50.0, 200.0])
def test_tustin_phase_is_the_warped_continuous_phase(f):
    """y -> x2_hat: the phase of the discrete response at f is the continuous observer's at the
    bilinear prewarped frequency (2/T) tan(omega T/2), within 0.5 degrees (and the gain too)."""
    law = discretize(_cfg(discretization="tustin"))
    omega = 2 * np.pi * f
    warped = _continuous_y_to_x2(2 / T * np.tan(omega * T / 2))
    Hd = _phase_y_to_x2(law, f)
    assert abs(np.degrees(np.angle(Hd / warped))) < 0.5
    assert abs(Hd) == pytest.approx(abs(warped), rel=1e-3)


def test_phase_error_at_50_hz_tustin_and_zoh():
    """Against the unwarped continuous response: tustin -1.40 degrees (was -10.40 with the output
    equation dropped), zoh -9.16 degrees (unchanged)."""
    Hc = _continuous_y_to_x2(2 * np.pi * 50.0)
    tustin = np.degrees(np.angle(_phase_y_to_x2(discretize(_cfg(discretization="tustin")), 50.0) / Hc))
    zoh = np.degrees(np.angle(_phase_y_to_x2(discretize(PAPER), 50.0) / Hc))
    assert tustin == pytest.approx(-1.404, abs=0.01)
    assert zoh == pytest.approx(-9.161, abs=0.01)


def test_spectral_radius_zoh_maps_poles():
    law = discretize(PAPER)
    A, _ = _paper_A_B()
    assert law.spectral_radius == pytest.approx(max(abs(np.exp(np.linalg.eigvals(A) * T))), rel=1e-12)
    assert law.spectral_radius < 1.0 - PAPER.controller.stability_margin


def test_euler_at_1khz_is_refused_and_zoh_accepted():
    with pytest.raises(ConfigError) as exc:
        discretize(_cfg(discretization="euler"))
    assert exc.value.field == "controller.discretization"
    assert "1.016" in exc.value.reason        # the spectral radius the paper quotes
    discretize(_cfg(discretization="zoh"))
    discretize(_cfg(discretization="tustin"))


def test_euler_stability_boundary_near_0p76_ms():
    """The paper: forward Euler is unstable above about 0.76 ms."""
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
    state, inputs, nxt, env, X, W = _random_step(law, 3)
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
