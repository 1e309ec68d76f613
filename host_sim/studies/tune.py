"""Gain tuning of the ESO-STC (``esostc tune``): CMA-ES over the gains against the robust study.

Decision variables: ``host_sim.studies.tune_space`` (each in log space, between bounds).

Objective.  The p95 (order statistic, numpy ``inverted_cdf``) of the settled Error_b of the
generated C in the C closed loop over ``samples`` plants of [uncertainty], drawn exactly as the
robust study draws them (``host_sim.studies.robust.sample_values``, seed [tune] seed): COMMON RANDOM
NUMBERS, the same plants and noise for every candidate, so two candidates differ only by their
gains and the objective is a deterministic function of them.  Constraints, by rank (a candidate
meeting every one ranks before any that misses one, which ranks by how much it misses):

  * the config is valid and the discrete observer stable with margin (``codegen.discretize``),
    else penalised without simulation: objective 1e3 + 1;
  * the command rate, the RMS over the samples of each run's RMS of (u[k] - u[k-1]) / T (bar/s, the
    sensor noise of [uncertainty] and of the envelope's cases included), at most [tune]
    max_command_rate (default 1.5x that of the starting gains on the same runs, and then each run's
    too at most 1.5x the starting gains' on the same plant and motion: no plant pays for the
    others' average); every sample within
    the [robust] spec on the [reference]; and on each ``[[envelope.case]]`` (every sample run on it
    too) the p10, p50 and p95 settled Error_b each at most (1 + [tune] max_regression) times the
    starting gains', and a command rate (RMS over the case's runs) at most 1.5x the starting gains'
    there (or [tune] max_command_rate, when set; a case with its own sensor noise measures the rate
    at that noise): the tuner may not buy the reference's figure with a motion, a load or a noise the
    user declared.  Else objective 1 + (rate / max - 1)^+
    + (fraction of samples outside the spec) + sum over the cases' figures of (figure / limit - 1)^+.

The super-twisting condition k2 >= [tune] rho_margin x |rho'| (``super_twisting``: |rho'| measured on the
nominal plant with the candidate's gains, on the workers beside its runs) is imposed, as no harm, on the
columns (the [reference], each case) where the starting gains meet it: a miss adds (rho_margin |rho'| /
k2 - 1) per column to the violation.  Where the starting gains do not meet it either, it is reported, not
imposed: over a force step rho' jumps by about c1 F / m (some 2800 m/s^3 for the 60 N step of
examples/paper.toml against the paper's k2 = 193.6), beyond any gains of a usable command rate.  At
rho_margin 0 it is only measured (the start and the tuned gains) and reported.
The eq. (33) condition is reported, not imposed: ``codegen.design.eq33_max_L`` gives the largest L
for which the gains are an eq. (30)-(31) design that meets (33).

Optimiser.  CMA-ES (the ``cma`` package, ask/tell), in the unit box with its BoundTransform,
sigma0 = 0.2, population 4 + floor(3 ln n) rounded up to even, its normal draws from
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(2**62,)))`` (no global random state), so
a run depends only on (config, free, budget, samples, seed): not on the workers.  Each generation
is one batch: every candidate is one Dask task (split into chunks when the workers outnumber the
population) that runs its samples.  A float32 law runs in the TUNING BUILD
(``host_sim.studies.tuning_build``): the generated C with its numbers as run-time coefficients,
compiled once per study (each worker imports it from the build cache), the worker discretising the
candidate and passing its coefficients (``run_tuning_candidate``); the folded build, the one that
ships, runs the best candidate and ``CHECKED`` others drawn at random at the end, and their metrics
must be bit-identical (else ``TuningMismatch``: a generator bug).  A fixed-point law builds each
candidate's C on the worker (``run_candidate``, ``robust.run_chunk``): its Q formats follow the
gains.  ``budget`` counts evaluated candidates, the starting gains first; CMA-ES's own stop (a
flat or converged population) may end it earlier.  Ctrl-C ends the run with the best so far
(``TuneResult.interrupted``; the folded check is then skipped: ``TuneResult.checked`` empty).
"""
from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import cma
import numpy as np

