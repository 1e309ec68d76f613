"""Tests of the PMA plant simulation: host_sim/plant.py and host_sim/csrc/pma_plant.c.

Expectations come from closed forms (static equilibrium, lag step response, LTI matrix
exponential), from scipy's DOP853 and from known splitmix64 outputs, not from the code
under test.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
import shutil
import subprocess
from fractions import Fraction

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from codegen.config import Config, ConfigError, PlantConfig, load_config, parse_config
from host_sim.loop.plant import (
    C_HEADER,
    C_SOURCE,
    DELAY_HISTORY,
    PmaPlant,
    SplitMix64,
    c_cdef,
    c_x0,
    delay_split,
    params_to_c,
    static_equilibrium,
)

from helpers import ROOT

pytestmark = [pytest.mark.cc]   # the C plant, built with cffi

NOMINAL = PlantConfig()


def cfg_with(**kw) -> PlantConfig:
    return dataclasses.replace(NOMINAL, **kw)


def closed_form_eq(cfg: PlantConfig, p: float) -> float:
    m = cfg.mass + cfg.load
    return (cfg.f0 + cfg.f1 * p - m * cfg.gravity) / (cfg.k0 + cfg.k1 * p)


# --------------------------------------------------------------------------------------
# C build: the ``clib`` fixture of tests/host/conftest.py (the C plant alone, built once per module)
# --------------------------------------------------------------------------------------


class CPlant:
    """Thin wrapper of the C plant with the Python API."""

    def __init__(self, clib, cfg: PlantConfig, dt: float, x0: float | None = None, p0: float = 0.0):
        self.ffi, self.lib = clib.ffi, clib.lib
        self.prm = self.ffi.new("pma_plant_params_t *", params_to_c(cfg))
        self.st = self.ffi.new("pma_plant_t *")
        self.lib.pma_plant_init(self.st, self.prm, dt, c_x0(x0), p0)

    def step(self, u: float) -> None:
        self.lib.pma_plant_step(self.st, u)

    def measure(self) -> float:
        return self.lib.pma_plant_measure(self.st)

    def counts(self, x: float) -> int:
        return self.lib.pma_plant_counts(self.st, x)

    @property
    def x(self) -> float:
        return self.lib.pma_plant_x(self.st)

    @property
    def xdot(self) -> float:
        return self.lib.pma_plant_xdot(self.st)

    @property
    def pressure(self) -> float:
        return self.lib.pma_plant_pressure(self.st)


def test_c_compiles_warning_free(tmp_path):
    gcc = shutil.which("gcc")
    assert gcc is not None, "gcc not installed: run scripts/setup.sh"
    flags = ("-std=c99 -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wdouble-promotion -Wshadow "
             "-Werror").split()
    res = subprocess.run(
        [gcc, *flags, "-c", str(C_SOURCE), "-o", str(tmp_path / "pma_plant.o")],
        capture_output=True, text=True,
    )
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""


# --------------------------------------------------------------------------------------
# Static equilibrium
# --------------------------------------------------------------------------------------
def test_static_equilibrium_closed_form():
    cfg = cfg_with(load=1.5)
    for p in (0.0, 1.0, 2.5, 6.0):
        assert static_equilibrium(cfg, p) == pytest.approx(closed_form_eq(cfg, p), rel=1e-15, abs=0.0)
    # nominal numbers by hand: m = 2.9 + 1.5 = 4.4; P = 2: (-165 + 584 - 43.164) / 13800
    assert static_equilibrium(cfg, 2.0) == pytest.approx((-165.0 + 584.0 - 4.4 * 9.81) / 13800.0, rel=1e-14)


@pytest.mark.parametrize("load", [0.0, 1.5, 2.5])
@pytest.mark.parametrize("pressure", [0.5, 2.0, 4.5])
def test_static_equilibrium_reached(load, pressure):
    """From rest 1 mm below and 1 mm above the equilibrium, hold the pressure: x settles on the
    closed form. The slowest pole is about (k0 + k1 P) / b >= 2.4 1/s, so the hold is 10 s
    (dt = 10 ms, the held pressure solved exactly; the tail is then < 1e-13 m)."""
    cfg = cfg_with(load=load)
    x_eq = closed_form_eq(cfg, pressure)
    for offset in (-1e-3, 1e-3):  # below: inflating branch, above: deflating branch
        plant = PmaPlant(cfg, 0.01)
        plant.reset(x0=x_eq + offset, p0=pressure)
        assert plant.x == x_eq + offset and plant.xdot == 0.0 and plant.pressure == pressure
        for _ in range(1000):
            plant.step(pressure)
        assert abs(plant.x - x_eq) < 1e-9, (load, pressure, offset, plant.x - x_eq)
        assert abs(plant.xdot) < 1e-9


def test_reset_without_x0_starts_at_equilibrium_and_stays():
    cfg = cfg_with(load=2.5)
    plant = PmaPlant(cfg, 1e-3)
    plant.reset(None, 3.0)
    assert plant.x == pytest.approx(closed_form_eq(cfg, 3.0), rel=1e-14)
    assert plant.xdot == 0.0 and plant.pressure == 3.0
    for _ in range(200):
        plant.step(3.0)
    assert abs(plant.x - closed_form_eq(cfg, 3.0)) < 1e-14
    # the initial pressure is clamped to the valve range
    plant.reset(None, 9.0)
    assert plant.pressure == cfg.p_max
    assert plant.x == pytest.approx(closed_form_eq(cfg, cfg.p_max), rel=1e-14)
    # the constructor uses cfg.x0
    assert PmaPlant(cfg_with(x0=0.0123), 1e-3).x == 0.0123


# --------------------------------------------------------------------------------------
# Direction-dependent damping
# --------------------------------------------------------------------------------------
DAMP_CFG = cfg_with(b1i=300.0, b1d=120.0, load=1.5)
DAMP_P = 2.0


def _lti_solution(cfg: PlantConfig, p: float, b: float, x0: float, v0: float, t: float):
    """Exact solution of m x'' + b x' + k x = F at constant pressure (no branch switch)."""
    m = cfg.mass + cfg.load
    k = cfg.k0 + cfg.k1 * p
    x_eq = closed_form_eq(cfg, p)
    a = np.array([[0.0, 1.0], [-k / m, -b / m]])
    z = expm(a * t) @ np.array([x0 - x_eq, v0])
    return z[0] + x_eq, z[1]


