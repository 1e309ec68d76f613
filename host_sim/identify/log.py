"""The bench log: one CSV format for a bench, a PIL and a simulated run, read with its checks.

A log is UTF-8 text: ``#`` comment lines (where it came from), a header row naming the columns,
then one row per control period. Columns: ``t`` (s), ``u`` (bar, the command sent to the valve),
``y`` (m, the measured position) and, optionally, ``p`` (bar, a measured muscle pressure) and
``r`` (m, the reference). ``write_log`` prints each float as its ``repr``, so a log read back
holds the very same numbers. ``read_log`` refuses, in one ``ConfigError(field, "FILE: reason")``,
anything identification would misread: a missing or unknown column, a value that is not a finite
number, a time column that is not uniform at the config's sample time, a log shorter than
``LOG_MIN_DURATION``, a command outside the valve's range, a position outside the sensor span.

A uniform log at another period is refused too, unless the caller asks to resample it
(``resample=True``, ``esostc identify --resample``): from ``RESAMPLE_FASTEST`` times faster to
``RESAMPLE_SLOWEST`` times slower than the control period, onto the controller's grid ``t0 + k T``:
``u`` as a zero-order hold (a command is held until the next one: the value in force at each new
instant), ``y``, ``p``, ``r`` linearly interpolated.
"""
from __future__ import annotations

import math
import os
import stat
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen import output
from codegen.config import Config
from codegen.errors import ConfigError, shown

LOG_COLUMNS = ("t", "u", "y")       # required: s, bar (the command sent to the valve), m (measured position)
OPTIONAL_COLUMNS = ("p", "r")       # bar (a measured muscle pressure), m (the reference)
UNITS = {"t": "s", "u": "bar", "y": "m", "p": "bar", "r": "m"}
LOG_MAX_BYTES = 64 << 20   # a log is at most 64 MiB: ten minutes at 1 kHz with every column is about 60 MB
LOG_MIN_DURATION = 2.0     # s, the shortest log identification takes
PERIOD_RTOL = 1e-6         # the log's period may differ this much (relative) from [controller] sample_time
RANGE_RTOL = 1e-9          # u and y may leave their range by this fraction of it (a conversion's last bits)
MM_PER_M = 1e3
# resampling bounds, as multiples of [controller] sample_time T: a log up to 50x faster (its u
# column still a command held for T or longer, or the hold misreads it), or up to 4x slower (y
# interpolated over 4 T still follows a valve lag of 5 ms and more; slower hides it and the delay)
RESAMPLE_FASTEST = 50.0
RESAMPLE_SLOWEST = 4.0


@dataclass(frozen=True)
class BenchLog:
    """One logged run, column by column (``p``, ``r``: None when the log has no such column)."""

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    p: np.ndarray | None
    r: np.ndarray | None
    source: str                  # the path it was read from ("" in memory)
    comments: tuple[str, ...] = ()   # its comment lines, without the leading "# "
    resampled_from: float | None = None   # s, the period the file has when read_log resampled it

    @property
    def columns(self) -> tuple[str, ...]:
        """The names of the columns this log holds, in the order a log file writes them."""
        return LOG_COLUMNS + tuple(c for c in OPTIONAL_COLUMNS if getattr(self, c) is not None)


def csv_number(cell: str) -> float:
    """A CSV cell as a float: Python's float syntax less its digit separators (float("1_0") is 10)."""
    if "_" in cell:
        raise ValueError(cell)
    return float(cell)


def read_log_bytes(path: Path, field: str, what: str = "a CSV file") -> bytes:
    """The bytes of log ``path``: a regular file of at most ``LOG_MAX_BYTES`` (checked before it is
    opened and on the open file, as the config reader does); ``what`` the file the refusal asks for."""
    def refuse(reason: str) -> ConfigError:
        return ConfigError(field, f"{path}: {reason}")

    def too_big(size: int) -> ConfigError:
        return refuse(f"{size} bytes is larger than the {LOG_MAX_BYTES >> 20} MiB a log may have")

    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            raise refuse(f"is not a regular file; give {what}")
        if st.st_size > LOG_MAX_BYTES:
            raise too_big(st.st_size)
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):   # the file opened, not one swapped in
                raise refuse(f"is not a regular file; give {what}")
            raw = fh.read(LOG_MAX_BYTES + 1)
            output.reading(fh.fileno())   # an output folder holding the log keeps it
    except FileNotFoundError:
        raise refuse("no such file") from None
    except OSError as exc:
        raise refuse(str(exc.strerror or exc)) from None
    if len(raw) > LOG_MAX_BYTES:
        raise too_big(len(raw))
    return raw


