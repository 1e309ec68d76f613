"""The plant's cost per control period, its integrator against the one it replaced, side by side.

The C plant (host_sim/loop/csrc/pma_plant.c) replays, open loop, the command sequence of a closed-loop
run of the generated ESO-STC (8 s at 1 kHz on the paper config), once with its integrator (exact at
constant pressure, RK4 where the pressure varies, reversals located) and once with the former fixed
grid of `[plant] substeps` RK4 steps a period (``fixed_grid``, kept in the C for this measurement).
Each figure is the fastest of several repeats, the two integrators alternating, all in one C call a
run (no Python per period). Also printed: the largest position difference between the two.

    python3 benchmarks/plant_speed.py [--repeats 7]

``per_period_ns(plant, dt, u, fixed_grid)`` is the plain function behind the table.
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import sys
import tempfile
import time
from pathlib import Path

import cffi
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from codegen.config import Config, PlantConfig, load_config  # noqa: E402
from host_sim.loop.plant import C_SOURCE, CSRC_DIR, auto_steps, c_cdef, c_x0, params_to_c  # noqa: E402
from host_sim.loop.simulate import LoopModule  # noqa: E402

_RUNNER = """
void plant_replay(const pma_plant_params_t *params, double dt, double x0, double p0, const double *u,
                  uint32_t n, double *x)
{
    static pma_plant_t plant;
    uint32_t k;
    pma_plant_init(&plant, params, dt, x0, p0);
    for (k = 0u; k < n; ++k) {
        pma_plant_step(&plant, u[k]);
        x[k] = plant.x;
    }
}
"""
_lib = None


def _plant_lib():
    """The C plant and a replay loop, built once with cffi."""
    global _lib
    if _lib is None:
        ffi = cffi.FFI()
        ffi.cdef(c_cdef() + "\nvoid plant_replay(const pma_plant_params_t *params, double dt, double x0, "
                 "double p0, const double *u, uint32_t n, double *x);")
        name = "_plant_speed"
        ffi.set_source(name, '#include "pma_plant.h"\n' + _RUNNER, sources=[str(C_SOURCE)],
                       include_dirs=[str(CSRC_DIR)], extra_compile_args=["-std=c99", "-O2", "-ffp-contract=off"],
                       libraries=["m"])
        so = ffi.compile(tmpdir=tempfile.mkdtemp(prefix="plant_speed_"), verbose=False)
        spec = importlib.util.spec_from_file_location(name, so)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        _lib = mod
    return _lib


def replay(plant: PlantConfig, dt: float, u: np.ndarray, p0: float,
           fixed_grid: bool = False) -> tuple[np.ndarray, float]:
    """(the positions after each period, the wall time of the replay in s)."""
    mod = _plant_lib()
    ffi, lib = mod.ffi, mod.lib
    prm = ffi.new("pma_plant_params_t *", params_to_c(plant, fixed_grid=fixed_grid))
    u = np.ascontiguousarray(u, dtype=float)
    x = np.empty(len(u))
    began = time.perf_counter()
    lib.plant_replay(prm, dt, c_x0(plant.x0), p0, ffi.cast("double *", ffi.from_buffer(u)), len(u),
                     ffi.cast("double *", ffi.from_buffer(x)))
    return x, time.perf_counter() - began


def per_period_ns(plant: PlantConfig, dt: float, u: np.ndarray, fixed_grid: bool = False, repeats: int = 7,
                  p0: float = 1.5) -> float:
    """The plant's cost per control period (ns): the fastest of ``repeats`` replays of ``u``."""
    return min(replay(plant, dt, u, p0, fixed_grid)[1] for _ in range(repeats)) / len(u) * 1e9


def closed_loop_commands(cfg: Config, duration: float = 8.0) -> tuple[np.ndarray, float]:
    """The generated ESO-STC's commands in a closed-loop run on ``cfg`` and the run's start pressure."""
    run = LoopModule.build(cfg).run_c(cfg, duration)
    return run.u, float(run.pressure[0])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    cfg = load_config(ROOT / "examples" / "paper.toml")
    dt = cfg.controller.sample_time
    cases = [("ideal valve", {}), ("10 ms lag", {"valve_tau": 0.01}),
             ("20 ms lag, 2 ms delay, 2.5 kg", {"valve_tau": 0.02, "delay": 0.002, "load": 2.5})]
    print(f"{'plant':32s} {'RK4 x ' + str(cfg.plant.substeps):>12s} {'now':>10s} {'ratio':>6s} "
          f"{'steps':>5s} {'max |dx|':>9s}")
    for label, change in cases:
        case = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, **change))
        u, p0 = closed_loop_commands(case)
        old_ns, new_ns = [], []
        for _ in range(args.repeats):  # alternating, so both see the same machine
            old_ns.append(per_period_ns(case.plant, dt, u, True, 1, p0))
            new_ns.append(per_period_ns(case.plant, dt, u, False, 1, p0))
        x_old, _ = replay(case.plant, dt, u, p0, True)
        x_new, _ = replay(case.plant, dt, u, p0, False)
        steps = auto_steps(case.plant, dt) if case.plant.valve_tau > 0.0 else 0
        print(f"{label:32s} {min(old_ns):9.0f} ns {min(new_ns):7.0f} ns {min(old_ns) / min(new_ns):5.1f}x "
              f"{steps:5d} {float(np.max(np.abs(x_new - x_old))):9.1e}")
    print("steps: RK4 steps a period where the pressure varies (0: solved exactly); max |dx|: largest position "
          "difference from the former integrator, m (the accuracy against DOP853: tests/host/test_plant_accuracy.py)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
