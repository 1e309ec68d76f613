"""The continuous ESO-STC of the paper as sympy expressions with named symbols.

This module is the single source of truth of the mathematics: the discretisation turns
it into a ``DiscreteLaw``, from which both the emitted C and the float64 reference come.

Equations (numbers as in the paper: Actuators 2021, 10(2), 35):
  observer (6)-(8):  x1_hat' = x2_hat + beta1 e,  x2_hat' = d_hat + beta2 e + g0 u,
                     d_hat' = beta3 e,            e = y - x1_hat
  sliding variable (19): s = c1 (y - r) + (x2_hat - r_dot)
  control (23):      u = (r_ddot - c1 e2 - beta2 e - k1 |s|^(1/2) sgn(s) - v - d_hat) / g0,
                     e2 = x2_hat - r_dot,  v' = k2 sgn(s)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp


class Saturate(sp.Function):
    """``Saturate(x, lo, hi)``: x limited to [lo, hi]; a NaN maps to ``lo``.

    NaN goes to the lower limit because the lower limit (0 bar, vent) is the actuator's safe
    side; a plain ``min(max())`` would let NaN through.  +/-inf saturate like any large value;
    a non-finite state is reported by ``<prefix>_state_is_finite()`` for the caller to latch.
    """

    nargs = 3

    @classmethod
    def eval(cls, x, lo, hi):
        if x.is_Number and lo.is_Number and hi.is_Number:
            return lo if not x > lo else (x if x < hi else hi)
        return None

    @staticmethod
    def numpy_impl(x, lo, hi):
        return np.where(x > lo, np.where(x < hi, x, hi), lo)


class IntegralGate(sp.Function):
    """``IntegralGate(dv, u_eq, u, sense, lo, hi)``: the integral's increment ``dv``, or 0.

    Anti-windup by conditional integration.  ``sense`` (+1 or -1) is the sign with which the
    integral enters the command, ``u_eq - u`` the excess the saturation cut off.  An
    increment is dropped when it would push the command further into the saturation it is
    in: ``sense * dv * (u_eq - u) > 0``.  Inside the limits ``u = u_eq`` and ``dv`` passes
    unchanged, so the law is exact whenever it is not saturated.  For the STC integral v of
    eq. (23), sense = -1.  (A non-finite excess compares false: the increment passes.)
    ``lo`` and ``hi`` are the limits ``u`` was saturated to; the decision does not use them, the
    error analysis does (the decision can only differ between two evaluations next to a limit).
    """

    nargs = 6

    @staticmethod
    def numpy_impl(dv, u_eq, u, sense, lo=None, hi=None):
        with np.errstate(invalid="ignore"):
            blocked = sense * dv * (u_eq - u) > 0.0
        return np.where(blocked, 0.0, dv)


class NonFinite(sp.Function):
    """``NonFinite(x, ...)``: 0 when every argument is finite, NaN otherwise (``x - x`` summed).

    The combined finiteness check of the float32 step (``codegen.transform.guard_nonfinite``):
    added to the unsaturated command it sends any non-finite value (NaN, +/-inf, an overflow) to
    the NaN path of ``Saturate`` (the lower limit), and added to the integral's update it makes
    the state non-finite.  Exact: for finite arguments the term is +0 and adds nothing.  Never
    lowered to fixed point (integers are always finite).
    """

    @staticmethod
    def numpy_impl(*xs):
        with np.errstate(invalid="ignore"):
            return sum(np.asarray(x, dtype=float) - np.asarray(x, dtype=float) for x in xs)


@dataclass(frozen=True)
class Step:
    """One assignment of the control step: ``target = expr``, with the equation it implements."""

    target: sp.Symbol
    expr: sp.Expr
    equation: str
    comment: str


# Named symbols.  Inputs of the step, states, gains and limits.
y, r, r_dot, r_ddot = sp.symbols("y r r_dot r_ddot", real=True)
x1_hat, x2_hat, d_hat, v = sp.symbols("x1_hat x2_hat d_hat v", real=True)
beta1, beta2, beta3, c1, k1, k2, g0 = sp.symbols("beta1 beta2 beta3 c1 k1 k2 g0", positive=True)
u_min, u_max, T = sp.symbols("u_min u_max T", real=True)
u = sp.Symbol("u", real=True)

INPUTS = (y, r, r_dot, r_ddot)
OBSERVER_STATES = (x1_hat, x2_hat, d_hat)
STATES = OBSERVER_STATES + (v,)
GAINS = (beta1, beta2, beta3, c1, k1, k2, g0)
LIMITS = (u_min, u_max)

# Intermediate quantities of the step (locals in the emitted C).
e, e2, ey, s, sg, ssq, w, u_eq, sgi = sp.symbols("e e2 ey s sg ssq w u_eq sgi", real=True)


def observer_matrices() -> tuple[sp.Matrix, sp.Matrix]:
    """Continuous ESO, eq. (6)-(8), as x_hat' = A x_hat + B [u, y]^T.

    ``A`` is the error-dynamics matrix A1 of eq. (12)-(13).
    """
    A = sp.Matrix([[-beta1, 1, 0], [-beta2, 0, 1], [-beta3, 0, 0]])
    B = sp.Matrix([[0, beta1], [g0, beta2], [0, beta3]])
    return A, B


def control_law_paper() -> sp.Expr:
    """Eq. (23) as printed (with e1' read as e2 = x2_hat - r_dot: the printed e1' is the velocity error)."""
    s_expr = c1 * (y - r) + (x2_hat - r_dot)
    return (r_ddot - c1 * (x2_hat - r_dot) - beta2 * (y - x1_hat)
            - k1 * sp.sqrt(sp.Abs(s_expr)) * sp.sign(s_expr) - v - d_hat) / g0


def control_steps() -> tuple[Step, ...]:
    """The control part of one step, as a chain of small assignments.

    The chain is algebraically identical to ``control_law_paper()`` (checked by
    ``check_control_steps``) but names the shared subexpressions so that each is computed
    once and numeric constants are folded per assignment, not distributed over sums.
    """
    return (
        Step(e, y - x1_hat, "eq. (6)-(8)", "output error of the observer"),
        Step(e2, x2_hat - r_dot, "eq. (19), (23)", "estimated velocity error"),
        Step(ey, y - r, "eq. (19)", "position error"),
        Step(s, c1 * ey + e2, "eq. (19)", "sliding variable"),
        Step(sg, sp.sign(s), "eq. (23)", "sgn(s), with sgn(0) = 0"),
        Step(ssq, sp.sqrt(sp.Abs(s)) * sg, "eq. (23)", "|s|^(1/2) sgn(s)"),
        Step(w, r_ddot - v - d_hat, "eq. (23)", "feed-forward minus integral and disturbance estimate"),
        Step(u_eq, w / g0 - (c1 / g0) * e2 - (beta2 / g0) * e - (k1 / g0) * ssq, "eq. (23)",
             "unsaturated command"),
        Step(u, Saturate(u_eq, u_min, u_max), "saturation", "applied command, limited to [u_min, u_max]"),
    )


def integral_steps() -> tuple[Step, Step]:
    """v' = k2 sgn(s) by forward Euler, gated against wind-up (see IntegralGate).

    Returns the gate (a local, computed with the control) and the update of ``v``.
    """
    return (Step(sgi, IntegralGate(sg, u_eq, u, -1, u_min, u_max), "anti-windup",
                 "sgn(s) while integrating, 0 while the integral would deepen saturation"),
            Step(v, v + (T * k2) * sgi, "eq. (23), forward Euler", "STC integral"))


# ----------------------------------------------------------------------------- baselines
# STC without observer: the velocity comes from a filtered difference of the position.
y_prev, x2_f = sp.symbols("y_prev x2_f", real=True)
tau_v, tau_d, kp, ki, kd = sp.symbols("tau_v tau_d kp ki kd", positive=True)
x2n, e_i, e_g, i_pid, v_f, vn, ed = sp.symbols("x2n e_i e_g i_pid v_f vn ed", real=True)
STC_STATES = (y_prev, x2_f, v)
PID_STATES = (y_prev, v_f, i_pid)


dy = sp.Symbol("dy", real=True)


def filtered_difference(state: sp.Symbol, tau: sp.Symbol) -> sp.Expr:
    """First-order low-pass (time constant tau, exact for a held input) of dy/T, dy = y - y_prev."""
    a = sp.exp(-T / tau)
    return a * state + ((1 - a) / T) * dy


def stc_steps() -> tuple[tuple[Step, ...], tuple[Step, ...]]:
    """Baseline STC of the paper's comparison: eq. (19), (23) with x2_hat replaced by a filtered
    difference of y and no disturbance estimate.  Returns (locals, state updates)."""
    local = (
        Step(dy, y - y_prev, "baseline", "position difference over one period"),
        Step(x2n, filtered_difference(x2_f, tau_v), "baseline", "velocity by filtered difference"),
        Step(e2, x2n - r_dot, "eq. (19)", "velocity error"),
        Step(ey, y - r, "eq. (19)", "position error"),
        Step(s, c1 * ey + e2, "eq. (19)", "sliding variable"),
        Step(sg, sp.sign(s), "eq. (23)", "sgn(s), with sgn(0) = 0"),
        Step(ssq, sp.sqrt(sp.Abs(s)) * sg, "eq. (23)", "|s|^(1/2) sgn(s)"),
        Step(w, r_ddot - v, "eq. (23)", "feed-forward minus integral"),
        Step(u_eq, w / g0 - (c1 / g0) * e2 - (k1 / g0) * ssq, "eq. (23) without d_hat",
             "unsaturated command"),
        Step(u, Saturate(u_eq, u_min, u_max), "saturation", "applied command, limited to [u_min, u_max]"),
        Step(sgi, IntegralGate(sg, u_eq, u, -1, u_min, u_max), "anti-windup",
             "sgn(s) while integrating, 0 while the integral would deepen saturation"),
    )
    updates = (
        Step(y_prev, y, "baseline", "position for the next difference"),
        Step(x2_f, x2n, "baseline", "filtered velocity"),
        Step(v, v + (T * k2) * sgi, "eq. (23), forward Euler", "STC integral"),
    )
    return local, updates


def pid_steps() -> tuple[tuple[Step, ...], tuple[Step, ...]]:
    """Baseline PID: u = kp e + i + kd (r_dot - filtered y'), derivative on the measurement (no
    kick from a reference step), integral by forward Euler with conditional integration."""
    local = (
        Step(e_i, r - y, "PID", "position error"),
        Step(dy, y - y_prev, "PID", "position difference over one period"),
        Step(vn, filtered_difference(v_f, tau_d), "PID", "velocity by filtered difference"),
        Step(ed, r_dot - vn, "PID", "derivative of the error (reference rate minus filtered y')"),
        Step(u_eq, kp * e_i + i_pid + kd * ed, "PID", "unsaturated command"),
        Step(u, Saturate(u_eq, u_min, u_max), "saturation", "applied command, limited to [u_min, u_max]"),
        Step(e_g, IntegralGate(e_i, u_eq, u, 1, u_min, u_max), "anti-windup",
             "error while integrating, 0 while the integral would deepen saturation"),
    )
    updates = (
        Step(y_prev, y, "PID", "position for the next difference"),
        Step(v_f, vn, "PID", "filtered velocity"),
        Step(i_pid, i_pid + (ki * T) * e_g, "PID, forward Euler", "integral term"),
    )
    return local, updates


def check_control_steps() -> None:
    """Raise if the step chain no longer equals eq. (23): a guard against editing mistakes."""
    subs: dict[sp.Symbol, sp.Expr] = {}
    for st in control_steps()[:-1]:
        subs[st.target] = st.expr.xreplace(subs)
    # expand suffices (the chain only names subexpressions) and avoids simplify's 0.6 s
    diff = sp.expand(subs[u_eq] - control_law_paper())
    if diff != 0:
        raise AssertionError(f"control steps differ from eq. (23) by {diff}")


# ----------------------------------------------------------------------------- bumpless start
# <prefix>_init(st, y0, u0): the muscle at rest at the measured position y0, held by the pressure
# u0 the valve applies when the loop closes.  Each law starts from the state in which it is at
# rest there: its first command, at y0 = r with r_dot = r_ddot = 0, is u0 (limited to the command
# range, as any command is).  Cold start (every non-position state 0) would instead command about
# u_min: the muscle drops by the whole held load before the integral or the observer catch up.
y0, u0 = sp.symbols("y0 u0", real=True)
INIT_INPUTS = (y0, u0)
u0_applied = Saturate(u0, u_min, u_max)      # the pressure as a command of the law


@dataclass(frozen=True)
class Init:
    """The initial value ``expr`` (in y0, u0 and the gains) of one state, with the equation it implements."""

    state: sp.Symbol
    expr: sp.Expr
    equation: str


def eso_stc_init() -> tuple[Init, ...]:
    """Observer at rest at y0 (x1_hat' = x2_hat' = 0 with e = 0), holding u0: eq. (7) at rest,
    0 = d_hat + g0 u, gives the lumped disturbance the held pressure balances; with v = 0 the
    command of eq. (23) at s = 0 is -d_hat / g0 = u0."""
    return (Init(x1_hat, y0, "eq. (6) at rest: x1_hat = y0 (e = 0)"),
            Init(x2_hat, sp.Integer(0), "eq. (6) at rest: x2_hat = 0 (x1' = 0)"),
            Init(d_hat, -g0 * u0_applied,
                 "eq. (7) at rest: d_hat = -g0 u0, the disturbance the held pressure balances"),
            Init(v, sp.Integer(0), "eq. (23): v = 0, so that u = -d_hat / g0 = u0 at s = 0"))


def stc_init() -> tuple[Init, ...]:
    """Baseline STC at rest: no disturbance estimate, so the integral carries the held load:
    eq. (23) at s = 0 is u = -v / g0, which is u0 for v = -g0 u0."""
    return (Init(y_prev, y0, "baseline at rest: y_prev = y0 (no difference)"),
            Init(x2_f, sp.Integer(0), "baseline at rest: x2_f = 0"),
            Init(v, -g0 * u0_applied, "eq. (23) at s = 0: u = -v / g0, so v = -g0 u0 gives u = u0"))


def pid_init() -> tuple[Init, ...]:
    """Baseline PID at rest: with no error and no velocity the command is the integral term."""
    return (Init(y_prev, y0, "PID at rest: y_prev = y0 (no difference)"),
            Init(v_f, sp.Integer(0), "PID at rest: v_f = 0"),
            Init(i_pid, u0_applied, "PID at rest: u = i_pid, so i_pid = u0 gives u = u0"))


def first_command(steps, init: dict) -> sp.Expr:
    """The unsaturated command ``u_eq`` of the first step from the initial state ``init``
    (state symbol -> expression) at rest on the reference: y = y0 = r, r_dot = r_ddot = 0."""
    env: dict = {y: y0, r: y0, r_dot: sp.Integer(0), r_ddot: sp.Integer(0), **init}
    for st in steps:
        env[st.target] = st.expr.xreplace(env)
        if st.target == u_eq:
            return env[u_eq]
    raise AssertionError("the steps compute no u_eq")


def check_bumpless(steps, inits: tuple[Init, ...]) -> None:
    """Raise unless the first command from ``inits`` at rest on the reference is u0 (limited)."""
    got = first_command(steps, {i.state: i.expr for i in inits})
    if sp.expand(got - u0_applied) != 0:
        raise AssertionError(f"the first command from the initial state is {got}, not {u0_applied}")
