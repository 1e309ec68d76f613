"""The search space of ``esostc tune``: the decision variables, their bounds, the gains of a point.

Decision variables (``free``; default ``beta, c1, k1, k2``; g0 is kept unless freed), each searched
in log space, mapped onto [0, 1] between its bounds; every bound is widened to include the starting
value, and every candidate value is rounded to 6 significant digits, so the config written is
exactly the one evaluated:

  beta       the observer by its bandwidth w_o = cbrt(beta3), its poles' pattern kept: with the
             config's gains b1, b2, b3 and w_0 = cbrt(b3), beta1 = b1 (w_o / w_0), beta2 = b2 (w_o / w_0)^2,
             beta3 = w_o^3 (each rounded): every pole scaled by w_o / w_0, so the start is the config's
             observer itself (for a triple pole, b = 3 w_0, 3 w_0^2, w_0^3, this is beta = 3 w_o, 3 w_o^2,
             w_o^3); w_o in [max(10 rad/s, w_lo), min(0.5 / T, w_hi)], where [w_lo, w_hi] is where the
             config's discretisation of that pattern has a spectral radius <= 1 - stability_margin (found
             by bisection; zoh needs w_o T >= -ln(1 - margin), about the margin); 0.5 / T keeps the
             observer below a tenth of the sample rate, where the sensor noise and the hold's lag take
             over.
  beta1, beta2, beta3   free one by one instead (the others kept): [3 W, 3 W'], [3 W^2, 3 W'^2],
             [W^3, W'^3] for those w_o bounds W, W'; a candidate that is not Hurwitz or not stable
             with margin is penalised without simulation.
  c1         [10 1/s, 0.2 / T]: the sliding surface's pole well inside the observer's band.
  k1         [k1 / 10, 10 k1], k2 [k2 / 100, 100 k2], g0 [g0 / 4, 4 g0] around the starting gains.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from codegen.config import Config, ConfigError
from codegen.constants import OBSERVER_ARGS
from codegen.discretize import observer_numeric, observer_realisation

FREE_CHOICES = ("beta", "beta1", "beta2", "beta3", "c1", "k1", "k2", "g0")
DEFAULT_FREE = ("beta", "c1", "k1", "k2")
GAIN_KEYS = ("beta1", "beta2", "beta3", "c1", "k1", "k2", "g0")
UNITS = {"w_o": "rad/s", "beta1": "1/s", "beta2": "1/s^2", "beta3": "1/s^3", "c1": "1/s", "k1": "", "k2": "",
         "g0": "(m/s^2)/bar"}
W_MIN = 10.0              # rad/s, slowest observer bandwidth
W_T_MAX = 0.5             # fastest observer bandwidth times T
C1_MIN = 10.0             # 1/s
C1_T_MAX = 0.2            # largest c1 times T
SPANS = {"k1": 10.0, "k2": 100.0, "g0": 4.0}   # factor either side of the starting gain
DIGITS = 6                # significant digits of every candidate value


def _round(x: float) -> float:
    return float(f"{x:.{DIGITS}g}")


@dataclass(frozen=True)
class Variable:
    """One decision variable, searched in log space between ``low`` and ``high``."""

    name: str          # "w_o" (the observer bandwidth) or a [controller] key
    low: float
    high: float
    start: float
    pattern: tuple[float, float, float] = (3.0, 3.0, 1.0)   # w_o: beta_i = pattern_i w_o^i

    def value(self, x: float) -> float:
        """The (rounded) value at ``x`` in [0, 1]."""
        lo, hi = math.log(self.low), math.log(self.high)
        return _round(math.exp(lo + min(max(float(x), 0.0), 1.0) * (hi - lo)))

    def position(self, v: float) -> float:
        lo, hi = math.log(self.low), math.log(self.high)
        return 0.5 if hi == lo else min(max((math.log(v) - lo) / (hi - lo), 0.0), 1.0)

    def text(self) -> str:
        unit = f" {UNITS[self.name]}" if UNITS[self.name] else ""
        return f"{self.name} [{self.low:.4g}, {self.high:.4g}]{unit}"


def parse_free(values: str | Iterable[str] | None) -> tuple[str, ...]:
    """The free gains from ``--free`` (comma-separated, repeatable), in FREE_CHOICES order."""
    if values is None:
        return DEFAULT_FREE
    if isinstance(values, str):
        values = [values]
    names = [n.strip() for v in values for n in str(v).split(",")]
    if not names or any(not n for n in names):
        raise ConfigError("--free", f"expected names separated by commas, from {', '.join(FREE_CHOICES)}")
    for n in names:
        if n not in FREE_CHOICES:
            raise ConfigError("--free", f"{n[:40]!r} is not one of {', '.join(FREE_CHOICES)}")
    if len(set(names)) != len(names):
        raise ConfigError("--free", f"a gain is given twice: {', '.join(names)}")
    if "beta" in names and any(n in names for n in OBSERVER_ARGS):
        raise ConfigError("--free", "give either beta (the bandwidth w_o: beta1..3 together) or beta1, beta2, "
                                    "beta3 one by one, not both")
    return tuple(n for n in FREE_CHOICES if n in names)


def with_gains(cfg: Config, gains: dict[str, float]) -> Config:
    return dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, **gains))


def observer_pattern(cfg: Config) -> tuple[float, float, float]:
    """(b1 / w_0, b2 / w_0^2, b3 / w_0^3) of the config's observer gains, w_0 = cbrt(b3) to 6 digits (the
    variable's start): beta_i = pattern_i w^i is the configured observer with every pole scaled by w / w_0."""
    c = cfg.controller
    w0 = _round(c.beta3 ** (1.0 / 3.0))
    return (c.beta1 / w0, c.beta2 / (w0 * w0), c.beta3 / w0 ** 3)


