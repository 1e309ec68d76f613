"""Discretisation of the ESO-STC: Config + symbolic model -> DiscreteLaw.

The linear observer is discretised by one of
  zoh    exact zero-order hold: [Ad Bd; 0 I] = expm([A B; 0 0] T)   (default)
  euler  forward Euler:          Ad = I + A T,  Bd = B T
  tustin bilinear (trapezoidal) on the state, inputs held over the period:
                                 Ad = (I - A T/2)^-1 (I + A T/2),  Bd = (I - A T/2)^-1 B T
and the STC integral v' = k2 sgn(s) by forward Euler.  The observer is fed the applied
(saturated) command of the same step.  Before anything is emitted the discrete observer
must be stable with margin: spectral radius of Ad <= 1 - stability_margin.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import sympy as sp

from . import GENERATOR, model
from .config import Config, ConfigError


@dataclass(frozen=True)
class StateSpec:
    name: str
    init: str        # "y0" or "0": the value esostc_init gives it
    unit: str
    description: str


@dataclass(frozen=True)
class InputSpec:
    name: str
    unit: str
    description: str
    range: tuple[float, float]


@dataclass(frozen=True)
class Constant:
    name: str
    value: float
    meaning: str


@dataclass(frozen=True)
class DiscreteLaw:
    """Everything downstream needs about one discrete controller; nothing re-derives the maths."""

    kind: str                            # "eso-stc" | "stc" | "pid"
    title: str                           # one line, for the file headers
    summary: tuple[str, ...]             # a few lines describing the law, for the header
    prefix: str
    method: str
    sample_time: float
    states: tuple[StateSpec, ...]
    inputs: tuple[InputSpec, ...]
    steps: tuple[model.Step, ...]        # locals, in order; the last control step yields u
    updates: tuple[model.Step, ...]      # next-state assignments (targets are state symbols)
    output: sp.Symbol
    u_min: float
    u_max: float
    constants: tuple[Constant, ...]      # numeric constants folded into the steps, for the docs
    config_hash: str
    Ad: tuple[tuple[float, ...], ...] = ()   # observer (eso-stc only)
    Bd: tuple[tuple[float, ...], ...] = ()   # columns: u, y
    spectral_radius: float | None = None
    stability_margin: float = 0.0
    generator: str = GENERATOR

    @property
    def method_note(self) -> str:
        if self.spectral_radius is None:
            return f"{self.method} at T = {self.sample_time:g} s"
        return (f"observer {self.method} at T = {self.sample_time:g} s, spectral radius "
                f"{self.spectral_radius:.6f} (limit {1.0 - self.stability_margin:.6f}); "
                f"STC integral forward Euler")


def observer_numeric(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """The continuous observer matrices A (3x3) and B (3x2, columns u, y) with the configured gains."""
    A, B = model.observer_matrices()
    vals = _gain_values(cfg)
    return (np.array(A.subs(vals), dtype=float), np.array(B.subs(vals), dtype=float))


def _gain_values(cfg: Config) -> dict:
    c = cfg.controller
    return {model.beta1: c.beta1, model.beta2: c.beta2, model.beta3: c.beta3, model.c1: c.c1,
            model.k1: c.k1, model.k2: c.k2, model.g0: c.g0, model.T: c.sample_time,
            model.u_min: c.u_min, model.u_max: c.u_max}


def discretize_zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = scipy.linalg.expm(M * T)
    return E[:n, :n], E[:n, n:]


def discretize_euler(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    return np.eye(A.shape[0]) + A * T, B * T


def discretize_tustin(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    n = A.shape[0]
    left = np.eye(n) - A * (T / 2.0)
    return np.linalg.solve(left, np.eye(n) + A * (T / 2.0)), np.linalg.solve(left, B * T)


DISCRETIZERS = {"zoh": discretize_zoh, "euler": discretize_euler, "tustin": discretize_tustin}


def check_observer(cfg: Config, Ad: np.ndarray) -> float:
    """Refuse an observer that is unstable (continuous or discrete); return the spectral radius."""
    c = cfg.controller
    # Routh-Hurwitz for s^3 + beta1 s^2 + beta2 s + beta3 (all gains are already positive).
    if not c.beta1 * c.beta2 > c.beta3:
        raise ConfigError("controller.beta3",
                          f"observer not Hurwitz: needs beta1*beta2 > beta3 ({c.beta1 * c.beta2:g} <= {c.beta3:g})")
    rho = float(max(abs(np.linalg.eigvals(Ad))))
    limit = 1.0 - c.stability_margin
    if not rho <= limit:
        raise ConfigError(
            "controller.discretization",
            f"{c.discretization} observer unstable at sample_time {c.sample_time:g} s: spectral radius "
            f"{rho:.6f} > {limit:.6f} (1 - stability_margin); use zoh or a shorter sample_time")
    return rho


def observer_updates(Ad: np.ndarray, Bd: np.ndarray, equation: str) -> tuple[model.Step, ...]:
    """The discrete observer update in innovation form.

    x_hat+ = Ad x_hat + Bu u + By y is rewritten with e = y - x1_hat as
    x_hat+ = (Ad + By [1 0 0]) x_hat + Bu u + By e.  The first column of Ad + By [1 0 0] is
    exactly [1, 0, 0] for zoh, euler and tustin (a held y = x1_hat with x2_hat = d_hat = u = 0
    is an equilibrium of the observer, and each method keeps equilibria), so three products
    vanish, and the near-cancelling pair By y - (By) x1_hat is never formed in float32.
    """
    col0 = Ad[:, 0] + Bd[:, 1]
    if not np.allclose(col0, [1.0, 0.0, 0.0], rtol=0.0, atol=1e-9 * max(1.0, float(np.abs(Bd).max()))):
        raise AssertionError(f"innovation form does not hold: first column {col0}")
    xs = model.OBSERVER_STATES
    out = []
    for i, target in enumerate(xs):
        expr = xs[i] if i == 0 else sp.Integer(0)
        expr += sum((sp.Float(float(Ad[i, j]), 17) * xs[j] for j in (1, 2)), sp.Integer(0))
        expr += sp.Float(float(Bd[i, 0]), 17) * model.u + sp.Float(float(Bd[i, 1]), 17) * model.e
        out.append(model.Step(target, expr, equation, f"observer update of {target}"))
    return tuple(out)


def _numeric(expr: sp.Expr, vals: dict) -> sp.Expr:
    """Substitute gains and fold every constant subexpression to one float64 number."""
    return expr.xreplace({k: sp.Float(float(vv), 17) for k, vv in vals.items()})


def _inputs(cfg: Config) -> tuple[InputSpec, ...]:
    ranges = cfg.ranges
    return (
        InputSpec("y", "m", "measured position x1", ranges.y),
        InputSpec("r", "m", "reference position x1d", ranges.r),
        InputSpec("r_dot", "m/s", "reference velocity x1d'", ranges.r_dot),
        InputSpec("r_ddot", "m/s^2", "reference acceleration x1d''", ranges.r_ddot),
    )


def _numeric_steps(steps, vals) -> tuple[model.Step, ...]:
    return tuple(model.Step(st.target, _numeric(st.expr, vals), st.equation, st.comment) for st in steps)


KINDS = ("eso-stc", "stc", "pid")


def discretize(cfg: Config, kind: str = "eso-stc") -> DiscreteLaw:
    """The DiscreteLaw of one configured controller: the ESO-STC or a baseline."""
    if kind == "eso-stc":
        return discretize_eso_stc(cfg)
    if kind == "stc":
        return discretize_stc(cfg)
    if kind == "pid":
        return discretize_pid(cfg)
    raise ValueError(f"unknown controller kind {kind!r}")


def discretize_stc(cfg: Config) -> DiscreteLaw:
    c, b = cfg.controller, cfg.stc
    vals = {model.c1: b.c1, model.k1: b.k1, model.k2: b.k2, model.g0: b.g0, model.tau_v: b.velocity_tau,
            model.T: c.sample_time, model.u_min: c.u_min, model.u_max: c.u_max}
    local, updates = model.stc_steps()
    a = math.exp(-c.sample_time / b.velocity_tau)
    return DiscreteLaw(
        kind="stc", title="STC baseline (no observer)",
        summary=("Baseline of the paper's comparison: the super-twisting law of eq. (19), (23)",
                 "with the velocity from a filtered difference of the measured position and",
                 "no disturbance estimate."),
        prefix=b.prefix, method="filtered difference, forward Euler", sample_time=c.sample_time,
        states=(StateSpec("y_prev", "y0", "m", "previous measured position"),
                StateSpec("x2_f", "0", "m/s", "filtered velocity"),
                StateSpec("v", "0", "m/s^2", "super-twisting integral state")),
        inputs=_inputs(cfg), steps=_numeric_steps(local, vals), updates=_numeric_steps(updates, vals),
        output=model.u, u_min=c.u_min, u_max=c.u_max,
        constants=(Constant("a_v", a, "velocity filter pole exp(-T/velocity_tau)"),
                   Constant("1/g0", 1.0 / b.g0, "inverse nominal input gain"),
                   Constant("T*k2", c.sample_time * b.k2, "Euler step of the STC integral")),
        config_hash=cfg.codegen_hash("stc"))


def discretize_pid(cfg: Config) -> DiscreteLaw:
    c, p = cfg.controller, cfg.pid
    vals = {model.kp: p.kp, model.ki: p.ki, model.kd: p.kd, model.tau_d: p.derivative_tau,
            model.T: c.sample_time, model.u_min: c.u_min, model.u_max: c.u_max}
    local, updates = model.pid_steps()
    a = math.exp(-c.sample_time / p.derivative_tau)
    return DiscreteLaw(
        kind="pid", title="PID baseline",
        summary=("Baseline of the paper's comparison: PID with the derivative on the filtered",
                 "measured velocity (no kick from the reference) and conditional integration."),
        prefix=p.prefix, method="filtered difference, forward Euler", sample_time=c.sample_time,
        states=(StateSpec("y_prev", "y0", "m", "previous measured position"),
                StateSpec("v_f", "0", "m/s", "filtered velocity"),
                StateSpec("i_pid", "0", "bar", "integral term")),
        inputs=_inputs(cfg), steps=_numeric_steps(local, vals), updates=_numeric_steps(updates, vals),
        output=model.u, u_min=c.u_min, u_max=c.u_max,
        constants=(Constant("a_d", a, "derivative filter pole exp(-T/derivative_tau)"),
                   Constant("ki*T", p.ki * c.sample_time, "Euler step of the integral")),
        config_hash=cfg.codegen_hash("pid"))


def discretize_eso_stc(cfg: Config) -> DiscreteLaw:
    """Build the DiscreteLaw of the configured ESO-STC, refusing an unstable observer."""
    c = cfg.controller
    model.check_control_steps()
    A, B = observer_numeric(cfg)
    Ad, Bd = DISCRETIZERS[c.discretization](A, B, c.sample_time)
    rho = check_observer(cfg, Ad)
    vals = _gain_values(cfg)

    steps = [model.Step(st.target, _numeric(st.expr, vals), st.equation, st.comment)
             for st in model.control_steps()]
    gate, v_update = model.integral_steps()
    steps.append(model.Step(gate.target, _numeric(gate.expr, vals), gate.equation, gate.comment))

    updates = list(observer_updates(Ad, Bd, f"eq. (6)-(8), {c.discretization}"))
    updates.append(model.Step(v_update.target, _numeric(v_update.expr, vals), v_update.equation,
                              v_update.comment))

    inputs = _inputs(cfg)
    states = (
        StateSpec("x1_hat", "y0", "m", "ESO estimate of the position x1"),
        StateSpec("x2_hat", "0", "m/s", "ESO estimate of the velocity x2"),
        StateSpec("d_hat", "0", "m/s^2", "ESO estimate of the lumped disturbance d*"),
        StateSpec("v", "0", "m/s^2", "super-twisting integral state"),
    )
    constants = (
        Constant("1/g0", 1.0 / c.g0, "inverse nominal input gain"),
        Constant("c1/g0", c.c1 / c.g0, "sliding slope over g0"),
        Constant("beta2/g0", c.beta2 / c.g0, "observer gain over g0"),
        Constant("k1/g0", c.k1 / c.g0, "STC proportional gain over g0"),
        Constant("T*k2", c.sample_time * c.k2, "Euler step of the STC integral"),
    ) + tuple(Constant(f"Ad[{i}][{j}]", float(Ad[i, j]), "discrete observer matrix")
              for i in range(3) for j in (1, 2)) + tuple(
        Constant(f"Bd[{i}][{j}]", float(Bd[i, j]), "observer gain of " + ("u" if j == 0 else "e = y - x1_hat"))
        for i in range(3) for j in range(2))

    return DiscreteLaw(
        kind="eso-stc", title="ESO-STC controller",
        summary=("ESO-STC controller: a third-order linear extended state observer (eq. 6-8) and a",
                 "super-twisting sliding-mode law (eq. 19, 23) for a pneumatic muscle actuator."),
        prefix=c.prefix, method=c.discretization, sample_time=c.sample_time,
        states=states, inputs=inputs, steps=tuple(steps), updates=tuple(updates), output=model.u,
        u_min=c.u_min, u_max=c.u_max, constants=constants,
        Ad=tuple(tuple(float(x) for x in row) for row in Ad),
        Bd=tuple(tuple(float(x) for x in row) for row in Bd),
        spectral_radius=rho, stability_margin=c.stability_margin, config_hash=cfg.codegen_hash(),
    )
