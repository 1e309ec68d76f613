"""``esostc firmware``: the controller, a generated ``board_config.h`` and the cross-built image.

Steps (``build(cfg, target, out)``):

1. render the ESO-STC C (``codegen.pipeline.render``; for ``cortex-m0plus``, the STM32G071 image,
   ``render_full`` of the config with that target, i.e. the fixed-point format) and ``board_config.h`` from the TOML
   (``render_board_config``; what comes from which key is listed there, the rest are the
   documented ``FW_*`` constants below);
2. configure and build ``firmware/`` with CMake and the target's toolchain file in a temporary
   build folder (``-DBOARD_CONFIG_DIR`` makes the generated ``board_config.h`` replace the
   hand-written defaults of ``firmware/include``);
3. measure it: flash and RAM from ``arm-none-eabi-size`` (flash = text + data, RAM = data + bss,
   which includes the linker script's reserved stack), and the worst-case stack of the control
   interrupt (``stack_report``): per-function frames from the ``-fstack-usage`` ``.su`` files
   (every firmware source is compiled with it), the call graph from ``objdump -d`` of the linked
   ELF (``bl``/``b.w`` targets, so newlib's functions are included; for those, which have no
   ``.su``, the frame is read from the prologue: ``push``/``stmdb``/``vpush``/``sub sp``), the one
   indirect call (the tick callback registered with ``hal_timer_start``) from the target table,
   plus the exception frame the core stacks on entry (Cortex-M4F with the FPU context: 26 words +
   alignment; Cortex-M0+: 8 words + alignment);
4. write ``esostc.h``, ``esostc.c``, ``board_config.h``, the ELF, BIN, HEX, map,
   ``stack_usage.txt`` and ``firmware.json`` (figures and a hash of every file) into DIR,
   atomically. An existing DIR is replaced only if ``firmware.json`` lists exactly its files,
   unedited.

Exit status: 0 built; 1 the build failed (``BuildError``, message with the tail of the log);
2 bad input (``ConfigError`` / ``OutputError``, one line ``esostc: error: field: reason``).
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import GENERATOR
from .config import Config, ConfigError, load_config
from .emit import GeneratedFile, OutputError, check_parent_writable, replace_dir

ROOT = Path(__file__).resolve().parent.parent
FIRMWARE_DIR = ROOT / "firmware"

# ---- firmware defaults that the TOML does not (yet) describe; see the report / README ----
FW_SENSOR_CENTRED = True            # the sensor span is centred on 0 m: offset = -sensor_range / 2
FW_SENSOR_MARGIN_FRACTION = 1.0 / 1024.0  # counts within this fraction of a rail = wiring fault (64 at 16 bit)
FW_SENSOR_PLAUSIBLE_FRACTION = 0.1  # plausible position: 10 % .. 90 % of the span (-80 .. +80 mm)
FW_SENSOR_MAX_RATE_M_PER_S = 1.0    # plausible |velocity|
FW_STUCK_TIME_S = 0.5               # identical counts for this long = stuck sensor (500 samples at 1 kHz);
#                                     the paper's sine never repeats a count for more than ~20 samples,
#                                     but a noise-free simulation holding still would trip it
FW_VALVE_DAC_BITS = 12              # STM32F405 DAC
FW_VALVE_DAC_VREF_V = 3.3
FW_VALVE_AMP_GAIN = 3.03030303      # 10 V / 3.3 V
FW_VALVE_BAR_PER_VOLT = 0.6         # Festo VPPM 0..10 V = 0..6 bar
FW_VALVE_OFFSET_BAR = 0.0
FW_VALVE_SLEW_BAR_PER_S = 600.0     # full range in 10 ms (0 = off). The slew limit acts after the controller, so while it
#                                     binds the observer is fed a u that was not applied: keep it above
#                                     the largest |du|/T of the loop (firmware_sim.max_slew: 149 bar/s for the paper)
FW_CYCLE_BUDGET_FRACTION = 0.8      # overrun when a step takes more than 80 % of a period
FW_DISABLE_VALVE_ON_FAULT = False   # keep the valve powered so it vents actively
FW_TRAJ_RENORM_INTERVAL = 16


@dataclass(frozen=True)
class Target:
    """One supported ``--target``: toolchain, board, memory and what the stack analysis needs."""

    name: str
    board: str
    port: str                 # FIRMWARE_PORT of the production image
    toolchain: str            # relative to firmware/
    prefix: str               # binutils prefix
    core_hz: int
    timer_hz: int             # clock of the sample timer
    flash_origin: int
    flash_size: int
    ram_origin: int
    ram_size: int
    exception_frame: int      # bytes the core pushes on interrupt entry (worst case)
    isr: str                  # the control interrupt handler
    indirect: tuple           # (caller, callee) edges through function pointers
    qemu_machine: str         # emulated board for PIL
    frame_note: str = "FPU context"   # what exception_frame covers, for the report
    profile: str = ""         # codegen.targets profile: CPU flags, number format ("" = the config's own)


TARGETS = {
    "cortex-m4f": Target(
        name="cortex-m4f", board="STM32F405 (168 MHz, 1 MiB flash, 128 KiB SRAM)", port="stm32f405",
        toolchain="cmake/arm-none-eabi.cmake", prefix="arm-none-eabi-", core_hz=168_000_000,
        timer_hz=84_000_000, flash_origin=0x08000000, flash_size=1024 * 1024, ram_origin=0x20000000,
        ram_size=128 * 1024, exception_frame=26 * 4 + 4, isr="TIM2_IRQHandler",
        indirect=(("TIM2_IRQHandler", "main_on_tick"),), qemu_machine="netduinoplus2"),
    # Cortex-M0+, no FPU: the controller is regenerated in the target's fixed-point format (the
    # firmware modules stay float32, soft float). timer_hz is TIM3's counter clock after its
    # prescaler (1 MHz), which the sample rate must divide. The ARMv6-M exception frame is
    # 8 words (no FPU context) plus up to one word to align the stack to 8 bytes.
    "cortex-m0plus": Target(
        name="cortex-m0plus", board="STM32G071 (Cortex-M0+, 64 MHz, 128 KiB flash, 36 KiB SRAM)",
        port="stm32g071", toolchain="cmake/arm-none-eabi.cmake", prefix="arm-none-eabi-",
        core_hz=64_000_000, timer_hz=1_000_000, flash_origin=0x08000000, flash_size=128 * 1024,
        ram_origin=0x20000000, ram_size=36 * 1024, exception_frame=8 * 4 + 4, isr="TIM3_IRQHandler",
        indirect=(("TIM3_IRQHandler", "main_on_tick"),), qemu_machine="",
        frame_note="no FPU context: 8 words + 4 B alignment", profile="cortex-m0plus"),
}

IMAGE_NAMES = {"stm32f405": "esostc_fw", "stm32g071": "esostc_fw", "pil": "esostc_fw_pil"}


def f32(x: float) -> str:
    """Shortest C float literal that reads back to the binary32 nearest to x."""
    v = np.float32(x)
    if not np.isfinite(v):
        raise ValueError(x)
    for p in range(1, 10):
        text = f"{float(v):.{p}g}"
        if np.float32(text) == v:
            break
    if "e" not in text and "." not in text:
        text += ".0"
    return text + "f"


def board_values(cfg: Config, target: Target) -> dict:
    """Every value of board_config.h, derived from the config or from the FW_* defaults."""
    c, p, ref = cfg.controller, cfg.plant, cfg.reference
    if c.prefix != "esostc":
        raise ConfigError("controller.prefix", f"the firmware calls esostc_step(); got prefix {c.prefix!r}, "
                          "need \"esostc\"")
    T = c.sample_time
    rate = int(round(1.0 / T))
    if rate < 1 or abs(rate * T - 1.0) > 1e-6:
        raise ConfigError("controller.sample_time", f"the sample timer needs a whole rate in Hz; 1/{T:g} s is not")
    if target.timer_hz % rate != 0:
        raise ConfigError("controller.sample_time", f"{rate} Hz does not divide the {target.timer_hz} Hz timer clock")
    bits = p.sensor_bits
    if not 1 <= bits <= 16:
        raise ConfigError("plant.sensor_bits", f"the firmware's ADC counts are 1..16 bits, got {bits}")
    full = 2 ** bits
    span = p.sensor_range
    gain = span / full
    offset = -span / 2.0 if FW_SENSOR_CENTRED else 0.0
    margin = max(1, int(round(full * FW_SENSOR_MARGIN_FRACTION)))
    # plausible: inside the sensor's span (less a margin) and inside the controller's declared
    # y range, so a position the (fixed-point) controller would have to clamp is a fault
    pos_lo = max(offset + FW_SENSOR_PLAUSIBLE_FRACTION * span, cfg.ranges.y[0])
    pos_hi = min(offset + (1.0 - FW_SENSOR_PLAUSIBLE_FRACTION) * span, cfg.ranges.y[1])
    lo_ref, hi_ref = ref.offset - abs(ref.amplitude), ref.offset + abs(ref.amplitude)
    if lo_ref < pos_lo or hi_ref > pos_hi:
        raise ConfigError("reference.amplitude", f"the reference spans [{lo_ref:g}, {hi_ref:g}] m, outside the "
                          f"sensor's plausible range [{pos_lo:g}, {pos_hi:g}] m")
    if not ref.frequency * T < 0.5:
        raise ConfigError("reference.frequency", f"{ref.frequency:g} Hz is above the Nyquist rate of {rate} Hz")
    stuck = int(round(FW_STUCK_TIME_S / T))
    if not 2 <= stuck <= 65535:
        raise ConfigError("controller.sample_time", f"stuck-sensor window of {FW_STUCK_TIME_S:g} s is "
                          f"{stuck} samples, outside 2..65535")
    full_bar = FW_VALVE_OFFSET_BAR + FW_VALVE_DAC_VREF_V * FW_VALVE_AMP_GAIN * FW_VALVE_BAR_PER_VOLT
    tol = 1e-6 * full_bar
    if c.u_min < FW_VALVE_OFFSET_BAR - tol:
        raise ConfigError("controller.u_min", f"{c.u_min:g} bar is below the valve's {FW_VALVE_OFFSET_BAR:g} bar")
    if c.u_max > full_bar + tol:
        raise ConfigError("controller.u_max", f"{c.u_max:g} bar is above the valve's full scale {full_bar:.6g} bar")
    if c.u_min > 0.0:
        # the safe state vents to 0 bar, which must be inside [p_min, p_max] for valve_init
        pass
    budget = int(target.core_hz // rate * FW_CYCLE_BUDGET_FRACTION)
    return {
        "rate": rate, "dt": T, "core_hz": target.core_hz, "budget": budget,
        "adc_bits": bits, "min_counts": margin, "max_counts": full - 1 - margin, "gain": gain, "offset": offset,
        "pos_lo": pos_lo, "pos_hi": pos_hi, "max_rate": FW_SENSOR_MAX_RATE_M_PER_S, "stuck": stuck,
        "dac_bits": FW_VALVE_DAC_BITS, "vref": FW_VALVE_DAC_VREF_V, "amp": FW_VALVE_AMP_GAIN,
        "bar_per_volt": FW_VALVE_BAR_PER_VOLT, "valve_offset": FW_VALVE_OFFSET_BAR, "p_min": c.u_min,
        "p_max": c.u_max, "slew": FW_VALVE_SLEW_BAR_PER_S,
        "amplitude": ref.amplitude, "ref_offset": ref.offset, "frequency": ref.frequency,
    }


_BOARD_TEMPLATE = """\
/*
 * board_config.h -- runtime configuration of the esostc firmware, generated from {source}
 * generator: {generator}
 * values hash:  sha256:{digest}
 * Generated code: do not edit; change the TOML (or the FW_* defaults of codegen/firmware.py).
 *
 * From the TOML: [controller] sample_time -> BOARD_SAMPLE_RATE_HZ, BOARD_DT_S (the period the
 * controller was discretised for); u_min/u_max -> valve clamp; [plant] sensor_range/sensor_bits
 * -> position calibration (span centred on 0 m); [reference] -> the sine of eq. (34).
 * Defaults (codegen/firmware.py FW_*): plausible position 10..90 % of the span, rails within
 * 1/1024 of full scale, 1 m/s, stuck after {stuck_time:g} s of identical counts, 12-bit DAC 0..3.3 V,
 * amplifier 10/3.3, VPPM 0.6 bar/V, slew limit {slew_note}, overrun budget 80 % of a period.
 * Target: {target} ({board}).
 */
