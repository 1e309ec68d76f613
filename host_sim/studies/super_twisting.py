"""The super-twisting condition, measured on the closed loop (issue 24).

With the observer's compensation the sliding variable of eq. (19) obeys

    s' = -k1 |s|^(1/2) sgn(s) - v + rho,    v' = k2 sgn(s),    rho = c1 (x2 - x2_hat)

(substitute eq. (23), whose command cancels the observer's innovation beta2 (y - x1_hat) / g0 as well as
d_hat, and the observer's eq. (8) into s' = c1 (x2 - x2d) + x2_hat' - x2d'): rho is the velocity the
observer has not yet caught.  The twisting term holds s = 0 in finite time only while k2 exceeds |rho'|
(and k1 is large enough for it); below that the loop runs in a band around s = 0 whose width grows as
k2 falls.  ``perturbation_rates`` measures the largest |rho'| (a first difference over one sample period)
on the nominal plant without sensor noise (the condition is about the muscle's motion and loads; noise
through x2_hat would dominate it), on the [reference] and on each ``[[envelope.case]]``, over each run's
settled window: x2 is the plant's true velocity, x2_hat the generated C's estimate.

The figure depends on the gains (rho is the observer's error), so it is measured per candidate, not
bounded once.  A force step makes rho' jump (x2' jumps by the step over the mass): its figure is that
jump as one sample period sees it, proportional to the step.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from codegen.config import Config
from host_sim.loop.excitation import excitation
from host_sim.loop.simulate import LoopModule


@dataclass(frozen=True)
class PerturbationRates:
    """The largest |rho'| (m/s^3) per column: the [reference] first, then each envelope case."""

    columns: tuple[str, ...]
    rates: tuple[float, ...]

    @property
    def largest(self) -> tuple[str, float]:
        """(column, rate) of the largest (a non-finite rate, a diverged run, counts as the largest)."""
        i = max(range(len(self.rates)), key=lambda j: (not math.isfinite(self.rates[j]), self.rates[j]))
        return self.columns[i], self.rates[i]


def perturbation_rate(lm: LoopModule, cfg: Config, duration: float, coefficients=None, case=None) -> float:
    """The largest |rho[k+1] - rho[k]| / T over the settled window of one traced run of ``cfg``'s plant
    without sensor noise (inf when the run diverges)."""
    cfg = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, sensor_noise=0.0))
    case = None if case is None else dataclasses.replace(case, sensor_noise=None)
    run = lm.run_c(cfg, duration, coefficients, case=case)
    c = cfg.controller
    with np.errstate(all="ignore"):
        rho = c.c1 * (run.xdot - run.states["x2_hat"])
        rate = np.abs(np.diff(rho[excitation(cfg, duration, case).settled_from:])) / c.sample_time
    if rate.size == 0:
        return math.nan
    return float(np.max(rate)) if np.all(np.isfinite(rate)) else math.inf


def perturbation_rates(lm: LoopModule, cfg: Config, duration: float, coefficients=None,
                       columns: tuple[int, ...] | None = None) -> PerturbationRates:
    """``perturbation_rate`` on the nominal plant of ``cfg``, on the [reference] and on each envelope case
    (``columns``: only those, indices into that order)."""
    cases = (None, *cfg.envelope.cases)
    names = ("reference", *cfg.envelope.names)
    pick = range(len(cases)) if columns is None else columns
    return PerturbationRates(tuple(names[i] for i in pick),
                             tuple(perturbation_rate(lm, cfg, duration, coefficients, cases[i]) for i in pick))
