"""Tests of the PMA plant simulation: host_sim/plant.py and host_sim/csrc/pma_plant.c.

Expectations come from closed forms (static equilibrium, lag step response, LTI matrix
exponential), from scipy's DOP853 and from known splitmix64 outputs, not from the code
under test.
"""
from __future__ import annotations

import dataclasses
import importlib.util
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from codegen.config import PlantConfig  # noqa: E402
from host_sim.plant import (  # noqa: E402
    C_SOURCE,
    CSRC_DIR,
    PmaPlant,
    SplitMix64,
    c_cdef,
    c_x0,
    params_to_c,
    static_equilibrium,
)

NOMINAL = PlantConfig()


def cfg_with(**kw) -> PlantConfig:
    return dataclasses.replace(NOMINAL, **kw)


def closed_form_eq(cfg: PlantConfig, p: float) -> float:
    m = cfg.mass + cfg.load
    return (cfg.f0 + cfg.f1 * p - m * cfg.gravity) / (cfg.k0 + cfg.k1 * p)


# --------------------------------------------------------------------------------------
# C build (own small cffi module, in a pytest temporary directory)
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def clib(tmp_path_factory):
    import cffi
    tmp = tmp_path_factory.mktemp("pma_plant_cffi")
    ffi = cffi.FFI()
    ffi.cdef(c_cdef())
    name = "_pma_plant_test"
    ffi.set_source(
        name,
        '#include "pma_plant.h"',
        sources=[str(C_SOURCE)],
        include_dirs=[str(CSRC_DIR)],
        extra_compile_args=["-std=c99", "-O2", "-ffp-contract=off"],
        libraries=["m"],
    )
    so = ffi.compile(tmpdir=str(tmp), verbose=False)
    spec = importlib.util.spec_from_file_location(name, so)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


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
    flags = "-std=c99 -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wshadow -Werror".split()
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
    (dt = 10 ms, 20 RK4 substeps; the tail is then < 1e-13 m)."""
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
    # of only 10 us would already put x off by 1.2e-6 m. Measured RK4 error of this 2-bar step with 20
    # substeps: 3.3e-12 m, 3.3e-9 m/s (4th order: 2.0e-13 m with 40 substeps).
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
    # measured here: 4.0e-13 m (tau = 0) and 9.0e-13 m (tau = 20 ms); 1000 substeps agree with
    # DOP853 to 1.2e-15 m, 5 substeps are off by ~1e-11 m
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
    cfg = cfg_with(sensor_bits=bits, sensor_range=0.2, sensor_noise=0.0, sensor_bias=0.0)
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
    base = plant.counts() * plant.quantum + bias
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
