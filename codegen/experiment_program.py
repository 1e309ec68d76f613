"""The firmware's identification program (``esostc firmware --experiment FILE``): the valve
command or the reference of an ``esostc experiment`` as a knot table in flash
(``firmware/include/experiment.h``), rendered as ``experiment_program.c``.

The knots are samples of the program itself (index, value): between two knots the firmware
interpolates linearly, so a held level with a jump (steps, binary sequences) takes two knots one
sample apart and a smooth program (chirp, multi-sine) as many as keep every sample within a
tolerance: half a DAC code for a valve program (the DAC rounds the command to a code anyway), a
quarter of an ADC count for a reference. The knots are chosen greedily (the longest segment from
each knot whose straight line stays within the tolerance of every sample it spans), in one pass.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from . import GENERATOR, emit
from .boards import Board
from .config import Config, ConfigError
from .emit import GeneratedFile
from .formats import float32

PROGRAM_FILE = "experiment_program.c"
KINDS = {"u": "valve", "r": "reference"}     # the program's column -> what it drives
LEAD_IN_S = 2.0            # s the first value is held before the program: the muscle comes to rest
KNOT_BYTES = 8             # sizeof(experiment_knot_t)
FLASH_SHARE = 0.5          # the table may take at most this share of the board's flash
KNOTS_MAX = 65536          # EXPERIMENT_KNOTS_MAX
SAMPLES_MAX = 1 << 24      # EXPERIMENT_SAMPLES_MAX
FIELD = "--experiment"


@dataclass(frozen=True)
class ExperimentProgram:
    """One program as the firmware plays it: ``column`` 'u' (bar) or 'r' (m), one value per period."""

    column: str
    values: np.ndarray
    dt: float
    source: str            # the file's name, for the provenance
    sha256: str            # of the file's bytes

    @property
    def kind(self) -> str:
        return KINDS[self.column]


@dataclass(frozen=True)
class KnotTable:
    samples: tuple[int, ...]
    values: tuple[float, ...]       # float32-rounded
    tolerance: float
    lead_in: int                    # samples
    value_min: float                # of the knots: control_task_init() checks them against its limits
    value_max: float


def lead_in_periods(dt: float) -> int:
    """Periods the firmware holds the program's first value before it (``LEAD_IN_S``)."""
    return int(round(LEAD_IN_S / dt))


def knots(values: np.ndarray, tolerance: float) -> list[int]:
    """The knot indices: 0, the last sample, and greedily the farthest sample each segment reaches
    with every sample in between within ``tolerance`` of its straight line."""
    v = np.asarray(values, dtype=float)
    n = v.size
    out = [0]
    i = 0
    while i < n - 1:
        lo, hi = -np.inf, np.inf     # the slopes from knot i that keep every sample passed within tolerance
        best = i + 1
        j = i + 1
        while j < n:
            d = j - i
            slope = (v[j] - v[i]) / d
            if lo <= slope <= hi:
                best = j
            lo = max(lo, (v[j] - tolerance - v[i]) / d)
            hi = min(hi, (v[j] + tolerance - v[i]) / d)
            if lo > hi:
                break
            j += 1
        out.append(best)
        i = best
    return out


def tolerance(program: ExperimentProgram, board: dict) -> float:
    """Half a DAC code (valve) or a quarter of an ADC count (reference), in the program's unit."""
    if program.column == "u":
        bar_per_code = board["bar_per_volt"] * board["amp"] * board["vref"] / (2 ** board["dac_bits"] - 1)
        return 0.5 * bar_per_code
    return 0.25 * board["gain"]


def check_program(program: ExperimentProgram, cfg: Config, board: dict) -> None:
    """What the firmware's control_task_init() would refuse, as one line naming --experiment."""
    T = cfg.controller.sample_time
    if abs(program.dt - T) > 1e-6 * T:
        raise ConfigError(FIELD, f"its period is {program.dt:g} s, the controller's sample_time {T:g} s")
    v = program.values
    if v.size < 2 or v.size >= SAMPLES_MAX:
        raise ConfigError(FIELD, f"{v.size} samples; a program has 2..{SAMPLES_MAX - 1}")
    if not np.all(np.isfinite(v)):
        raise ConfigError(FIELD, f"a non-finite {program.column} at row {int(np.flatnonzero(~np.isfinite(v))[0]) + 1}")
    if program.column == "u":
        lo, hi, what = board["p_min"], board["p_max"], "the valve range [u_min, u_max]"
    else:
        lo, hi, what = board["pos_lo"], min(board["pos_hi"], board["stroke_limit"]), \
            "the sensor's plausible band below the stroke limit"
    bad = np.flatnonzero((v < lo) | (v > hi))
    if bad.size:
        k = int(bad[0])
        raise ConfigError(FIELD, f"{program.column} = {v[k]:g} at t = {k * T:g} s is outside {what} "
                                 f"[{lo:g}, {hi:g}]")
    if program.column == "r" and np.any(v >= board["stroke_limit"]):
        raise ConfigError(FIELD, f"the reference reaches the stroke limit {board['stroke_limit']:g} m")


def knot_table(program: ExperimentProgram, cfg: Config, board: dict, target: Board) -> KnotTable:
    check_program(program, cfg, board)
    tol = tolerance(program, board)
    idx = knots(program.values, tol)
    size = len(idx) * KNOT_BYTES
    if len(idx) > KNOTS_MAX or size > FLASH_SHARE * target.flash_size:
        raise ConfigError(FIELD, f"the program needs {len(idx)} knots ({size} B) at a tolerance of {tol:.3g}, more "
                                 f"than {100 * FLASH_SHARE:g} % of the {target.board}'s {target.flash_size} B flash; "
                                 "use a shorter --duration or --kind steps or prbs")
    vals = tuple(float(np.float32(program.values[i])) for i in idx)
    return KnotTable(tuple(idx), vals, tol, lead_in_periods(cfg.controller.sample_time), min(vals), max(vals))


def render_program(program: ExperimentProgram, cfg: Config, board: dict, target: Board) -> GeneratedFile:
    """``experiment_program.c``: the const knot table and ``board_experiment_program``."""
    table = knot_table(program, cfg, board, target)
    rows = [f"{{ {s}U, {float32.literal(v)} }}" for s, v in zip(table.samples, table.values)]
    digest = hashlib.sha256("\n".join(rows).encode()).hexdigest()
    text = emit.environment().get_template("experiment_program.c.j2").render(
        generator=GENERATOR, source=program.source, sha256=program.sha256, digest=digest, kind=program.kind,
        KIND="EXPERIMENT_VALVE" if program.column == "u" else "EXPERIMENT_REFERENCE",
        unit="bar" if program.column == "u" else "m", samples=program.values.size, n=len(rows), rows=rows,
        tolerance=f"{table.tolerance:.3g}", lead_in=table.lead_in, lead_in_s=f"{LEAD_IN_S:g}",
        dt=float32.literal(program.dt), vmin=float32.literal(table.value_min),
        vmax=float32.literal(table.value_max), target=target.name)
    return GeneratedFile(PROGRAM_FILE, text)
