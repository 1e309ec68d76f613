"""An experiment's program file (``DIR/experiment.csv`` of ``esostc experiment``) read back for the
firmware that plays it (``esostc firmware --experiment``, ``esostc pil --experiment``).

The file: ``#`` comment lines, the header ``t,u`` (the valve command, bar) or ``t,r`` (the
reference, m), one row per control period from t = 0 at ``[controller] sample_time``. Anything
else is one ConfigError naming ``--experiment``; what the firmware cannot play (a command outside
the valve range, a reference outside the plausible band) is refused by
``codegen.experiment_program`` when the firmware is generated.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from codegen.config import Config
from codegen.errors import ConfigError
from codegen.experiment_program import FIELD, KINDS, ExperimentProgram

from .log import PERIOD_RTOL, csv_number, read_log_bytes


def read_program(path: str | Path, cfg: Config, field: str = FIELD) -> ExperimentProgram:
    """The program in ``path`` (see the module docstring)."""
    path = Path(path)
    raw = read_log_bytes(path, field)

    def refuse(reason: str) -> ConfigError:
        return ConfigError(field, f"{path}: {reason}")

    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise refuse("is not UTF-8 text; give the experiment.csv of esostc experiment") from None
    header, rows = None, []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        if header is None:
            if len(cells) != 2 or cells[0] != "t" or cells[1] not in KINDS:
                raise refuse(f"line {number}: the header must be t,u (a valve program) or t,r (a reference), "
                             f"got {line[:60]!r}")
            header = cells
            continue
        if len(cells) != 2:
            raise refuse(f"line {number}: {len(cells)} cells, the header has 2")
        try:
            rows.append((csv_number(cells[0]), csv_number(cells[1])))
        except ValueError:
            raise refuse(f"line {number}: not a number: {line[:60]!r}") from None
    if header is None:
        raise refuse("no header row t,u or t,r")
    if len(rows) < 2:
        raise refuse(f"{len(rows)} rows; a program has at least 2")
    data = np.array(rows, dtype=float)
    t, v = data[:, 0], data[:, 1]
    if not np.all(np.isfinite(data)):
        bad = int(np.flatnonzero(~np.isfinite(data).all(axis=1))[0])
        raise refuse(f"row {bad + 1}: a non-finite value")
    T = cfg.controller.sample_time
    k = np.arange(t.size)
    off = np.flatnonzero(np.abs(t - k * T) > PERIOD_RTOL * T * np.maximum(k, 1))
    if off.size:
        j = int(off[0])
        raise refuse(f"row {j + 1}: t = {float(t[j])!r} s, but a program has one row per period {T:g} s from t = 0 "
                     f"(expected {j * T!r})")
    return ExperimentProgram(header[1], v, T, path.name, hashlib.sha256(raw).hexdigest())