from codegen.config import (
    SECTIONS,
    TUNE_BUDGET_MAX,
    TUNE_SAMPLES_MAX,
    Config,
    ConfigError,
    check_robust_duration,
    parse_config,
)
from codegen.config.envelope import envelope_table
from codegen.config.validate import validate
from codegen.design import eq33_max_L
from codegen.discretize import discretize
from codegen.errors import ClusterError, EsostcError, UsageError, one_line

from .cluster import check_client, check_cluster_args, completed, probe_scheduler, use_client
from .robust import (
    CHUNK_MIN,
    METRICS,
    SETTLED_B,
    RobustResult,
    _Progress,
    loop_module,
    meets_spec,
    run_chunk,
    run_robust,
    sample_values,
    study_columns,
)
from .super_twisting import PerturbationRates, perturbation_rates
from .tune_space import (
    Variable,
    candidate_gains,
    parse_free,
    popsize,
    search_space,
    with_gains,
)
from .tuning_build import KIND, row_columns, run_tuning_chunk, same_metrics, tunable, tuning_module, tuning_source

RATE = METRICS.index("command_rate_rms")
SIGMA0 = 0.2              # CMA-ES initial step, in the unit box (a fifth of each log range)
RATE_FACTOR = 1.5         # default max_command_rate: this times the starting gains' command rate
# an envelope case's settled Error_b is held, sample quantile by quantile, to the starting gains': its best
# plants (p10: the tail a p95 alone lets a tuner trade away), its typical and its bad ones
CASE_QUANTILES = (10, 50, 95)
CASE_FIGURES = (*(f"p{q} settled Error_b" for q in CASE_QUANTILES), "command rate")
PENALTY = 1.0             # objective of a simulated candidate that misses a constraint, plus how much
INFEASIBLE = 1e3          # objective of a candidate not simulated (invalid, unstable observer, build refused)
ERROR_PREFIX = "build or run failed:"   # a candidate's task raised (not a refusal of bad input)
OPTIMISER_KEY = 2 ** 62   # spawn key of the optimiser's random stream (no sample index reaches it)
CHECK_KEY = 2 ** 62 + 1   # spawn key of the draw of the candidates the folded build re-runs
CHECKED = 3               # candidates besides the best the folded build re-runs (tuning build only)
OPTIMISER = f"CMA-ES (pycma {cma.__version__})"


def revalidated(cfg: Config) -> Config:
    """``cfg`` through ``parse_config`` again (as ``esostc design`` checks a changed config)."""
    data = {}
    for s in SECTIONS:
        obj = getattr(cfg, s)
        data[s] = {f.name: list(v) if isinstance(v, tuple) else v
                   for f in dataclasses.fields(obj) if (v := getattr(obj, f.name)) is not None}
    if cfg.uncertainty.ranges:
        data["uncertainty"] = {k: [lo, hi] for k, lo, hi in cfg.uncertainty.ranges}
    if cfg.envelope.cases:
        data["envelope"] = envelope_table(cfg.envelope)
    return dataclasses.replace(parse_config(data, source=cfg.source), identification=cfg.identification)


@dataclass
class Evaluation:
    """One candidate: its gains, its metrics over the samples and its objective."""

    index: int                          # 0: the starting gains; then in the order CMA-ES proposed them
    values: dict[str, float]            # the decision variables (w_o or [controller] keys)
    gains: dict[str, float]             # the [controller] gains it sets
    cfg: Config | None = None
    metrics: np.ndarray | None = None   # (samples, len(METRICS)); None: not simulated
    objective: float = math.inf
    status: str = "pending"             # "feasible" | "constraint" (simulated, misses one) | "infeasible"
    reason: str = ""
    p50: float = math.nan
    p95: float = math.nan
    max: float = math.nan
    rate: float = math.nan              # bar/s, RMS over the samples of each run's command_rate_rms
    failures: int = 0                   # samples outside the [robust] spec (or not finite)
    # per [[envelope.case]], over its block of rows: (p10, p50, p95 settled Error_b, command rate RMS)
    case_stats: tuple[tuple[float, ...], ...] = ()
    build: str = ""                     # the tuning build that ran it (TuningSource.key); "": the folded one
    rho: PerturbationRates | None = None   # the largest |rho'| per column on the nominal plant (super_twisting)

    @property
    def case_p95(self) -> tuple[float, ...]:
        return tuple(c[CASE_QUANTILES.index(95)] for c in self.case_stats)

    @property
    def done(self) -> bool:
        return self.status != "pending"


