"""Accuracy of the plant's integrator (host_sim/loop/plant.py, host_sim/loop/csrc/pma_plant.c) against
an independent DOP853 reference (rtol 1e-12) that stops at every zero of the velocity and restarts on
the other damping branch; on the corners of examples/paper.toml's [uncertainty]. Also: a reversal
inside a period against the closed form, the step-count rule, and C == Python on these runs.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.optimize import brentq

from codegen.config import PlantConfig, load_config
from host_sim.loop.plant import PmaPlant, auto_steps, c_x0, params_to_c

from helpers import PAPER

pytestmark = [pytest.mark.cc]

CFG = load_config(PAPER)
T = CFG.controller.sample_time
RANGES = {key: (lo, hi) for key, lo, hi in CFG.uncertainty.ranges}
P_START = 1.6  # bar, the run starts at rest at the equilibrium of this pressure


def corner(**ends: str) -> PlantConfig:
    """The paper's plant with the named [uncertainty] keys at their "lo" or "hi" end."""
    values = {key: RANGES[key][0 if end == "lo" else 1] for key, end in ends.items()}
    return dataclasses.replace(CFG.plant, **values)


# heaviest and softest, longest lag and delay, pressure-dependent damping (any real [plant] key may be
# an [uncertainty] key; the paper's has none of b1i, b1d, so they are set here); lightest and stiffest
# on the ideal valve and on the lag; the 10 ms lag on the nominal muscle
CORNERS = {
    "heavy-soft-lag-delay-b1": dataclasses.replace(
        corner(load="hi", valve_tau="hi", delay="hi", k0="lo", k1="lo", b0i="lo", b0d="lo", f0="hi", f1="hi"),
        b1i=300.0, b1d=120.0),
    "light-stiff-ideal-delay": corner(load="lo", valve_tau="lo", delay="hi", k0="hi", k1="hi", b0i="lo",
                                      b0d="lo", f0="lo", f1="lo"),
    "light-stiff-lag": dataclasses.replace(
        corner(load="lo", valve_tau="hi", k0="hi", k1="hi", b0i="hi", b0d="hi"), delay=0.37 * T),
    "nominal-lag-10ms": dataclasses.replace(CFG.plant, valve_tau=0.01),
    # the shortest lag the 4 steps a period cover (a shorter one takes ceil(4 T / valve_tau)): the tightest
    "nominal-lag-1ms": dataclasses.replace(CFG.plant, valve_tau=0.001),
}


def commands(n: int) -> list[float]:
    """A chirp (0.5 Hz rising 16 Hz per s) with a 37 Hz ripple like a tracking loop's, a 2.5 bar
    pulse and a 1.5 bar dip: the velocity reverses many times, inside periods."""
    out = []
    for k in range(n):
        t = k * T
        u = P_START + 1.2 * math.sin(2 * math.pi * (0.5 + 8.0 * t) * t) + 0.3 * math.sin(2 * math.pi * 37 * t)
        if 300 <= k < 420:
            u += 2.5
        if 700 <= k < 760:
            u -= 1.5
        out.append(u)
    return out


def equilibrium(cfg: PlantConfig, p: float) -> float:
    m = cfg.mass + cfg.load
    return (cfg.f0 + cfg.f1 * p - m * cfg.gravity) / (cfg.k0 + cfg.k1 * p)


