"""The coordinates identification fits in, and those it reports in.

Reported (``Scale``): each [plant] key that must be positive (f1, k0) as its logarithm, so its 95 %
interval is multiplicative; each that may be zero (k1, the damping, valve_tau, delay) or take
either sign (f0) on a linear scale, bounded at zero where the key is. The valve's keys are counted
in control periods.

Fitted (``FitCoordinates``): the same, except the mechanical keys, which move as one common scale
(the logarithm of a reference key, f1 when free) and their ratios to it. On a muscle as damped as the
paper's, scaling f1, k, b and ``f0 - m g`` together keeps the static balance and the slow response
and moves only the fast mechanical pole ``b / m`` (which trades against the delay): in the keys
themselves that is a curved valley the least-squares steps creep along, in these coordinates one
axis. Each log's start position is a further coordinate (millimetres from its first samples).
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from codegen.config import PlantConfig, spec_of
from codegen.config.schema import DELAY_HISTORY, DELAY_MAX, VALVE_TAU_MAX

MECHANICAL_KEYS = ("f0", "f1", "k0", "k1", "b0i", "b1i", "b0d", "b1d", "friction")   # forces: one common scale
VALVE_KEYS = ("valve_tau", "delay")
SCALE_KEYS = ("f1", "k0", "b0i", "b0d")   # the reference of the common scale: the first free one, positive
X0_UNIT = 1e-3                            # m, a start position's coordinate unit


def key_sign(key: str) -> str:
    """The [plant] key's sign rule: "positive", "nonneg" or "" (either sign)."""
    return spec_of(next(f for f in dataclasses.fields(PlantConfig) if f.name == key)).sign


def magnitude(key: str, plant: PlantConfig, dt: float) -> float:
    """A value of ``key`` below which it counts as zero: a period for the valve, else a twentieth
    of what the term weighs on ``plant``."""
    if key in VALVE_KEYS:
        return dt
    span = max(plant.p_max - plant.p_min, 1e-9)
    # f0 and the friction are forces (a config without friction gives no scale of its own)
    weight = {"f0": plant.f1 * span, "friction": plant.f1 * span, "k1": plant.k0 / span, "b1i": plant.b0i / span,
              "b1d": plant.b0d / span}.get(key, abs(getattr(plant, key)))
    return max(0.05 * abs(weight), 1e-9)


@dataclass(frozen=True)
class Scale:
    """One quantity's coordinate: ``ln v`` when ``log``, else ``v / unit`` within ``[lower, upper]``."""

    key: str
    log: bool
    unit: float
    lower: float
    upper: float

    def coordinate(self, v: float) -> float:
        if self.log:
            return math.log(max(v, 1e-12 * self.unit))
        return min(max(v, self.lower), self.upper) / self.unit

    def value(self, c: float) -> float:
        return math.exp(c) if self.log else c * self.unit

    def bounds(self) -> tuple[float, float]:
        if self.log:
            return -math.inf, math.inf
        return self.lower / self.unit, self.upper / self.unit


def report_scale(key: str, plant: PlantConfig, dt: float) -> Scale:
    """The coordinate ``key`` is reported in (module docstring)."""
    sign = key_sign(key)
    upper = {"valve_tau": VALVE_TAU_MAX, "delay": min(DELAY_MAX, (DELAY_HISTORY - 2) * dt)}.get(key, math.inf)
    unit = dt if key in VALVE_KEYS else max(abs(getattr(plant, key)), magnitude(key, plant, dt))
    return Scale(key, sign == "positive", unit, 0.0 if sign in ("positive", "nonneg") else -math.inf, upper)


class FitCoordinates:
    """The coordinates of the output-error fit (module docstring), around the start ``start``."""

    def __init__(self, start: PlantConfig, free: Sequence[str], dt: float, x_starts: Sequence[float]):
        self.start = start
        self.free = tuple(free)
        self.x_starts = tuple(x_starts)
        self.mg = (start.mass + start.load) * start.gravity
        self.reported = tuple(report_scale(k, start, dt) for k in self.free)
        mech = [k for k in self.free if k in MECHANICAL_KEYS]
        self.reference = next((k for k in SCALE_KEYS if k in mech and getattr(start, k) > 0.0), None) \
            if len(mech) > 1 else None
        s0 = getattr(start, self.reference) if self.reference is not None else 1.0
        scales = []
        for key, rep in zip(self.free, self.reported):
            if key == self.reference:             # the common scale: always a logarithm
                scales.append(Scale(key, True, rep.unit, 0.0, math.inf))
                continue
            if not self._is_ratio(key):
                scales.append(rep)
                continue
            ratio = self._offset_free(key, getattr(start, key)) / s0
            unit = max(abs(ratio), magnitude(key, start, dt) / s0)
            scales.append(Scale(key, rep.log, unit, rep.lower, math.inf))
        self.scales = tuple(scales)

    def _is_ratio(self, key: str) -> bool:
        """Whether ``key`` is fitted as its ratio to the reference key."""
        return self.reference is not None and key in MECHANICAL_KEYS and key != self.reference

    def _offset_free(self, key: str, v: float) -> float:
        return v - self.mg if key == "f0" else v

    @property
    def size(self) -> int:
        return len(self.free) + len(self.x_starts)

    def initial(self) -> np.ndarray:
        """The start's coordinates (each within its bounds)."""
        s0 = getattr(self.start, self.reference) if self.reference is not None else 1.0
        c = []
        for key, sc in zip(self.free, self.scales):
            v = getattr(self.start, key)
            c.append(sc.coordinate(self._offset_free(key, v) / s0 if self._is_ratio(key) else v))
        return np.array(c + [0.0] * len(self.x_starts))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = [sc.bounds()[0] for sc in self.scales] + [-math.inf] * len(self.x_starts)
        hi = [sc.bounds()[1] for sc in self.scales] + [math.inf] * len(self.x_starts)
        return np.array(lo), np.array(hi)

    def values(self, c: np.ndarray) -> dict[str, float]:
        """The free keys' values at coordinates ``c``."""
        s = math.exp(float(c[self.free.index(self.reference)])) if self.reference is not None else 1.0
        out = {}
        for i, (key, sc) in enumerate(zip(self.free, self.scales)):
            v = sc.value(float(c[i]))
            if self._is_ratio(key):
                v = v * s + (self.mg if key == "f0" else 0.0)
            out[key] = v
        return out

    def plant(self, c: np.ndarray) -> tuple[PlantConfig, list[float]]:
        """The plant and each log's start position at coordinates ``c``."""
        n = len(self.free)
        return (dataclasses.replace(self.start, **self.values(c)),
                [x + float(t) * X0_UNIT for x, t in zip(self.x_starts, c[n:])])

    def reported_coordinates(self, c: np.ndarray) -> np.ndarray:
        """The free keys' reported coordinates (``Scale.coordinate`` of ``reported``) at ``c``."""
        values = self.values(c)
        return np.array([rep.coordinate(values[rep.key]) if rep.log else values[rep.key] / rep.unit
                         for rep in self.reported])

    def reporting_jacobian(self, c: np.ndarray) -> np.ndarray:
        """d(reported coordinates) / d(fit coordinates) at ``c``, by central differences of the map
        (plain arithmetic, no simulation)."""
        g = np.zeros((len(self.free), c.shape[0]))
        for j in range(len(self.free)):
            h = 1e-6 * max(1.0, abs(float(c[j])))
            up, down = c.copy(), c.copy()
            up[j] += h
            down[j] -= h
            g[:, j] = (self.reported_coordinates(up) - self.reported_coordinates(down)) / (2.0 * h)
        return g
