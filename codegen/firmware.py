"""The firmware's generated sources: the controller and ``board_config.h`` of one board.

``render_sources(cfg, board)`` renders the ESO-STC C (for ``cortex-m0plus``, the STM32G071
image, in that target's fixed-point format) and ``board_config.h`` from the TOML
(``board_values``: the board is [firmware], ``codegen.config.FirmwareConfig``, whose defaults
are documented there; what comes from which key is listed in the template). Building, measuring
and writing the image is the host side's (``host_sim.firmware_build``).
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

from . import GENERATOR, emit
from .boards import Board
from .config import Config, ConfigError, FirmwareConfig
from .discretize import discretize
from .emit import GeneratedFile
from .experiment_program import ExperimentProgram, render_program
from .formats import StateRanges, float32
from .operating_point import initial_command
from .pipeline import RangeProvider, Rendered, cmake_lists, render_full, with_target

# plausibility monitor (firmware/include/plausibility.h): until [firmware] describes them
FW_PLAUS_BAND_COUNTS = 2            # the reading "stands still" while within +/- 2 counts of its anchor
FW_PLAUS_RESPONSE_TIME_S = 0.01     # a command change is judged once the reading stood still this long
#                                     (the plant's response: [uncertainty] delay <= 2 ms, valve lag <= 20 ms)
FW_PLAUS_COMMAND_FRACTION = 0.1     # a still reading while the command moved by more than 10 % of
#                                     [u_min, u_max] (0.6 bar) = stuck sensor; nominal and [uncertainty]
#                                     plants move it by at most 0.31 bar while the reading stands still
FW_PLAUS_SAME_TIME_S = 0.03         # identical counts this long while the reference travelled more than
FW_PLAUS_REFERENCE_COUNTS = 3       # 3 counts = stuck sensor: the nominal and [uncertainty] plants, noise-free
#                                     or not, never read identical counts for 25 periods while it moves


def board_values(cfg: Config, target: Board) -> dict:
    """Every value of board_config.h: [firmware] (``codegen.config.FirmwareConfig``; a key left
    at None from the other sections or the board) and the sections it derives from. Anything the
    firmware cannot take is a ConfigError naming the key."""
    c, p, ref, fw = cfg.controller, cfg.plant, cfg.reference, cfg.firmware
    T = c.sample_time
    rate = int(round(1.0 / T))
    if rate < 1 or abs(rate * T - 1.0) > 1e-6:
        raise ConfigError("controller.sample_time", f"the sample timer needs a whole rate in Hz; 1/{T:g} s is not")
    core_hz = _board_clock("firmware.core_clock_hz", fw.core_clock_hz, target.core_hz, target, "core clock")
    timer_hz = _board_clock("firmware.timer_clock_hz", fw.timer_clock_hz, target.timer_hz, target,
                            f"sample timer ({target.isr.split('_')[0]}) clock")
    for key, given, wired, what in (("adc_channel", fw.adc_channel, target.adc_channel, "reads the position on ADC "
                                     "input"), ("dac_channel", fw.dac_channel, target.dac_channel,
                                                "writes the valve setpoint to DAC output")):
        if given is not None and given != wired:
            raise ConfigError(f"firmware.{key}", f"{given}, but the {target.port} port {what} {wired} "
                                                 f"({target.board}); another wiring needs a port of its own")
    if timer_hz % rate != 0:
        raise ConfigError("controller.sample_time", f"{rate} Hz does not divide the {timer_hz} Hz timer clock")
    bits = p.sensor_bits
    if not 1 <= bits <= 16:
        raise ConfigError("plant.sensor_bits", f"the firmware's ADC counts are 1..16 bits, got {bits}")
    full = 2 ** bits
    counts_per_m = fw.sensor_counts_per_m if fw.sensor_counts_per_m is not None else full / p.sensor_range
    gain = 1.0 / counts_per_m
    span = full * gain
    offset = fw.sensor_offset if fw.sensor_offset is not None else p.sensor_min
    margin = max(1, int(round(full * fw.sensor_margin)))
    # plausible: inside the sensor's span (less a margin) and inside the controller's declared
    # y range, so a position the (fixed-point) controller would have to clamp is a fault
    pos_lo = max(offset + fw.sensor_plausible * span, cfg.ranges.y[0])
    pos_hi = min(offset + (1.0 - fw.sensor_plausible) * span, cfg.ranges.y[1])
    lo_ref, hi_ref = ref.offset - abs(ref.amplitude), ref.offset + abs(ref.amplitude)
    if lo_ref < pos_lo or hi_ref > pos_hi:
        key = "firmware.sensor_offset" if fw.sensor_offset is not None else (
            "firmware.sensor_counts_per_m" if fw.sensor_counts_per_m is not None else "reference.amplitude")
        raise ConfigError(key, f"the reference spans [{lo_ref:g}, {hi_ref:g}] m, outside the firmware sensor's "
                               f"plausible range [{pos_lo:g}, {pos_hi:g}] m (span [{offset:g}, {offset + span:g}] m, "
                               f"{100 * fw.sensor_plausible:g} % in from each end, within ranges.y)")
    if not ref.frequency * T < 0.5:
        raise ConfigError("reference.frequency", f"{ref.frequency:g} Hz is above the Nyquist rate of {rate} Hz")
    stuck = int(round(fw.stuck_time / T))
    if fw.stuck_time > 0.0 and not 2 <= stuck <= 65535:
        raise ConfigError("firmware.stuck_time", f"{fw.stuck_time:g} s is {stuck} samples at {rate} Hz; the "
                                                 "stuck-sensor window is 2..65535 samples (or 0 s: off)")
    stroke = stroke_limit(cfg)
    if stroke > offset + span:
        raise ConfigError("firmware.stroke_limit", f"{stroke:g} m is beyond the sensor's span "
                                                   f"[{offset:g}, {offset + span:g}] m")
    full_bar = fw.valve_offset + fw.valve_vref * fw.valve_amp_gain * fw.valve_bar_per_volt
    tol = 1e-6 * abs(full_bar)
    if c.u_min < fw.valve_offset - tol:
        raise ConfigError("controller.u_min", f"{c.u_min:g} bar is below the valve's {fw.valve_offset:g} bar "
                                              "(firmware.valve_offset)")
    if c.u_max > full_bar + tol:
        raise ConfigError("controller.u_max", f"{c.u_max:g} bar is above the valve's full scale {full_bar:.6g} bar "
                                              "(firmware.valve_offset + valve_vref * valve_amp_gain * "
                                              "valve_bar_per_volt)")
    budget = int(core_hz // rate * fw.cycle_budget)
    plaus_response = int(round(FW_PLAUS_RESPONSE_TIME_S / T))
    if plaus_response > 65535:
        raise ConfigError("controller.sample_time", f"the plausibility monitor's response time of "
                          f"{FW_PLAUS_RESPONSE_TIME_S:g} s is {plaus_response} samples, above 65535")
    plaus_same = int(round(FW_PLAUS_SAME_TIME_S / T))
    if plaus_same > 65535:
        raise ConfigError("controller.sample_time", f"the plausibility monitor's {FW_PLAUS_SAME_TIME_S:g} s of "
                          f"identical counts are {plaus_same} samples, above 65535")
    return {
        "rate": rate, "dt": T, "core_hz": core_hz, "timer_hz": timer_hz, "budget": budget,
        "adc_bits": bits, "min_counts": margin, "max_counts": full - 1 - margin, "gain": gain, "offset": offset,
        "pos_lo": pos_lo, "pos_hi": pos_hi, "max_rate": fw.sensor_max_rate, "stuck": stuck,
        "stuck_time": fw.stuck_time, "stroke_limit": stroke,
        "dac_bits": fw.valve_dac_bits, "vref": fw.valve_vref, "amp": fw.valve_amp_gain,
        "bar_per_volt": fw.valve_bar_per_volt, "valve_offset": fw.valve_offset, "p_min": c.u_min,
        "p_max": c.u_max, "slew": fw.valve_slew, "initial_bar": initial_command(cfg),
        "disable": fw.disable_valve_on_fault, "renorm": fw.renorm_interval,
        "amplitude": ref.amplitude, "ref_offset": ref.offset, "frequency": ref.frequency,
        "plaus_band": FW_PLAUS_BAND_COUNTS,
        "plaus_response": plaus_response, "plaus_command": FW_PLAUS_COMMAND_FRACTION * (c.u_max - c.u_min),
        "plaus_same": plaus_same, "plaus_reference": FW_PLAUS_REFERENCE_COUNTS * gain,
    }


def stroke_limit(cfg: Config) -> float:
    """The highest position before the firmware vents, m: [firmware] stroke_limit, by default the
    reference's maximum + ``FirmwareConfig.STROKE_MARGIN``."""
    fw, ref = cfg.firmware, cfg.reference
    return fw.stroke_limit if fw.stroke_limit is not None else \
        ref.offset + abs(ref.amplitude) + FirmwareConfig.STROKE_MARGIN


