"""The design equations of ``esostc design``: ESO-STC gains from a bandwidth and eq. (30)-(33).

Observer gains (eq. 6-8) either from a bandwidth ``w_o`` (all three observer poles at -w_o):
``beta1 = 3 w_o, beta2 = 3 w_o^2, beta3 = w_o^3``, or given explicitly.

Super-twisting gains (eq. 30-31) from the auxiliary parameters ``chi, alpha, beta, gamma`` and
the bound ``L`` on the derivative of the observer's disturbance error:
``k1 = chi sqrt(2 gamma / ((1 - beta) alpha)) sqrt(L)``, ``k2 = (1 + beta) / (1 - beta) L``,
valid when ``chi > 0``, ``0 < beta < 1``, ``alpha > 0``, ``gamma > 1``, ``L > 0`` and (33)
``chi - (2/gamma) alpha > alpha^2 - beta (1 + chi) alpha + (1 + chi)^2 / 4``;
or ``k1, k2`` given explicitly.

The designed config is validated as ``generate`` would (including the discrete observer's
stability at the sample time), then simulated in closed loop on the configured ``[plant]``
with the generated C (``host_sim.design_check``), and written as TOML (``codegen.config.write``).

Settling criterion (``settles``; its thresholds in ``codegen.constants``, which the command
line imports without numpy): over the LAST reference period of the run,
  * ``Error_b = max |x1d - x1| <= SETTLE_ERROR_B`` (1e-3 m), and
  * the command is at ``u_min`` or ``u_max`` in fewer than ``SETTLE_SAT_FRACTION`` (20 %) of
    the samples (it does not chatter between the limits).
A design that does not settle is still written (it is a valid controller, just not a
recommended one): a ``warning:`` line is printed and the exit status is still 0.
Exit status 2: bad input (nothing written); 1: the host C build failed (nothing written).
"""
from __future__ import annotations

import math

import numpy as np

from .errors import ConfigError

# ---------------------------------------------------------------------------------------------
# The design equations


def observer_gains_from_bandwidth(w_o: float) -> tuple[float, float, float]:
    """Triple pole at -w_o: (s + w_o)^3 = s^3 + 3 w_o s^2 + 3 w_o^2 s + w_o^3."""
    if not (math.isfinite(w_o) and w_o > 0.0):
        raise ConfigError("--w-o", f"must be > 0, got {w_o:g}")
    return 3.0 * w_o, 3.0 * w_o * w_o, w_o ** 3


def check_stc_conditions(L: float, chi: float, alpha: float, beta: float, gamma: float) -> None:
    """Raise ConfigError naming the first violated condition of eq. (30)-(33)."""
    if not chi > 0.0:
        raise ConfigError("--chi", f"must be > 0, got {chi:g}")
    if not 0.0 < beta < 1.0:
        raise ConfigError("--beta", f"must be in (0, 1), got {beta:g}")
    if not alpha > 0.0:
        raise ConfigError("--alpha", f"must be > 0, got {alpha:g}")
    if not gamma > 1.0:
        raise ConfigError("--gamma", f"must be > 1, got {gamma:g}")
    if not L > 0.0:
        raise ConfigError("--L", f"must be > 0, got {L:g}")
    lhs = chi - (2.0 / gamma) * alpha
    rhs = alpha * alpha - beta * (1.0 + chi) * alpha + (1.0 + chi) ** 2 / 4.0
    if not lhs > rhs:
        raise ConfigError(
            "--chi --alpha --beta --gamma",
            f"violate condition (33): chi - (2/gamma) alpha = {lhs:.6g} must exceed "
            f"alpha^2 - beta (1 + chi) alpha + (1 + chi)^2/4 = {rhs:.6g}")


def stc_gains(L: float, chi: float, alpha: float, beta: float, gamma: float) -> tuple[float, float]:
    """Eq. (30)-(31), after checking the conditions: returns (k1, k2)."""
    check_stc_conditions(L, chi, alpha, beta, gamma)
    k1 = chi * math.sqrt(2.0 * gamma / ((1.0 - beta) * alpha)) * math.sqrt(L)
    k2 = (1.0 + beta) / (1.0 - beta) * L
    return k1, k2


def eq33_margin(k1: float, k2: float, L: float) -> float:
    """How far (33) can hold for the gains ``k1, k2`` designed by eq. (30)-(31) for the bound ``L``.

    Given k1, k2 and 0 < L < k2, eq. (31) fixes ``beta = (k2 - L) / (k2 + L)`` and eq. (30) then
    ``chi = k1 sqrt(alpha / (gamma (k2 + L)))`` for each ``alpha > 0, gamma > 1``; the result is
    the largest ``lhs - rhs`` of (33) over alpha, gamma (a log grid, zoomed in on its best point six
    times): positive when some admissible chi, alpha, beta, gamma give exactly these gains and meet (33)."""
    if not (k1 > 0.0 and k2 > 0.0 and 0.0 < L < k2):
        return -math.inf
    beta = (k2 - L) / (k2 + L)

    def margin(alpha, gamma):
        chi = k1 * np.sqrt(alpha / (gamma * (k2 + L)))
        return chi - 2.0 * alpha / gamma - (alpha * alpha - beta * (1.0 + chi) * alpha + (1.0 + chi) ** 2 / 4.0)

    la, lg = np.linspace(-4.0, 3.0, 141), np.linspace(-4.0, 4.0, 161)   # log10 alpha, log10 (gamma - 1)
    best = -math.inf
    for _ in range(7):
        A, G = np.meshgrid(la, lg)
        grid = margin(10.0 ** A, 1.0 + 10.0 ** G)
        i = np.unravel_index(int(np.argmax(grid)), grid.shape)
        best = max(best, float(grid[i]))
        da, dg = 2.0 * (la[1] - la[0]), 2.0 * (lg[1] - lg[0])
        la, lg = np.linspace(A[i] - da, A[i] + da, 21), np.linspace(G[i] - dg, G[i] + dg, 21)
    return best


def eq33_max_L(k1: float, k2: float) -> float:
    """The largest L for which ``k1, k2`` are an eq. (30)-(31) design meeting (33) (0: none): L bounds
    the rate of the perturbation of the sliding dynamics, so a larger L is a wider guarantee.  Found
    by bisection in log L on (1e-12 k2, k2) (the margin of ``eq33_margin`` falls as L grows)."""
    lo, hi = 1e-12 * k2, k2 * (1.0 - 1e-12)
    if not eq33_margin(k1, k2, lo) > 0.0:
        return 0.0
    if eq33_margin(k1, k2, hi) > 0.0:
        return hi
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        if eq33_margin(k1, k2, mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return lo


def observer_poles(beta1: float, beta2: float, beta3: float):
    """Continuous observer poles: roots of s^3 + beta1 s^2 + beta2 s + beta3."""
    return np.roots([1.0, beta1, beta2, beta3])
