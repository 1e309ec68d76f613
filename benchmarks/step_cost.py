"""Cost of one controller step on each target: instructions executed in the emulator, and size.

Run: python3 benchmarks/step_cost.py [--config examples/paper.toml] [--vectors 1000]
         [--targets cortex-m4f,...] [--kinds eso-stc,stc,pid]
Each cell is bit-checked against the host build first (host_sim.emulate.compare_with_host);
instruction counts are min/median/max over the verification vectors, estimated cycles the same
with each executed instruction weighted by the core's TRM timing (host_sim.cycles; "-" where
no model), sizes are the object's.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from codegen.config import load_config  # noqa: E402
from host_sim.emulation.bit_exact import UNICORN_MODELS, EmulateError, compare_with_host  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "examples" / "paper.toml"))
    ap.add_argument("--vectors", type=int, default=1000)
    ap.add_argument("--targets", default=",".join(UNICORN_MODELS))
    ap.add_argument("--kinds", default="eso-stc,stc,pid")
    args = ap.parse_args()
    cfg = load_config(args.config)
    print(f"{'target':14s} {'kind':8s} {'format':8s} {'insns min/med/max':>20s} {'est. cycles':>16s} "
          f"{'.text':>6s} {'.data':>6s} {'.bss':>5s}  host bits")
    ok = True
    for target in args.targets.split(","):
        for kind in args.kinds.split(","):
            try:
                rep = compare_with_host(cfg, kind, target, args.vectors)
            except EmulateError as exc:
                print(f"{target:14s} {kind:8s} error: {exc}")
                ok = False
                continue
            lo, med, hi = rep.insn_stats
            cyc = "-" if rep.cycle_stats is None else "/".join(f"{x:g}" for x in rep.cycle_stats)
            s = rep.sizes
            print(f"{target:14s} {kind:8s} {rep.number_format:8s} {f'{lo}/{med:g}/{hi}':>20s} {cyc:>16s} "
                  f"{s['text']:6d} {s['data']:6d} {s['bss']:5d}  "
                  f"{'identical' if rep.passed else f'{rep.mismatch_count} differ'}")
            ok &= rep.passed
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