@pytest.mark.parametrize("v0", [0.05, -0.05])
def test_damping_instantaneous_deceleration(v0):
    """At the equilibrium only damping acts: x'' = -b v / m, b from the direction of v."""
    cfg = dataclasses.replace(DAMP_CFG, substeps=1)
    m = cfg.mass + cfg.load
    b_expected = (cfg.b0i + cfg.b1i * DAMP_P) if v0 >= 0 else (cfg.b0d + cfg.b1d * DAMP_P)
    b_other = (cfg.b0d + cfg.b1d * DAMP_P) if v0 >= 0 else (cfg.b0i + cfg.b1i * DAMP_P)
    a_expected = -b_expected * v0 / m
    a_other = -b_other * v0 / m
    dt = 1e-9
    plant = PmaPlant(cfg, dt)
    x_eq = closed_form_eq(cfg, DAMP_P)
    plant.set_state(x_eq, v0, DAMP_P)
    plant.step(DAMP_P)
    a_measured = (plant.xdot - v0) / dt
    print(f"v0={v0}: a={a_measured:.9g}, expected {a_expected:.9g}, other branch {a_other:.9g}")
    assert a_measured == pytest.approx(a_expected, rel=1e-5)
    assert abs(a_measured - a_other) > 0.1 * abs(a_expected)


@pytest.mark.parametrize("v0", [0.05, -0.05])
def test_damping_branch_over_an_interval(v0):
    """Over 3 ms (no velocity sign change yet) the trajectory is the LTI solution with the
    damping of the direction of motion, and clearly not the other one."""
    cfg = DAMP_CFG
    dt = 1e-3
    b_in = cfg.b0i + cfg.b1i * DAMP_P
    b_de = cfg.b0d + cfg.b1d * DAMP_P
    b_expected, b_other = (b_in, b_de) if v0 >= 0 else (b_de, b_in)
    x_eq = closed_form_eq(cfg, DAMP_P)
    plant = PmaPlant(cfg, dt)
    plant.set_state(x_eq, v0, DAMP_P)
    for k in range(1, 4):
        plant.step(DAMP_P)
        assert math.copysign(1.0, plant.xdot) == math.copysign(1.0, v0)
        x_ref, v_ref = _lti_solution(cfg, DAMP_P, b_expected, x_eq, v0, k * dt)
        x_oth, _ = _lti_solution(cfg, DAMP_P, b_other, x_eq, v0, k * dt)
        assert abs(plant.x - x_ref) < 1e-12
        assert abs(plant.xdot - v_ref) < 1e-9
        assert abs(plant.x - x_oth) > 1e-6


# --------------------------------------------------------------------------------------
# Valve
# --------------------------------------------------------------------------------------
def test_valve_lag_step_response():
    tau, dt = 0.02, 1e-3
    cfg = cfg_with(valve_tau=tau)
    plant = PmaPlant(cfg, dt)
    plant.reset(None, 0.0)
    for k in range(1, 201):
        plant.step(4.0)
        t = k * dt
        assert abs(plant.pressure - 4.0 * (1.0 - math.exp(-t / tau))) < 1e-12, k
    # from a non-zero pressure downwards
    plant.reset(None, 3.0)
    for k in range(1, 101):
        plant.step(1.0)
        assert abs(plant.pressure - (1.0 + 2.0 * math.exp(-k * dt / tau))) < 1e-12, k


def test_valve_clamps_the_command():
    tau, dt = 0.01, 1e-3
    cfg = cfg_with(valve_tau=tau, p_min=0.5, p_max=5.0)
    plant = PmaPlant(cfg, dt)
    plant.reset(None, 2.0)
    for k in range(1, 51):
        plant.step(10.0)  # clamped to 5
        assert abs(plant.pressure - (5.0 - 3.0 * math.exp(-k * dt / tau))) < 1e-12
    plant.reset(None, 2.0)
    for k in range(1, 51):
        plant.step(-3.0)  # clamped to 0.5
        assert abs(plant.pressure - (0.5 + 1.5 * math.exp(-k * dt / tau))) < 1e-12
    for _ in range(500):
        plant.step(-3.0)
    assert abs(plant.pressure - 0.5) < 1e-12


def test_ideal_valve_is_instantaneous_and_clamped():
    cfg = cfg_with(valve_tau=0.0, p_min=0.5, p_max=5.0)
    dt = 1e-3
    plant = PmaPlant(cfg, dt)
    plant.reset(None, 1.0)
    x_start = plant.x
    plant.step(3.0)
    assert plant.pressure == 3.0
    # the mechanics saw P = 3 over the whole period (moving up: inflating damping); a valve lag
    # of only 10 us would already put x off by 1.2e-6 m. Constant pressure is solved exactly.
    x_ref, v_ref = _lti_solution(cfg, 3.0, cfg.b0i + cfg.b1i * 3.0, x_start, 0.0, dt)
    assert abs(plant.x - x_ref) < 2e-11 and abs(plant.xdot - v_ref) < 2e-8
    assert abs(plant.x - x_start) > 5e-5  # it moved (6.2e-5 m)
    plant.step(7.0)
    assert plant.pressure == 5.0
    plant.step(-1.0)
    assert plant.pressure == 0.5


