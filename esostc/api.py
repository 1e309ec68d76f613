"""The public Python API of esostc: what the commands use, for scripts and notebooks.

Every function returns plain data (dataclasses, numpy arrays), never printed text::

    import esostc
    cfg = esostc.load_config("examples/paper.toml")
    result, law = esostc.verify(cfg)
    sim = esostc.simulate(cfg, "eso-stc", load=1.5)
    print(result.passed, sim.metrics.error_b_settled)

Every entry validates what it is given by the command line's rules: a ``Config`` built or changed
in code (``cfg.with_changes(controller={"k1": 9.5})``, or ``dataclasses.replace``) is validated
again as if it had been read from a file, and every argument is checked as its option would be.
Bad input raises ``esostc.ConfigError`` (or ``UsageError``, ``OutputError``); every error is an
``esostc.EsostcError``.  ``run_robust`` and ``tune_config`` start their worker processes so that
they do not import the calling script again: a plain script needs no ``if __name__ == "__main__":``.
"""
from __future__ import annotations

import importlib
import inspect
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from codegen import config as _config
from codegen import pipeline
from codegen.config import KINDS, LOAD_MAX, VECTORS_MAX, Config, check_config, default_duration
from codegen.discretize import DiscreteLaw
from codegen.emit import GeneratedFile
from codegen.errors import ConfigError, MissingPackageError, shown
from codegen.formats import StateRanges
from codegen.pipeline import Rendered
from codegen.targets import TARGETS
from esostc import args as _args
from host_sim.checks.verify import VerifyResult, verify_config
from host_sim.identify import experiment as _experiment
from host_sim.identify.log import read_log
from host_sim.loop.simulate import ClosedLoopRanges, Run, rendered_for
from host_sim.studies import comparison as experiments

if TYPE_CHECKING:
    from host_sim.identify.estimate import Identification

__all__ = ["Config", "Experiment", "Rendered", "Run", "Simulation", "StateRanges", "VerifyResult",
           "check_config", "experiment", "generate", "identify", "load_config", "number_format", "render", "run_robust",
           "simulate", "tune_config", "verify"]


def _path(name: str, value: object) -> Path:
    if isinstance(value, bytes) or not isinstance(value, (str, os.PathLike)):
        raise ConfigError(name, f"expected a path (str or os.PathLike), got {type(value).__name__} {shown(value)}")
    return Path(value)


def _flag(name: str, value: object) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(name, f"expected True or False, got {type(value).__name__} {shown(value)}")
    return value


