"""Monte Carlo robustness study: each controller's generated C on plants drawn from [uncertainty], on Dask.

Sampling.  Sample ``i`` of a study with seed ``s`` has its own random stream,
``numpy.random.default_rng(SeedSequence(s, spawn_key=(i,)))`` (the ``i``-th child of
``SeedSequence(s).spawn(n)``).  From it, in this order: one uniform per [uncertainty] key in the
file's order, ``low + (high - low) * u`` (clamped into ``[low, high]`` against rounding), then the
sample's sensor-noise seed ``plant.seed`` (uniform in ``0 .. 2**63 - 1``).  A sample therefore
depends only on (config, seed, i): not on the chunking, the worker count or the scheduler.

Execution.  Runs are grouped into tasks of one controller and a contiguous chunk of samples
(16-64 runs for any study of useful size, at most ``TASKS_MAX`` tasks); a task makes one cffi call per run
(``LoopModule.run_metrics``: the whole closed loop in C, reduced to the metrics in the loop, no
traces; the worst run a summary draws is rerun with ``run_c``).  Each worker process keeps its loaded
modules in a per-process dict; the client builds every module first, so the content-addressed
build cache (``host_sim/toolchain/host_module.py``, ``ESOSTC_CACHE``) is warm and workers on the same host only
import.  By default the study runs on a ``distributed.LocalCluster`` of one single-threaded
worker process per core; ``scheduler="tcp://HOST:PORT"`` uses running workers instead, and
``client=`` an open ``distributed.Client`` (left open: ``esostc tune`` runs every candidate's study
on one cluster; ``use_client``).  Worker processes of the local cluster ignore SIGINT, so Ctrl-C
stops only the client, which closes the cluster.  Results
are put back in sample order, so ``runs.csv`` is byte-identical for any worker count or scheduler
(on one host: workers on another machine share the result only if their libm rounds alike).

Failures.  A ``scheduler`` must answer with a Dask handshake within ``CONNECT_TIMEOUT``
(``probe_scheduler``, before any work: distributed's own connect waits for it without a limit).
A worker lost during the study has its tasks rerun on the others (Dask); with no worker for
``LOST_WAIT`` the study raises ClusterError, and Ctrl-C raises StudyInterrupted (a
KeyboardInterrupt): both carry the runs that finished as a partial ``RobustResult``.  A run whose
plant state goes non-finite is a result (``RobustResult.diverged``: when; it fails the spec).

Metrics per run (m; the settled ones from the end of the first period of the reference):
``error_a`` = mean |x1d - x1|, ``error_b`` = max |x1d - x1|, ``error_a_settled``,
``error_b_settled``, ``command_rate_rms`` = RMS of (u[k] - u[k-1]) / T in bar/s; ``ok`` when all
five are finite and the settled ones are within [robust] error_a_max, error_b_max.
"""
from __future__ import annotations

import dataclasses
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from codegen.config import (
    KINDS,
    ROBUST_SAMPLES_MAX,
    Config,
    check_robust_duration,
)
from codegen.config.schema import EnvelopeCase
from codegen.constants import KIND_LABELS
from codegen.errors import ClusterError, UsageError, shown
from host_sim.loop.margins import LoopMargins, controller_margins
from host_sim.loop.simulate import LoopModule, Run, tracking_errors

from .cluster import check_client, check_cluster_args, completed, probe_scheduler, use_client

METRICS = ("error_a", "error_b", "error_a_settled", "error_b_settled", "command_rate_rms")


SETTLED_B = METRICS.index("error_b_settled")


LABELS = KIND_LABELS
CASE_SEP = "@"      # a study's column: a controller alone (on the [reference]) or controller@case ([envelope])


def study_columns(cfg: Config, kinds: Sequence[str]) -> tuple[str, ...]:
    """Each controller on the [reference], then on every ``[[envelope.case]]``, in the config's order."""
    return tuple(c for k in kinds for c in (k, *(f"{k}{CASE_SEP}{name}" for name in cfg.envelope.names)))


def column_parts(cfg: Config, column: str) -> tuple[str, EnvelopeCase | None]:
    """(controller kind, envelope case or None) of a study's column."""
    kind, _, name = column.partition(CASE_SEP)
    if not name:
        return kind, None
    for case in cfg.envelope.cases:
        if case.name == name:
            return kind, case
    raise UsageError(f"--controller: {column!r}: the config's [envelope] has no case {name!r}")