# --------------------------------------------------------------------------------------
# Integration accuracy
# --------------------------------------------------------------------------------------
def _sine_commands(dt: float, n: int) -> list[float]:
    return [1.5 + math.sin(2.0 * math.pi * 0.25 * k * dt) for k in range(n)]


def _reference_dop853(cfg: PlantConfig, dt: float, cmds, x0: float, p0: float) -> np.ndarray:
    """Period by period DOP853 (rtol 1e-11) with the exact lag pressure inside the period."""
    m = cfg.mass + cfg.load
    tau = cfg.valve_tau
    z = np.array([x0, 0.0])
    p_start = p0
    xs = []
    for u in cmds:
        pc = min(max(u, cfg.p_min), cfg.p_max)

        def pressure(t, pc=pc, ps=p_start):
            return pc if tau <= 0.0 else pc + (ps - pc) * math.exp(-t / tau)

        def rhs(t, zz, pressure=pressure):
            x, v = zz
            p = pressure(t)
            b = (cfg.b0i + cfg.b1i * p) if v >= 0.0 else (cfg.b0d + cfg.b1d * p)
            return [v, (cfg.f0 + cfg.f1 * p - m * cfg.gravity - b * v - (cfg.k0 + cfg.k1 * p) * x) / m]

        sol = solve_ivp(rhs, (0.0, dt), z, method="DOP853", rtol=1e-11, atol=1e-15)
        assert sol.success
        z = sol.y[:, -1]
        p_start = pressure(dt)
        xs.append(z[0])
    return np.array(xs)


@pytest.mark.parametrize("tau", [0.0, 0.02])
@pytest.mark.slow
def test_integration_accuracy_vs_dop853(tau):
    dt, n = 1e-3, 2000
    cfg = cfg_with(valve_tau=tau, b1i=50.0, b1d=20.0)
    cmds = _sine_commands(dt, n)
    x0 = closed_form_eq(cfg, 1.5)
    plant = PmaPlant(cfg, dt)  # default substeps
    plant.reset(x0, 1.5)
    xs, vs = [], []
    for u in cmds:
        plant.step(u)
        xs.append(plant.x)
        vs.append(plant.xdot)
    ref = _reference_dop853(cfg, dt, cmds, x0, 1.5)
    err = float(np.max(np.abs(np.array(xs) - ref)))
    span = float(np.ptp(ref))
    signs = np.sign(vs)
    signs = signs[signs != 0.0]
    sign_changes = int(np.sum(np.diff(signs) != 0))
    print(f"tau={tau}: substeps={cfg.substeps}, max |x - x_DOP853| = {err:.3e} m "
          f"(stroke {span:.4f} m, {sign_changes} velocity sign change(s))")
    assert span > 0.01  # a real trajectory
    assert sign_changes >= 1  # the damping switch is exercised
    # measured here: 6.9e-17 m (tau = 0: solved exactly) and 1.5e-13 m (tau = 20 ms, 4 RK4 steps per
    # period); tests/host/test_plant_accuracy.py has the [uncertainty] corners against an evented reference
    assert err < 1e-11


# --------------------------------------------------------------------------------------
# Sensor and noise generator
# --------------------------------------------------------------------------------------
def test_splitmix64_known_outputs():
    r = SplitMix64(0)
    # reference splitmix64 (Vigna) from state 0
    assert r.next_u64() == 0xE220A8397B1DCDAF
    assert r.next_u64() == 0x6E789E6AA1B965F4
    assert r.next_u64() == 0x06C45D188009454F
    u = SplitMix64(7)
    vals = [u.uniform() for _ in range(20000)]
    assert all(0.0 < v <= 1.0 for v in vals)
    assert abs(sum(vals) / len(vals) - 0.5) < 0.01


