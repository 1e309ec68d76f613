"""Closed-loop simulation speed: the C loop, per-step cffi calls from Python, and the numpy reference.

Run: python3 benchmarks/closed_loop_speed.py [--config examples/paper.toml] [--seconds 60]
Prints closed-loop steps per second for each (one core; the target for the C loop is 1e6).
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from codegen.config import load_config
from host_sim.loop.simulate import LoopModule, run_reference

ROOT = Path(__file__).resolve().parent.parent


def rate(fn, steps: int, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return steps / statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "examples" / "paper.toml"))
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated time of the C-loop run")
    args = ap.parse_args()
    cfg = load_config(args.config)
    T = cfg.controller.sample_time
    lm = LoopModule.build(cfg)
    n_c = int(round(args.seconds / T))
    n_py = int(round(2.0 / T))
    n_ref = int(round(0.5 / T))
    c = rate(lambda: lm.run_c(cfg, args.seconds), n_c, 5)
    py = rate(lambda: lm.run_python(cfg, 2.0), n_py, 3)
    ref = rate(lambda: run_reference(cfg, lm.law, 0.5), n_ref, 3)
    print("plant: exact at constant pressure, RK4 where it varies (at most [plant] substeps = "
          f"{cfg.plant.substeps} steps a period); controller: generated ESO-STC")
    print(f"C loop (one cffi call per run)      {c:12,.0f} closed-loop steps/s")
    print(f"Python loop, per-step cffi calls    {py:12,.0f} closed-loop steps/s")
    print(f"Python loop, float64 numpy reference {ref:11,.0f} closed-loop steps/s")
    print(f"C loop target 1,000,000 steps/s: {'met' if c >= 1e6 else 'MISSED'}")


if __name__ == "__main__":
    main()
