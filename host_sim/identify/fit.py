"""How well a model explains a log: the NRMSE fit and a whiteness check of the residual.

The fit is the one MATLAB's ``compare`` prints, ``100 (1 - |y - y_model| / |y - mean(y)|)`` %
(100: the model reproduces the log; 0: no better than the log's mean; negative: worse). The
residual of a model that explains the log is the sensor's noise, white: its normalised
autocorrelation at lags 1..``WHITENESS_LAGS`` then stays within ``+-1.96 / sqrt(N)`` (the 95 %
band of a white sequence of N samples) but for about one lag in twenty. A residual with more than
half of them outside (``COLOURED_FRACTION``) is coloured: the model leaves structure in it (a wrong
basin, a key wrongly held, an effect eq. (1)-(2) lack), whatever its fit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

WHITENESS_LAGS = 20
Z95 = 1.959963984540054    # the standard normal's two-sided 95 % quantile
COLOURED_FRACTION = 0.5    # lags outside the band, of those checked, above which a residual is not white


def nrmse_fit(y: np.ndarray, y_model: np.ndarray) -> float:
    """NRMSE fit in percent of ``y_model`` to ``y`` (-inf when ``y`` is constant and the model misses it)."""
    y = np.asarray(y, dtype=float)
    spread = float(np.linalg.norm(y - y.mean()))
    miss = float(np.linalg.norm(y - np.asarray(y_model, dtype=float)))
    if spread == 0.0:
        return 100.0 if miss == 0.0 else -math.inf
    return 100.0 * (1.0 - miss / spread)


@dataclass(frozen=True)
class Whiteness:
    """The residual's normalised autocorrelation at lags 1..len(autocorrelation) against its band."""

    autocorrelation: tuple[float, ...]
    band: float                 # 1.96 / sqrt(N)

    @property
    def outside(self) -> int:
        """How many lags leave the band."""
        return sum(1 for r in self.autocorrelation if abs(r) > self.band)

    @property
    def expected_outside(self) -> float:
        """How many lags a white residual leaves it by chance (5 %)."""
        return 0.05 * len(self.autocorrelation)

    @property
    def coloured_limit(self) -> float:
        """The count of lags outside the band above which the residual is not white."""
        return COLOURED_FRACTION * len(self.autocorrelation)

    @property
    def coloured(self) -> bool:
        """Whether the residual is plainly not white (module docstring)."""
        return self.outside > self.coloured_limit


def whiteness(residual: np.ndarray, lags: int = WHITENESS_LAGS) -> Whiteness:
    """The whiteness check of ``residual`` (mean removed) at lags 1..``lags`` (fewer for a short one)."""
    e = np.asarray(residual, dtype=float)
    e = e - e.mean()
    n = e.shape[0]
    lags = max(0, min(lags, n - 1))
    power = float(e @ e)
    if power == 0.0:
        return Whiteness(tuple(0.0 for _ in range(lags)), Z95 / math.sqrt(max(n, 1)))
    acf = tuple(float(e[k:] @ e[:n - k]) / power for k in range(1, lags + 1))
    return Whiteness(acf, Z95 / math.sqrt(n))
