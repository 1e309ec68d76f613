"""The model's response to a logged command: the project's C plant run open loop, one call per run.

Identification simulates the three-element model on the command of each log hundreds of times
(every iteration of the output-error fit, every column of its Jacobian), so the run is the C plant
of ``host_sim/loop/csrc/pma_plant.c`` driven by ``csrc/open_loop.c``, built once with cffi and
cached as every host module is (``host_sim.toolchain.host_module``).

Where a run starts: the muscle at rest at ``x0``, held by the pressure that balances it there
(``codegen.operating_point.holding_pressure``, clamped to the valve's range), which is also the
valve's input before the first command. That is how a closed-loop run of the simulator starts,
and how an experiment that opens with a hold starts.
"""
from __future__ import annotations

import math
from functools import lru_cache
from types import ModuleType

import numpy as np

from codegen.config import PlantConfig
from codegen.operating_point import holding_pressure
from host_sim.loop.plant import C_SOURCE, CSRC_DIR, c_cdef, params_to_c
from host_sim.toolchain.cdef import marked_cdef
from host_sim.toolchain.host_module import build_module

OPEN_LOOP_HEADER = CSRC_DIR / "open_loop.h"
OPEN_LOOP_SOURCE = CSRC_DIR / "open_loop.c"


@lru_cache(maxsize=1)
def open_loop_module() -> ModuleType:
    """The cffi build of the C plant and its open-loop driver (built once per process, cached on disk)."""
    cdef = c_cdef() + marked_cdef(OPEN_LOOP_HEADER)
    return build_module("open_loop", cdef, [C_SOURCE, OPEN_LOOP_SOURCE], [CSRC_DIR], '#include "open_loop.h"\n')


def rest_pressure(plant: PlantConfig, x0: float) -> float:
    """The pressure holding the muscle at rest at ``x0``, within the valve's range (p_min when the
    balance has no finite solution)."""
    try:
        p = holding_pressure(plant, x0)
    except ZeroDivisionError:
        p = plant.p_min
    if not math.isfinite(p):
        p = plant.p_min
    return min(max(p, plant.p_min), plant.p_max)


def _run(plant: PlantConfig, dt: float, u: np.ndarray, x0: float,
         measure: bool) -> tuple[np.ndarray, np.ndarray | None]:
    module = open_loop_module()
    lib, ffi = module.lib, module.ffi
    u_c = np.ascontiguousarray(u, dtype=np.float64)
    x = np.empty(u_c.shape[0])
    y = np.empty(u_c.shape[0]) if measure else None
    params = ffi.new("pma_plant_params_t *", params_to_c(plant))
    with np.errstate(all="ignore"):
        lib.open_loop_run(params, float(dt), float(x0), rest_pressure(plant, float(x0)),
                          ffi.cast("double *", ffi.from_buffer(u_c)), u_c.shape[0],
                          ffi.cast("double *", ffi.from_buffer(x)), ffi.NULL,
                          ffi.cast("double *", ffi.from_buffer(y)) if y is not None else ffi.NULL)
    return x, y


def simulate(plant: PlantConfig, dt: float, u: np.ndarray, x0: float) -> np.ndarray:
    """The true position (no sensor) at each period of a run from rest at ``x0`` holding ``u[k]`` in
    period ``k``; NaN from where the plant's state goes non-finite."""
    return _run(plant, dt, u, x0, False)[0]


def simulate_measured(plant: PlantConfig, dt: float, u: np.ndarray, x0: float) -> tuple[np.ndarray, np.ndarray]:
    """``(x, y)``: the true position and the plant's sensor reading of it (quantised, biased, with the
    ``sensor_noise`` of ``plant.seed``) at each period of the same run: a simulated open-loop log."""
    x, y = _run(plant, dt, u, x0, True)
    assert y is not None
    return x, y


DIVERGED_RESIDUAL = 1.0   # m: the model's miss on a sample where it went non-finite (least squares needs finite)


def measured(plant: PlantConfig, dt: float, u: np.ndarray, y: np.ndarray, x0: float) -> np.ndarray:
    """The model's measurement of the run on command ``u`` from ``x0``: its position plus the sensor's
    bias (the noise and quantisation are what is left of ``y``); where the model went non-finite,
    ``DIVERGED_RESIDUAL`` away from the logged ``y``."""
    x = simulate(plant, dt, u, x0)
    return np.where(np.isfinite(x), x + plant.sensor_bias, y + DIVERGED_RESIDUAL)


def initial_position(y: np.ndarray, plant: PlantConfig) -> float:
    """Where a log starts, from its first samples (the fit refines it)."""
    return float(np.mean(y[:5])) - plant.sensor_bias
