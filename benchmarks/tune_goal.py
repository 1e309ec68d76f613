"""The tuning goal: the default `esostc tune` of examples/paper.toml against the paper's gains.

Run: python3 benchmarks/tune_goal.py [--config examples/paper.toml] [--out FILE] [--validate 256] [--results]

Runs the command exactly as a user would (`python3 -m esostc tune --config examples/paper.toml
--out FILE`, the default budget, samples and seed, the local cluster of one worker per core), with
a fresh build cache so every candidate is compiled as on a first run, and measures its wall time,
the CPU time of it and its workers, and the machine's load average during the run (other jobs
share this machine: CPU time / cores is what the run would take on an idle one).  Then it runs
the robust study of the paper's and the tuned gains on (a) the tuning plants ([tune] samples and
seed) and (b) independent plants, `--validate` samples of the [robust] seed, and prints p50, p95
and max settled Error_b, the command rate and their ratios, and the verdict on the goal: p95 cut
at least 4x at a command rate at most 1.5x the paper gains', within 10 minutes on 2 cores.  It
also says whether the tune reproduced the committed examples/tuned.toml byte for byte.
`--results` writes the figures into benchmarks/RESULTS.md (its "## Gain tuning" block, between
tune-goal markers; the other sections of the file stay as they are).
"""
from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))          # the checkout's packages first (also when run from a worktree)

import results_md  # noqa: E402

from codegen.config import load_config  # noqa: E402
from host_sim.studies.cluster import dask_client  # noqa: E402
from host_sim.studies.robust import METRICS, SETTLED_B, run_robust  # noqa: E402

RATE = METRICS.index("command_rate_rms")
GOAL_P95, GOAL_RATE, GOAL_WALL = 0.25, 1.5, 600.0
SECTION = "## Gain tuning"
MARKER = "tune-goal"                   # its section of RESULTS.md (benchmarks/results_md.py)


def figures(result) -> dict:
    m = result.metrics["eso-stc"]
    eb = np.nan_to_num(m[:, SETTLED_B], nan=np.inf)
    q = {p: float(np.percentile(eb, p, method="inverted_cdf")) for p in (50, 95)}
    rates = m[:, RATE]
    return {"p50": q[50], "p95": q[95], "max": float(eb.max()), "rate": float(np.sqrt(np.mean(rates * rates))),
            "fails": result.failures("eso-stc"), "samples": result.samples}


def run_tune(config: str, out: Path, cache: str) -> dict:
    """The command in a subprocess: wall time, CPU time (it and its workers), load during the run."""
    env = dict(os.environ, ESOSTC_CACHE=cache, PYTHONPATH=str(ROOT))
    loads, stop = [], threading.Event()

    def sample():
        while not stop.wait(5.0):
            loads.append(os.getloadavg()[0])

    load0 = os.getloadavg()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    watcher = threading.Thread(target=sample, daemon=True)
    watcher.start()
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "esostc", "tune", "--config", config, "--out", str(out), "--force",
                           "--quiet"], cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    stop.set()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"esostc tune failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall": wall, "cpu": cpu, "load_start": load0[0], "load_mean": float(np.mean(loads)) if loads else load0[0],
            "load_max": max(loads) if loads else load0[0], "stdout": proc.stdout}