@pytest.mark.parametrize("bits", [16, 12])
def test_sensor_quantisation_and_bias(bits):
    """The span [0, 0.2] m (sensor_min = 0): counts from 0 m."""
    cfg = cfg_with(sensor_bits=bits, sensor_min=0.0, sensor_range=0.2, sensor_noise=0.0, sensor_bias=0.0)
    q = 0.2 / 2**bits
    plant = PmaPlant(cfg, 1e-3)
    assert plant.quantum == q
    for k in (0, 1, 17, 1000, 2**bits // 3):
        for frac, expect in ((0.0, k), (0.49, k), (0.51, k + 1), (-0.49, k)):
            x = (k + frac) * q
            if x < 0:
                continue
            plant.reset(x0=x)
            assert plant.measure() == pytest.approx(expect * q, rel=1e-12, abs=1e-18), (k, frac)
    # neighbouring codes are one step apart
    plant.reset(x0=100.2 * q)
    a = plant.measure()
    plant.reset(x0=101.2 * q)
    assert plant.measure() - a == pytest.approx(q, rel=1e-9)
    # clamping at both ends of the scale
    plant.reset(x0=-0.01)
    assert plant.measure() == 0.0
    plant.reset(x0=0.5)
    assert plant.measure() == pytest.approx((2**bits - 1) * q, rel=1e-14)
    assert plant.counts(0.5) == 2**bits - 1 and plant.counts(-1.0) == 0 and plant.counts(math.nan) == 0
    # bias adds after quantisation, also at the clamp
    biased = PmaPlant(dataclasses.replace(cfg, sensor_bias=-2.5e-4), 1e-3)
    biased.reset(x0=17.3 * q)
    assert biased.measure() == pytest.approx(17 * q - 2.5e-4, rel=1e-12)
    biased.reset(x0=0.5)
    assert biased.measure() == pytest.approx((2**bits - 1) * q - 2.5e-4, rel=1e-12)


def test_sensor_noise_statistics_and_reproducibility():
    sigma, bias = 1e-4, 5e-5
    cfg = cfg_with(sensor_noise=sigma, sensor_bias=bias, seed=2024)
    plant = PmaPlant(cfg, 1e-3)
    plant.reset(x0=0.05)
    base = (cfg.sensor_min + plant.counts() * plant.quantum) + bias
    n = 100_000
    y = np.array([plant.measure() for _ in range(n)])
    e = y - base
    std = float(np.std(e))
    print(f"noise: sample std {std:.4e} (target {sigma:.1e}), mean {float(np.mean(e)):.2e}")
    assert abs(std / sigma - 1.0) < 0.05
    assert abs(float(np.mean(e))) < 5 * sigma / math.sqrt(n)
    assert abs(float(np.mean(np.abs(e) < sigma)) - 0.6827) < 0.01  # Gaussian, not uniform
    # reproducible: reset reseeds; same seed -> same sequence; another seed -> another sequence
    plant.reset(x0=0.05)
    again = np.array([plant.measure() for _ in range(1000)])
    assert np.array_equal(again, y[:1000])
    other = PmaPlant(cfg, 1e-3)
    other.reset(x0=0.05)
    assert np.array_equal(np.array([other.measure() for _ in range(1000)]), y[:1000])
    third = PmaPlant(dataclasses.replace(cfg, seed=2025), 1e-3)
    third.reset(x0=0.05)
    assert not np.array_equal(np.array([third.measure() for _ in range(1000)]), y[:1000])
    # no noise: no generator draw, exact quantised value
    quiet = PmaPlant(dataclasses.replace(cfg, sensor_noise=0.0), 1e-3)
    quiet.reset(x0=0.05)
    assert quiet.measure() == base


# --------------------------------------------------------------------------------------
# C vs Python
# --------------------------------------------------------------------------------------
def test_c_rng_matches_python_bit_for_bit(clib):
    ffi, lib = clib.ffi, clib.lib
    st = ffi.new("uint64_t *", 123456789)
    py = SplitMix64(123456789)
    for _ in range(1000):
        assert lib.pma_rng_next(st) == py.next_u64()
    for _ in range(1000):
        assert lib.pma_rng_uniform(st) == py.uniform()
    for _ in range(5000):
        assert lib.pma_rng_normal(st) == py.normal()


def test_c_equilibrium_and_init(clib):
    cfg = cfg_with(load=2.5)
    prm = clib.ffi.new("pma_plant_params_t *", params_to_c(cfg))
    for p in (0.0, 1.7, 6.0):
        assert clib.lib.pma_plant_equilibrium(prm, p) == static_equilibrium(cfg, p)
    c = CPlant(clib, cfg, 1e-3, None, 2.0)
    assert c.x == static_equilibrium(cfg, 2.0) and c.xdot == 0.0 and c.pressure == 2.0
    c = CPlant(clib, cfg, 1e-3, 0.01, -4.0)
    assert c.x == 0.01 and c.pressure == cfg.p_min


@pytest.mark.parametrize("tau", [0.0, 0.015])
def test_c_matches_python_trajectory_and_measurements(clib, tau):
    dt, n = 1e-3, 2000
    cfg = cfg_with(valve_tau=tau, load=1.5, b1i=80.0, b1d=40.0, sensor_noise=2e-5,
                   sensor_bias=1e-4, seed=987654321, x0=None)
    # sine plus steps that hit both clamps
    cmds = [1.5 + 2.0 * math.sin(2.0 * math.pi * 0.5 * k * dt) + (4.0 if 700 <= k < 900 else 0.0)
            - (5.0 if 1300 <= k < 1500 else 0.0) for k in range(n)]
    py = PmaPlant(cfg, dt)
    py.reset(None, 1.5)
    c = CPlant(clib, cfg, dt, None, 1.5)
    worst = 0.0
    for u in cmds:
        py.step(u)
        c.step(u)
        ym_py, ym_c = py.measure(), c.measure()
        for a, b, scale in ((py.x, c.x, 0.1), (py.xdot, c.xdot, 1.0), (py.pressure, c.pressure, 6.0),
                            (ym_py, ym_c, 0.1)):
            d = abs(a - b) / scale
            worst = max(worst, d)
    print(f"tau={tau}: max relative C-Python difference over {n} steps: {worst:.3e}")
    assert worst <= 1e-12


# --------------------------------------------------------------------------------------
# Transport delay, valve slew limit (issue 11, item 2)
# --------------------------------------------------------------------------------------
DT = 1e-3


def _clamp(cfg: PlantConfig, u: float) -> float:
    return min(max(u, cfg.p_min), cfg.p_max)


def _square_commands(n: int) -> list[float]:
    """Large steps (some beyond both clamps) plus a sine: exercises rate limit and clamps."""
    out = []
    for k in range(n):
        u = 1.5 + 1.0 * math.sin(2.0 * math.pi * 3.0 * k * DT)
        if (k // 40) % 3 == 1:
            u += 4.0  # above p_max
        elif (k // 40) % 3 == 2:
            u -= 3.0  # below p_min
        out.append(u)
    return out


def test_history_length_is_one_constant():
    text = C_HEADER.read_text(encoding="utf-8")
    assert "double u_hist[4096];" in c_cdef()
    assert "#define PMA_PLANT_HISTORY 4096u" in text
    assert DELAY_HISTORY == 4096
    # the config accepts exactly the delays that history holds (4096 - 2 whole periods; one more is
    # refused by the config and by the plant alike); 0.2 ms periods keep them inside the 1 s maximum
    dt = 0.0002
    longest = _parse(controller={"sample_time": dt}, plant={"delay": 4094 * dt}).plant
    assert delay_split(longest.delay, dt) == (4094, 0.0)
    with pytest.raises(ConfigError) as exc:
        _parse(controller={"sample_time": dt}, plant={"delay": 4095 * dt})
    assert exc.value.field == "plant.delay"
    with pytest.raises(ValueError, match="delay"):
        delay_split(4095 * dt, dt)


def test_delay_split():
    assert delay_split(0.0, DT) == (0, 0.0)
    assert delay_split(-1.0, DT) == (0, 0.0)
    assert delay_split(math.nan, DT) == (0, 0.0)
    n, s = delay_split(0.3 * DT, DT)
    assert n == 0 and s == 0.3 * DT
    n, s = delay_split(1.7 * DT, DT)
    assert n == 1 and abs(s - 0.7 * DT) < 1e-18
    assert delay_split(2 * DT, DT) == (2, 0.0)
    assert 0.07 / 0.01 != 7.0  # 7.000000000000001: taken as 7 whole periods
    assert delay_split(0.07, 0.01) == (7, 0.0)
    assert delay_split(0.003, 0.001) == (3, 0.0)
    assert delay_split(1.0, DT) == (1000, 0.0)
    assert delay_split((DELAY_HISTORY - 2) * DT, DT) == (DELAY_HISTORY - 2, 0.0)
    with pytest.raises(ValueError, match="delay"):
        delay_split((DELAY_HISTORY - 1) * DT, DT)
    with pytest.raises(ValueError, match="delay"):
        PmaPlant(cfg_with(delay=5.0), DT)


def _run(plant, cmds):
    out = []
    for u in cmds:
        plant.step(u)
        out.append((plant.x, plant.xdot, plant.pressure, plant.measure()))
    return out


C_VS_PY_CASES = [
    # (delay in periods, valve_tau, valve_rate, sensor_noise)
    (0.0, 0.0, 0.0, 0.0),
    (0.3, 0.0, 0.0, 0.0),
    (1.7, 0.0, 0.0, 0.0),
    (2.0, 0.0, 0.0, 0.0),
    (0.3, 0.015, 0.0, 0.0),
    (1.7, 0.015, 0.0, 0.0),
    (2.0, 0.015, 0.0, 0.0),
    (0.0, 0.015, 80.0, 0.0),
    (0.0, 0.0, 80.0, 0.0),
    (0.5, 0.015, 80.0, 0.0),
    (1.7, 0.015, 80.0, 0.0),
    (1.7, 0.0, 80.0, 0.0),
    (2.0, 0.01, 200.0, 0.0),
    (1.7, 0.015, 80.0, 3e-5),
    (0.3, 0.0, 0.0, 3e-5),
]


@pytest.mark.parametrize("delay_periods,tau,rate,noise", C_VS_PY_CASES)
def test_c_matches_python_bit_for_bit_with_delay_and_rate(clib, delay_periods, tau, rate, noise):
    cfg = cfg_with(delay=delay_periods * DT, valve_tau=tau, valve_rate=rate, sensor_noise=noise,
                   sensor_bias=-2e-5, seed=4242, load=1.0, b1i=60.0, b1d=30.0, substeps=7)
    cmds = _square_commands(600)
    py = PmaPlant(cfg, DT)
    py.reset(None, 2.0)
    c = CPlant(clib, cfg, DT, None, 2.0)
    a, b = _run(py, cmds), _run(c, cmds)
    assert a == b  # exact equality of x, xdot, pressure and the measurement, every period
    assert max(abs(r[2] - 2.0) for r in a) > 1.0  # the valve moved


@pytest.mark.parametrize("tau,rate", [(0.0, 0.0), (0.015, 0.0), (0.01, 120.0), (0.0, 120.0)])
@pytest.mark.parametrize("periods,delay,dt", [(1, 1 * DT, DT), (2, 2 * DT, DT), (3, 0.003, DT), (7, 0.07, 0.01)])
def test_whole_period_delay_is_a_shifted_command_sequence(clib, tau, rate, periods, delay, dt):
    """Delay n T == the delay-free plant fed [p_init] * n + u[:-n] (0.07 / 0.01 is
    7.000000000000001 in binary: still 7 periods)."""
    p_init = 2.5
    base = cfg_with(valve_tau=tau, valve_rate=rate, load=1.5)
    cmds = _square_commands(400)
    shifted = [p_init] * periods + cmds[:-periods]
    delayed = PmaPlant(dataclasses.replace(base, delay=delay), dt)
    delayed.reset(None, p_init)
    plain = PmaPlant(base, dt)
    plain.reset(None, p_init)
    a, b = _run(delayed, cmds), _run(plain, shifted)
    assert a == b
    c = CPlant(clib, dataclasses.replace(base, delay=delay), dt, None, p_init)
    assert _run(c, cmds) == a
    # and the delay is real: without it the trajectory differs
    undelayed = PmaPlant(base, dt)
    undelayed.reset(None, p_init)
    assert max(abs(r[0] - q[0]) for r, q in zip(_run(undelayed, cmds), a)) > 1e-4


def test_valve_input_before_the_first_command_is_the_initial_pressure():
    """Ideal valve, delay 2.5 T, start at rest at 1 bar, command 5 bar from the first period:
    the pressure stays 1 bar for two periods, switches to 5 bar half-way through the third."""
    cfg = cfg_with(delay=2.5 * DT, valve_tau=0.0)
    plant = PmaPlant(cfg, DT)
    plant.reset(None, 1.0)
    x_eq = closed_form_eq(cfg, 1.0)
    for _ in range(2):
        plant.step(5.0)
        assert plant.pressure == 1.0
        assert abs(plant.x - x_eq) < 1e-15 and abs(plant.xdot) < 1e-13
    plant.step(5.0)
    assert plant.pressure == 5.0
    # rest for the first half of the period, then half a period at 5 bar (moving up: inflating
    # damping): the LTI solution over T / 2
    x_ref, v_ref = _lti_solution(cfg, 5.0, cfg.b0i + cfg.b1i * 5.0, x_eq, 0.0, 0.5 * DT)
    assert abs(plant.x - x_ref) < 2e-11 and abs(plant.xdot - v_ref) < 2e-8
    assert plant.x - x_eq > 1e-5  # it moved
    # with the lag the initial pressure is also the target before the first command
    lag = PmaPlant(cfg_with(delay=2.5 * DT, valve_tau=0.02), DT)
    lag.reset(None, 1.0)
    lag.step(5.0)
    lag.step(5.0)
    assert lag.pressure == 1.0


def _reference_delay_dop853(cfg: PlantConfig, dt: float, cmds, x0: float, p0: float):
    """DOP853 (rtol 1e-11) of x, v and (for a valve with lag) P' = clip((c - P) / tau, -R, R),
    piecewise between the instants where the delayed target c(t) = clamp(u(t - D)) changes
    (k T and j T + D); the target on a piece is read at its midpoint."""
    m = cfg.mass + cfg.load
    tau, rate, delay = cfg.valve_tau, cfg.valve_rate, cfg.delay
    n = len(cmds)
    p_init = _clamp(cfg, p0)
    cuts = sorted({k * dt for k in range(n + 1)} | {j * dt + delay for j in range(n) if j * dt + delay < n * dt})

    def target(t):
        j = math.floor((t - delay) / dt)
        return p_init if j < 0 else _clamp(cfg, cmds[j])

    z = np.array([x0, 0.0, p_init])
    xs, ps = [], []
    for a, b in itertools.pairwise(cuts):
        c = target(0.5 * (a + b))

        def rhs(t, zz, c=c):
            x, v, p = zz
            if tau > 0.0:
                dp = (c - p) / tau
                if rate > 0.0:
                    dp = min(max(dp, -rate), rate)
            else:
                p, dp = c, 0.0
            bb = (cfg.b0i + cfg.b1i * p) if v >= 0.0 else (cfg.b0d + cfg.b1d * p)
            return [v, (cfg.f0 + cfg.f1 * p - m * cfg.gravity - bb * v - (cfg.k0 + cfg.k1 * p) * x) / m, dp]

        sol = solve_ivp(rhs, (a, b), z, method="DOP853", rtol=1e-11, atol=1e-14)
        assert sol.success
        z = sol.y[:, -1]
        if tau <= 0.0:
            z[2] = c
        if abs(b / dt - round(b / dt)) < 1e-9:
            xs.append(z[0])
            ps.append(z[2])
    return np.array(xs), np.array(ps)


@pytest.mark.parametrize("tau,rate", [(0.0, 0.0), (0.015, 0.0), (0.015, 60.0)])
@pytest.mark.parametrize("delay_periods", [0.5, 1.3, 0.37])
@pytest.mark.slow
def test_fractional_delay_matches_fine_reference(tau, rate, delay_periods):
    """0.5 T falls on an RK4 step boundary (4 steps a period), 0.37 T inside a step, 1.3 T
    1e-19 s after a period boundary (a sliver of a piece)."""
    n = 600
    cfg = cfg_with(delay=delay_periods * DT, valve_tau=tau, valve_rate=rate, b1i=50.0, b1d=20.0)
    cmds = [1.5 + 1.2 * math.sin(2.0 * math.pi * 2.0 * k * DT) + (2.5 if 200 <= k < 300 else 0.0)
            for k in range(n)]
    x0 = closed_form_eq(cfg, 1.5)
    plant = PmaPlant(cfg, DT)
    plant.reset(x0, 1.5)
    xs, ps = [], []
    for u in cmds:
        plant.step(u)
        xs.append(plant.x)
        ps.append(plant.pressure)
    x_ref, p_ref = _reference_delay_dop853(cfg, DT, cmds, x0, 1.5)
    assert len(x_ref) == n
    err_x = float(np.max(np.abs(np.array(xs) - x_ref)))
    err_p = float(np.max(np.abs(np.array(ps) - p_ref)))
    # the same plant and reference without the delay: the delay must add no error of its own
    nodelay_cfg = dataclasses.replace(cfg, delay=0.0)
    nodelay = PmaPlant(nodelay_cfg, DT)
    nodelay.reset(x0, 1.5)
    xs0 = []
    for u in cmds:
        nodelay.step(u)
        xs0.append(nodelay.x)
    x_ref0, _ = _reference_delay_dop853(nodelay_cfg, DT, cmds, x0, 1.5)
    err0 = float(np.max(np.abs(np.array(xs0) - x_ref0)))
    effect = float(np.max(np.abs(np.array(xs0) - x_ref)))
    print(f"delay {delay_periods} T, tau {tau}, rate {rate}: |x - ref| {err_x:.3e} m (without delay "
          f"{err0:.3e} m), |P - ref| {err_p:.3e} bar, delay effect {effect:.3e} m")
    # measured: 1.0e-10 .. 3.4e-10 m (lag; its 15 ms take 3 RK4 steps a period), 4.9e-11 .. 1.5e-10 m
    # (lag + rate limit), 1.5e-16 ..
    # 3.7e-15 m (ideal valve: solved exactly, the reversal where the 2.5 bar drop comes located in
    # closed form; 5.6e-9 m with the RK4 of before, which did not locate it)
    assert err_x < (1e-13 if tau == 0.0 else 5e-10)
    assert err_x <= 1.1 * err0 + 2e-10
    assert err_p < 1e-8  # the reference's own error (the plant's pressure is the closed form)
    assert effect > 1e3 * err_x


@pytest.mark.parametrize("tau", [0.0, 0.004, 0.03])
@pytest.mark.parametrize("delay_periods", [0.0, 1.7])
def test_slew_limit_is_never_exceeded(tau, delay_periods):
    rate = 150.0  # bar/s: 0.15 bar per period
    cfg = cfg_with(valve_tau=tau, valve_rate=rate, delay=delay_periods * DT)
    plant = PmaPlant(cfg, DT)
    plant.reset(None, 1.0)
    prev = plant.pressure
    steps = []
    for u in _square_commands(1200):
        plant.step(u)
        steps.append(abs(plant.pressure - prev))
        prev = plant.pressure
        assert cfg.p_min - 1e-12 <= plant.pressure <= cfg.p_max + 1e-12
    worst = max(steps)
    print(f"tau {tau}, delay {delay_periods} T: largest |dP| per period {worst:.6g} bar (limit {rate * DT:g})")
    assert worst <= rate * DT + 1e-12
    assert worst > 0.999 * rate * DT  # the limit is active
    # and the target is still reached: hold 6 bar long enough (30 tau)
    for _ in range(1000):
        plant.step(6.0)
    assert abs(plant.pressure - 6.0) < 1e-9


def test_slew_limited_ramp_closed_form():
    """From 1 bar to 5 bar at R = 100 bar/s: an ideal valve ramps 0.1 bar per period for 40
    periods and then holds; with the lag tau = 10 ms the ramp ends when 5 - P = R tau = 1 bar,
    at s1 = 30 ms, and the exponential follows: P = 5 - exp(-(t - s1) / tau)."""
    rate, tau = 100.0, 0.01
    ideal = PmaPlant(cfg_with(valve_rate=rate), DT)
    ideal.reset(None, 1.0)
    for k in range(1, 61):
        ideal.step(5.0)
        assert abs(ideal.pressure - min(1.0 + rate * k * DT, 5.0)) < 1e-12, k
    lag = PmaPlant(cfg_with(valve_rate=rate, valve_tau=tau), DT)
    lag.reset(None, 1.0)
    s1 = (4.0 - rate * tau) / rate
    for k in range(1, 121):
        lag.step(5.0)
        t = k * DT
        expect = 1.0 + rate * t if t < s1 else 5.0 - rate * tau * math.exp(-(t - s1) / tau)
        assert abs(lag.pressure - expect) < 1e-12, k
    # below the rate the lag alone acts (|e| = 0.5 bar <= R tau = 1 bar)
    small = PmaPlant(cfg_with(valve_rate=rate, valve_tau=tau), DT)
    small.reset(None, 1.0)
    for k in range(1, 51):
        small.step(1.5)
        assert abs(small.pressure - (1.5 - 0.5 * math.exp(-k * DT / tau))) < 1e-12


def test_c_cuts_an_overlong_delay_to_the_history(clib):
    """The C cannot refuse: a delay beyond the history acts as DELAY_HISTORY - 2 periods."""
    cfg = cfg_with(substeps=1, valve_tau=0.0)
    n_max = DELAY_HISTORY - 2
    c = CPlant(clib, dataclasses.replace(cfg, delay=(DELAY_HISTORY + 100) * DT), DT, None, 1.0)
    ref = CPlant(clib, dataclasses.replace(cfg, delay=n_max * DT), DT, None, 1.0)
    for k in range(n_max + 3):
        u = 4.0 if k < 2 else 2.0
        c.step(u)
        ref.step(u)
        assert (c.x, c.pressure) == (ref.x, ref.pressure)
        assert c.pressure == (1.0 if k < n_max else 4.0 if k < n_max + 2 else 2.0), k


# --------------------------------------------------------------------------------------
# Sensor span [sensor_min, sensor_min + sensor_range]
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("lo,span,bits", [(-0.05, 0.25, 16), (-0.1, 0.4, 12), (0.02, 0.1, 10)])
def test_sensor_span_reads_negative_positions_and_clamps(clib, lo, span, bits):
    cfg = cfg_with(sensor_min=lo, sensor_range=span, sensor_bits=bits)
    q = span / 2**bits
    top = 2**bits - 1
    plant = PmaPlant(cfg, DT)
    c = CPlant(clib, cfg, DT, 0.0, 0.0)
    assert plant.quantum == q
    for k in (0, 1, 5, 2**bits // 5, 2**bits // 2, top - 1, top):
        for frac, expect in ((0.0, k), (0.3, k), (0.7, k + 1), (-0.3, k)):
            x = lo + (k + frac) * q
            expect = min(max(expect, 0), top)
            assert plant.counts(x) == expect and c.counts(x) == expect, (k, frac)
            plant.reset(x0=x)
            assert plant.measure() == pytest.approx(lo + expect * q, rel=0.0, abs=1e-15)
    # negative positions inside the span are read as such, to within half a quantum
    for x in (-0.049, -0.03, -0.001, -1e-5):
        if lo <= x:
            plant.reset(x0=x)
            assert abs(plant.measure() - x) <= 0.5 * q + 1e-15
            assert plant.measure() < 0.0 or x > -0.5 * q
    # clamping at both ends of the span
    for x, counts, y in ((lo - 0.01, 0, lo), (lo - 5.0, 0, lo), (lo + span + 0.01, top, lo + top * q),
                         (math.inf, top, lo + top * q), (-math.inf, 0, lo), (math.nan, 0, lo)):
        assert plant.counts(x) == counts and c.counts(x) == counts, x
        if math.isfinite(x):
            plant.reset(x0=x)
            assert plant.measure() == pytest.approx(y, rel=0.0, abs=1e-15)
    # C and Python measure the same
    for x in np.linspace(lo - 0.02, lo + span + 0.02, 257):
        plant.reset(x0=float(x))
        c.lib.pma_plant_set_state(c.st, float(x), 0.0, 0.0)
        assert plant.measure() == c.measure()
    # and count the same at the half-count boundaries and a double either side (the C multiplies by 1 / q
    # when q is a power of two, as for the 0.25 m span, and divides otherwise)
    for k in range(0, top, max(1, top // 97)):
        mid = lo + (k + 0.5) * q
        for x in (math.nextafter(mid, -math.inf), mid, math.nextafter(mid, math.inf)):
            assert plant.counts(x) == c.counts(x), (k, x)


def test_default_sensor_span_covers_the_default_ranges():
    cfg = Config()
    lo, hi = cfg.ranges.y
    assert cfg.plant.sensor_min == lo == -0.05
    assert cfg.plant.sensor_min + cfg.plant.sensor_range == hi == 0.2
    assert PmaPlant(cfg.plant, DT).quantum == 0.25 / 65536  # exact: 0.25 is a power of two


# --------------------------------------------------------------------------------------
# Configuration checks of the new [plant] keys and of the command limits
# --------------------------------------------------------------------------------------
_CONTROLLER = {"beta1": 113.4, "beta2": 1.4e5, "beta3": 1.0e6, "c1": 173.9, "k1": 7.97, "k2": 193.6,
               "g0": 100.4, "sample_time": 0.001}


def _parse(**sections):
    data = {"controller": dict(_CONTROLLER)}
    for name, table in sections.items():
        data.setdefault(name, {}).update(table)
    return parse_config(data)


@pytest.mark.parametrize("sections,field,word", [
    ({"plant": {"delay": -0.001}}, "plant.delay", "negative"),
    ({"plant": {"valve_rate": -1.0}}, "plant.valve_rate", "negative"),
    ({"plant": {"delay": 1.5}}, "plant.delay", "maximum"),
    ({"plant": {"delay": 0.5}, "controller": {"sample_time": 1e-4}}, "plant.delay", "at most 4094"),
    ({"plant": {"sensor_min": -0.04}}, "plant.sensor_min", "ranges.y"),
    ({"plant": {"sensor_range": 0.2}}, "plant.sensor_range", "ranges.y"),
    ({"ranges": {"y": [-0.1, 0.2]}}, "plant.sensor_min", "ranges.y"),
    ({"ranges": {"y": [-0.05, 0.3]}}, "plant.sensor_range", "ranges.y"),
    ({"controller": {"u_min": -0.5}}, "controller.u_min", "plant.p_min"),
    ({"controller": {"u_max": 7.0}}, "controller.u_max", "plant.p_max"),
    ({"plant": {"p_min": 0.5}}, "controller.u_min", "plant.p_min"),
    ({"plant": {"p_max": 5.0}}, "controller.u_max", "plant.p_max"),
])
def test_config_refuses(sections, field, word):
    with pytest.raises(ConfigError) as exc:
        _parse(**sections)
    msg = str(exc.value)
    print(msg)
    assert exc.value.field == field
    assert msg.startswith(field + ": ") and "\n" not in msg
    assert word in msg


def test_config_accepts():
    cfg = _parse(plant={"delay": 0.00037, "valve_rate": 120.0})
    assert cfg.plant.delay == 0.00037 and cfg.plant.valve_rate == 120.0
    assert _parse(plant={"delay": 1.0}).plant.delay == 1.0  # the maximum
    # the sensor span must cover ranges.y = [-0.05, 0.2] m: from sensor_min = -0.1 the shortest
    # range is 0.3 m, computed here in exact decimals (in binary floating point -0.1 + 0.3 falls short
    # of 0.2 by 3e-17 m, which the config forgives); a nanometre less is refused
    y_lo, y_hi, sensor_min = Fraction("-0.05"), Fraction("0.2"), Fraction("-0.1")
    shortest = float(y_hi - sensor_min)
    assert _parse(plant={"sensor_min": float(sensor_min), "sensor_range": shortest}).plant.sensor_range == shortest
    with pytest.raises(ConfigError, match="plant.sensor_range"):
        _parse(plant={"sensor_min": float(sensor_min), "sensor_range": shortest - 1e-9})
    # and sensor_min at most ranges.y's bottom
    assert _parse(plant={"sensor_min": float(y_lo), "sensor_range": 0.25}).plant.sensor_min == float(y_lo)
    with pytest.raises(ConfigError, match="plant.sensor_min"):
        _parse(plant={"sensor_min": float(y_lo) + 1e-9, "sensor_range": 0.25})
    # command limits equal to, or inside, the valve's range
    assert _parse(controller={"u_min": 0.5, "u_max": 5.5}).controller.u_max == 5.5
    assert _parse(plant={"p_min": -1.0, "p_max": 8.0}).plant.p_max == 8.0


def test_paper_example_loads_with_the_new_keys():
    cfg = load_config(ROOT / "examples" / "paper.toml")
    assert cfg.plant == Config().plant
    assert cfg.plant.delay == 0.0 and cfg.plant.valve_rate == 0.0
    assert cfg.plant.sensor_min <= cfg.ranges.y[0]
    assert cfg.plant.sensor_min + cfg.plant.sensor_range >= cfg.ranges.y[1]
