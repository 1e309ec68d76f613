"""The worst case over the [uncertainty] box (``esostc robust --worst-case N``): a search, not a sample.

Monte Carlo says how often a plant fails; a user signing off a controller also wants the worst plant
the box holds.  For each study column (a controller on the [reference], or on an ``[[envelope.case]]``)
this maximises the settled Error_b over the box within ``budget`` runs:

  1. the box's centre, then each key at its low and at its high end, the others at the centre (2 d
     runs for d keys): which end of each key hurts;
  2. the corner of those ends (most effects on a muscle loop are monotone: the longest lag, the
     heaviest load, ...);
  3. CMA-ES (the ``cma`` package, as ``esostc tune``) in the unit box from the worst point so far
     for the runs left but a tenth, its normal draws seeded from ``SeedSequence(seed, spawn_key=(2**62 +
     2,))``;
  4. when the runs are noisy (a sensor noise in [plant], [uncertainty] or the case), that last tenth
     on the worst point with the noise seeds of samples 1, 2, ... (the worst realisation is kept).

Until step 4 every run uses one noise seed (that of sample 0 of the study seed), so two points differ
by their plant only.  A run that diverges is the worst there is: the search stops there.  The runs are few
and each depends on the last generation, so they run in this process (``robust.loop_module``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cma
import numpy as np

from codegen.config import Config, check_robust_duration
from codegen.errors import UsageError

from .robust import SETTLED_B, _with_plant, column_parts, loop_module, sample_values, study_columns

SEARCH_KEY = 2 ** 62 + 2       # spawn key of the search's own random stream (no sample index reaches it)
SIGMA0 = 0.25                  # CMA-ES step in the unit box
WORST_CASE_MAX = 1_000_000


@dataclass(frozen=True)
class WorstCase:
    """The worst point one column's search found."""

    column: str
    keys: tuple[str, ...]
    values: tuple[float, ...]   # the corner, in [uncertainty] order
    error_b: float              # settled Error_b there, m (inf: the run diverged)
    runs: int
    config: Config              # the config with that plant

    def line(self) -> str:
        at = ", ".join(f"{k}={v:.6g}" for k, v in zip(self.keys, self.values)) or "the nominal plant"
        what = "diverged" if not math.isfinite(self.error_b) else f"settled Error_b {self.error_b:.3e} m"
        return f"worst case {self.column}: {what} after {self.runs} runs at {at}"


class _Budget(Exception):
    pass


def search_column(cfg: Config, column: str, budget: int, seed: int | None = None) -> WorstCase:
    """The worst settled Error_b of ``column`` over ``cfg``'s [uncertainty] box within ``budget`` runs."""
    if isinstance(budget, bool) or not isinstance(budget, int) or not 1 <= budget <= WORST_CASE_MAX:
        raise UsageError(f"--worst-case: must be an integer in 1..{WORST_CASE_MAX} (runs per controller), "
                         f"got {budget!r}")
    duration = check_robust_duration(cfg)
    kind, case = column_parts(cfg, column)
    lm = loop_module(cfg, kind)
    seed = cfg.robust.seed if seed is None else seed
    noise_seed = sample_values(cfg, 0, seed)[1]
    ranges = cfg.uncertainty.ranges
    lo = np.array([r[1] for r in ranges])
    span = np.array([r[2] - r[1] for r in ranges])
    d = len(ranges)
    keys = cfg.uncertainty.keys
    noisy = (cfg.plant.sensor_noise > 0.0 or (case is not None and (case.sensor_noise or 0.0) > 0.0)
             or any(k == "sensor_noise" and hi > 0.0 for k, _, hi in ranges))
    reserve = budget // 10 if noisy else 0
    seen: list[tuple[float, np.ndarray, int]] = []

    def f(u: np.ndarray, limit: int = budget - reserve, noise: int = noise_seed) -> float:
        if len(seen) >= limit:
            raise _Budget
        values = lo + np.clip(u, 0.0, 1.0) * span
        m, diverged = lm.run_metrics(_with_plant(cfg, values, noise), duration, case=case)
        eb = math.inf if diverged is not None or not math.isfinite(m[SETTLED_B]) else float(m[SETTLED_B])
        seen.append((eb, np.clip(u, 0.0, 1.0), noise))
        if eb == math.inf:
            raise _Budget
        return eb

    try:
        centre = np.full(d, 0.5)
        f(centre)
        ends = centre.copy()
        for j in range(d):
            got = []
            for end in (0.0, 1.0):
                u = centre.copy()
                u[j] = end
                got.append(f(u))
            ends[j] = 0.0 if got[0] > got[1] else 1.0
        if d:
            f(ends)
        if d >= 2:
            start = max(seen, key=lambda s: s[0])[1]
            rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(SEARCH_KEY,)))
            es = cma.CMAEvolutionStrategy(list(start), SIGMA0, {
                "bounds": [0.0, 1.0], "seed": np.nan, "randn": lambda *shape: rng.standard_normal(shape),
                "verbose": -9, "verb_log": 0, "verb_disp": 0})
            while len(seen) < budget - reserve and not es.stop():
                X = es.ask()
                es.tell(X, [-f(np.asarray(x)) for x in X])
    except _Budget:
        pass
    worst_eb, best, _ = max(seen, key=lambda s: s[0])
    if worst_eb < math.inf:     # a diverged run is the worst already
        try:
            for j in range(1, budget - len(seen) + 1):   # the reserve (and what CMA-ES left) on noise seeds
                f(best, budget, sample_values(cfg, j, seed)[1])
        except _Budget:
            pass
    eb, u, noise = max(seen, key=lambda s: s[0])
    values = lo + u * span
    return WorstCase(column, keys, tuple(float(v) for v in values), eb, len(seen), _with_plant(cfg, values, noise))


def search_worst(cfg: Config, kinds, budget: int, seed: int | None = None) -> list[WorstCase]:
    """``search_column`` for each controller of ``kinds`` on the [reference] and on every envelope case."""
    return [search_column(cfg, column, budget, seed) for column in study_columns(cfg, kinds)]