def column_label(column: str) -> str:
    """``ESO-STC`` for a controller on the [reference], ``ESO-STC @ load-step`` on a case."""
    kind, _, name = column.partition(CASE_SEP)
    return LABELS[kind] + (f" @ {name}" if name else "")


CHUNK_MIN, CHUNK_MAX = 16, 64


# tasks a study makes at most: Dask's scheduler (in the client's process on a local cluster) keeps
# some kilobytes of bookkeeping per task, so beyond 512 x 64 runs the tasks grow instead
TASKS_MAX = 512


SEED_SPAN = 2 ** 63          # the noise seed of a sample is in 0 .. 2**63 - 1 (fits a TOML integer)


WORST_LISTED = 5


SEED_MAX = 2 ** 64 - 1       # numpy's SeedSequence takes any, [robust] seed stops here: so does --seed


def sample_values(cfg: Config, i: int, seed: int | None = None) -> tuple[np.ndarray, int]:
    """The [uncertainty] values (config order) and the noise seed of sample ``i``."""
    seed = cfg.robust.seed if seed is None else seed
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(i),)))
    ranges = cfg.uncertainty.ranges
    values = np.empty(len(ranges))
    for j, (_, lo, hi) in enumerate(ranges):
        values[j] = min(max(lo + (hi - lo) * rng.random(), lo), hi)
    noise_seed = int(rng.integers(0, SEED_SPAN, dtype=np.uint64))
    return values, noise_seed


def sample_config(cfg: Config, i: int, seed: int | None = None) -> Config:
    """``cfg`` with the plant of sample ``i`` (to re-run one sample of a study)."""
    values, noise_seed = sample_values(cfg, i, seed)
    return _with_plant(cfg, values, noise_seed)


def _with_plant(cfg: Config, values: np.ndarray, noise_seed: int) -> Config:
    changes = {key: float(v) for key, v in zip(cfg.uncertainty.keys, values)}
    return dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, seed=noise_seed, **changes))


def run_metrics(cfg: Config, run: Run) -> np.ndarray:
    """The five METRICS of one run (NaN where the run blew up): the tracking errors over the whole run
    and after the first reference period (``simulate.tracking_errors``), and the RMS command rate."""
    period = 1.0 / cfg.reference.frequency
    error_a, error_b = tracking_errors(run)
    settled_a, settled_b = tracking_errors(run, period)
    with np.errstate(all="ignore"):
        du = np.diff(run.u)
        du /= cfg.controller.sample_time
        # np.mean: numpy's pairwise sum, the one the C loop's metrics reproduce bit for bit (np.dot
        # would sum in BLAS's order)
        return np.array([error_a, error_b, settled_a, settled_b,
                         math.sqrt(float(np.mean(du * du))) if du.size else 0.0])


def column_spec(cfg: Config, column: str | None = None) -> tuple[float, float]:
    """(error_a_max, error_b_max) of a study column: its envelope case's, else [robust]'s."""
    case = None if column is None else column_parts(cfg, column)[1]
    a = cfg.robust.error_a_max if case is None or case.error_a_max is None else case.error_a_max
    b = cfg.robust.error_b_max if case is None or case.error_b_max is None else case.error_b_max
    return a, b


def meets_spec(cfg: Config, m: np.ndarray, column: str | None = None) -> np.ndarray:
    """``ok`` for rows of METRICS: all finite, settled errors within the column's spec (``column_spec``)."""
    m = np.atleast_2d(m)
    a_max, b_max = column_spec(cfg, column)
    with np.errstate(invalid="ignore"):
        return (np.isfinite(m).all(axis=1) & (m[:, METRICS.index("error_a_settled")] <= a_max)
                & (m[:, SETTLED_B] <= b_max))


_MODULES: dict[tuple[str, str], LoopModule] = {}


_MODULES_LOCK = threading.Lock()


@contextmanager
def _cache_env(cache_root: str | None) -> Iterator[None]:
    """Use the client's build cache unless this process has its own ``ESOSTC_CACHE``."""
    if not cache_root or os.environ.get("ESOSTC_CACHE"):
        yield
        return
    os.environ["ESOSTC_CACHE"] = cache_root
    try:
        yield
    finally:
        os.environ.pop("ESOSTC_CACHE", None)