def _header(names: list[str], line: int, refuse) -> list[str]:
    known = LOG_COLUMNS + OPTIONAL_COLUMNS
    for name in names:
        if name not in known:
            raise refuse(f"line {line}: unknown column {shown(name)} (a log has the columns "
                         f"{', '.join(LOG_COLUMNS)} and optionally {', '.join(OPTIONAL_COLUMNS)})")
        if names.count(name) > 1:
            raise refuse(f"line {line}: column {name!r} appears twice")
    for name in LOG_COLUMNS:
        if name not in names:
            raise refuse(f"missing column {name!r} ({UNITS[name]}); the header row (line {line}) names "
                         f"{', '.join(names)}")
    return names


def _parse(text: str, refuse) -> tuple[list[str], np.ndarray, np.ndarray, tuple[str, ...]]:
    """Header names, data (one row per sample), the file line of each row, and the comment lines."""
    comments: list[str] = []
    names: list[str] | None = None
    rows: list[list[float]] = []
    lines: list[int] = []
    for number, raw_line in enumerate(text.splitlines(), start=1):
        line = raw_line.strip()
        if line.startswith("#"):
            comments.append(line[1:].removeprefix(" "))
            continue
        if not line:
            continue
        cells = [c.strip() for c in line.split(",")]
        if names is None:
            names = _header(cells, number, refuse)
            continue
        if len(cells) != len(names):
            raise refuse(f"line {number}: {len(cells)} values, the header names {len(names)} columns")
        row = []
        for name, cell in zip(names, cells):
            try:
                value = csv_number(cell)
            except ValueError:
                raise refuse(f"line {number}: {name} = {shown(cell)} is not a number") from None
            if not math.isfinite(value):
                raise refuse(f"line {number}: {name} is {value} (a log holds finite numbers only)")
            row.append(value)
        rows.append(row)
        lines.append(number)
    if names is None:
        raise refuse("no header row (t,u,y[,p][,r]) and no data" if comments else "empty file")
    if not rows:
        raise refuse("no data rows after the header")
    return names, np.array(rows, dtype=np.float64), np.array(lines), tuple(comments)


def _check_time(t: np.ndarray, lines: np.ndarray, cfg: Config, resample: bool, refuse) -> float | None:
    """Refuse a ``t`` that is not increasing, not uniform, too short, or (unless ``resample``) at
    another period than ``[controller] sample_time``; returns the log's period when it is to be
    resampled, else None."""
    T = cfg.controller.sample_time
    dt = np.diff(t)
    if dt.size and not np.all(dt > 0.0):
        i = int(np.flatnonzero(~(dt > 0.0))[0])
        raise refuse(f"line {lines[i + 1]}: t = {t[i + 1]:.9g} s does not increase (the row before has "
                     f"t = {t[i]:.9g} s)")
    # tolerance: the relative one, plus the rounding of t itself (t = k T printed as a decimal)
    tol = PERIOD_RTOL * T + 4.0 * float(np.spacing(np.max(np.abs(t))))
    period = T
    if dt.size:
        period = (t[-1] - t[0]) / dt.size
        off = np.abs(dt - period)
        i = int(np.argmax(off))
        if off[i] > tol:
            raise refuse(f"line {lines[i + 1]}: t steps by {dt[i]:.6g} s, the log's mean period is "
                         f"{period:.6g} s: t is not uniform (a sample missing or doubled?)")
        if abs(period - T) > tol:
            if not resample:
                raise refuse(f"the log's period is {period:.6g} s, not [controller] sample_time {T:g} s "
                             "(log at the control rate, or resample it: esostc identify --resample)")
            _check_resample_bounds(period, T, refuse)
        else:
            period = T
    covered = t.size * period
    if covered < LOG_MIN_DURATION * (1.0 - PERIOD_RTOL):
        raise refuse(f"{t.size} samples cover {covered:g} s, fewer than the {LOG_MIN_DURATION:g} s a log needs")
    return None if period == T else period


def _check_resample_bounds(period: float, T: float, refuse) -> None:
    if period < T / RESAMPLE_FASTEST:
        raise refuse(f"the log's period {period:.6g} s is more than {RESAMPLE_FASTEST:g}x faster than "
                     f"[controller] sample_time {T:g} s: too fast to resample (log at most {RESAMPLE_FASTEST:g}x "
                     "the control rate)")
    if period > RESAMPLE_SLOWEST * T:
        raise refuse(f"the log's period {period:.6g} s is more than {RESAMPLE_SLOWEST:g}x [controller] "
                     f"sample_time {T:g} s: too slow to resample (the valve lag and the delay fall between its "
                     "samples; log at the control rate)")