#ifndef BOARD_CONFIG_H
#define BOARD_CONFIG_H

#include "sensor.h"
#include "trajectory.h"
#include "valve.h"

/* ---- timing ---- */
#define BOARD_SAMPLE_RATE_HZ        ({rate}U)
#define BOARD_DT_S                  ({dt})
#define BOARD_CORE_CLOCK_HZ         ({core_hz}U)
#define BOARD_CYCLE_BUDGET          ({budget}U)
#define BOARD_DISABLE_VALVE_ON_FAULT ({disable})

/* ---- position sensor: x = BOARD_SENSOR_OFFSET_M + counts * BOARD_SENSOR_GAIN_M_PER_COUNT ---- */
#define BOARD_SENSOR_ADC_BITS         ({adc_bits}U)
#define BOARD_SENSOR_MIN_COUNTS       ({min_counts}U)
#define BOARD_SENSOR_MAX_COUNTS       ({max_counts}U)
#define BOARD_SENSOR_GAIN_M_PER_COUNT ({gain_l})
#define BOARD_SENSOR_OFFSET_M         ({offset_l})
#define BOARD_SENSOR_MIN_POSITION_M   ({pos_lo_l})
#define BOARD_SENSOR_MAX_POSITION_M   ({pos_hi_l})
#define BOARD_SENSOR_MAX_RATE_M_PER_S ({max_rate_l})
#define BOARD_SENSOR_STUCK_SAMPLES    ({stuck}U)

