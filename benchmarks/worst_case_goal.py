"""The worst-case search's goal (issue 24): a corner at least as bad as the worst of 10^3 Monte Carlo
samples, found with at most a tenth of their runs.

Run: python3 benchmarks/worst_case_goal.py [--config examples/paper.toml] [--samples 1000] [--budget 100]
         [--results]

For each column of the config's study (the ESO-STC on the [reference], then on each [[envelope.case]]):
the largest settled Error_b of `--samples` Monte Carlo samples ([robust] seed, a local cluster of one
worker per core), and that of `esostc robust --worst-case BUDGET`'s search (host_sim.studies.worst_case),
side by side with their run counts.  ``--results`` writes the table into benchmarks/RESULTS.md (its
"worst-case" section).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))          # the checkout's packages first (also when run from a worktree)

import results_md  # noqa: E402

from codegen.config import load_config  # noqa: E402
from host_sim.studies.robust import SETTLED_B, run_robust  # noqa: E402
from host_sim.studies.worst_case import search_column  # noqa: E402

MARKER = "worst-case"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "examples" / "paper.toml"))
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--budget", type=int, default=100)
    ap.add_argument("--results", action="store_true")
    args = ap.parse_args()
    cfg = load_config(args.config)
    t0 = time.perf_counter()
    mc = run_robust(cfg, ("eso-stc",), samples=args.samples, progress=False)
    t_mc = time.perf_counter() - t0
    rows, missed = [], 0
    for column in mc.kinds:
        eb = np.nan_to_num(mc.metrics[column][:, SETTLED_B], nan=np.inf)
        worst = float(np.max(eb))
        t1 = time.perf_counter()
        found = search_column(cfg, column, args.budget)
        ok = found.error_b >= worst and found.runs * 10 <= args.samples
        missed += not ok
        rows.append((column, f"{worst:.4e}", f"{found.error_b:.4e}", f"{found.error_b / worst:.3f}",
                     f"{found.runs} / {args.samples}", f"{time.perf_counter() - t1:.1f}",
                     "met" if ok else "MISSED"))
        print(f"{column}: Monte Carlo worst {worst:.4e} m ({args.samples} runs), search {found.error_b:.4e} m "
              f"({found.runs} runs): {found.error_b / worst:.3f}x, {'met' if ok else 'MISSED'}")
    verdict = "all met" if not missed else f"{missed} missed"
    print(f"Monte Carlo {t_mc:.1f} s on {mc.workers} workers; goals: {verdict}")
    if args.results:
        lines = ["## Worst-case search (issue 24: `esostc robust --worst-case N`)", "",
                 f"`python3 benchmarks/worst_case_goal.py --results`: {Path(args.config).name}, the ESO-STC on the "
                 f"[reference] and each [[envelope.case]]; the largest settled Error_b of {args.samples} Monte Carlo "
                 f"samples against the search's with a budget of {args.budget} runs. Goal: at least as bad with at "
                 "most a tenth of the runs.", "",
                 "| column | Monte Carlo worst (m) | search (m) | search / MC | runs, search / MC | search s "
                 "| verdict |",
                 "|---|---|---|---|---|---|---|", *(f"| {' | '.join(r)} |" for r in rows)]
        results_md.write_section(ROOT / "benchmarks" / "RESULTS.md", MARKER, "\n".join(lines))
        print("wrote benchmarks/RESULTS.md")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
