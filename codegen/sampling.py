"""Pseudo-random samples whose values are fixed by the seed alone, on any machine and numpy version.

The samples reach generated files: the golden vectors of the cmocka tests, and the points at
which the fixed-point plan weighs its command error bound (a choice of the plan, so of the C).
numpy's ``Generator`` methods may change their streams between releases (NEP 19 promises only the
bit generators' streams), and a normal deviate through ``log``/``cos`` carries the last bits of
whichever SIMD libm numpy picked on that processor. So the bits come from SplitMix64 in Python
integers and every transform is float64 arithmetic in a fixed order (exact but for the
documented roundings of + and *): the same seed gives the same floats everywhere.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_MASK = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15
_UNIT = 2.0 ** -53
IRWIN_HALL_TERMS = 12      # a normal deviate: the sum of 12 uniforms less 6 (mean 0, variance 1)


class SampleStream:
    """The draws ``vectors`` and the fixed-point plan need, in numpy's calling style."""

    def __init__(self, seed: int):
        self._seed = np.uint64(int(seed) & _MASK)
        self._count = 0          # outputs drawn so far

    def _next_raw(self, n: int) -> np.ndarray:
        """The next n outputs of SplitMix64 (Steele, Lea, Flood 2014), as uint64: output k mixes
        seed + (k + 1) * golden; numpy's uint64 arithmetic wraps modulo 2^64, as the generator's."""
        k = np.arange(self._count + 1, self._count + n + 1, dtype=np.uint64)
        self._count += n
        with np.errstate(over="ignore"):
            z = self._seed + k * np.uint64(_GOLDEN)
            z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
            z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))

    def _unit(self, n: int) -> np.ndarray:
        """n values in [0, 1), each a multiple of 2^-53 (exact in float64)."""
        return (self._next_raw(n) >> np.uint64(11)).astype(float) * _UNIT

    def uniform(self, lo: float = 0.0, hi: float = 1.0, size: int | tuple[int, ...] | None = None):
        """lo + (hi - lo) u, u uniform in [0, 1); a float for ``size=None``, else an array."""
        if size is None:
            return float(lo + (hi - lo) * self._unit(1)[0])
        shape = (size,) if isinstance(size, int) else tuple(size)
        u = self._unit(int(np.prod(shape))).reshape(shape)
        return lo + (hi - lo) * u

    def normal(self, mean: float = 0.0, sigma: float = 1.0, size: int | None = None):
        """mean + sigma z, z the Irwin-Hall approximation of a standard normal (|z| <= 6)."""
        n = 1 if size is None else int(size)
        z = np.zeros(n)
        for _ in range(IRWIN_HALL_TERMS):      # one term at a time: a fixed order of the sum
            z = z + self._unit(n)
        z = z - IRWIN_HALL_TERMS / 2.0
        out = mean + sigma * z
        return float(out[0]) if size is None else out

    def choice(self, values: Sequence):
        """One of ``values``, uniformly (the modulo bias is below 2^-60 for short sequences)."""
        if not values:
            raise ValueError("choice from an empty sequence")
        return values[int(self._next_raw(1)[0] % np.uint64(len(values)))]