TaskResult = tuple[int, np.ndarray | None, np.ndarray | None, str, str, float, PerturbationRates | None]


def _task(start: int, run) -> TaskResult:
    """(start, values, metrics, "", build, seconds of its runs, perturbation rates) of ``run()``, or (start,
    None, None, reason, "", 0.0, None) when it is refused or fails (reason ``ERROR_PREFIX ...``: a generator
    bug must not end a long search; it is reported)."""
    try:
        values, metrics, build, seconds, rho = run()
    except ConfigError as exc:               # the candidate's observer, refused as ``_prepare`` says it
        return start, None, None, exc.reason, "", 0.0, None
    except EsostcError as exc:
        return start, None, None, one_line(str(exc)), "", 0.0, None
    except Exception as exc:  # noqa: BLE001 (reported by summary_lines)
        return start, None, None, one_line(f"{ERROR_PREFIX} {type(exc).__name__}: {exc}"), "", 0.0, None
    return start, values, metrics, "", build, seconds, rho


def _folded_chunk(cfg: Config, start: int, stop: int, seed: int, duration: float, cache_root: str | None,
                  per_case: int, rho_columns: tuple[int, ...]):
    lm = loop_module(cfg, KIND, cache_root)  # built (or imported) first: the time below is the runs'
    t0 = time.perf_counter()
    parts = [run_chunk(cfg, column, i0, i1, seed, duration, cache_root)
             for column, i0, i1 in row_columns(cfg, start, stop, per_case)]
    values = np.concatenate([p[1] for p in parts])
    metrics = np.concatenate([p[2] for p in parts])
    rho = perturbation_rates(lm, cfg, duration, None, rho_columns) if rho_columns else None
    return values, metrics, "", time.perf_counter() - t0, rho


def run_candidate(cfg: Config, start: int, stop: int, seed: int, duration: float,
                  cache_root: str | None = None, per_case: int | None = None,
                  rho_columns: tuple[int, ...] = ()) -> TaskResult:
    """Worker task: rows ``start .. stop - 1`` (``tuning_build.row_columns``: samples of the [reference],
    then of each envelope case, ``per_case`` each) of one candidate in its folded build, built here
    (once per process), and the perturbation rates of ``rho_columns`` (``super_twisting``): ``_task``'s
    values."""
    return _task(start, lambda: _folded_chunk(cfg, start, stop, seed, duration, cache_root, per_case or stop,
                                              rho_columns))


def run_tuning_candidate(cfg: Config, start: int, stop: int, seed: int, duration: float,
                         cache_root: str | None = None, per_case: int | None = None,
                         rho_columns: tuple[int, ...] = ()) -> TaskResult:
    """Worker task: ``run_candidate`` in the tuning build (``tuning_build.run_tuning_chunk``)."""
    return _task(start, lambda: run_tuning_chunk(cfg, KIND, start, stop, seed, duration, cache_root, per_case,
                                                 rho_columns))


def _rms_rate(m: np.ndarray) -> float:
    rates = m[:, RATE]
    rates = rates[np.isfinite(rates)]
    return math.sqrt(float(np.mean(rates * rates))) if rates.size else math.inf


def _block_stats(m: np.ndarray) -> tuple[float, ...]:
    """(the CASE_QUANTILES of the settled Error_b, command rate RMS) of one block of runs."""
    eb = np.nan_to_num(m[:, SETTLED_B], nan=np.inf)
    return (*(float(np.percentile(eb, q, method="inverted_cdf")) for q in CASE_QUANTILES), _rms_rate(m))


def row_blocks(cfg: Config, rows: np.ndarray) -> list[np.ndarray]:
    """A candidate's stacked rows (``tuning_build.row_columns``) cut into its blocks: the [reference]'s
    samples, then each envelope case's."""
    blocks = 1 + len(cfg.envelope.cases)
    n = len(rows) // blocks
    return [rows[b * n:(b + 1) * n] for b in range(blocks)]