def _board_clock(key: str, given: int | None, board_hz: int, target: Board, what: str) -> int:
    """A clock of [firmware]: the board's, which the port's clock set-up produces (None: take it)."""
    if given is not None and given != board_hz:
        raise ConfigError(key, f"{given} Hz, but the {target.port} port sets its {what} up for {board_hz} Hz "
                               f"({target.board}); another clock needs a port of its own")
    return board_hz


def render_board_config(cfg: Config, target: Board, experiment: str | None = None) -> GeneratedFile:
    """board_config.h; ``experiment``: the program file's name (its table is in experiment_program.c)."""
    v = board_values(cfg, target)
    lits = {f"{k}_l": float32.literal(v[k]) for k in ("gain", "offset", "pos_lo", "pos_hi", "max_rate", "vref", "amp",
                                           "bar_per_volt", "valve_offset", "p_min", "p_max", "slew", "initial_bar",
                                           "amplitude", "ref_offset", "frequency", "stroke_limit",
                                           "plaus_command", "plaus_reference")}
    digest = hashlib.sha256(json.dumps(v, sort_keys=True).encode()).hexdigest()
    text = emit.environment().get_template("board_config.h.j2").render(
        source=Path(cfg.source).name if cfg.source else "the config", generator=GENERATOR, digest=digest,
        stuck_time=f"{v['stuck_time']:g} s" if v["stuck"] else "off", slew_note="off" if v["slew"] == 0 else
        f"{v['slew']:g} bar/s", target=target.name, board=target.board, fw=cfg.firmware, v=v, experiment=experiment,
        dt=float32.literal(v["dt"]), disable="true" if v["disable"] else "false",
        renorm=v["renorm"], **{k: v[k] for k in ("rate", "core_hz", "budget", "adc_bits",
                                                              "min_counts", "max_counts", "stuck", "dac_bits",
                                                              "plaus_band", "plaus_response", "plaus_same")},
        **lits)
    return GeneratedFile("board_config.h", text)


