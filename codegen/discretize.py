"""Discretisation of the ESO-STC: Config + symbolic model -> DiscreteLaw.

The linear observer is discretised by one of
  zoh    exact zero-order hold: [Ad Bd; 0 I] = expm([A B; 0 0] T)   (default)
  euler  forward Euler:          Ad = I + A T,  Bd = B T
  tustin bilinear transform (trapezoidal rule) of the whole observer, output equation included:
         the estimates the law uses at step k are Cd xi[k] + Dd w[k], with the measured y fed
         through (Dd != 0), exactly scipy's cont2discrete(..., method="bilinear") from y.  The
         command u is the one exception: it is held over the period (it is, by the actuator), so
         it enters as in the trapezoidal rule with a held input and never feeds through; its
         bilinear transform would put u[k] into the estimates u[k] is computed from (an
         algebraic loop).  See ``tustin_realisation``.
and the STC integral v' = k2 sgn(s) by forward Euler.  The observer is fed the applied
(saturated) command of the same step.  Before anything is emitted the discrete observer
must be stable with margin: spectral radius of Ad <= 1 - stability_margin.

Each state's initial value (``StateSpec.init``) is an expression in y0 and u0 from the model's
bumpless start (``model.eso_stc_init`` etc.); the reference and the fixed-point plan evaluate and
lower that expression, and ``check_first_command`` refuses a law whose first command from it, at
rest on the reference, is not u0.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import sympy as sp

from . import GENERATOR, model, precise
from .config import Config, ConfigError


@dataclass(frozen=True)
class StateSpec:
    name: str
    init: sp.Expr    # the value <prefix>_init(st, y0, u0) gives it, in model.y0 and model.u0 (gains folded)
    unit: str
    description: str
    init_equation: str = ""   # which equation the initial value implements (for the doc comments)

    @property
    def tracks_position(self) -> bool:
        """The state starts at the measured position y0 (it follows the position)."""
        return model.y0 in self.init.free_symbols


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
    # The discrete observer as emitted (eso-stc only), on the stored states xi = (x1_hat, x2_hat,
    # d_hat) and w = [u, y]:  xi[k+1] = Ad xi[k] + Bd w[k];  estimates the law uses at step k:
    # Cd xi[k] + Dd w[k].  zoh/euler: Cd = I, Dd = 0 (the states are the estimates); tustin: see
    # tustin_realisation.
    Ad: tuple[tuple[float, ...], ...] = ()   # 3x3
    Bd: tuple[tuple[float, ...], ...] = ()   # 3x2, columns: u, y
    Cd: tuple[tuple[float, ...], ...] = ()   # 3x3
    Dd: tuple[tuple[float, ...], ...] = ()   # 3x2, columns: u, y (the u column is always 0)
    spectral_radius: float | None = None
    stability_margin: float = 0.0
    generator: str = GENERATOR
    # States stored scaled by a law transformation (``codegen.transform``): (stored name, model
    # name, g) with stored = model / g, e.g. ("d_bar", "d_hat", g0). Ad..Dd above stay on the model's
    # estimates; ``transform.model_states`` maps stored values back.
    scaled_states: tuple[tuple[str, str, float], ...] = ()

    @property
    def method_note(self) -> str:
        if self.spectral_radius is None:
            return f"{self.method} at T = {self.sample_time:g} s"
        method = ("tustin (bilinear with its output equation, y fed through, u held)"
                  if self.method == "tustin" else self.method)
        return (f"observer {method} at T = {self.sample_time:g} s, spectral radius "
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
    """Exact zero-order hold, [Ad Bd; 0 I] = expm([A B; 0 0] T), at 256 bits, rounded once."""
    Ad, Bd = _zoh(precise.matrix(A), precise.matrix(B), T)
    return precise.to_float64(Ad), precise.to_float64(Bd)


def discretize_euler(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward Euler, Ad = I + A T, Bd = B T, each entry rounded once."""
    Ad, Bd = _euler(precise.matrix(A), precise.matrix(B), T)
    return precise.to_float64(Ad), precise.to_float64(Bd)