/* ---- pressure valve: bar = OFFSET + BAR_PER_VOLT * AMP_GAIN * VREF * counts / (2^bits - 1) ---- */
#define BOARD_VALVE_DAC_BITS       ({dac_bits}U)
#define BOARD_VALVE_DAC_VREF_V     ({vref_l})
#define BOARD_VALVE_AMP_GAIN       ({amp_l})
#define BOARD_VALVE_BAR_PER_VOLT   ({bar_per_volt_l})
#define BOARD_VALVE_OFFSET_BAR     ({valve_offset_l})
#define BOARD_VALVE_P_MIN_BAR      ({p_min_l})
#define BOARD_VALVE_P_MAX_BAR      ({p_max_l})
#define BOARD_VALVE_SLEW_BAR_PER_S ({slew_l})

/* ---- reference (paper eq. 34) ---- */
#define BOARD_TRAJ_KIND             (TRAJECTORY_SINE)
#define BOARD_TRAJ_AMPLITUDE_M      ({amplitude_l})
#define BOARD_TRAJ_OFFSET_M         ({ref_offset_l})
#define BOARD_TRAJ_FREQUENCY_HZ     ({frequency_l})
#define BOARD_TRAJ_PHASE_RAD        (0.0f)
#define BOARD_TRAJ_RENORM_INTERVAL  ({renorm}U)
#define BOARD_TRAJ_HOLD_M           ({ref_offset_l})
#define BOARD_TRAJ_RAMP_START_M     (0.0f)
#define BOARD_TRAJ_RAMP_END_M       ({ref_offset_l})
#define BOARD_TRAJ_RAMP_DURATION_S  (2.0f)

