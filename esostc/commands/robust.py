"""``esostc robust``: Monte Carlo over the uncertain plant, on Dask."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from codegen.config import KINDS
from codegen.errors import ClusterError
from esostc import api
from esostc import args as check
from host_sim.studies.cluster import terminate_as_interrupt
from host_sim.studies.robust import StudyInterrupted, exit_status, run_robust
from host_sim.studies.robust_output import check_robust_out, write_robust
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


def run(args) -> int:
    if args.out is not None:
        check.output_dir("--out", args.out)     # a place that takes the folder: refused before the study
    cfg = api.load_config(args.config)
    kinds = KINDS if args.controller == "all" else (args.controller,)
    if args.out is not None:
        check_robust_out(Path(args.out), force=args.force)
    with terminate_as_interrupt():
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