def pattern_gains(pattern: Sequence[float], w: float) -> tuple[float, float, float]:
    return pattern[0] * w, pattern[1] * w * w, pattern[2] * w ** 3


def _radius(cfg: Config, w: float) -> float:
    """Spectral radius of the config's discretisation of its observer scaled to the bandwidth w."""
    c = with_gains(cfg, dict(zip(OBSERVER_ARGS, pattern_gains(observer_pattern(cfg), w))))
    A, B = observer_numeric(c)
    Ad = observer_realisation(c.controller.discretization, A, B, c.controller.sample_time)[0]
    return float(max(abs(np.linalg.eigvals(Ad))))


def bandwidth_bounds(cfg: Config) -> tuple[float, float]:
    """[max(W_MIN, w_lo), min(W_T_MAX / T, w_hi)]: the observer bandwidths of the search, all of
    them stable with the config's margin (poles scaled together: the stable set is an interval)."""
    T, limit = cfg.controller.sample_time, 1.0 - cfg.controller.stability_margin
    lo, hi = W_MIN, W_T_MAX / T

    def stable(w):
        return _radius(cfg, w) <= limit

    if lo < hi and not stable(lo) and stable(hi):   # too slow (zoh, tustin, euler: a lower bound)
        a, b = lo, hi
        for _ in range(50):
            m = math.sqrt(a * b)
            a, b = (a, m) if stable(m) else (m, b)
        lo = b
    if lo < hi and stable(lo) and not stable(hi):   # too fast (euler only)
        a, b = lo, hi
        for _ in range(50):
            m = math.sqrt(a * b)
            a, b = (m, b) if stable(m) else (a, m)
        hi = a
    if not (lo < hi and stable(lo) and stable(hi)):
        raise ConfigError("controller.stability_margin",
                          f"no observer bandwidth in [{W_MIN:g}, {W_T_MAX / T:g}] rad/s is stable with margin "
                          f"{cfg.controller.stability_margin:g} under {cfg.controller.discretization} at T = {T:g} s")
    return _round(lo * (1 + 1e-5)), _round(hi * (1 - 1e-5))


def search_space(cfg: Config, free: Sequence[str] = DEFAULT_FREE) -> tuple[Variable, ...]:
    """The decision variables of ``free`` with their bounds (module docstring)."""
    c, T = cfg.controller, cfg.controller.sample_time
    out = []

    def add(name, lo, hi, start):
        out.append(Variable(name, _round(min(lo, start)), _round(max(hi, start)), start))

    if "beta" in free or any(n in free for n in OBSERVER_ARGS):
        w_lo, w_hi = bandwidth_bounds(cfg)
        if "beta" in free:
            start = _round(c.beta3 ** (1.0 / 3.0))
            out.append(Variable("w_o", _round(min(w_lo, start)), _round(max(w_hi, start)), start,
                                observer_pattern(cfg)))
        for n, p, k in (("beta1", 1, 3.0), ("beta2", 2, 3.0), ("beta3", 3, 1.0)):
            if n in free:
                add(n, k * w_lo ** p, k * w_hi ** p, getattr(c, n))
    if "c1" in free:
        add("c1", C1_MIN, C1_T_MAX / T, c.c1)
    for n in ("k1", "k2", "g0"):
        if n in free:
            v = getattr(c, n)
            add(n, v / SPANS[n], v * SPANS[n], v)
    return tuple(out)


def candidate_gains(variables: Sequence[Variable], x: Sequence[float]) -> tuple[dict, dict]:
    """(values of the variables, [controller] gains) at the point ``x`` of the unit box."""
    values, gains = {}, {}
    for var, xi in zip(variables, x):
        v = var.value(xi)
        values[var.name] = v
        if var.name == "w_o":
            gains.update(zip(OBSERVER_ARGS, (_round(b) for b in pattern_gains(var.pattern, v))))
        else:
            gains[var.name] = v
    return values, gains


def popsize(n: int) -> int:
    """CMA-ES's default population 4 + floor(3 ln n), rounded up to even (two workers kept busy)."""
    lam = 4 + int(3 * math.log(n))
    return lam + lam % 2