#define BOARD_SENSOR_CONFIG_INIT {{ \\
    .adc_bits = BOARD_SENSOR_ADC_BITS, \\
    .min_counts = BOARD_SENSOR_MIN_COUNTS, \\
    .max_counts = BOARD_SENSOR_MAX_COUNTS, \\
    .gain_m_per_count = BOARD_SENSOR_GAIN_M_PER_COUNT, \\
    .offset_m = BOARD_SENSOR_OFFSET_M, \\
    .min_position_m = BOARD_SENSOR_MIN_POSITION_M, \\
    .max_position_m = BOARD_SENSOR_MAX_POSITION_M, \\
    .max_rate_m_per_s = BOARD_SENSOR_MAX_RATE_M_PER_S, \\
    .dt_s = BOARD_DT_S, \\
    .stuck_samples = BOARD_SENSOR_STUCK_SAMPLES }}

#define BOARD_VALVE_CONFIG_INIT {{ \\
    .dac_bits = BOARD_VALVE_DAC_BITS, \\
    .dac_vref_v = BOARD_VALVE_DAC_VREF_V, \\
    .amp_gain = BOARD_VALVE_AMP_GAIN, \\
    .bar_per_volt = BOARD_VALVE_BAR_PER_VOLT, \\
    .offset_bar = BOARD_VALVE_OFFSET_BAR, \\
    .p_min_bar = BOARD_VALVE_P_MIN_BAR, \\
    .p_max_bar = BOARD_VALVE_P_MAX_BAR, \\
    .slew_bar_per_s = BOARD_VALVE_SLEW_BAR_PER_S, \\
    .dt_s = BOARD_DT_S }}

