"""Host simulation of the firmware itself: the firmware modules with the host HAL port and the
generated controller, in closed loop with the C plant (``csrc/fw_loop.c``, one cffi call per run).

Per period: plant position -> ADC counts through the board calibration of the generated
``board_config.h`` (the same centred 16-bit span as on target) -> ``hal_host_set_adc`` ->
``hal_host_tick`` (``control_task_step``) -> ``hal_host_get_dac`` -> valve counts -> bar -> plant.

Fault scenarios (``fault_flags``): ``sensor-range`` (ADC reads 0 counts from the start period on:
a broken wire), ``stuck`` (the ADC repeats the last healthy counts from the start period on),
``nan`` (the controller output of the start period is NaN; test hook compiled with
``-DFW_FAULT_INJECTION=1``), ``overrun`` (the next tick is already pending in the start period),
``adc-fail`` (the conversion fails in the start period); host only (not in ``FAULTS``, no PIL
frame flag): ``nan-input`` (the controller adapter's position input of the start period is NaN).
Each latches a fault and the DAC gets the
vent code in the period the fault is detected (for ``stuck``: when the run of identical counts
reaches ``BOARD_SENSOR_STUCK_SAMPLES``).
"""
from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen import resources
from codegen.boards import BOARDS, FAULTS
from codegen.config import Config
from codegen.experiment_program import PROGRAM_FILE, ExperimentProgram, lead_in_periods
from codegen.firmware import board_values
from codegen.firmware import firmware_config as fw_config
from host_sim.loop.plant import CSRC_DIR as PLANT_CSRC_DIR
from host_sim.loop.plant import c_cdef, c_x0, params_to_c
from host_sim.loop.simulate import _start, reference_signal, tracking_errors
from host_sim.toolchain.cdef import marked_cdef
from host_sim.toolchain.host_module import build_module

from .image import firmware_sources
from .telemetry import FRAME_SIZE

CSRC_DIR = Path(__file__).resolve().parent / "csrc"     # fw_loop.c: the firmware's loop with the C plant

FLAGS = {"adc-fail": 1, "overrun": 2, "nan": 4, "clear": 8, "sensor-range": 16, "stuck": 32, "nan-input": 64}
PERSISTENT = ("sensor-range", "stuck")   # plant-side faults that stay from the start period on

CONTROL_FAULT_BITS = {0x01: "SENSOR", 0x02: "ADC_READ", 0x04: "CONTROLLER", 0x08: "OVERRUN",
                      0x10: "REENTRY", 0x20: "VALVE", 0x40: "NOT_INIT", 0x80: "STUCK", 0x100: "STROKE"}


def fault_names(bits: int) -> str:
    return "|".join(n for b, n in CONTROL_FAULT_BITS.items() if bits & b) or "none"


@dataclass
class FwRun:
    t: np.ndarray
    r: np.ndarray          # exact reference (float64), m
    x: np.ndarray          # plant position at the sample, m
    adc: np.ndarray        # ADC counts given to the firmware
    dac: np.ndarray        # DAC counts the firmware wrote
    u: np.ndarray          # controller output (float32), bar
    pressure: np.ndarray   # valve pressure applied to the plant, bar
    faults: np.ndarray     # latched CONTROL_FAULT_* bits after each step
    flags: np.ndarray      # FW_SIM_* flags of each period
    telemetry: np.ndarray | None = None   # (n, 18) uint8: the telemetry frame of each period (telemetry.h)

    def errors(self, start: float = 0.0) -> tuple[float, float]:
        """Error_a = mean |x1d - x1|, Error_b = max |x1d - x1| over t >= start (eq. 36, 37)."""
        return tracking_errors(self, start)


def fault_flags(n: int, kind: str | None = None, start: int = 0) -> np.ndarray:
    """Per-period FW_SIM_* flags for one fault scenario."""
    flags = np.zeros(n, dtype=np.uint8)
    if kind is None:
        return flags
    if kind not in FLAGS:
        raise ValueError(f"unknown fault {kind!r}; known: {', '.join(FAULTS)}")
    if kind in PERSISTENT:
        flags[start:] |= FLAGS[kind]
    else:
        flags[start] |= FLAGS[kind]
    return flags


def loop_cdef() -> str:
    return marked_cdef(CSRC_DIR / "fw_loop.h")


FW_SOURCES = ["src/fw_float.c", "src/sensor.c", "src/valve.c", "src/trajectory.c", "src/plausibility.c",
              "src/experiment.c", "src/telemetry.c", "src/control_task.c", "src/controller.c",
              "ports/host/hal_host.c"]