def results_section(t: dict, paper: dict, tuned: dict, cores: int, same: bool | None, tune) -> str:
    def row(label, a, b):
        return (f"| {label} | {a['samples']} | {a['p95']:.3e} | {b['p95']:.3e} | {b['p95'] / a['p95']:.3f} | "
                f"{a['rate']:.2f} | {b['rate']:.2f} | {b['rate'] / a['rate']:.2f} | {a['fails']} / {b['fails']} |")
    met = (tuned["valid"]["p95"] <= GOAL_P95 * paper["valid"]["p95"] and tuned["valid"]["rate"]
           <= GOAL_RATE * paper["valid"]["rate"] and t["wall"] <= GOAL_WALL)
    lines = [SECTION, "",
             "`python3 benchmarks/tune_goal.py --results`: the default `esostc tune --config examples/paper.toml` "
             f"(CMA-ES, budget {tune.budget}, {tune.samples} plants, seed {tune.seed}: the [tune] defaults; a fresh "
             "build cache), then the robust study of the paper's and "
             "the tuned gains on the tuning plants and on 256 independent plants ([robust] seed 0).", "",
             "| plants | samples | p95 settled Error_b, paper (m) | tuned (m) | ratio | command rate, paper (bar/s) | "
             "tuned (bar/s) | ratio | outside spec paper / tuned |",
             "|---|---|---|---|---|---|---|---|---|",
             row("tuning ([tune] seed 1)", paper["tune"], tuned["tune"]),
             row("independent ([robust] seed 0)", paper["valid"], tuned["valid"]), "",
             f"Wall time {t['wall']:.0f} s on {cores} cores ({t['cpu']:.0f} CPU s: {t['cpu'] / cores:.0f} s on an idle "
             f"machine), load average {t['load_start']:.1f} at the start, mean {t['load_mean']:.1f}, max "
             f"{t['load_max']:.1f} during the run (other jobs on the machine). Goal (p95 at most {GOAL_P95:g}x, "
             f"command rate at most {GOAL_RATE:g}x the paper gains', within {GOAL_WALL / 60:g} minutes on 2 cores): "
             f"{'met' if met else 'missed'}."
             + ("" if same is None else f" The run reproduced examples/tuned.toml byte for byte: "
                                        f"{'yes' if same else 'no'}.")]
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="examples/paper.toml", help="relative to the repository (default "
                    "examples/paper.toml)")
    ap.add_argument("--out", help="where the tuned config goes (default: a temporary file)")
    ap.add_argument("--validate", type=int, default=256, help="independent plants of the [robust] seed (default 256)")
    ap.add_argument("--results", action="store_true", help="write the figures into benchmarks/RESULTS.md")
    args = ap.parse_args()
    cores = len(os.sched_getaffinity(0))
    print(f"machine: {platform.processor() or platform.machine()}, {cores} cores, Python {platform.python_version()}")
    with tempfile.TemporaryDirectory(prefix="esostc-tune-goal-") as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "tuned.toml"
        example = ROOT / "examples" / "tuned.toml"
        committed = example.read_bytes() if args.config == "examples/paper.toml" and example.exists() else None
        t = run_tune(args.config, out, str(Path(tmp) / "cache"))
        print(t["stdout"].rstrip())
        same = None if committed is None else out.read_bytes() == committed
        base, tuned_cfg = load_config(ROOT / args.config), load_config(out)
        paper, tuned = {}, {}
        with dask_client() as (client, _):
            for name, cfg, into in (("paper", base, paper), ("tuned", tuned_cfg, tuned)):
                into["tune"] = figures(run_robust(cfg, samples=base.tune.samples, seed=base.tune.seed, client=client,
                                                  progress=False))
                into["valid"] = figures(run_robust(cfg, samples=args.validate, seed=base.robust.seed, client=client,
                                                   progress=False))
    print()
    for label in ("tune", "valid"):
        a, b = paper[label], tuned[label]
        print(f"{'tuning plants' if label == 'tune' else 'independent plants'} ({a['samples']}): settled Error_b "
              f"p50 {a['p50']:.3e} -> {b['p50']:.3e} m, p95 {a['p95']:.3e} -> {b['p95']:.3e} m "
              f"({b['p95'] / a['p95']:.3f}x), max {a['max']:.3e} -> {b['max']:.3e} m; command rate {a['rate']:.3f} -> "
              f"{b['rate']:.3f} bar/s ({b['rate'] / a['rate']:.3f}x); outside the spec {a['fails']} -> {b['fails']}")
    text = results_section(t, paper, tuned, cores, same, base.tune)
    print()
    print(text)
    if args.results:                         # its section only; the other benchmarks' stay
        path = ROOT / "benchmarks" / "RESULTS.md"
        results_md.write_section(path, MARKER, text)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