def _stats(ev: Evaluation, cfg: Config) -> None:
    """The figures of ``ev``'s runs: percentiles and spec failures of the [reference]'s block (the first
    ``samples`` rows), each envelope case's block's figures (``_block_stats``), the command rate over
    every run."""
    m, *cases = row_blocks(cfg, ev.metrics)
    eb = np.nan_to_num(m[:, SETTLED_B], nan=np.inf)
    ev.p50, ev.p95 = (float(np.percentile(eb, q, method="inverted_cdf")) for q in (50, 95))
    ev.max = float(np.max(eb))
    ev.case_stats = tuple(_block_stats(block) for block in cases)
    ev.rate = _rms_rate(ev.metrics)
    ev.failures = int(np.count_nonzero(~meets_spec(cfg, m)))


def row_rate_limits(start: Evaluation) -> np.ndarray:
    """Each run's command-rate limit: RATE_FACTOR times the starting gains' rate on that plant and motion
    (inf where the start's is not finite: nothing to hold the candidate to)."""
    rates = start.metrics[:, RATE]
    return np.where(np.isfinite(rates), RATE_FACTOR * rates, np.inf)


def score(ev: Evaluation, cfg: Config, rate_max: float, case_max: tuple[tuple[float, ...], ...] = (),
          row_rate_max: np.ndarray | None = None, rho_held: tuple[str, ...] = ()) -> None:
    """Set ``ev``'s objective and status from its metrics (module docstring); ``case_max``: per envelope
    case the largest (p10, p50, p95 settled Error_b, command rate RMS) it may have (the starting gains'
    quantiles times 1 + [tune] max_regression, and the rate's limit); ``row_rate_max``: each run's
    command-rate limit (``row_rate_limits``; None: none); ``rho_held``: the columns on which k2 >= [tune]
    rho_margin x |rho'| is imposed (``ev.rho`` has their figures)."""
    _stats(ev, cfg)
    n = len(row_blocks(cfg, ev.metrics)[0])
    excess = min(ev.rate / rate_max - 1.0, 1e3) if math.isfinite(ev.rate) else 1e3
    row_excess, worst_row = 0.0, 0.0
    if row_rate_max is not None:
        rates = np.nan_to_num(ev.metrics[:, RATE], nan=np.inf)
        over = np.where(np.isfinite(row_rate_max), rates / row_rate_max, 0.0)
        worst_row = float(np.max(over)) if over.size else 0.0
        row_excess = min(worst_row - 1.0, 1e3) if worst_row > 1.0 else 0.0
    worse = [(f"{case.name}: {what}", p, lim) for case, got, lims in zip(cfg.envelope.cases, ev.case_stats, case_max)
             for what, p, lim in zip(CASE_FIGURES, got, lims) if not p <= lim]
    regression = sum(min(p / lim - 1.0, 1e3) if math.isfinite(p) and lim > 0.0 else 1e3 for _, p, lim in worse)
    margin, k2 = cfg.tune.rho_margin, (ev.cfg.controller.k2 if ev.cfg is not None else math.nan)
    held = [(name, r) for name, r in zip(ev.rho.columns, ev.rho.rates) if name in rho_held] if ev.rho else []
    short = [(name, r, min(margin * r / k2 - 1.0, 1e3) if math.isfinite(r) else 1e3) for name, r in held
             if not k2 >= margin * r]
    twisting = sum(x for _, _, x in short)
    violation = max(0.0, excess) + row_excess + ev.failures / n + regression + twisting
    if violation > 0.0:
        ev.status, ev.objective = "constraint", PENALTY + violation
        why = []
        if excess > 0.0:
            why.append(f"command rate {ev.rate:.4g} bar/s > {rate_max:.4g}")
        if row_excess > 0.0:
            why.append(f"command rate on one run {worst_row * RATE_FACTOR:.3g}x the starting gains' there "
                       f"(> {RATE_FACTOR:g}x)")
        if ev.failures:
            why.append(f"{ev.failures} of {n} samples outside the [robust] spec")
        why += [f"envelope case {name} {p:.4g} > {lim:.4g}" for name, p, lim in worse]
        why += [f"k2 {k2:.4g} < {margin:g} x |rho'| {r:.4g} m/s^3 ({name})" for name, r, _ in short]
        ev.reason = "; ".join(why)
    else:
        ev.status, ev.objective, ev.reason = "feasible", ev.p95, ""


