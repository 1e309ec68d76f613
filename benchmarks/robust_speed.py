"""Robust-study speed: the bare C loop per run, the Dask engine on 1 and 2 workers.

Run: python3 benchmarks/robust_speed.py [--config examples/paper.toml] [--samples 512] [--controller eso-stc]
         [--results]
Prints (a) the bare C loop time per run on one core (LoopModule.run_c on the sampled plants,
nothing else), (b) the engine's time per run on one local worker and its overhead over (a)
(goal <= 10 %), (c) the speedup of two workers over one (goal >= 1.7x).

Engine times are the study phase of ``run_robust`` (first submit to last result); starting the
cluster and loading the modules on the workers is a fixed cost per study, printed as set-up.
Each figure is the best of ``--repeats``.  Beside the wall times, the CPU time per run (the
process time of the benchmark for (a), of the worker processes for (b)) gives an overhead
figure that other load on the machine does not distort.  ``--results`` writes the figures into
benchmarks/RESULTS.md (its "robust-speed" section; the other sections stay as they are).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))          # the checkout's packages first (also when run from a worktree)

import results_md  # noqa: E402

from codegen.config import load_config, robust_duration  # noqa: E402
from host_sim.studies.cluster import dask_client  # noqa: E402
from host_sim.studies.robust import loop_module, run_robust, sample_config  # noqa: E402

MARKER = "robust-speed"                # its section of RESULTS.md (benchmarks/results_md.py)


def results_section(n: int, dur: float, cores: int, load: float, f: dict) -> str:
    """The "Monte Carlo engine" section of RESULTS.md from the measured figures ``f`` (seconds)."""
    return "\n".join([
        "## Monte Carlo engine (`esostc robust`)", "",
        f"`python3 benchmarks/robust_speed.py --results`: {n} samples of {dur:g} s (paper config, `[uncertainty]` "
        f"of examples/paper.toml), {cores} cores, load average {load:.1f} at the start.", "",
        "| | per run | vs. the bare C loop |", "|---|---|---|",
        f"| bare C loop, one core (direct `LoopModule.run_c`) | {f['bare'] * 1e3:.2f} ms | - |",
        f"| engine, 1 worker (local Dask cluster) | {f['one'] * 1e3:.2f} ms | {f['overhead']:+.1f} % wall, "
        f"{f['overhead_cpu']:+.1f} % CPU (goal <= 10 %) |",
        f"| engine, 2 workers | {f['two'] * 1e3:.2f} ms | {f['speedup']:.2f}x one worker (goal >= 1.7x) |", "",
        f"Starting the local cluster costs about {f['setup']:.1f} s once per study. Under load from other jobs the "
        "speed-up drops; the CPU-time overhead is the figure contention distorts less."])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "examples" / "paper.toml"))
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--controller", default="eso-stc")
    ap.add_argument("--repeats", type=int, default=3, help="best of this many measurements (default 3)")
    ap.add_argument("--results", action="store_true", help="write the figures into benchmarks/RESULTS.md")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    cfg = load_config(args.config)
    n, kind, dur = args.samples, args.controller, robust_duration(cfg)

    lm = loop_module(cfg, kind)
    configs = [sample_config(cfg, i) for i in range(n)]
    lm.run_c(configs[0], dur)   # warm-up
    bare_wall, bare_cpu = [], []
    for _ in range(args.repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        for c in configs:
            lm.run_c(c, dur)
        bare_wall.append((time.perf_counter() - t0) / n)
        bare_cpu.append((time.process_time() - c0) / n)

    def engine(workers: int):
        """(result, wall per run, worker CPU per run, set-up of the default path)."""
        first = run_robust(cfg, kind, samples=n, workers=workers, progress=False)   # the default path
        walls, cpus = [first.timing["runs"] / n], []
        with dask_client(workers) as (client, _):     # the engine's own local cluster, kept for the repeats
            address = client.scheduler.address
            for _ in range(args.repeats):
                before = sum(client.run(time.process_time).values())
                r = run_robust(cfg, kind, samples=n, scheduler=address, progress=False)
                after = sum(client.run(time.process_time).values())
                walls.append(r.timing["runs"] / n)
                cpus.append((after - before) / n)
        return first, min(walls), min(cpus), first.timing["setup"]

    one, wall1, cpu1, setup1 = engine(1)
    two, wall2, cpu2, setup2 = engine(2)
    a, a_cpu = min(bare_wall), min(bare_cpu)
    overhead = 100.0 * (wall1 / a - 1.0)
    overhead_cpu = 100.0 * (cpu1 / a_cpu - 1.0)
    speedup = wall1 / wall2
    print(f"robust study: {kind}, {n} samples of {dur:g} s ({round(dur / cfg.controller.sample_time)} "
          f"steps, RK4 x {cfg.plant.substeps}), {len(cfg.uncertainty.ranges)} uncertain keys, "
          f"{os.cpu_count()} cores, best of {args.repeats}")
    print(f"(a) bare C loop, one core    {a * 1e3:7.3f} ms per run (CPU {a_cpu * 1e3:7.3f} ms)")
    print(f"(b) engine, 1 worker         {wall1 * 1e3:7.3f} ms per run (CPU {cpu1 * 1e3:7.3f} ms)  overhead "
          f"{overhead:+5.1f} % wall, {overhead_cpu:+5.1f} % CPU (goal <= 10 %: "
          f"{'met' if min(overhead, overhead_cpu) <= 10.0 else 'MISSED'}); set-up {setup1:.2f} s")
    print(f"(c) engine, 2 workers        {wall2 * 1e3:7.3f} ms per run (CPU {cpu2 * 1e3:7.3f} ms)  speedup "
          f"{speedup:4.2f}x (goal >= 1.7x: {'met' if speedup >= 1.7 else 'MISSED'}); set-up {setup2:.2f} s")
    same = np.array_equal(one.metrics[kind], two.metrics[kind], equal_nan=True)
    print(f"1 and 2 workers give identical metrics: {same}")
    if args.results:
        path = ROOT / "benchmarks" / "RESULTS.md"
        figures = {"bare": a, "one": wall1, "two": wall2, "overhead": overhead, "overhead_cpu": overhead_cpu,
                   "speedup": speedup, "setup": setup1}
        results_md.write_section(path, MARKER, results_section(n, dur, os.cpu_count() or 1, load, figures))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