def reference(cfg: PlantConfig, dt: float, cmds: list[float], x0: float, p0: float) -> np.ndarray:
    """Positions at the period ends: DOP853 (rtol 1e-12, atol 1e-16) between the instants where the
    valve target clamp(u(t - delay)) changes, the exact lag pressure on each such interval, and
    terminal events at the velocity's zeros (restarted there at v = 0 on the branch the acceleration
    gives). No slew limit (the corners have none)."""
    assert cfg.valve_rate == 0.0
    m = cfg.mass + cfg.load
    mg = m * cfg.gravity
    tau, delay = cfg.valve_tau, cfg.delay
    n = len(cmds)
    clamp = lambda u: min(max(u, cfg.p_min), cfg.p_max)  # noqa: E731
    raw = sorted({k * dt for k in range(n + 1)} | {j * dt + delay for j in range(n) if 0 < j * dt + delay < n * dt})
    cuts = [raw[0]]
    for t in raw[1:]:  # a delay of whole periods cuts where the periods do
        if t - cuts[-1] > 1e-12 * dt:
            cuts.append(t)
        elif abs(t / dt - round(t / dt)) < 1e-9:
            cuts[-1] = t

    def target(t: float) -> float:
        j = math.floor((t - delay) / dt + 1e-9)
        return clamp(p0) if j < 0 else clamp(cmds[j])

    x, v, p = x0, 0.0, clamp(p0)
    xs = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        c, pa = target(0.5 * (a + b)), p

        def pressure(t, c=c, pa=pa, a=a):
            return c if tau <= 0.0 else c + (pa - c) * math.exp(-(t - a) / tau)

        t = a
        while t < b:
            pt = pressure(t)
            up = v > 0 or (v == 0 and cfg.f0 + cfg.f1 * pt - mg - (cfg.k0 + cfg.k1 * pt) * x >= 0)
            b0, b1, sign = (cfg.b0i, cfg.b1i, 1.0) if up else (cfg.b0d, cfg.b1d, -1.0)

            def rhs(tt, z, b0=b0, b1=b1):
                pp = pressure(tt)
                return [z[1], (cfg.f0 + cfg.f1 * pp - mg - (b0 + b1 * pp) * z[1] - (cfg.k0 + cfg.k1 * pp) * z[0]) / m]

            def zero(tt, z, sign=sign):
                return z[1] + sign * 1e-18  # crossed only once v has the other sign (not at a start at v = 0)
            zero.terminal = True

            sol = solve_ivp(rhs, (t, b), [x, v], method="DOP853", rtol=1e-12, atol=1e-16, events=zero)
            assert sol.status >= 0
            if sol.status == 1:
                t, x, v = float(sol.t_events[0][0]), float(sol.y_events[0][0][0]), 0.0
            else:
                t, x, v = b, float(sol.y[0, -1]), float(sol.y[1, -1])
        p = pressure(b)
        if abs(b / dt - round(b / dt)) < 1e-9:
            xs.append(x)
    return np.array(xs)


def run_both(clib, cfg: PlantConfig, cmds: list[float], x0: float, p0: float):
    """Python and C positions and velocities at the period ends."""
    py = PmaPlant(cfg, T)
    py.reset(x0, p0)
    ffi, lib = clib.ffi, clib.lib
    prm = ffi.new("pma_plant_params_t *", params_to_c(cfg))
    st = ffi.new("pma_plant_t *")
    lib.pma_plant_init(st, prm, T, c_x0(x0), p0)
    out = np.empty((len(cmds), 4))
    for k, u in enumerate(cmds):
        py.step(u)
        lib.pma_plant_step(st, u)
        out[k] = (py.x, py.xdot, lib.pma_plant_x(st), lib.pma_plant_xdot(st))
    return out


@pytest.mark.parametrize("name", list(CORNERS))
def test_position_within_1e9_m_of_dop853_on_the_corners(clib, name):
    cfg = CORNERS[name]
    cmds = commands(800)
    x0 = equilibrium(cfg, P_START)
    got = run_both(clib, cfg, cmds, x0, P_START)
    assert np.array_equal(got[:, :2], got[:, 2:])  # C == Python, bit for bit
    ref = reference(cfg, T, cmds, x0, P_START)
    err = float(np.max(np.abs(got[:, 0] - ref)))
    signs = np.sign(got[:, 1])
    reversals = int(np.sum(np.diff(signs[signs != 0]) != 0))
    print(f"{name}: valve_tau {cfg.valve_tau * 1e3:g} ms, delay {cfg.delay * 1e3:g} ms, load {cfg.load:g} kg, "
          f"{auto_steps(cfg, T)} RK4 steps per varying period: max |x - x_DOP853| = {err:.2e} m, "
          f"{reversals} reversals, stroke {np.ptp(ref) * 1e3:.1f} mm")
    assert reversals >= 10 and np.ptp(ref) > 0.01  # the damping switch and a real stroke are exercised
    # measured: 1.2e-10 m (heavy, 20 ms lag), 2e-16 m (ideal valve), 2.5e-10 m (light, 20 ms lag),
    # 6.0e-10 m (10 ms lag; each on 3 RK4 steps a period, the long-lag rule), 9.5e-10 m (1 ms lag, 4 steps)
    assert err <= 1e-9