def loop_module(cfg: Config, kind: str, cache_root: str | None = None) -> LoopModule:
    """This process's build of ``kind`` for ``cfg`` (built, or imported from the cache, once)."""
    key = (kind, cfg.codegen_hash(kind))
    with _MODULES_LOCK:
        lm = _MODULES.get(key)
        if lm is None:
            with _cache_env(cache_root):
                lm = LoopModule.build(cfg, kind)
            _MODULES[key] = lm
        return lm


def _load_modules(cfg: Config, kinds: Sequence[str], cache_root: str | None) -> int:
    for kind in kinds:
        loop_module(cfg, kind, cache_root)
    return os.getpid()


def run_chunk(cfg: Config, column: str, start: int, stop: int, seed: int, duration: float,
              cache_root: str | None = None) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """Samples ``start .. stop - 1`` of one column (a controller, on the [reference] or an envelope
    case): (start, values, metrics, diverged), where ``diverged`` is each run's time of the first
    non-finite plant state (NaN: it stayed finite)."""
    kind, case = column_parts(cfg, column)
    lm = loop_module(cfg, kind, cache_root)
    n = stop - start
    values = np.empty((n, len(cfg.uncertainty.ranges)))
    metrics = np.empty((n, len(METRICS)))
    diverged = np.full(n, np.nan)
    for j in range(n):
        values[j], noise_seed = sample_values(cfg, start + j, seed)
        c = _with_plant(cfg, values[j], noise_seed)
        metrics[j], diverged_at = lm.run_metrics(c, duration, case=case)   # no traces: the metrics in the C loop
        if diverged_at is not None:
            diverged[j] = diverged_at
    return start, values, metrics, diverged


@dataclass
class RobustResult:
    """A finished study: per sample the drawn values, per controller and sample the metrics."""

    cfg: Config
    kinds: tuple[str, ...]
    keys: tuple[str, ...]               # [uncertainty] keys, config order (columns of ``values``)
    seed: int
    duration: float                     # s per run
    values: np.ndarray                  # (samples, len(keys)) drawn parameters
    noise_seeds: np.ndarray             # (samples,) uint64 plant.seed of each sample
    metrics: dict[str, np.ndarray]      # kind -> (samples, len(METRICS)), columns METRICS
    ok: dict[str, np.ndarray]           # kind -> (samples,) bool
    workers: int                        # worker processes that ran it
    scheduler: str | None               # address, or None for a local cluster
    timing: dict[str, float] = field(default_factory=dict)   # setup, runs, total (s)
    # kind -> (samples,) time (s) of the first non-finite plant state of each run, NaN if none
    diverged: dict[str, np.ndarray] = field(default_factory=dict)
    # kind -> (samples,) bool: the run finished; missing kinds: all finished (a partial study:
    # interrupted, or its cluster lost every worker; ``partial`` says why)
    finished: dict[str, np.ndarray] = field(default_factory=dict)
    partial: str = ""
    # controller -> the margins of its linearised loop on the nominal plant (``with_margins``; empty: not asked)
    margins: dict[str, LoopMargins] = field(default_factory=dict)

    @property
    def samples(self) -> int:
        return len(self.noise_seeds)

    def done(self, kind: str) -> np.ndarray:
        """(samples,) bool: which runs of ``kind`` finished."""
        got = self.finished.get(kind)
        return np.ones(self.samples, dtype=bool) if got is None else got

    def runs_done(self, kind: str) -> int:
        return int(np.count_nonzero(self.done(kind)))

    def failures(self, kind: str) -> int:
        """Finished runs of ``kind`` that fail the spec."""
        return int(np.count_nonzero(~self.ok[kind] & self.done(kind)))

    def diverged_at(self, kind: str, i: int) -> float | None:
        got = self.diverged.get(kind)
        return None if got is None or not np.isfinite(got[i]) else float(got[i])

    def divergences(self, kind: str) -> int:
        got = self.diverged.get(kind)
        return 0 if got is None else int(np.count_nonzero(np.isfinite(got) & self.done(kind)))

    def reason(self, kind: str, i: int) -> str:
        """Why run ``i`` of ``kind`` fails (empty when it meets the spec)."""
        if not self.done(kind)[i]:
            return "not run"
        t = self.diverged_at(kind, i)
        if t is not None:
            return f"diverged at t = {t:g} s"
        if self.ok[kind][i]:
            return ""
        m = self.metrics[kind][i]
        a_max, b_max = column_spec(self.cfg, kind)
        if not np.isfinite(m).all():
            return "non-finite metric"
        parts = [f"{name} {m[j]:.3e} > {limit:g}" for j, name, limit in
                 ((SETTLED_B - 1, "error_a_settled", a_max), (SETTLED_B, "error_b_settled", b_max))
                 if m[j] > limit]
        return "; ".join(parts)

    def worst(self, kind: str, count: int = WORST_LISTED) -> list[int]:
        """Finished sample indices by settled Error_b, worst first (a non-finite run counts as worst)."""
        eb = np.nan_to_num(self.metrics[kind][:, SETTLED_B], nan=np.inf)
        order = np.argsort(-eb, kind="stable")
        done = self.done(kind)
        return [int(i) for i in order[done[order]][:count]]

    def sample_config(self, i: int) -> Config:
        return _with_plant(self.cfg, self.values[i], int(self.noise_seeds[i]))


