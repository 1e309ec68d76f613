"""``esostc robust``: Monte Carlo over the uncertain plant, on Dask."""
from __future__ import annotations

from pathlib import Path

from codegen.config import KINDS
from esostc import api
from esostc import args as check
from host_sim.robust import exit_status, run_robust, summary_lines
from host_sim.robust_output import check_robust_out, write_robust


def run(args) -> int:
    if args.out is not None:
        check.output_dir("--out", args.out)     # a place that takes the folder: refused before the study
    cfg = api.load_config(args.config)
    kinds = KINDS if args.controller == "all" else (args.controller,)
    if args.out is not None:
        check_robust_out(Path(args.out), force=args.force)
    result = run_robust(cfg, kinds, samples=args.samples, seed=args.seed, workers=args.workers,
                        scheduler=args.scheduler, progress=not args.quiet)
    for line in summary_lines(result):
        print(line)
    if args.out is not None:
        names = write_robust(result, Path(args.out), force=args.force)
        print(f"wrote {args.out}: {', '.join(names)}")
    return exit_status(result)