def firmware_config(cfg: Config, board: Board) -> Config:
    """The config the firmware's controller is generated from: a board with a codegen profile
    (cortex-m0plus) regenerates it for that profile, i.e. in its number format (fixed point
    unless the config asks for float32 explicitly)."""
    return with_target(cfg, board.profile) if board.profile else cfg


def check_firmware(cfg: Config, board: Board) -> None:
    """Everything about ``cfg`` the firmware of ``board`` refuses that is cheap to find: the board
    values and the discretised ESO-STC (stable at the sample time). Commands call it before
    their first stage line, so a refused config gets its one error line alone."""
    fw_cfg = firmware_config(cfg, board)
    board_values(fw_cfg, board)
    discretize(fw_cfg, "eso-stc")


API_HEADER = "controller_api.h"   # the firmware includes it, never <prefix>.h itself


def render_controller_api(rendered: Rendered) -> GeneratedFile:
    """``controller_api.h``: the names the firmware's controller adapter calls
    (``controller_state_t``, ``CONTROLLER_API_INIT``/``STEP``/..., ``CONTROLLER_FIXED_POINT``)
    mapped to the generated controller of the configured prefix, in its number format."""
    law = rendered.law
    env = emit.environment()
    body = env.get_template("controller_api.h.j2").render(
        prefix=law.prefix, PREFIX=law.prefix.upper())
    return emit.sealed_file(env, API_HEADER, f"{law.title}: the firmware's names for it", law,
                            rendered.number_format, law.method_note + rendered.fmt.method_note, body)


def render_sources(cfg: Config, board: Board,
                   ranges: RangeProvider | StateRanges | None = None,
                   program: ExperimentProgram | None = None) -> list[GeneratedFile]:
    """The controller files, ``controller_api.h``, the controller's ``CMakeLists.txt`` (as for
    ``generate``) and board_config.h (ConfigError on anything the firmware cannot take).

    ``cfg`` is the ``firmware_config``; ``ranges`` the host's range provider (or its ranges) that a
    fixed-point controller is lowered with (``pipeline.render_full``). The firmware's controller
    adapter (firmware/src/controller.c) takes either API, of any prefix, through ``controller_api.h``.
    ``program``: the identification experiment the firmware plays (``experiment_program.c``)."""
    board_file = render_board_config(cfg, board, program.source if program is not None else None)
    extra = [render_program(program, cfg, board_values(cfg, board), board)] if program is not None else []
    rendered = render_full(cfg, "eso-stc", ranges)
    return list(rendered.files) + [render_controller_api(rendered), cmake_lists([rendered]), board_file] + extra
