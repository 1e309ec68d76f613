"""``esostc robust``: Monte Carlo over the uncertain plant, on Dask."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from codegen import output
from codegen.config import KINDS, config_to_toml, read_config_text
from codegen.errors import ClusterError, UsageError
from esostc import api
from esostc import args as check
from host_sim.studies.cluster import terminate_as_interrupt
from host_sim.studies.robust import (
    RobustResult,
    StudyInterrupted,
    check_study,
    column_spec,
    exit_status,
    run_robust,
    with_margins,
)
from host_sim.studies.robust_output import MANIFEST_KIND, check_robust_out, write_robust, write_summary
from host_sim.studies.robust_stream import find_leftover, read_prefix, streamed_study, study_identity
from host_sim.studies.robust_text import summary_lines
from host_sim.studies.worst_case import search_worst


def _report(result, args) -> None:
    """The summary on stdout and, with --out, the study's folder (a partial one says so in both)."""
    result = result if result.partial else with_margins(result)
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
    result = result if result.partial else with_margins(result)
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


WORST_MANIFEST = "robust-worst-case"


def _worst_case(args, cfg, kinds) -> int:
    """``--worst-case N``: the search of ``host_sim.studies.worst_case`` per column, a line each; with
    --out DIR each corner as a config (the input's text with the corner's [plant] values) and a summary."""
    if args.resume or args.samples is not None:
        raise UsageError(f"--worst-case: searches instead of sampling; {'--resume' if args.resume else '--samples'} "
                         "is for the Monte Carlo study")
    base_text = read_config_text(args.config) if args.out is not None else ""
    if args.out is not None:
        output.check_dir(Path(args.out), output.manifest_owner(WORST_MANIFEST), force=args.force, option="--out")
    found = search_worst(cfg, kinds, args.worst_case, args.seed)
    limits = [column_spec(cfg, w.column)[1] for w in found]
    for w, limit in zip(found, limits):
        print(w.line() + ("" if w.error_b <= limit else f" (above the spec's error_b_max {limit:g} m)"))
    if args.out is not None:
        names = []
        with output.staged_dir(args.out, output.manifest_owner(WORST_MANIFEST), force=args.force, option="--out",
                               manifest=WORST_MANIFEST, purpose="robust") as stage:
            for w in found:
                name = f"worst_case_{w.column.replace('@', '_at_')}.toml"
                header = ("esostc robust --worst-case: the plant of the [uncertainty] box with the largest settled "
                          "Error_b found", w.line())
                text = config_to_toml(w.config, header, base_text, out=str(Path(args.out) / name))
                (stage / name).write_text(text, encoding="utf-8", newline="\n")
                names.append(name)
            (stage / "worst_case.md").write_text("# Worst cases\n\n" + "".join(f"- {w.line()}\n" for w in found),
                                                 encoding="utf-8", newline="\n")
        print(f"wrote {args.out}: {', '.join(names)}, worst_case.md")
    return 0 if all(w.error_b <= limit for w, limit in zip(found, limits)) else 1


def run(args) -> int:
    if args.out is not None:
        check.output_dir("--out", args.out)     # a place that takes the folder: refused before the study
    elif args.resume:
        raise UsageError("--resume: continues a study written with --out DIR; give that --out")
    cfg = api.load_config(args.config)
    kinds = KINDS if args.controller == "all" else (args.controller,)
    if args.worst_case is not None:
        return _worst_case(args, cfg, kinds)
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