class FirmwareSim:
    """One cffi build of the firmware modules + host HAL + generated controller + plant."""

    def __init__(self, module, cfg: Config, board: dict, program: ExperimentProgram | None = None):
        self.module, self.ffi, self.lib = module, module.ffi, module.lib
        self.cfg = cfg
        self.board = board
        self.program = program

    @classmethod
    def build(cls, cfg: Config, target: str = "cortex-m4f", program: ExperimentProgram | None = None) -> "FirmwareSim":
        """``program``: the identification experiment the firmware plays (``esostc firmware --experiment``)."""
        tgt = BOARDS[target]
        files = firmware_sources(cfg, tgt, program)
        with tempfile.TemporaryDirectory(prefix="esostc-fwsim-") as tmp:
            gen = Path(tmp) / "gen"
            gen.mkdir()
            for f in files:
                (gen / f.name).write_text(f.text, encoding="utf-8", newline="\n")
            fw = resources.firmware_dir()
            sources = [gen / f"{fw_config(cfg, tgt).controller.prefix}.c"] + [fw / s for s in FW_SOURCES] + \
                      [gen / f.name for f in files if f.name == PROGRAM_FILE] + \
                      [PLANT_CSRC_DIR / "pma_plant.c", CSRC_DIR / "fw_loop.c"]
            module = build_module("fwsim", c_cdef() + loop_cdef(), sources,
                                  [gen, fw / "include", fw / "ports" / "host", CSRC_DIR, PLANT_CSRC_DIR],
                                  '#include "fw_loop.h"\n', extra_cflags=["-DFW_FAULT_INJECTION=1"])
        return cls(module, cfg, board_values(cfg, tgt), program)

    # the plant's start, shared with the PIL driver
    def start(self) -> tuple[float, float]:
        r0 = float(reference_signal(self.cfg, np.zeros(1))[0][0])
        return _start(self.cfg, self.cfg.plant, r0)

    def lead_in(self) -> int:
        """Periods before the experiment's program starts (0 without one)."""
        return lead_in_periods(self.cfg.controller.sample_time) if self.program is not None else 0

    def reference(self, n: int) -> np.ndarray:
        """The reference of n periods: the config's (eq. 34), or a reference program's samples held at
        both ends (the lead-in, after the end); NaN for a valve program (the controller rests)."""
        if self.program is None:
            return reference_signal(self.cfg, np.arange(n) * self.cfg.controller.sample_time)[0]
        if self.program.column != "r":
            return np.full(n, np.nan)
        k = np.clip(np.arange(n) - self.lead_in(), 0, self.program.values.size - 1)
        return self.program.values[k]

    def periods(self, duration: float) -> int:
        return int(round(duration / self.cfg.controller.sample_time))

    def run(self, duration: float, flags: np.ndarray | None = None) -> FwRun:
        ffi, lib = self.ffi, self.lib
        T = self.cfg.controller.sample_time
        n = self.periods(duration) if flags is None else len(flags)
        flags = np.zeros(n, dtype=np.uint8) if flags is None else np.ascontiguousarray(flags, dtype=np.uint8)
        t = np.arange(n) * T
        r = self.reference(n)
        x0, p0 = self.start()
        params = ffi.new("pma_plant_params_t *", params_to_c(self.cfg.plant))
        x, p = np.empty(n), np.empty(n)
        adc, dac = np.empty(n, dtype=np.uint16), np.empty(n, dtype=np.uint16)
        u = np.empty(n, dtype=np.float32)
        faults = np.empty(n, dtype=np.uint32)
        frames = np.zeros((n, FRAME_SIZE), dtype=np.uint8)

        def ptr(a, ctype):
            return ffi.cast(ctype, ffi.from_buffer(a))

        lib.fw_loop_run(params, T, c_x0(x0), p0, n, ptr(flags, "uint8_t *"), ptr(x, "double *"),
                        ptr(adc, "uint16_t *"), ptr(dac, "uint16_t *"), ptr(u, "float *"), ptr(p, "double *"),
                        ptr(faults, "uint32_t *"), ptr(frames, "uint8_t *"))
        if lib.fw_loop_init_status() != 0:
            raise RuntimeError(f"control_task_init() refused board_config.h (status {lib.fw_loop_init_status()})")
        return FwRun(t, r, x, adc, dac, u, p, faults, flags, frames)

    def new_plant(self):
        """A fresh plant side (fw_plant_t) at the run's start, for the PIL driver."""
        fp = self.ffi.new("fw_plant_t *")
        params = self.ffi.new("pma_plant_params_t *", params_to_c(self.cfg.plant))
        x0, p0 = self.start()
        self.lib.fw_plant_begin(fp, params, self.cfg.controller.sample_time, c_x0(x0), p0)
        return fp


def settle_start(cfg: Config) -> float:
    """Metrics 'after the first period of the reference'."""
    return 1.0 / cfg.reference.frequency


def safe_within_one_period(run: FwRun, start: int, safe_counts: int = 0) -> tuple[int, bool]:
    """(first period with a latched fault, DAC at the vent code from that period on)."""
    idx = np.flatnonzero(run.faults != 0)
    if len(idx) == 0:
        return -1, False
    k = int(idx[0])
    return k, bool(np.all(run.dac[k:] == safe_counts))


def max_slew(run: FwRun, T: float) -> float:
    """Largest |du|/T of the controller output (bar/s), to size a non-binding slew limit."""
    u = run.u.astype(float)
    return float(np.max(np.abs(np.diff(u))) / T) if len(u) > 1 else 0.0


__all__ = ["FirmwareSim", "FwRun", "fault_flags", "FAULTS", "FLAGS", "fault_names", "settle_start",
           "safe_within_one_period", "max_slew", "math"]