def discretize_tustin(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """State matrices of the bilinear transform (scipy's Ad, Bd); the output equation is separate,
    see ``tustin_realisation``: on their own these drop Cd, Dd (= Tustin times 2/(z+1))."""
    Ad, Bd = _tustin(precise.matrix(A), precise.matrix(B), T)
    return precise.to_float64(Ad), precise.to_float64(Bd)


# The methods on 256-bit matrices (codegen.precise): the realisations compose them and round once.
def _zoh(A, B, T: float):
    n, m = A.rows, B.cols
    E = precise.expm(precise.block(A, B, precise.zeros(m, n), precise.zeros(m, m)) * precise.scalar(T))
    return precise.part(E, range(n), range(n)), precise.part(E, range(n), range(n, n + m))


def _euler(A, B, T: float):
    t = precise.scalar(T)
    return precise.eye(A.rows) + A * t, B * t


def _tustin(A, B, T: float):
    half = precise.scalar(T) / 2
    left = precise.eye(A.rows) - A * half
    return precise.solve(left, precise.eye(A.rows) + A * half), precise.solve(left, B * precise.scalar(T))


DISCRETIZERS = {"zoh": discretize_zoh, "euler": discretize_euler, "tustin": discretize_tustin}


def tustin_realisation(A: np.ndarray, B: np.ndarray, T: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The bilinear observer, output equation included, as (Ad, Bd, Cd, Dd) on states that track
    the estimates (columns of B, Bd, Dd: u, y).

    The trapezoidal rule with y linear and u held between samples,
        x[k+1] = Ab x[k] + Dy (y[k] + y[k+1]) + Bu u[k],
        Ab = (I - AT/2)^-1 (I + AT/2),  Dy = (I - AT/2)^-1 B_y T/2,  Bu = (I - AT/2)^-1 B_u T,
    gives the estimates x[k] exactly as scipy's bilinear transform does from y (Dd_y = Dy, the
    same map for any realisation), and from the held u the bilinear map times 2/(z+1).  It is
    realised on a state xi that needs no future sample, in "current observer" form:
        estimate  x[k] = xi[k] + Dy (y[k] - xi1[k])          (Cd = I - Dy e1^T, Dd = [0, Dy])
        update    xi[k+1] = P (Ab x[k] + Dy y[k] + Bu u[k]),   P = Cd^-1 = I + Dy e1^T / (1 - Dy1)
    so xi differs from the estimate only by Dy times the innovation y - xi1, and xi1 tracks the
    position.  Ad = P Ab Cd is similar to Ab (same poles), and the first column of
    Ad + Bd_y e1^T is again [1, 0, 0] (innovation form, see ``observer_updates``).
    All of it at 256 bits (``codegen.precise``), each entry rounded once at the end.
    """
    Ad, Bd, Cd, Dd = _tustin_realisation(precise.matrix(A), precise.matrix(B), T)
    return precise.to_float64(Ad), precise.to_float64(Bd), precise.to_float64(Cd), precise.to_float64(Dd)


def _tustin_realisation(A, B, T: float):
    n = A.rows
    Ab, Bb = _tustin(A, B, T)
    Dy = precise.column(Bb, 1) / 2           # scipy: Dd = C Bd / 2 (alpha = 1/2), C = I
    e1t = precise.part(precise.eye(n), range(1), range(n))       # the row e1^T
    Cd = precise.eye(n) - Dy * e1t
    P = precise.eye(n) + Dy * e1t / (1 - Dy[0, 0])
    Ad = P * Ab * Cd
    Bd = precise.hstack(P * precise.column(Bb, 0), P * (Ab + precise.eye(n)) * Dy)
    Dd = precise.hstack(precise.zeros(n, 1), Dy)
    return Ad, Bd, Cd, Dd


# Locals of the tustin observer's output equation (see tustin_realisation, tustin_output_steps).
e_pred, x2_est, d_est = sp.symbols("e_pred x2_est d_est", real=True)


def tustin_output_steps(Dd: np.ndarray, steps: list[model.Step]) -> list[model.Step]:
    """The control steps with the estimates of the tustin output equation in place of the states.

    x_est = xi + Dd_y e_pred with e_pred = y - x1_hat (x1_hat, x2_hat, d_hat hold xi): the
    velocity and disturbance estimates become locals, and the law's output error
    e = y - x1_est = (1 - Dd[0][1]) e_pred is formed from the innovation (no x1_est, no cancelling
    y - x1_est in float32).
    """
    Dy = Dd[:, 1]
    eq = "eq. (6)-(8), tustin output equation"
    out = [model.Step(e_pred, model.y - model.x1_hat, eq, "innovation of the observer state, y - x1_hat"),
           model.Step(x2_est, model.x2_hat + sp.Float(float(Dy[1]), 17) * e_pred, eq,
                      "ESO estimate of the velocity x2 (observer state plus feed-through of y)"),
           model.Step(d_est, model.d_hat + sp.Float(float(Dy[2]), 17) * e_pred, eq,
                      "ESO estimate of the disturbance d* (observer state plus feed-through of y)")]
    rep = {model.x2_hat: x2_est, model.d_hat: d_est}
    for st in steps:
        if st.target == model.e:
            out.append(model.Step(model.e, sp.Float(float(1.0 - Dy[0]), 17) * e_pred, st.equation,
                                  "output error y - x1_est of the estimate x1_est = x1_hat + Dd[0][1] e_pred"))
        else:
            out.append(model.Step(st.target, st.expr.xreplace(rep), st.equation, st.comment))
    left = set().union(*(st.expr.free_symbols for st in out[3:])) & set(model.OBSERVER_STATES)
    if left:
        raise AssertionError(f"tustin: control steps still read the observer state {sorted(map(str, left))}")
    return out


def observer_realisation(method: str, A: np.ndarray, B: np.ndarray, T: float
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(Ad, Bd, Cd, Dd) of the emitted observer (see ``DiscreteLaw``), each entry computed at 256
    bits and rounded once (``codegen.precise``: the same bits with any numpy/scipy build)."""
    if method == "tustin":
        return tustin_realisation(A, B, T)
    Ad, Bd = DISCRETIZERS[method](A, B, T)
    return Ad, Bd, np.eye(A.shape[0]), np.zeros_like(Bd)


def spectral_radius(Ad: np.ndarray) -> float:
    """max |eigenvalue| of the emitted (float64) Ad, at 256 bits, rounded once."""
    return precise.spectral_radius(precise.matrix(Ad))


def check_observer(cfg: Config, Ad: np.ndarray) -> float:
    """Refuse an observer that is unstable (continuous or discrete); return the spectral radius."""
    c = cfg.controller
    # Routh-Hurwitz for s^3 + beta1 s^2 + beta2 s + beta3 (all gains are already positive).
    if not c.beta1 * c.beta2 > c.beta3:
        raise ConfigError("controller.beta3",
                          f"observer not Hurwitz: needs beta1*beta2 > beta3 ({c.beta1 * c.beta2:g} <= {c.beta3:g})")
    rho = spectral_radius(Ad)
    limit = 1.0 - c.stability_margin
    if not rho <= limit:
        raise ConfigError(
            "controller.discretization",
            f"{c.discretization} observer unstable at sample_time {c.sample_time:g} s: spectral radius "
            f"{rho:.6f} > {limit:.6f} (1 - stability_margin); use zoh or a shorter sample_time")
    return rho


def observer_updates(Ad: np.ndarray, Bd: np.ndarray, equation: str,
                     innovation: sp.Symbol = model.e) -> tuple[model.Step, ...]:
    """The discrete observer update in innovation form.

    x_hat+ = Ad x_hat + Bu u + By y is rewritten with e = y - x1_hat as
    x_hat+ = (Ad + By [1 0 0]) x_hat + Bu u + By e.  The first column of Ad + By [1 0 0] is
    exactly [1, 0, 0] for zoh, euler and tustin (a held y = x1_hat with x2_hat = d_hat = u = 0
    is an equilibrium of the observer, and each method keeps equilibria), so three products
    vanish, and the near-cancelling pair By y - (By) x1_hat is never formed in float32.
    For tustin the states are xi of ``tustin_realisation`` and ``innovation`` is y - xi1.
    """
    col0 = Ad[:, 0] + Bd[:, 1]
    if not np.allclose(col0, [1.0, 0.0, 0.0], rtol=0.0, atol=1e-9 * max(1.0, float(np.abs(Bd).max()))):
        raise AssertionError(f"innovation form does not hold: first column {col0}")
    xs = model.OBSERVER_STATES
    out = []
    for i, target in enumerate(xs):
        expr = xs[i] if i == 0 else sp.Integer(0)
        expr += sum((sp.Float(float(Ad[i, j]), 17) * xs[j] for j in (1, 2)), sp.Integer(0))
        expr += sp.Float(float(Bd[i, 0]), 17) * model.u + sp.Float(float(Bd[i, 1]), 17) * innovation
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


def _state_specs(inits: tuple[model.Init, ...], vals: dict, docs) -> tuple[StateSpec, ...]:
    """The states in the order of ``inits`` (initial values with the gains folded in);
    ``docs``: (unit, description) of each."""
    return tuple(StateSpec(i.state.name, _numeric(i.expr, vals), unit, description, i.equation)
                 for i, (unit, description) in zip(inits, docs, strict=True))


def check_first_command(law: DiscreteLaw) -> None:
    """Bumpless start: the emitted steps, from the emitted initial state at rest on the reference
    (y = y0 = r, r_dot = r_ddot = 0), command u0 for every u0 in [u_min, u_max] (float64, to
    1e-12 relative: the folded constants g0 and 1/g0 are each rounded once)."""
    got = model.first_command(law.steps, {sp.Symbol(s.name, real=True): s.init for s in law.states})
    y_mid = 0.5 * (law.inputs[0].range[0] + law.inputs[0].range[1])
    for u0 in np.linspace(law.u_min, law.u_max, 7):
        val = float(got.xreplace({model.y0: sp.Float(y_mid, 17), model.u0: sp.Float(float(u0), 17)}))
        if not abs(val - u0) <= 1e-12 * max(1.0, abs(u0)):
            raise AssertionError(f"{law.kind}: the first command from <prefix>_init(y0, u0 = {u0:g}) at rest "
                                 f"on the reference is {val!r}, not u0")




def discretize(cfg: Config, kind: str = "eso-stc") -> DiscreteLaw:
    """The DiscreteLaw of one configured controller: the ESO-STC or a baseline."""
    builders = {"eso-stc": discretize_eso_stc, "stc": discretize_stc, "pid": discretize_pid}
    if kind not in builders:
        raise ValueError(f"unknown controller kind {kind!r}")
    law = prune_unused_steps(builders[kind](cfg))
    check_first_command(law)
    return law


def prune_unused_steps(law: DiscreteLaw) -> DiscreteLaw:
    """The law without the locals nothing reads: a gain of 0 (a PID's ki or kd) removes the term
    that read them, and the C must not carry an unused variable (-Wunused-variable, -Werror)."""
    read = set().union(*(st.expr.free_symbols for st in law.updates)) | {law.output}
    kept = []
    for st in reversed(law.steps):
        if st.target in read:
            kept.append(st)
            read |= st.expr.free_symbols
    if len(kept) == len(law.steps):
        return law
    return dataclasses.replace(law, steps=tuple(reversed(kept)))


def discretize_stc(cfg: Config) -> DiscreteLaw:
    c, b = cfg.controller, cfg.stc
    vals = {model.c1: b.c1, model.k1: b.k1, model.k2: b.k2, model.g0: b.g0, model.tau_v: b.velocity_tau,
            model.T: c.sample_time, model.u_min: c.u_min, model.u_max: c.u_max}
    local, updates = model.stc_steps()
    a = precise.exp_float64(-c.sample_time / b.velocity_tau)
    return DiscreteLaw(
        kind="stc", title="STC baseline (no observer)",
        summary=("Baseline of the paper's comparison: the super-twisting law of eq. (19), (23)",
                 "with the velocity from a filtered difference of the measured position and",
                 "no disturbance estimate."),
        prefix=b.prefix, method="filtered difference, forward Euler", sample_time=c.sample_time,
        states=_state_specs(model.stc_init(), vals, (("m", "previous measured position"),
                                                     ("m/s", "filtered velocity"),
                                                     ("m/s^2", "super-twisting integral state"))),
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
    a = precise.exp_float64(-c.sample_time / p.derivative_tau)
    return DiscreteLaw(
        kind="pid", title="PID baseline",
        summary=("Baseline of the paper's comparison: PID with the derivative on the filtered",
                 "measured velocity (no kick from the reference) and conditional integration."),
        prefix=p.prefix, method="filtered difference, forward Euler", sample_time=c.sample_time,
        states=_state_specs(model.pid_init(), vals, (("m", "previous measured position"),
                                                     ("m/s", "filtered velocity"),
                                                     ("bar", "integral term"))),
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
    Ad, Bd, Cd, Dd = observer_realisation(c.discretization, A, B, c.sample_time)
    rho = check_observer(cfg, Ad)
    vals = _gain_values(cfg)
    tustin = c.discretization == "tustin"

    steps = [model.Step(st.target, _numeric(st.expr, vals), st.equation, st.comment)
             for st in model.control_steps()]
    gate, v_update = model.integral_steps()
    steps.append(model.Step(gate.target, _numeric(gate.expr, vals), gate.equation, gate.comment))
    if tustin:
        steps = tustin_output_steps(Dd, steps)

    updates = list(observer_updates(Ad, Bd, f"eq. (6)-(8), {c.discretization}",
                                    e_pred if tustin else model.e))
    updates.append(model.Step(v_update.target, _numeric(v_update.expr, vals), v_update.equation,
                              v_update.comment))

    inputs = _inputs(cfg)
    # at rest the Tustin states equal the estimates (e_pred = 0), so they start at the same values
    states = _state_specs(model.eso_stc_init(), vals, (
        ("m", "ESO estimate of the position x1"),
        ("m/s", "ESO estimate of the velocity x2"),
        ("m/s^2", "ESO estimate of the lumped disturbance d*"),
        ("m/s^2", "super-twisting integral state")))
    if tustin:
        states = tuple(dataclasses.replace(s, description=f"Tustin ESO state of {q} (the estimate adds "
                                           f"Dd[{i}][1] (y - x1_hat))") for i, (s, q) in
                       enumerate(zip(states[:3], ("the position x1", "the velocity x2", "the disturbance d*")))
                       ) + states[3:]
    constants = (
        Constant("1/g0", 1.0 / c.g0, "inverse nominal input gain"),
        Constant("c1/g0", c.c1 / c.g0, "sliding slope over g0"),
        Constant("beta2/g0", c.beta2 / c.g0, "observer gain over g0"),
        Constant("k1/g0", c.k1 / c.g0, "STC proportional gain over g0"),
        Constant("T*k2", c.sample_time * c.k2, "Euler step of the STC integral"),
    ) + tuple(Constant(f"Ad[{i}][{j}]", float(Ad[i, j]), "discrete observer matrix")
              for i in range(3) for j in (1, 2)) + tuple(
        Constant(f"Bd[{i}][{j}]", float(Bd[i, j]), "observer gain of " + ("u" if j == 0 else
                 ("e_pred = y - x1_hat" if tustin else "e = y - x1_hat")))
        for i in range(3) for j in range(2))
    if tustin:
        constants += tuple(Constant(f"Dd[{i}][1]", float(Dd[i, 1]), "output feed-through of y - x1_hat")
                           for i in range(3)) + (
            Constant("1-Dd[0][1]", float(1.0 - Dd[0, 1]), "e = y - x1_est over e_pred = y - x1_hat"),)

    return DiscreteLaw(
        kind="eso-stc", title="ESO-STC controller",
        summary=("ESO-STC controller: a third-order linear extended state observer (eq. 6-8) and a",
                 "super-twisting sliding-mode law (eq. 19, 23) for a pneumatic muscle actuator."),
        prefix=c.prefix, method=c.discretization, sample_time=c.sample_time,
        states=states, inputs=inputs, steps=tuple(steps), updates=tuple(updates), output=model.u,
        u_min=c.u_min, u_max=c.u_max, constants=constants,
        Ad=tuple(tuple(float(x) for x in row) for row in Ad),
        Bd=tuple(tuple(float(x) for x in row) for row in Bd),
        Cd=tuple(tuple(float(x) for x in row) for row in Cd),
        Dd=tuple(tuple(float(x) for x in row) for row in Dd),
        spectral_radius=rho, stability_margin=c.stability_margin, config_hash=cfg.codegen_hash(),
    )
