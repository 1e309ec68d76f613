"""``esostc report``: a static HTML code-generation report of the config's ESO-STC (offline, file://)."""
from __future__ import annotations

import sys
import time

from esostc import api
from esostc import args as check


def run(args) -> int:
    out = check.output_dir("--out", args.out)     # a folder in a place that takes one, before any work
    report = check.plots_module("report", "host_sim.report")   # matplotlib: said before any work
    cfg = api.load_config(args.config, target=args.target)
    report.check_report_dir(out, force=args.force, cfg=cfg)

    def progress(message: str) -> None:
        if not args.quiet:
            print(f"report: {message}", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    rep = report.gather(cfg, run_misra=not args.no_misra, run_firmware=not args.no_firmware, progress=progress)
    progress(f"write {out}")
    report.write_report(rep, out, force=args.force)
    verify = "verify PASS" if rep.verify is not None and rep.verify.passed else "verify FAIL"
    misra = ("MISRA skipped" if not rep.misra.ran else
             "MISRA: no unjustified finding" if rep.misra.ok else "MISRA FAIL")
    lines = sum(1 for f in rep.files for ln in f.lines if ln.target)
    print(f"wrote {out / report.INDEX} ({verify}; {misra}; {lines} C lines linked, "
          f"{len(rep.steps) - len(rep.untraced)} of {len(rep.steps)} steps traced; "
          f"{time.perf_counter() - t0:.1f} s)")
    for problem in ([rep.verify.error] if rep.verify is not None and rep.verify.error else []) + \
            rep.size_errors + rep.firmware_errors + rep.untraced + \
            ([rep.misra.note] if rep.misra.ran and rep.misra.note else []):
        print(f"  problem: {problem}")
    return 0 if rep.passed else 1