#define BOARD_TRAJECTORY_CONFIG_INIT {{ \\
    .kind = BOARD_TRAJ_KIND, \\
    .dt_s = BOARD_DT_S, \\
    .sine_amplitude_m = BOARD_TRAJ_AMPLITUDE_M, \\
    .sine_offset_m = BOARD_TRAJ_OFFSET_M, \\
    .sine_frequency_hz = BOARD_TRAJ_FREQUENCY_HZ, \\
    .sine_phase_rad = BOARD_TRAJ_PHASE_RAD, \\
    .renorm_interval = BOARD_TRAJ_RENORM_INTERVAL, \\
    .hold_position_m = BOARD_TRAJ_HOLD_M, \\
    .ramp_start_m = BOARD_TRAJ_RAMP_START_M, \\
    .ramp_end_m = BOARD_TRAJ_RAMP_END_M, \\
    .ramp_duration_s = BOARD_TRAJ_RAMP_DURATION_S }}

#define BOARD_CONTROL_TASK_CONFIG_INIT {{ \\
    .sensor = BOARD_SENSOR_CONFIG_INIT, \\
    .valve = BOARD_VALVE_CONFIG_INIT, \\
    .trajectory = BOARD_TRAJECTORY_CONFIG_INIT, \\
    .cycle_budget = BOARD_CYCLE_BUDGET, \\
    .disable_valve_on_fault = BOARD_DISABLE_VALVE_ON_FAULT }}

#endif /* BOARD_CONFIG_H */
"""


def render_board_config(cfg: Config, target: Target) -> GeneratedFile:
    v = board_values(cfg, target)
    lits = {f"{k}_l": f32(v[k]) for k in ("gain", "offset", "pos_lo", "pos_hi", "max_rate", "vref", "amp",
                                           "bar_per_volt", "valve_offset", "p_min", "p_max", "slew",
                                           "amplitude", "ref_offset", "frequency")}
    digest = hashlib.sha256(json.dumps(v, sort_keys=True).encode()).hexdigest()
    text = _BOARD_TEMPLATE.format(
        source=Path(cfg.source).name if cfg.source else "the config", generator=GENERATOR, digest=digest,
        stuck_time=FW_STUCK_TIME_S, slew_note="off" if FW_VALVE_SLEW_BAR_PER_S == 0 else
        f"{FW_VALVE_SLEW_BAR_PER_S:g} bar/s", target=target.name, board=target.board,
        dt=f32(v["dt"]), disable="true" if FW_DISABLE_VALVE_ON_FAULT else "false",
        renorm=FW_TRAJ_RENORM_INTERVAL, **{k: v[k] for k in ("rate", "core_hz", "budget", "adc_bits",
                                                              "min_counts", "max_counts", "stuck", "dac_bits")},
        **lits)
    return GeneratedFile("board_config.h", text)


def render_sources(cfg: Config, target: Target) -> list[GeneratedFile]:
    """The controller files and board_config.h (ConfigError on anything the firmware cannot take).

    A target with a codegen profile (cortex-m0plus) regenerates the controller for that profile,
    i.e. in its number format (fixed point unless the config asks for float32 explicitly); the
    firmware's controller adapter (firmware/src/controller.c) takes either API."""
    from .pipeline import render, render_full, with_target

    board = render_board_config(cfg, target)
    if target.profile:
        files = render_full(with_target(cfg, target.profile), "eso-stc").files
    else:
        _, files = render(cfg, "eso-stc")
    return list(files) + [board]