def _number(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(name, f"expected a number, got {type(value).__name__} {shown(value)}")
    try:
        return float(value)
    except OverflowError:
        raise ConfigError(name, f"{shown(value)} is out of range") from None


def _kind(name: str, value: object) -> str:
    if not isinstance(value, str) or value not in KINDS:
        raise ConfigError(name, f"{shown(value)} is not one of {', '.join(KINDS)}")
    return value


def _kinds(value: object) -> tuple[str, ...]:
    """``kinds``: one kind, ``"all"``, or a sequence of kinds (each once)."""
    if value == "all":
        return KINDS
    if isinstance(value, str):
        return (_kind("kinds", value),)
    if not isinstance(value, (tuple, list)) or not value:
        raise ConfigError("kinds", f"expected a controller kind ({', '.join(KINDS)}, 'all') or a sequence of them, "
                                   f"got {shown(value)}")
    kinds = tuple(_kind("kinds", k) for k in value)
    if len(set(kinds)) != len(kinds):
        raise ConfigError("kinds", f"a controller is given twice: {', '.join(kinds)}")
    return kinds


def load_config(path: str | Path, *, target: str | None = None, vectors: int | None = None) -> Config:
    """Read and validate a TOML config (``ConfigError`` names the field); ``target`` overrides
    ``[target] name`` (as ``--target``), ``vectors`` ``[verify] vectors`` (as ``--vectors``)."""
    path = _path("path", path)
    if target is not None and (not isinstance(target, str) or target not in TARGETS):
        raise ConfigError("target", f"{shown(target)} is not one of {', '.join(sorted(TARGETS))}")
    if vectors is not None and (isinstance(vectors, bool) or not isinstance(vectors, int)):
        raise ConfigError("vectors", f"expected an integer, got {type(vectors).__name__} {shown(vectors)}")
    _args.count("vectors", vectors, 100, VECTORS_MAX)
    cfg = check_config(pipeline.with_target(_config.load_config(path), target))   # validated as the target's
    if vectors is not None:
        cfg = cfg.with_changes(verify={"vectors": vectors})
    return cfg


def number_format(cfg: Config) -> str:
    """The number format the C of ``cfg`` is emitted in (``float32`` or ``fixed``)."""
    return pipeline.number_format(check_config(cfg))


def render(cfg: Config, kind: str = "eso-stc") -> Rendered:
    """One controller through every generator stage (files in memory, nothing written)."""
    return rendered_for(check_config(cfg), _kind("kind", kind))


def generate(cfg: Config, out: str | Path, kinds: str | tuple[str, ...] = ("eso-stc",),
             with_tests: bool = False, force: bool = False) -> list[GeneratedFile]:
    """Write the C of each kind (``"eso-stc"``, ``("stc", "pid")``, ``"all"``) into ``out``
    (atomically; nothing is written if a check fails; an ``out`` holding anything but esostc's
    unedited output is replaced only with ``force``)."""
    cfg, kinds = check_config(cfg), _kinds(kinds)
    out = _args.output_dir("out", str(_path("out", out)))
    with_tests, force = _flag("with_tests", with_tests), _flag("force", force)
    # the folder is checked before the closed-loop ranges are computed (pipeline.generate)
    return pipeline.generate(cfg, Path(out), kinds, with_tests, ClosedLoopRanges(), force=force)


def verify(cfg: Config, kind: str = "eso-stc", keep: str | Path | None = None,
           stage=None) -> tuple[VerifyResult, DiscreteLaw]:
    """Build the generated C on the host and check it against the float64 reference
    (``stage(message)``, if given, is called before each stage)."""
    cfg, kind = check_config(cfg), _kind("kind", kind)
    keep_dir = _args.output_dir("keep", str(_path("keep", keep))) if keep is not None else None
    if stage is not None and not callable(stage):
        raise ConfigError("stage", f"expected a function of one message, got {type(stage).__name__}")
    extra = {} if stage is None else {"stage": stage}
    return verify_config(cfg, kind, Path(keep_dir) if keep_dir is not None else None, **extra)


@dataclass(frozen=True)
class Simulation:
    """One closed-loop run: the config it ran with (load applied), the time series, the metrics."""

    config: Config
    run: Run
    metrics: experiments.Metrics


def simulate(cfg: Config, kind: str = "eso-stc", load: float | None = None,
             duration: float | None = None) -> Simulation:
    """Run the generated C of ``kind`` in the C closed loop on the configured plant (``load``, kg,
    replaces ``[plant] load`` as ``--load``; ``duration``, s, as ``--duration``)."""
    cfg, kind = check_config(cfg), _kind("kind", kind)
    if load is not None:
        load = _number("load", load)
        _args.real("load", load, 0.0, LOAD_MAX)
    if duration is not None:
        duration = _number("duration", duration)
        _config.check_duration("duration", duration, cfg)   # at least one period, bounded
    run_cfg, run = experiments.Simulator(cfg).run(kind, load, duration if duration is not None
                                                   else default_duration(cfg))
    return Simulation(run_cfg, run, experiments.metrics(run_cfg, kind, run_cfg.plant.load, run))


def _options(name: str, function, options: dict) -> None:
    """Keyword options of ``function`` only (an unknown one is refused in one line, not a TypeError)."""
    known = [p for p in inspect.signature(function).parameters if p not in ("cfg", "kinds")]
    for key in options:
        if key not in known:
            raise ConfigError(key, f"not an option of {name}{_config.did_you_mean(key, known)} "
                                   f"(options: {', '.join(known)})")


def run_robust(cfg: Config, kinds: str | tuple[str, ...] = ("eso-stc",), **options):
    """The Monte Carlo study of ``esostc robust`` over ``[uncertainty]`` (``host_sim.robust.run_robust``:
    ``samples``, ``seed``, ``workers``, ``scheduler``, ``progress``, ...); returns a ``RobustResult``."""
    # dask and distributed take about half a second to import: only the study loads them
    from host_sim.studies import robust  # noqa: PLC0415

    cfg, kinds = check_config(cfg), _kinds(kinds)
    _options("run_robust", robust.run_robust, options)
    if "progress" in options:
        _flag("progress", options["progress"])
    return robust.run_robust(cfg, kinds, **options)


def tune_config(cfg: Config, **options):
    """The gain tuning of ``esostc tune`` (``host_sim.tune.tune_config``: ``budget``, ``samples``,
    ``seed``, ``free``, ``max_command_rate``, ``workers``, ``scheduler``, ``progress``, ...); returns a
    ``TuneResult`` whose ``config`` is the tuned config."""
    try:   # the optimiser (cma), and dask: only tuning loads them
        tune = importlib.import_module("host_sim.studies.tune")
    except ImportError as exc:
        raise MissingPackageError(f"tune_config needs the cma package (CMA-ES), which is not installed ({exc}): "
                                  "pip install cma") from None
    cfg = check_config(cfg)
    _options("tune_config", tune.tune_config, options)
    if "progress" in options:
        _flag("progress", options["progress"])
    free = options.get("free")
    if free is not None and not isinstance(free, str) and not (
            isinstance(free, (tuple, list)) and all(isinstance(name, str) for name in free)):
        raise ConfigError("free", f"expected gain names (a string 'w_o,c1' or a sequence of names), got {shown(free)}")
    if options.get("max_command_rate") is not None:
        rate = _number("max_command_rate", options["max_command_rate"])
        if not (math.isfinite(rate) and rate > 0.0):
            raise ConfigError("max_command_rate", f"must be positive and finite, got {rate:g}")
    return tune.tune_config(cfg, **options)


@dataclass(frozen=True)
class Experiment:
    """A designed identification experiment: the program (``t``, ``u``, ``r``, the nominal position
    ``x``) and the standard deviation each free key is expected to be identified to."""

    program: _experiment.Program
    identifiability: _experiment.Identifiability


def experiment(cfg: Config, kind: str = _experiment.DEFAULT_KIND, duration: float = _experiment.DEFAULT_DURATION,
               seed: int = _experiment.DEFAULT_SEED, out: str | Path | None = None, force: bool = False) -> Experiment:
    """The experiment of ``esostc experiment``: ``kind`` (steps, chirp, prbs, closed-loop) over
    ``duration`` s from ``seed``, refused (``ConfigError``) when a free key would be unidentifiable;
    written as the folder ``out`` (experiment.csv, README.md, identifiability.md) when given."""
    cfg = check_config(cfg)
    if not isinstance(kind, str) or kind not in _experiment.KINDS:
        raise ConfigError("kind", f"{shown(kind)} is not one of {', '.join(_experiment.KINDS)}")
    duration = _number("duration", duration)
    _args.real("duration", duration, _experiment.DURATION_MIN, _experiment.DURATION_MAX)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ConfigError("seed", f"expected an integer, got {type(seed).__name__} {shown(seed)}")
    _args.count("seed", seed, 0, _config.INT_MAX)
    force = _flag("force", force)
    out_dir = _args.output_dir("out", str(_path("out", out))) if out is not None else None
    if out_dir is not None:    # the folder before any work, as the command does
        _experiment.check_experiment_out(out_dir, force=force)
    program = _experiment.design(cfg, kind, duration, seed)
    ident = _experiment.identifiability(cfg, program)
    _experiment.check_identifiable(ident, program)
    if out_dir is not None:
        _experiment.write_experiment(out_dir, cfg, program, ident, force=force)
    return Experiment(program, ident)


def identify(cfg: Config, logs: str | Path | list | tuple, free: str | list | tuple | None = None,
             validate: str | Path | None = None, stage=None, resample: bool = False) -> Identification:
    """The grey-box identification of ``esostc identify`` from the log file(s) ``logs`` (one path or a
    sequence), each checked against ``cfg`` as ``--log``; ``free``: the keys to estimate (``"f1,k0"``
    or a sequence; default ``[identify] free``); ``validate``: a log kept out of the fit; ``resample``: a
    log at another uniform period is put on the controller's grid (``esostc identify --resample``).  Returns the
    ``Identification`` (``.plant``, ``.estimates``, ``.fits``, ``.validation``); nothing is written."""
    # scipy.optimize takes about a second to import: only identification loads it
    estimate = importlib.import_module("host_sim.identify.estimate")
    cfg = check_config(cfg)
    paths = [logs] if isinstance(logs, (str, os.PathLike)) else logs
    if not isinstance(paths, (list, tuple)) or not paths:
        raise ConfigError("logs", f"expected a log path or a sequence of them, got {shown(logs)}")
    if free is None:
        keys = estimate.check_free(cfg.identify.free, "identify.free")
    elif isinstance(free, str):
        keys = estimate.parse_free([free], "free")
    elif isinstance(free, (list, tuple)) and all(isinstance(k, str) for k in free):
        keys = estimate.check_free(free, "free")
    else:
        raise ConfigError("free", f"expected key names (a string 'f1,k0' or a sequence of names), got {shown(free)}")
    if stage is not None and not callable(stage):
        raise ConfigError("stage", f"expected a function of one message, got {type(stage).__name__}")
    if not isinstance(resample, bool):
        raise ConfigError("resample", f"expected True or False, got {shown(resample)}")
    log_paths = [_path("logs", p) for p in paths]
    validate_path = _path("validate", validate) if validate is not None else None
    # the logs are read last, once every argument is checked
    bench = [read_log(p, cfg, "logs", resample=resample) for p in log_paths]
    held_out = read_log(validate_path, cfg, "validate", resample=resample) if validate_path is not None else None
    extra = {} if stage is None else {"progress": stage}
    return estimate.identify(cfg, bench, keys, held_out, **extra)
