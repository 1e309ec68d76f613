"""``esostc robust``: Monte Carlo over the uncertain plant, on Dask."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from codegen import output
from codegen.config import KINDS
from codegen.errors import ClusterError, UsageError
from esostc import api
from esostc import args as check
from host_sim.studies.cluster import terminate_as_interrupt
from host_sim.studies.robust import RobustResult, StudyInterrupted, check_study, exit_status, run_robust
from host_sim.studies.robust_output import MANIFEST_KIND, check_robust_out, write_robust, write_summary
from host_sim.studies.robust_stream import find_leftover, read_prefix, streamed_study, study_identity
from host_sim.studies.robust_text import summary_lines


def _report(result, args) -> None:
    """The summary on stdout and, with --out, the study's folder (a partial one says so in both)."""
    for line in summary_lines(result):
        print(line)
    if args.out is None or not any(result.runs_done(k) for k in result.kinds):
        return
    try:
        names = write_robust(result, Path(args.out), force=args.force)
    except KeyboardInterrupt:   # Ctrl-C while the figures are drawn: the runs without them, then exit 130
        result = dataclasses.replace(result, partial=result.partial or "interrupted while the figures were drawn")
        names = write_robust(result, Path(args.out), force=args.force, figures=False)
        print(f"wrote {args.out}: {', '.join(names)} (PARTIAL: {result.partial})")
        raise
    print(f"wrote {args.out}: {', '.join(names)}" + (f" (PARTIAL: {result.partial})" if result.partial else ""))


def _finish(stage: Path, result: RobustResult) -> tuple[RobustResult, list[str], bool]:
    """The summary printed and written beside the streamed runs.csv: (result, names, interrupted
    while the figures were drawn)."""
    for line in summary_lines(result):
        print(line)
    try:
        return result, write_summary(stage, result), False
    except KeyboardInterrupt:
        result = dataclasses.replace(result, partial=result.partial or "interrupted while the figures were drawn")
        return result, write_summary(stage, result, figures=False), True


def _streamed(args, cfg, kinds) -> int:
    """The study run inside its output's stage, runs.csv streamed (``robust_stream``)."""
    out = Path(args.out)
    kinds, samples, seed = check_study(cfg, kinds, args.samples, args.seed, args.workers, args.scheduler)
    adopt = None
    if args.resume:
        leftover = find_leftover(out)
        if leftover is None:
            raise UsageError(f"--resume: no interrupted study of {out} to resume (nothing written)")
        adopt = (leftover, read_prefix(leftover, cfg, kinds, samples, seed))
    stop: BaseException | None = None
    with streamed_study(out, output.manifest_owner(MANIFEST_KIND), study_identity(cfg, kinds, samples, seed),
                        cfg.uncertainty.keys, force=args.force, adopt=adopt) as runs:
        try:
            result = run_robust(cfg, kinds, samples=samples, seed=seed, workers=args.workers,
                                scheduler=args.scheduler, progress=not args.quiet, sink=runs.sink,
                                resumed=adopt[1].resumed if adopt else None)
        except StudyInterrupted as exc:      # Ctrl-C or SIGTERM: keep what finished, then exit 130
            if exc.result is None or not any(exc.result.runs_done(k) for k in exc.result.kinds):
                raise KeyboardInterrupt from None
            result, stop = exc.result, KeyboardInterrupt()
        except ClusterError as exc:           # every worker lost: keep what finished, then one line, exit 1
            if exc.result is None or not any(exc.result.runs_done(k) for k in exc.result.kinds):
                raise
            result, stop = exc.result, exc
        if stop is not None:
            runs.flush_finished(result)
        result, names, cut = _finish(runs.stage, result)
        if cut:
            stop = stop or KeyboardInterrupt()
    print(f"wrote {out}: {', '.join(names)}" + (f" (PARTIAL: {result.partial})" if result.partial else ""))
    if stop is not None:
        raise stop
    return exit_status(result)


def run(args) -> int:
    if args.out is not None:
        check.output_dir("--out", args.out)     # a place that takes the folder: refused before the study
    elif args.resume:
        raise UsageError("--resume: continues a study written with --out DIR; give that --out")
    cfg = api.load_config(args.config)
    kinds = KINDS if args.controller == "all" else (args.controller,)
    if args.out is not None:
        check_robust_out(Path(args.out), force=args.force)
    with terminate_as_interrupt():
        if args.out is not None:
            return _streamed(args, cfg, kinds)
        try:
            result = run_robust(cfg, kinds, samples=args.samples, seed=args.seed, workers=args.workers,
                                scheduler=args.scheduler, progress=not args.quiet)
        except StudyInterrupted as stop:     # Ctrl-C or SIGTERM: keep what finished, then exit 130
            if stop.result is not None:
                _report(stop.result, args)
            raise KeyboardInterrupt from None
        except ClusterError as exc:           # every worker lost: keep what finished, then one line, exit 1
            if exc.result is not None:
                _report(exc.result, args)
            raise
        _report(result, args)
    return exit_status(result)