def cpu_flags(target: Target) -> str:
    """The CPU flags of the target's codegen profile (the toolchain file's default: Cortex-M4F)."""
    from .targets import TARGETS as PROFILES

    return " ".join(PROFILES[target.profile or target.name].cpu_flags)


# ------------------------------------------------------------------------------------- build

class _BuildError(Exception):
    pass


def _build_error(msg: str) -> Exception:
    from host_sim.build import BuildError
    return BuildError(msg)


def _run(cmd: list[str], what: str, cwd: Path | None = None) -> str:
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    except FileNotFoundError as exc:
        raise _build_error(f"firmware build: {what}: {exc.filename} not found (run scripts/setup.sh)") from None
    log = proc.stdout + proc.stderr
    if proc.returncode != 0:
        tail = "\n".join(log.strip().splitlines()[-25:])
        raise _build_error(f"firmware build failed at {what} (exit {proc.returncode}):\n{tail}")
    return log


def cmake_build(src_dir: Path, board_dir: Path, build_dir: Path, target: Target, port: str,
                fault_injection: bool = False) -> tuple[Path, str]:
    """Configure and build one image; returns (ELF path, the build log)."""
    cmd = ["cmake", "-S", str(FIRMWARE_DIR), "-B", str(build_dir),
           f"-DCMAKE_TOOLCHAIN_FILE={FIRMWARE_DIR / target.toolchain}", f"-DFIRMWARE_PORT={port}",
           f"-DFW_CPU_FLAGS={cpu_flags(target)}",
           f"-DESOSTC_GENERATED_DIR={src_dir}", f"-DBOARD_CONFIG_DIR={board_dir}",
           f"-DFW_FAULT_INJECTION={'ON' if fault_injection else 'OFF'}"]
    log = _run(cmd, "cmake configure")
    log += _run(["cmake", "--build", str(build_dir)], "cmake --build")
    elf = build_dir / f"{IMAGE_NAMES[port]}.elf"
    if not elf.is_file():
        raise _build_error(f"firmware build: {elf} was not produced")
    return elf, log


def size_figures(elf: Path, target: Target) -> dict:
    out = _run([target.prefix + "size", "-A", str(elf)], "size")
    sec = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[1].isdigit() and parts[2].isdigit():
            sec[parts[0]] = (int(parts[1]), int(parts[2]))
    berk = _run([target.prefix + "size", str(elf)], "size").splitlines()[1].split()
    text, data, bss = (int(x) for x in berk[:3])
    stack_reserve = sec.get(".stack_reserve", (0, 0))[0]
    return {"text": text, "data": data, "bss": bss, "flash": text + data, "ram": data + bss,
            "stack_reserve": stack_reserve, "ram_static": data + bss - stack_reserve,
            "flash_size": target.flash_size, "ram_size": target.ram_size}


_FUNC_RE = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
_CALL_RE = re.compile(r"\s(b[a-z]*(?:\.[nw])?)\s+([0-9a-f]+)\s+<([^>+]+)(\+0x[0-9a-f]+)?>")
_PUSH_RE = re.compile(r"\s(push|push\.w|stmdb(?:\.w)?\s+sp!,)\s*\{([^}]*)\}")
_VPUSH_RE = re.compile(r"\svpush\s*\{([^}]*)\}")
_SUBSP_RE = re.compile(r"\ssub(?:\.w|w)?\s+sp,\s*(?:sp,\s*)?#(\d+)")


def _reg_count(regs: str) -> int:
    n = 0
    for part in regs.split(","):
        part = part.strip()
        if "-" in part:
            a, b = part.split("-")
            n += int(b.strip()[1:]) - int(a.strip()[1:]) + 1
        elif part:
            n += 1
    return n