def _resampled(columns: dict[str, np.ndarray], period: float, T: float) -> dict[str, np.ndarray]:
    """``columns`` (uniform at ``period``) on the grid ``t0 + k T`` up to the last logged instant:
    ``u`` held (the command in force at each instant), the other columns linearly interpolated."""
    t = columns["t"]
    t0 = float(t[0])
    span = float(t[-1]) - t0
    n = int(math.floor(span / T * (1.0 + PERIOD_RTOL))) + 1     # the last instant may sit on the last row
    grid = t0 + np.arange(n) * T
    # the row in force at each instant: its index from the grid's position in the log's periods (an
    # instant on a row, up to rounding, takes that row: the command sent then)
    position = (grid - t0) / period
    held = np.minimum(np.floor(position + PERIOD_RTOL).astype(np.int64), t.size - 1)
    out = {"t": grid, "u": np.ascontiguousarray(columns["u"][held])}
    for name, x in columns.items():
        if name not in out:
            out[name] = np.interp(grid, t, x)
    return out


def _check_range(name: str, x: np.ndarray, lo: float, hi: float, lines: np.ndarray, what: str, refuse) -> None:
    slack = RANGE_RTOL * (hi - lo)
    outside = (x < lo - slack) | (x > hi + slack)
    if not np.any(outside):
        return
    i = int(np.flatnonzero(outside)[0])
    unit = UNITS[name]
    hint = ""
    # a log in mm: most of it outside the span in m, all of it inside once divided by 1000 (a few
    # samples outside are a spike or a limit, not a unit)
    in_m = x / MM_PER_M
    if name == "y" and np.mean(outside) > 0.5 and np.all((in_m >= lo - slack) & (in_m <= hi + slack)):
        hint = "; a log in mm? (y is in m)"
    raise refuse(f"line {lines[i]}: {name} = {x[i]:.6g} {unit} is outside {what} [{lo:g}, {hi:g}] {unit}{hint}")


def read_log(path: Path, cfg: Config, field: str = "--log", resample: bool = False) -> BenchLog:
    """The log at ``path``, checked against ``cfg`` (its sample time, valve range and sensor span);
    with ``resample``, a uniform log at another period (within the bounds) on the controller's grid.

    Every refusal is one ``ConfigError(field, f"{path}: reason")``; ``field`` is the option the path
    came from (``--log``, ``--validate``)."""
    path = Path(path)

    def refuse(reason: str) -> ConfigError:
        return ConfigError(field, f"{path}: {reason}")

    raw = read_log_bytes(path, field)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise refuse(f"not UTF-8 text (byte {exc.start})") from None
    names, data, lines, comments = _parse(text.removeprefix("\ufeff"), refuse)   # a spreadsheet's BOM
    columns = {name: np.ascontiguousarray(data[:, i]) for i, name in enumerate(names)}
    period = _check_time(columns["t"], lines, cfg, resample, refuse)
    plant = cfg.plant
    _check_range("u", columns["u"], plant.p_min, plant.p_max, lines,
                 "the valve's range ([plant] p_min, p_max)", refuse)
    _check_range("y", columns["y"], plant.sensor_min, plant.sensor_min + plant.sensor_range, lines,
                 "the sensor span ([plant] sensor_min, sensor_range)", refuse)
    if period is not None:    # after the range checks, which name the file's lines
        columns = _resampled(columns, period, cfg.controller.sample_time)
    return BenchLog(t=columns["t"], u=columns["u"], y=columns["y"], p=columns.get("p"), r=columns.get("r"),
                    source=str(path), comments=comments, resampled_from=period)


def _comment_lines(comments: Sequence[str]) -> list[str]:
    """Each comment as ``# `` lines (a comment holding line breaks becomes several lines)."""
    return [f"# {part}".rstrip() for text in comments for part in str(text).splitlines() or [""]]


def write_log(path: Path, log: BenchLog, comments: Sequence[str] = ()) -> None:
    """Write ``log`` as CSV to ``path``: ``comments`` as ``# `` lines, the header row, then one row per
    sample with every float exact (``repr``: ``read_log`` gives back the same bits).

    ``path`` is written as it is; a command stages it (``codegen.output.staged_file``)."""
    names = log.columns
    arrays = [np.asarray(getattr(log, name), dtype=np.float64) for name in names]
    n = arrays[0].shape[0]
    for name, a in zip(names, arrays):
        if a.ndim != 1 or a.shape[0] != n:
            raise ValueError(f"write_log: column {name} has shape {a.shape}, t has ({n},)")
    text = [*_comment_lines(comments), ",".join(names)]
    text.extend(",".join(map(repr, row)) for row in zip(*(a.tolist() for a in arrays)))
    Path(path).write_text("\n".join(text) + "\n", encoding="utf-8", newline="\n")
