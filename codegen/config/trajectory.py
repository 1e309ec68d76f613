"""A user's reference trajectory file (``[[envelope.case]] reference = "trajectory"``): read, checked, and
evaluated with its first two derivatives.

The file is CSV: a header ``time,position`` (s, m), then one row per point, times from 0 strictly
increasing; ``#`` lines and blank lines are skipped.  The curve through the points is the natural cubic
spline (second derivative 0 at both ends): C2, so the law's feed-forward r_ddot is continuous, and exact
for a straight line.  A path is relative to the config's folder (``resolve``); a config written to
another folder gets it rewritten relative to that one (``rebased``).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError, shown

HEADER = ("time", "position")
POINTS_MAX = 1_000_000     # rows of a trajectory file
BYTES_MAX = 64 << 20       # its size


@dataclass(frozen=True)
class Trajectory:
    """The points of a trajectory file and the spline's second derivatives at them (``spline``)."""

    path: str                      # as the config gives it
    t: tuple[float, ...]
    x: tuple[float, ...]
    m: tuple[float, ...]           # the spline's second derivative at each point

    @property
    def end(self) -> float:
        return self.t[-1]

    def evaluate(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration) of the spline at ``times`` (within [0, end])."""
        t, x, m = (np.asarray(a, dtype=float) for a in (self.t, self.x, self.m))
        i = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
        h = t[i + 1] - t[i]
        a = (t[i + 1] - times) / h
        b = 1.0 - a
        r = a * x[i] + b * x[i + 1] + ((a ** 3 - a) * m[i] + (b ** 3 - b) * m[i + 1]) * h * h / 6.0
        rd = (x[i + 1] - x[i]) / h + ((1.0 - 3.0 * a * a) * m[i] + (3.0 * b * b - 1.0) * m[i + 1]) * h / 6.0
        rdd = a * m[i] + b * m[i + 1]
        return r, rd, rdd


def spline(t: list[float], x: list[float]) -> list[float]:
    """The natural cubic spline's second derivatives at the points (tridiagonal system, Thomas algorithm:
    the same operations in the same order on every machine)."""
    n = len(t)
    m = [0.0] * n
    if n < 3:
        return m
    c = [0.0] * n                  # the eliminated super-diagonal
    d = [0.0] * n                  # the eliminated right-hand side
    for i in range(1, n - 1):
        h0, h1 = t[i] - t[i - 1], t[i + 1] - t[i]
        rhs = 6.0 * ((x[i + 1] - x[i]) / h1 - (x[i] - x[i - 1]) / h0)
        diag = 2.0 * (h0 + h1) - h0 * c[i - 1]
        c[i] = h1 / diag
        d[i] = (rhs - h0 * d[i - 1]) / diag
    for i in range(n - 2, 0, -1):
        m[i] = d[i] - c[i] * m[i + 1]
    return m


def resolve(path: str, source: str) -> Path:
    """Where a trajectory file is: ``path`` relative to the folder of the config read from ``source`` (the
    working directory for a config not read from a file)."""
    p = Path(path)
    return p if p.is_absolute() else (Path(source).parent if source else Path.cwd()) / p


def rebased(path: str, source: str, out: str) -> str:
    """``path`` (relative to ``source``'s folder) relative to ``out``'s folder, for a config written to
    ``out``; absolute when it cannot be relative (another drive)."""
    target = os.path.abspath(resolve(path, source))
    try:
        return Path(os.path.relpath(target, os.path.dirname(os.path.abspath(out)))).as_posix()
    except ValueError:
        return Path(target).as_posix()


def read_trajectory(name: str, path: str, source: str) -> Trajectory:
    """The trajectory file ``path`` of the case ``name`` (``ConfigError`` naming ``name.trajectory`` and
    the line at fault)."""
    field = f"{name}.trajectory"
    where = resolve(path, source)
    try:
        if where.stat().st_size > BYTES_MAX:
            raise ConfigError(field, f"{path}: larger than {BYTES_MAX >> 20} MiB")
        text = where.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(field, f"{path}: no such file (a path is relative to the config's folder)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(field, f"{path}: cannot be read as UTF-8 text ({type(exc).__name__})") from None
    t: list[float] = []
    x: list[float] = []
    header = False
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        if not header:
            if tuple(c.lower() for c in cells) != HEADER:
                raise ConfigError(field, f"{path}:{number}: the header must be {','.join(HEADER)} (s, m), got "
                                         f"{shown(line)}")
            header = True
            continue
        if len(cells) != 2:
            raise ConfigError(field, f"{path}:{number}: expected 2 values (time, position), got {len(cells)}")
        try:
            ti, xi = float(cells[0]), float(cells[1])
        except ValueError:
            raise ConfigError(field, f"{path}:{number}: not a number: {shown(line)}") from None
        if not (math.isfinite(ti) and math.isfinite(xi)):
            raise ConfigError(field, f"{path}:{number}: values must be finite, got {shown(line)}")
        if not t and ti != 0.0:
            raise ConfigError(field, f"{path}:{number}: the first time must be 0 (the run's start), got {ti:g} s")
        if t and not ti > t[-1]:
            raise ConfigError(field, f"{path}:{number}: times must increase, {ti:g} s follows {t[-1]:g} s")
        t.append(ti)
        x.append(xi)
        if len(t) > POINTS_MAX:
            raise ConfigError(field, f"{path}: more than {POINTS_MAX} points")
    if len(t) < 2:
        raise ConfigError(field, f"{path}: needs a header and at least 2 points, got {len(t)}")
    return Trajectory(path, tuple(t), tuple(x), tuple(spline(t, x)))