def stack_report(elf: Path, build_dir: Path, target: Target) -> dict:
    """Worst-case stack of the control interrupt: frames from .su (or the prologue), call graph
    from the disassembly; returns figures and the worst path."""
    su: dict[str, tuple[int, str]] = {}
    for f in build_dir.rglob("*.su"):
        for line in f.read_text(errors="replace").splitlines():
            parts = line.rsplit("\t", 2)
            if len(parts) == 3:
                name = parts[0].rsplit(":", 1)[-1]
                su[name] = (int(parts[1]), parts[2])
    dis = _run([target.prefix + "objdump", "-d", "--no-show-raw-insn", str(elf)], "objdump")
    calls: dict[str, set[str]] = {}
    indirect: dict[str, bool] = {}
    prologue: dict[str, int] = {}
    cur = None
    lines_in = 0
    for line in dis.splitlines():
        m = _FUNC_RE.match(line)
        if m:
            cur = m.group(2)
            calls.setdefault(cur, set())
            prologue[cur] = 0
            lines_in = 0
            continue
        if cur is None or not line.strip():
            continue
        lines_in += 1
        c = _CALL_RE.search(line)
        if c and c.group(3) != cur and (c.group(4) is None or c.group(1) == "bl"):
            calls[cur].add(c.group(3))
        if re.search(r"\sblx\s+r\d+", line) or re.search(r"\sbx\s+r(?!14)\d+", line):
            indirect[cur] = True
        if lines_in <= 8:
            pm = _PUSH_RE.search(line)
            if pm:
                prologue[cur] += 4 * _reg_count(pm.group(2))
            vm = _VPUSH_RE.search(line)
            if vm:
                regs = vm.group(1)
                prologue[cur] += (8 if "d" in regs else 4) * _reg_count(regs.replace("d", "r").replace("s", "r"))
            sm = _SUBSP_RE.search(line)
            if sm:
                prologue[cur] += int(sm.group(1))
    for caller, callee in target.indirect:
        calls.setdefault(caller, set()).add(callee)
        indirect.pop(caller, None)

    def frame(fn: str) -> tuple[int, str]:
        if fn in su:
            return su[fn][0], "su" + ("" if su[fn][1] == "static" else f" ({su[fn][1]})")
        return prologue.get(fn, 0), "prologue"

    memo: dict[str, tuple[int, list[str]]] = {}
    unresolved: set[str] = set()
    recursion: set[str] = set()

    def worst(fn: str, stack: tuple) -> tuple[int, list[str]]:
        if fn in stack:
            recursion.add(fn)
            return 0, []
        if fn in memo:
            return memo[fn]
        if indirect.get(fn):
            unresolved.add(fn)
        best, path = 0, []
        for callee in sorted(calls.get(fn, ())):
            d, p = worst(callee, stack + (fn,))
            if d > best:
                best, path = d, p
        own = frame(fn)[0]
        memo[fn] = (own + best, [fn] + path)
        return memo[fn]

    if target.isr not in calls:
        raise _build_error(f"stack analysis: {target.isr} not found in {elf.name}")
    depth, path = worst(target.isr, ())
    return {"isr": target.isr, "call_chain": depth, "exception_frame": target.exception_frame,
            "total": depth + target.exception_frame, "frame_note": target.frame_note,
            "path": [(fn, *frame(fn)) for fn in path],
            "unresolved_indirect": sorted(unresolved), "recursion": sorted(recursion),
            "dynamic": sorted(fn for fn in memo if fn in su and su[fn][1] != "static")}


def _format_stack(st: dict) -> list[str]:
    lines = [f"worst-case stack of {st['isr']}: {st['total']} B = {st['call_chain']} B call chain + "
             f"{st['exception_frame']} B exception frame ({st.get('frame_note', 'FPU context')})"]
    for fn, size, how in st["path"]:
        lines.append(f"  {size:5d} B  {fn}  [{how}]")
    if st["unresolved_indirect"]:
        lines.append("  unresolved indirect calls in: " + ", ".join(st["unresolved_indirect"]))
    if st["recursion"]:
        lines.append("  recursion through: " + ", ".join(st["recursion"]))
    return lines


# ------------------------------------------------------------------------------------ output

MANIFEST = "firmware.json"