def _prepare(ev: Evaluation, base: Config, observer: bool = True) -> None:
    """Validate the candidate's config and (``observer``; else the worker does) its discrete
    observer; penalise it if refused.  Only the gains differ from the checked starting config, so
    ``validate`` (every rule of the sections the C depends on) decides; parsing the whole config
    again would cost more than a run (the best is, before it is written: ``tune_config``)."""
    try:
        ev.cfg = with_gains(base, ev.gains)
        validate(ev.cfg)
        if observer:
            discretize(ev.cfg, KIND)
    except ConfigError as exc:
        ev.cfg, ev.status, ev.objective, ev.reason = None, "infeasible", INFEASIBLE + 1.0, exc.reason


@dataclass
class TuneResult:
    """A tuning run: the starting gains, the best found, how they were found."""

    start_cfg: Config
    variables: tuple[Variable, ...]
    free: tuple[str, ...]
    budget: int
    samples: int
    seed: int
    duration: float
    popsize: int
    max_command_rate: float              # bar/s, the constraint used
    rate_given: bool                     # True: from [tune]/argument; False: RATE_FACTOR x the start's
    evaluations: list[Evaluation]        # completed, in index order
    interrupted: bool
    stop: str                            # why the search ended
    workers: int
    scheduler: str | None
    start_study: RobustResult | None = None
    best_study: RobustResult | None = None
    start_L: float | None = None         # eq. (33): largest L for the starting k1, k2
    best_L: float | None = None
    timing: dict[str, float] = field(default_factory=dict)
    cluster_error: str = ""              # the cluster lost every worker: the search stopped (interrupted)
    tuning: bool = False                 # candidates ran in the tuning build (float32), else compiled each
    builds: set[str] = field(default_factory=set)   # the tuning builds that ran candidates (TuningSource.key)
    checked: tuple[int, ...] = ()        # candidates whose folded build gave bit-identical metrics
    # per envelope case: the (p10, p50, p95 settled Error_b, command rate RMS) a candidate may have
    case_max: tuple[tuple[float, ...], ...] = ()
    # each run's command-rate limit (row_rate_limits; None when [tune] max_command_rate is given)
    row_rate_max: np.ndarray | None = None
    # the columns (indices into the [reference] and the cases) where the starting gains meet k2 >= [tune]
    # rho_margin x |rho'|: the condition is imposed there (empty: rho_margin 0, or met nowhere)
    rho_held: tuple[int, ...] = ()

    @property
    def rho_held_names(self) -> tuple[str, ...]:
        names = ("reference", *self.start_cfg.envelope.names)
        return tuple(names[i] for i in self.rho_held)

    @property
    def start(self) -> Evaluation | None:
        return self.evaluations[0] if self.evaluations and self.evaluations[0].index == 0 else None

    @property
    def best(self) -> Evaluation | None:
        """The lowest objective, the earliest on ties (None before any evaluation finished)."""
        done = [e for e in self.evaluations if e.done]
        return min(done, key=lambda e: (e.objective, e.index)) if done else None

    @property
    def feasible(self) -> bool:
        return self.best is not None and self.best.status == "feasible"

    @property
    def config(self) -> Config | None:
        """The tuned config (the best feasible candidate), or None."""
        return self.best.cfg if self.feasible else None


def _resolve(cfg: Config, budget, samples, seed, max_command_rate, workers, scheduler):
    t = cfg.tune
    budget = t.budget if budget is None else budget
    samples = t.samples if samples is None else samples
    seed = t.seed if seed is None else seed
    rate = t.max_command_rate if max_command_rate is None else max_command_rate
    for name, v, lo, hi in (("--budget", budget, 1, TUNE_BUDGET_MAX), ("--samples", samples, 1, TUNE_SAMPLES_MAX),
                            ("--seed", seed, 0, 2 ** 64 - 1)):
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise UsageError(f"{name}: must be an integer in {lo}..{hi}, got {v!r}")
    if rate is not None and (isinstance(rate, bool) or not isinstance(rate, (int, float))
                             or not (math.isfinite(rate) and rate > 0.0)):
        raise UsageError(f"max_command_rate: must be a positive number of bar/s, got {rate!r}")
    check_cluster_args(workers, scheduler)
    return budget, samples, seed, (None if rate is None else float(rate))