@pytest.mark.parametrize("draw", range(6))
def test_long_lag_rule_within_1e9_m_on_drawn_plants(clib, draw):
    """At the long-lag threshold (valve_tau = 10 T, the shortest lag that takes 3 RK4 steps a period)
    on plants drawn from [uncertainty] (two draws each, every other with a fractional delay): within
    1e-9 m of DOP853 (measured: 6.6e-10 m the worst of 60 draws, a light muscle; 1.8e-10 m on 4 steps)."""
    rng = np.random.default_rng(draw)
    worst = 0.0
    for j in range(2):
        values = {key: float(rng.uniform(lo, hi)) for key, (lo, hi) in RANGES.items()
                  if key in ("load", "f0", "f1", "k0", "k1", "b0i", "b0d", "delay")}
        if j == 0:
            values["delay"] = 0.0
        cfg = dataclasses.replace(CFG.plant, valve_tau=10.0 * T, **values)
        assert auto_steps(cfg, T) == 3
        cmds = commands(800)
        x0 = equilibrium(cfg, P_START)
        got = run_both(clib, cfg, cmds, x0, P_START)
        assert np.array_equal(got[:, :2], got[:, 2:])
        worst = max(worst, float(np.max(np.abs(got[:, 0] - reference(cfg, T, cmds, x0, P_START)))))
    print(f"draw {draw}: max |x - x_DOP853| = {worst:.2e} m")
    assert worst <= 1e-9

def _lti(cfg: PlantConfig, p: float, b: float, y0: float, v0: float, s: float) -> np.ndarray:
    """Closed form (matrix exponential) of y = x - x_eq, v at constant pressure on one branch."""
    m = cfg.mass + cfg.load
    k = cfg.k0 + cfg.k1 * p
    return expm(np.array([[0.0, 1.0], [-k / m, -b / m]]) * s) @ np.array([y0, v0])


def test_reversal_inside_a_period_at_constant_pressure(clib):
    """From the equilibrium moving up at 2 cm/s, the pressure held: the muscle overshoots and comes
    back, the velocity's zero inside period 9 (8.56 T); up to it the inflating branch's solution, after it the
    deflating one's from v = 0. The plant follows this to rounding; ignoring the switch would be off
    by micrometres."""
    cfg = dataclasses.replace(CORNERS["heavy-soft-lag-delay-b1"], valve_tau=0.0, delay=0.0)
    p = 2.0
    x_eq = equilibrium(cfg, p)
    b_up, b_down = cfg.b0i + cfg.b1i * p, cfg.b0d + cfg.b1d * p
    s_zero = brentq(lambda s: _lti(cfg, p, b_up, 0.0, 0.02, s)[1], 1e-6, 0.05, xtol=1e-16, rtol=1e-15)
    assert 8 * T < s_zero < 9 * T and abs(s_zero / T - round(s_zero / T)) > 0.1
    y_zero = _lti(cfg, p, b_up, 0.0, 0.02, s_zero)[0]
    plant = PmaPlant(cfg, T)
    plant.reset(x_eq, p)
    plant.set_state(x_eq, 0.02, p)
    ffi, lib = clib.ffi, clib.lib
    st = ffi.new("pma_plant_t *")
    lib.pma_plant_init(st, ffi.new("pma_plant_params_t *", params_to_c(cfg)), T, x_eq, p)
    lib.pma_plant_set_state(st, x_eq, 0.02, p)
    worst = worst_ignored = 0.0
    for k in range(1, 16):
        plant.step(p)
        lib.pma_plant_step(st, p)
        assert (plant.x, plant.xdot) == (lib.pma_plant_x(st), lib.pma_plant_xdot(st))
        s = k * T
        y = _lti(cfg, p, b_up, 0.0, 0.02, s)[0] if s < s_zero else _lti(cfg, p, b_down, y_zero, 0.0, s - s_zero)[0]
        worst = max(worst, abs(plant.x - (x_eq + y)))
        worst_ignored = max(worst_ignored, abs(_lti(cfg, p, b_up, 0.0, 0.02, s)[0] - y))
        assert (plant.xdot > 0.0) == (s < s_zero), k
    print(f"zero at {s_zero / T:.4f} T: max |x - closed form| = {worst:.2e} m (without the switch "
          f"{worst_ignored:.2e} m)")
    assert worst < 1e-15  # measured 3.5e-18 m
    assert worst_ignored > 1e-7