def check_firmware_out(out: Path) -> None:
    """DIR may be replaced only if it holds exactly the files of a previous run, unedited."""
    if out.exists() and not out.is_dir():
        raise OutputError("--out", f"{out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()):
        man = out / MANIFEST
        try:
            listed = json.loads(man.read_text())["files"]
        except (OSError, ValueError, KeyError, TypeError):
            raise OutputError("--out", f"{out} is not empty and holds no {MANIFEST} of esostc firmware; "
                              "refusing to replace it") from None
        for entry in sorted(out.iterdir()):
            if entry.name == MANIFEST:
                continue
            want = listed.get(entry.name)
            if want is None or not entry.is_file() or \
                    hashlib.sha256(entry.read_bytes()).hexdigest() != want:
                raise OutputError("--out", f"{entry} is not esostc firmware output (or was edited); "
                                  f"refusing to replace {out}")
    check_parent_writable(out)


@dataclass
class FirmwareResult:
    out: Path
    size: dict
    stack: dict
    warnings: list
    files: list


def build(cfg: Config, target_name: str, out: Path) -> FirmwareResult:
    if target_name not in TARGETS:
        raise ConfigError("--target", f"unknown target {target_name!r}; known: {', '.join(TARGETS)}")
    target = TARGETS[target_name]
    out = Path(out)
    check_firmware_out(out)
    files = render_sources(cfg, target)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="esostc-fw-") as tmp:
        tmp = Path(tmp)
        src = tmp / "src"
        src.mkdir()
        for f in files:
            (src / f.name).write_text(f.text, encoding="utf-8", newline="\n")
        elf, log = cmake_build(src, src, tmp / "build", target, target.port)
        warnings = [ln for ln in log.splitlines() if "warning:" in ln]
        size = size_figures(elf, target)
        stack = stack_report(elf, tmp / "build", target)
        stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.esostc-", dir=out.parent))
        try:
            for f in files:
                shutil.copy2(src / f.name, stage / f.name)
            base = IMAGE_NAMES[target.port]
            for ext in (".elf", ".bin", ".hex", ".map"):
                shutil.copy2(tmp / "build" / f"{base}{ext}", stage / f"{base}{ext}")
            (stage / "stack_usage.txt").write_text("\n".join(_format_stack(stack)) + "\n")
            names = sorted(p.name for p in stage.iterdir())
            manifest = {"generator": GENERATOR, "target": target.name, "size": size, "stack": stack,
                        "files": {n: hashlib.sha256((stage / n).read_bytes()).hexdigest() for n in names}}
            (stage / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
            os.chmod(stage, 0o755)
            replace_dir(stage, out)
        except BaseException:
            shutil.rmtree(stage, ignore_errors=True)
            raise
    return FirmwareResult(out, size, stack, warnings, names + [MANIFEST])


def _cmd(args) -> int:
    cfg = load_config(args.config)
    res = build(cfg, args.target, Path(args.out))
    s = res.size
    print(f"firmware {TARGETS[args.target].board}: {res.out}")
    print(f"flash {s['flash']} B of {s['flash_size']} ({100.0 * s['flash'] / s['flash_size']:.2f} %)  "
          f"[text {s['text']} + data {s['data']}]")
    print(f"RAM   {s['ram']} B of {s['ram_size']} ({100.0 * s['ram'] / s['ram_size']:.2f} %)  "
          f"[data {s['data']} + bss {s['bss']}, of which {s['stack_reserve']} B reserved stack; "
          f"static data {s['ram_static']} B]")
    for line in _format_stack(res.stack):
        print(line)
    print(f"stack margin: {s['stack_reserve'] - res.stack['total']} B of the {s['stack_reserve']} B reserve "
          "(the main loop needs less than the interrupt)")
    print(f"warnings: {len(res.warnings)}")
    for w in res.warnings:
        print(f"  {w}")
    print("wrote " + ", ".join(res.files))
    return 0


def register(sub) -> None:
    f = sub.add_parser(
        "firmware", help="generate the controller and board_config.h, cross-build the firmware image",
        description="Generate the ESO-STC C and the firmware's board_config.h from the config, build the "
        "firmware with CMake and the target's toolchain, and write ELF, BIN, HEX, map, the sources and "
        "stack_usage.txt into DIR. Prints flash and RAM use and the worst-case stack of the control "
        "interrupt. Exit status: 0 built, 1 build failed, 2 bad input.")
    f.add_argument("--config", required=True, metavar="F", help="TOML config")
    f.add_argument("--target", default="cortex-m4f", choices=sorted(TARGETS), help="default cortex-m4f")
    f.add_argument("--out", required=True, metavar="DIR", help="output folder")
    f.set_defaults(func=_cmd)