def _resolve(cfg: Config, kinds, samples, seed, workers, scheduler) -> tuple[tuple[str, ...], int, int]:
    """(the study's columns, samples, seed): controllers are expanded over the [envelope] cases
    (``study_columns``); columns already naming a case (``controller@case``) are taken as given."""
    kinds = (kinds,) if isinstance(kinds, str) else tuple(kinds)
    if not kinds:
        raise UsageError("--controller: no controller given")
    for k in kinds:
        if k.partition(CASE_SEP)[0] not in KINDS:
            raise UsageError(f"--controller: {k!r} is not one of {', '.join(KINDS)}")
        column_parts(cfg, k)
    if len(set(kinds)) != len(kinds):
        raise UsageError(f"--controller: a controller is given twice: {', '.join(kinds)}")
    if not any(CASE_SEP in k for k in kinds):
        kinds = study_columns(cfg, kinds)
    samples = cfg.robust.samples if samples is None else samples
    seed = cfg.robust.seed if seed is None else seed
    if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= ROBUST_SAMPLES_MAX:
        raise UsageError(f"--samples: must be an integer in 1..{ROBUST_SAMPLES_MAX}, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise UsageError(f"--seed: must be an integer in 0..2^64-1 (as [robust] seed), got {shown(seed)}")
    check_cluster_args(workers, scheduler)
    check_robust_duration(cfg)
    return kinds, samples, seed


def check_study(cfg: Config, kinds, samples=None, seed=None, workers=None,
                scheduler=None) -> tuple[tuple[str, ...], int, int]:
    """The checks ``run_robust`` makes before any work, for a caller that must not start a study
    that is refused (a resumed one): (kinds, samples, seed) resolved against [robust]."""
    kinds, samples, seed = _resolve(cfg, kinds, samples, seed, workers, scheduler)
    if scheduler is not None:
        probe_scheduler(scheduler)
    return kinds, samples, seed


def chunk_size(runs: int, workers: int) -> int:
    """Runs per task for a study of ``runs`` runs: about four tasks per worker, 16-64 runs each
    (fewer only when the study is too small to give every worker 16, more when it would take more
    than ``TASKS_MAX`` tasks)."""
    per_worker = math.ceil(runs / workers)
    size = max(1, min(CHUNK_MAX, max(min(CHUNK_MIN, per_worker), math.ceil(runs / (4 * workers)))))
    return max(size, math.ceil(runs / TASKS_MAX))


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) during a study's runs; ``result`` holds the runs that finished (``partial``)."""

    def __init__(self, result: "RobustResult | None" = None):
        super().__init__()
        self.result = result


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    return f"{h}h{rest // 60:02d}m" if h else f"{rest // 60}m{rest % 60:02d}s"