def test_reversal_inside_an_rk4_step_on_a_lag(clib):
    """A 5 ms lag, 4 bar for 12 periods then 0.5 bar: the velocity reverses inside an RK4 step (no
    period end near the zero), located on the step's Hermite cubic; against the reference with events."""
    cfg = dataclasses.replace(CFG.plant, valve_tau=0.005, load=1.0, b1i=200.0, b1d=-60.0)
    cmds = [4.0] * 12 + [0.5] * 40
    x0 = equilibrium(cfg, 1.0)
    got = run_both(clib, cfg, cmds, x0, 1.0)
    assert np.array_equal(got[:, :2], got[:, 2:])
    ref = reference(cfg, T, cmds, x0, 1.0)
    down = int(np.argmax(got[:, 1] < 0.0))
    assert down > 12 and got[down - 1, 1] > 0.0  # the reversal happened inside period `down`
    dev = np.abs(got[:, 0] - ref)
    err, near = float(np.max(dev)), float(np.max(dev[down - 2:down + 3]))
    print(f"reversal in period {down}: max |x - x_DOP853| = {err:.2e} m, around the reversal {near:.2e} m")
    # measured 4.6e-10 m where the 3.5 bar drop enters the lag (RK4's truncation: 16 times less with
    # twice the steps), 1.4e-11 m around the reversal
    assert err < 1e-9
    assert near < 1e-10


@pytest.mark.parametrize("tau,substeps,expected", [
    (0.0, 20, 4), (0.02, 20, 3), (0.01, 20, 3), (0.0099, 20, 4), (0.001, 20, 4), (0.0005, 20, 8),
    (0.0003, 20, 14), (1e-5, 20, 20), (0.01, 2, 2), (0.0005, 1, 1),
])
def test_steps_per_period(tau, substeps, expected):
    """max(n0, ceil(4 T / valve_tau), ceil(T max(b / m, sqrt(k / m)))) RK4 steps per period where the
    pressure varies (n0 = 3 on a lag of 10 T or more, else 4), at most substeps."""
    cfg = dataclasses.replace(CFG.plant, valve_tau=tau, substeps=substeps)
    assert auto_steps(cfg, T) == expected
    # a light mass: b0i / m = 2900 / 0.5 = 5800 1/s, 6 steps; 60 g: 49, cut to substeps
    if substeps == 20:
        assert auto_steps(dataclasses.replace(cfg, mass=0.5), T) == max(6, expected)
    assert auto_steps(dataclasses.replace(cfg, mass=0.06), T) == substeps


def test_former_fixed_grid_is_kept_for_measuring(clib):
    """params fixed_grid = 1 (benchmarks/plant_speed.py only): `substeps` RK4 steps a period; at 200
    it agrees with the present integrator on the 10 ms lag to within the latter's error against DOP853
    (6.0e-10 m on its 3 steps a period, test_position_within_1e9_m_of_dop853_on_the_corners), at 1 step
    it is off by 1.7e-7 m."""
    cfg = CORNERS["nominal-lag-10ms"]
    cmds = commands(400)
    x0 = equilibrium(cfg, P_START)
    ffi, lib = clib.ffi, clib.lib

    def positions(plant: PlantConfig, fixed_grid: bool) -> np.ndarray:
        st = ffi.new("pma_plant_t *")
        lib.pma_plant_init(st, ffi.new("pma_plant_params_t *", params_to_c(plant, fixed_grid)), T, x0, P_START)
        out = []
        for u in cmds:
            lib.pma_plant_step(st, u)
            out.append(lib.pma_plant_x(st))
        return np.array(out)

    now = positions(cfg, False)
    fine = float(np.max(np.abs(positions(dataclasses.replace(cfg, substeps=200), True) - now)))
    coarse = float(np.max(np.abs(positions(dataclasses.replace(cfg, substeps=1), True) - now)))
    print(f"fixed grid: 200 steps {fine:.1e} m, 1 step {coarse:.1e} m from the present integrator")
    assert fine < 1e-9 and coarse > 1e-8