class _Batch:
    """One generation on the cluster: each candidate as one or more tasks, results by index."""

    def __init__(self, client, n_workers, evs, base, samples, seed, duration, values, on_done, where,
                 tuning: bool = False, rho_columns: tuple[int, ...] = ()):
        # a candidate's rows: the samples on the [reference], then on each envelope case (row_columns)
        blocks = 1 + len(base.envelope.cases)
        self.client, self.per_case, self.seed, self.duration = client, samples, seed, duration
        self.samples = samples * blocks
        self.where, self.tuning, self.rho_columns = where, tuning, rho_columns
        self.values, self.on_done = np.tile(values, (blocks, 1)), on_done
        self.cache_root = os.environ.get("ESOSTC_CACHE")
        live = max(1, len(evs))
        parts = max(1, min(math.ceil(n_workers / live), self.samples // CHUNK_MIN or 1))
        self.size = math.ceil(self.samples / parts)
        self.base, self.evs, self.futures, self.owner, self.pending = base, evs, [], {}, {}
        self.run_seconds = 0.0      # the workers' time in the runs (the C loop), summed over the tasks

    def run(self) -> None:
        try:
            for ev in self.evs:
                _prepare(ev, self.base, observer=not self.tuning)   # one by one: workers start meanwhile
                if ev.status == "infeasible":
                    self.on_done(ev)
                    continue
                ev.metrics = np.full((self.samples, len(METRICS)), np.nan)
                self.pending[ev.index] = 0
                for start in range(0, self.samples, self.size):
                    stop = min(self.samples, start + self.size)
                    task = run_tuning_candidate if self.tuning else run_candidate
                    fut = self.client.submit(task, ev.cfg, start, stop, self.seed, self.duration,
                                             self.cache_root, self.per_case,
                                             self.rho_columns if start == 0 else (), pure=False)
                    self.futures.append(fut)
                    self.owner[fut.key] = ev
                    self.pending[ev.index] += 1
            for fut, (start, got_values, got_metrics, reason, build, seconds, rho) in completed(
                    self.client, self.futures, self.where):
                self.run_seconds += seconds
                ev = self.owner[fut.key]
                fut.release()
                if ev.done:
                    continue
                if got_metrics is None:
                    ev.metrics, ev.status, ev.objective, ev.reason = None, "infeasible", INFEASIBLE + 1.0, reason
                    self.on_done(ev)
                    continue
                stop = start + len(got_metrics)
                if not np.array_equal(got_values, self.values[start:stop]):
                    raise RuntimeError(f"a worker drew other values for samples {start}..{stop - 1} "
                                       "(another numpy version?)")
                ev.metrics[start:stop] = got_metrics
                ev.build = build
                if rho is not None:
                    ev.rho = rho
                self.pending[ev.index] -= 1
                if self.pending[ev.index] == 0:
                    self.on_done(ev)
        finally:
            for fut in self.futures:
                fut.cancel()


def _check_folded(result: TuneResult, client, n_workers: int, values: np.ndarray, where: str) -> tuple[int, ...]:
    """Re-run in the folded build (the C that ships) the best candidate and ``CHECKED`` others drawn
    at random among those the tuning build ran; their metrics must be bit-identical (NaN where
    NaN).  Returns their indices; raises TuningMismatch otherwise."""
    ran = [e for e in result.evaluations if e.build and e.metrics is not None]
    best = result.best
    chosen = [e for e in ran if best is not None and e.index == best.index]
    others = [e for e in ran if not chosen or e is not chosen[0]]
    rng = np.random.default_rng(np.random.SeedSequence(result.seed, spawn_key=(CHECK_KEY,)))
    chosen += [others[i] for i in sorted(rng.choice(len(others), min(CHECKED, len(others)), replace=False))]
    if not chosen:
        return ()
    again = [Evaluation(e.index, e.values, e.gains) for e in chosen]
    batch = _Batch(client, n_workers, again, result.start_cfg, result.samples, result.seed, result.duration, values,
                   lambda ev: None, where)
    batch.run()
    result.timing["check_runs"] = batch.run_seconds
    for tuned, folded in zip(chosen, again):
        same_metrics(tuned.index, tuned.gains, tuned.metrics, folded.metrics, folded.reason)
    return tuple(e.index for e in chosen)


def measure_rho(ev: Evaluation, result: TuneResult, duration: float) -> None:
    """``ev.rho``: ``super_twisting.perturbation_rates`` of its gains, in the client (the tuning build, imported
    once, or the folded one of a fixed-point law)."""
    if result.tuning:
        law = discretize(ev.cfg, KIND)
        src, coefficients = tuning_source(law, ev.cfg)
        lm = tuning_module(src, law, ev.cfg)
        ev.rho = perturbation_rates(lm, ev.cfg, duration, lm.coefficients(coefficients))
    else:
        ev.rho = perturbation_rates(loop_module(ev.cfg, KIND), ev.cfg, duration)


def _study(cfg: Config, ev: Evaluation, values, noise_seeds, seed, duration, n_workers, scheduler) -> RobustResult:
    """The robust study of ``ev``'s runs: a column per block of its rows (the [reference], each case)."""
    metrics = dict(zip(study_columns(cfg, (KIND,)), row_blocks(cfg, ev.metrics)))
    return RobustResult(cfg, tuple(metrics), cfg.uncertainty.keys, seed, duration, values, noise_seeds,
                        metrics, {c: meets_spec(cfg, m, c) for c, m in metrics.items()}, n_workers, scheduler)


def tune_config(cfg: Config, *, budget: int | None = None, samples: int | None = None, seed: int | None = None,
                free: str | Iterable[str] | None = None, max_command_rate: float | None = None,
                workers: int | None = None, scheduler: str | None = None, client=None,
                progress: bool = False, stream=None, tuning_build: bool = True) -> TuneResult:
    """Tune the ESO-STC gains of ``cfg`` (module docstring); ``TuneResult.config`` is the tuned config.

    ``budget``, ``samples``, ``seed``, ``max_command_rate`` override [tune]; ``free`` names the free
    gains (``parse_free``); ``workers``/``scheduler``/``client`` choose the Dask cluster as for
    ``run_robust`` (one cluster for the whole run); ``progress`` draws a bar on ``stream``
    (stderr).  ``tuning_build=False`` compiles every candidate as a fixed-point law does (the same
    result, slower: to measure the difference).  Ctrl-C returns the best so far with ``interrupted``
    set.  Raises UsageError or ConfigError for bad input (before any work)."""
    budget, samples, seed, rate_max = _resolve(cfg, budget, samples, seed, max_command_rate, workers, scheduler)
    check_client(client, workers, scheduler)
    free = parse_free(free)
    duration = check_robust_duration(cfg)
    law = discretize(cfg, KIND)                # the starting config itself must be valid
    if scheduler is not None:                  # a bad address or another service: before any work
        probe_scheduler(scheduler)
    variables = search_space(cfg, free)
    lam = popsize(len(variables))
    t0 = time.perf_counter()
    values = np.empty((samples, len(cfg.uncertainty.ranges)))
    noise_seeds = np.empty(samples, dtype=np.uint64)
    for i in range(samples):
        values[i], noise_seeds[i] = sample_values(cfg, i, seed)
    result = TuneResult(cfg, variables, free, budget, samples, seed, duration, lam, math.nan, rate_max is not None,
                        [], False, "", 0, scheduler, tuning=bool(tuning_build) and tunable(cfg))
    # the tuning build compiled here once (every worker imports it from the build cache), while the
    # cluster starts and the starting gains' folded build compiles (a compiler is a process of its own;
    # the discretisation stays in this thread: mpmath's working precision is not thread-safe)
    warm_up = ThreadPoolExecutor(1, thread_name_prefix="esostc-tuning-build")
    warmed = warm_up.submit(tuning_module, tuning_source(law, cfg)[0], law, cfg) if result.tuning else None
    start = Evaluation(0, {v.name: v.start for v in variables}, {}, cfg)
    bar = _Progress(budget, progress, stream, label="tune", unit="evaluations")

    def finished(ev: Evaluation) -> None:
        if ev.status == "pending":               # simulated: every sample is in
            score(ev, cfg, result.max_command_rate, result.case_max, result.row_rate_max, result.rho_held_names)
        result.evaluations.append(ev)
        result.evaluations.sort(key=lambda e: e.index)
        bar.add(1)
        best = result.best
        if best is not None and best.status == "feasible" and result.start and result.start.p95 > 0:
            bar.note = f"  best p95 {best.p95:.3e} m ({best.p95 / result.start.p95:.3g}x start)"
            bar._draw()

    try:
        with use_client(client, workers, scheduler, probe=False) as (cl, n_workers):
            result.workers = n_workers
            try:
                t1 = time.perf_counter()
                study = run_robust(cfg, (KIND,), samples=samples, seed=seed, progress=False, client=cl)
                start.metrics = np.concatenate([study.metrics[c] for c in study.kinds])   # row_columns' order
                if warmed is not None:
                    warmed.result()              # its build error, if any, here
                result.max_command_rate = rate_max
                _stats(start, cfg)
                if rate_max is None:
                    result.max_command_rate = RATE_FACTOR * start.rate if math.isfinite(start.rate) else math.inf
                    result.row_rate_max = row_rate_limits(start)
                keep = 1.0 + cfg.tune.max_regression
                result.case_max = tuple((*(keep * q for q in c[:-1]), RATE_FACTOR * c[-1] if rate_max is None
                                         else rate_max) for c in start.case_stats)
                result.start_study = study
                measure_rho(start, result, duration)
                margin = cfg.tune.rho_margin
                if margin > 0.0:
                    result.rho_held = tuple(i for i, r in enumerate(start.rho.rates)
                                            if cfg.controller.k2 >= margin * r)
                finished(start)
                rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(OPTIMISER_KEY,)))
                es = cma.CMAEvolutionStrategy(
                    [v.position(v.start) for v in variables], SIGMA0,
                    {"bounds": [0.0, 1.0], "popsize": lam, "seed": np.nan,
                     "randn": lambda *shape: rng.standard_normal(shape), "verbose": -9, "verb_log": 0,
                     "verb_disp": 0, "tolflatfitness": 10})
                index = 1
                while index < budget:
                    stop = es.stop()
                    if stop:
                        result.stop = "CMA-ES stopped: " + ", ".join(f"{k} {v:g}" if isinstance(v, (int, float))
                                                                    else str(k) for k, v in stop.items())
                        break
                    X = es.ask()
                    take = min(len(X), budget - index)
                    evs = []
                    for x in X[:take]:
                        vals, gains = candidate_gains(variables, x)
                        evs.append(Evaluation(index, vals, gains))
                        index += 1
                    batch = _Batch(cl, n_workers, evs, cfg, samples, seed, duration, values, finished,
                                   scheduler or "the local cluster", tuning=result.tuning,
                                   rho_columns=result.rho_held)
                    batch.run()
                    result.timing["runs"] = result.timing.get("runs", 0.0) + batch.run_seconds
                    if take < len(X):
                        break
                    es.tell(X, [ev.objective for ev in evs])
                if not result.stop:
                    result.stop = f"budget of {budget} evaluations used"
                result.timing["evaluations"] = time.perf_counter() - t1
                if result.tuning:
                    t2 = time.perf_counter()
                    result.checked = _check_folded(result, cl, n_workers, values, scheduler or "the local cluster")
                    result.timing["check"] = time.perf_counter() - t2
            except KeyboardInterrupt:
                result.interrupted = True
                result.stop = f"INTERRUPTED after {len(result.evaluations)} of {budget} evaluations"
            except ClusterError as exc:          # every worker lost: the best so far, then one line
                result.interrupted, result.cluster_error = True, str(exc)
                result.stop = (f"STOPPED after {len(result.evaluations)} of {budget} evaluations: the cluster "
                               "lost every worker")
    except KeyboardInterrupt:                   # while the cluster started or closed
        result.interrupted = True
        result.stop = f"INTERRUPTED after {len(result.evaluations)} of {budget} evaluations"
    finally:
        bar.close()
        warm_up.shutdown(wait=False)
    result.evaluations = [e for e in result.evaluations if e.done]
    result.builds = {e.build for e in result.evaluations if e.build}
    best = result.best
    if best is not None and best.cfg is not None and best.index > 0:
        best.cfg = revalidated(best.cfg)         # parsed whole, [uncertainty] corners included
    if best is not None and best.metrics is not None:
        result.best_study = (result.start_study if best.index == 0 else
                             _study(best.cfg, best, values, noise_seeds, seed, duration, result.workers, scheduler))
    if best is not None and best.index > 0 and best.cfg is not None and best.metrics is not None:
        measure_rho(best, result, duration)      # every column, for the report (the search measured the held ones)
    if result.start is not None:
        result.start_L = eq33_max_L(cfg.controller.k1, cfg.controller.k2)
    if result.feasible:
        result.best_L = eq33_max_L(best.cfg.controller.k1, best.cfg.controller.k2)
    result.timing["total"] = time.perf_counter() - t0
    return result