class _Progress:
    """A one-line progress bar on stderr (nothing when disabled): the count, the rate of this session's
    work and the time left at that rate; ``note`` is drawn after it. ``done``: work finished before
    (a resumed study), counted but not in the rate."""

    def __init__(self, total: int, enabled: bool, stream=None, label: str = "robust", unit: str = "runs",
                 done: int = 0):
        self.total, self.enabled, self.stream = total, enabled, stream or sys.stderr
        self.label, self.unit, self.note = label, unit, ""
        self.done, self.before, self.t0 = done, done, time.perf_counter()
        # on a terminal, the rest of a longer previous line erased (the time left comes and goes)
        self.erase = "\033[K" if getattr(self.stream, "isatty", lambda: False)() else ""
        self._draw()

    def _draw(self) -> None:
        if not self.enabled:
            return
        width = 30
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * round(width * frac)
        elapsed = time.perf_counter() - self.t0
        fresh = self.done - self.before
        pace = ""
        if fresh > 0 and elapsed > 0:
            rate = fresh / elapsed
            pace = f", {rate:.3g} {self.unit}/s" + (f", {_clock((self.total - self.done) / rate)} left"
                                                     if self.done < self.total else "")
        self.stream.write(f"\r{self.label} [{bar:<{width}}] {self.done}/{self.total} {self.unit} "
                          f"{100.0 * frac:5.1f} %  {elapsed:6.1f} s{pace}{self.note}{self.erase}")
        self.stream.flush()

    def add(self, n: int) -> None:
        self.done += n
        self._draw()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


# a study's tasks in flight or done but not yet in sample order, per worker: bounds the client's
# reorder buffer (and its futures) whatever the sample count
WINDOW_PER_WORKER = 8


Sink = Callable[["RobustResult", str, int, int], None]


def run_robust(cfg: Config, kinds: str | Sequence[str] = ("eso-stc",), samples: int | None = None,
               seed: int | None = None, workers: int | None = None, scheduler: str | None = None,
               progress: bool = True, chunk: int | None = None, client=None, sink: Sink | None = None,
               resumed: dict[str, tuple[np.ndarray, np.ndarray]] | None = None) -> RobustResult:
    """Run the Monte Carlo study of ``cfg`` for each controller in ``kinds``.

    ``samples``/``seed`` override [robust]; ``workers`` (default: the number of cores) sizes a
    local cluster, ``scheduler`` ("tcp://HOST:PORT") uses a running one instead, ``client`` (a
    ``distributed.Client``, not with either) an open one, which is left open; ``chunk`` forces
    the runs per task.  Results are taken in the order of ``runs.csv`` (controller, then sample):
    ``sink(result, kind, start, stop)`` is called for each chunk as soon as every run before it
    is in (the result's arrays filled up to there), so a caller can stream the rows; a partial
    result holds that prefix.  ``resumed`` (kind -> (metrics, diverged) of the first runs, as
    ``run_chunk`` returns them) continues a study that finished those.  Raises UsageError for a
    bad argument or scheduler, ConfigError for a bad config (exit 2 of the command); ClusterError
    when the cluster lost every worker and StudyInterrupted on Ctrl-C, each with ``.result`` the
    runs that finished (``partial`` set).
    """
    kinds, samples, seed = _resolve(cfg, kinds, samples, seed, workers, scheduler)
    check_client(client, workers, scheduler)
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1):
        raise UsageError(f"chunk: must be a positive integer, got {chunk!r}")
    duration = check_robust_duration(cfg)
    if scheduler is not None:   # a bad address or another service is refused before any work
        probe_scheduler(scheduler)
    t0 = time.perf_counter()
    builds = tuple(dict.fromkeys(column_parts(cfg, k)[0] for k in kinds))   # the controllers the columns run
    for kind in builds:         # fails early on a bad build, and warms the on-disk cache for the workers
        loop_module(cfg, kind)
    values = np.empty((samples, len(cfg.uncertainty.ranges)))
    noise_seeds = np.empty(samples, dtype=np.uint64)
    for i in range(samples):
        values[i], noise_seeds[i] = sample_values(cfg, i, seed)
    cache_root = os.environ.get("ESOSTC_CACHE")
    metrics = {kind: np.full((samples, len(METRICS)), np.nan) for kind in kinds}
    diverged = {kind: np.full(samples, np.nan) for kind in kinds}
    finished = {kind: np.zeros(samples, dtype=bool) for kind in kinds}
    ok = {kind: np.zeros(samples, dtype=bool) for kind in kinds}
    first = {kind: 0 for kind in kinds}          # the runs a resumed study had finished
    for kind, (got_metrics, got_diverged) in (resumed or {}).items():
        m = len(got_metrics)
        metrics[kind][:m], diverged[kind][:m], finished[kind][:m] = got_metrics, got_diverged, True
        ok[kind][:m] = meets_spec(cfg, got_metrics, kind) if m else False
        first[kind] = m
    where = scheduler or "the local cluster"
    with use_client(client, workers, scheduler, probe=False) as (client, n_workers):
        try:
            client.run(_load_modules, cfg, builds, cache_root)
        except (OSError, TimeoutError) as exc:
            opt = "--scheduler: " if scheduler else ""
            raise ClusterError(f"{opt}a worker of {where} failed while loading the controllers "
                               f"({type(exc).__name__}: {exc})") from None
        t1 = time.perf_counter()
        left = sum(samples - first[kind] for kind in kinds)
        size = chunk or chunk_size(max(left, 1), n_workers)
        tasks = [(kind, start, min(samples, start + size)) for kind in kinds
                 for start in range(first[kind], samples, size)]
        bar = _Progress(samples * len(kinds), progress, done=samples * len(kinds) - left)
        live = RobustResult(cfg, kinds, cfg.uncertainty.keys, seed, duration, values, noise_seeds, metrics, ok,
                            n_workers, scheduler, {}, diverged, finished)

        def result(partial: str = "") -> RobustResult:
            t2 = time.perf_counter()
            return dataclasses.replace(live, timing={"setup": t1 - t0, "runs": t2 - t1, "total": t2 - t0},
                                       finished=finished if partial else {}, partial=partial)

        window = WINDOW_PER_WORKER * max(1, n_workers)
        pending: set = set()
        index: dict = {}              # future key -> its task's place in ``tasks``
        arrived: dict[int, tuple] = {}
        submitted = released = 0

        def submit_more() -> None:
            nonlocal submitted
            while submitted < len(tasks) and submitted - released < window:
                kind, start, stop = tasks[submitted]
                fut = client.submit(run_chunk, cfg, kind, start, stop, seed, duration, cache_root, pure=False)
                pending.add(fut)
                index[fut.key] = submitted
                submitted += 1

        def keep(kind: str, start: int, stop: int, got) -> None:
            _, got_values, got_metrics, got_diverged = got
            if not np.array_equal(got_values, values[start:stop]):
                raise RuntimeError(f"a worker drew other values for samples {start}..{stop - 1} "
                                   "(another numpy version?)")
            metrics[kind][start:stop] = got_metrics
            diverged[kind][start:stop] = got_diverged
            ok[kind][start:stop] = meets_spec(cfg, got_metrics, kind)
            finished[kind][start:stop] = True

        def keep_arrived() -> None:
            """A study stopped early keeps the chunks that arrived after a gap too (not streamed: the
            command writes them after the streamed ones)."""
            for i in sorted(arrived):
                keep(*tasks[i], arrived.pop(i))

        try:
            submit_more()
            for fut, got in completed(client, pending, where):
                arrived[index.pop(fut.key)] = got
                bar.add(len(got[2]))
                fut.release()
                while released in arrived:        # in runs.csv's order: the next chunk is in
                    kind, start, stop = tasks[released]
                    keep(kind, start, stop, arrived.pop(released))
                    released += 1
                    if sink is not None:
                        sink(live, kind, start, stop)
                submit_more()
        except KeyboardInterrupt:
            keep_arrived()
            raise StudyInterrupted(result("interrupted")) from None
        except ClusterError as exc:
            keep_arrived()
            raise ClusterError(str(exc), result(str(exc))) from None
        finally:
            bar.close()
            for fut in pending:
                fut.cancel()
    return result()


def exit_status(result: RobustResult) -> int:
    """0 when every sample of every controller meets the spec, 1 otherwise."""
    return 0 if all(result.failures(k) == 0 for k in result.kinds) else 1


def with_margins(result: RobustResult) -> RobustResult:
    """``result`` with the margins of each controller's linearised loop on the nominal plant
    (``host_sim.loop.margins``), as ``esostc robust`` reports them."""
    cfg = result.cfg
    kinds = [k for k in result.kinds if CASE_SEP not in k]
    return dataclasses.replace(result, margins={k: controller_margins(loop_module(cfg, k), cfg, k, result.duration)
                                                for k in kinds})
