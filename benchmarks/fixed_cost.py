"""Cost of the fixed-point step on the integer-only targets (issue 13): instructions, estimated
cycles, sizes and int64 helper calls, before/after, as a section of benchmarks/RESULTS.md.

Run: python3 benchmarks/fixed_cost.py [--vectors 1000] [--json OUT] [--before benchmarks/fixed_cost_before.json]
         [--results benchmarks/RESULTS.md]
Each cell is bit-checked against the host build first (host_sim.emulate); instructions and
estimated cycles (host_sim.cycles: Cortex-M0+ with the fast single-cycle multiplier and with the
32-cycle small-multiplier option, Cortex-M3 from its TRM, RV32IMAC as the SiFive E31 pipeline)
are min/median/max over the verification vectors; "step .text" is <prefix>_step's symbol size, "object .text" the
whole object (step, init, tables); helpers are the library functions the object calls (nm -u).
``--json`` writes the measurement (benchmarks/fixed_cost_before.json is this script's output on
the generator before issue 13, commit 52b22a0); ``--results`` replaces the section between the
fixed-cost markers of RESULTS.md (appended when absent) and the cycle-model section (the models'
documentation, host_sim.cycles), and keeps the rest of the file (benchmarks/results_md.py).
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))          # the checkout's packages first (also when run from a worktree)

import results_md  # noqa: E402

from codegen.config import load_config  # noqa: E402
from codegen.constants import KINDS  # noqa: E402
from codegen.pipeline import with_target  # noqa: E402
from codegen.targets import TARGETS  # noqa: E402
from host_sim.emulation import bit_exact as emulate  # noqa: E402
from host_sim.emulation import cycles as cycle_models  # noqa: E402
from host_sim.loop.simulate import rendered_for  # noqa: E402

TARGET_LIST = ("cortex-m0plus", "cortex-m3", "rv32imac")
SECTION = "fixed-cost"                 # its section of RESULTS.md (benchmarks/results_md.py)
HELPERS = ("__aeabi_lmul", "__muldi3", "__aeabi_llsl", "__aeabi_lasr", "__aeabi_llsr", "__ashldi3", "__ashrdi3",
           "__lshrdi3", "__aeabi_ldivmod", "__divdi3")


def _stats(xs: list[int]) -> list[float]:
    return [min(xs), statistics.median(xs), max(xs)] if xs else []


def measure(cfg, target: str, kind: str, n: int, work: Path) -> dict:
    tcfg = with_target(cfg, target)
    rendered = rendered_for(tcfg, kind)
    pair, _notes, sizes = emulate.build_pair(rendered, target, work)
    states, inputs = emulate.vectors_for(rendered, tcfg, n, cfg.verify.seed)
    count, _shown, insns = pair.run(states, inputs)
    out = {"insns": _stats(insns), "cycles": _stats(list(getattr(pair, "cycles", []))), "text": sizes["text"],
           "identical": count == 0}
    if target == "cortex-m0plus":
        pair.cycle_model = cycle_models.model_for(target, small_multiplier=True)
        pair.cycles = []
        pair.run(states, inputs)
        out["cycles_small_mul"] = _stats(pair.cycles)
    obj = work / f"target-{target}" / f"{rendered.law.prefix}.o"
    nm = TARGETS[target].compiler.replace("-gcc", "-nm")
    syms = subprocess.run([nm, "-S", "--size-sort", str(obj)], capture_output=True, text=True).stdout
    out["step_text"] = next((int(ln.split()[1], 16) for ln in syms.splitlines()
                             if ln.split()[-1] == f"{rendered.law.prefix}_step"), -1)
    out["helpers"] = int64_helpers(obj, target)
    return out


def int64_helpers(obj: Path, target: str) -> list[str]:
    """The int64 library helpers the object calls (its undefined symbols, nm -u)."""
    nm = TARGETS[target].compiler.replace("-gcc", "-nm")
    undef = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True).stdout.split()
    return sorted(s for s in undef if s in HELPERS or s.startswith(("__aeabi_l", "__mul", "__div")))


def measure_all(n: int) -> dict:
    cfg = load_config(ROOT / "examples" / "paper.toml")
    res = {}
    with tempfile.TemporaryDirectory(prefix="esostc-fixed-cost-") as tmp:
        for target in TARGET_LIST:
            for kind in KINDS:
                res[f"{target}/{kind}"] = measure(cfg, target, kind, n, Path(tmp) / f"{target}-{kind}")
    return res


def _fmt(s: list[float]) -> str:
    return " / ".join(f"{x:g}" for x in s) if s else "-"


def markdown(after: dict, before: dict | None, n: int) -> str:
    L = ["## Fixed point on the integer-only cores (issue 13)", "",
         f"`python3 benchmarks/fixed_cost.py` (paper's config, {n} verify vectors per cell, each bit-identical to the "
         "host build). Estimated cycles: `host_sim.cycles`, zero-wait-state memory, the models of the section "
         "\"Cycle model\": Cortex-M0+ (Arm TRM timings) with the fast single-cycle multiplier, and in the last "
         "column with the 32-cycle small-multiplier option; Cortex-M3 (Arm TRM timings, pipeline refill P = 2); "
         "RV32IMAC as the SiFive E31 pipeline (result latencies and interlocks, every taken branch "
         "mispredicted). Before: the generator at commit 52b22a0 (int64 sums, "
         "`__aeabi_lmul` on ARMv6-M, 16-iteration square root, -O2), measured by the same script "
         "(`benchmarks/fixed_cost_before.json`; it predates the Cortex-M3 and RV32IMAC models: no cycles in "
         "their before rows).", "",
         "| target | kind | build | instructions min / median / max | est. cycles min / median / max | "
         "step .text (B) | object .text (B) | int64 helpers | est. cycles, M0+ 32-cycle multiplier |",
         "|---|---|---|---|---|---|---|---|---|"]
    for key in after:
        target, kind = key.split("/")
        for label, d in (("before", (before or {}).get(key)), ("after", after[key])):
            if d is None:
                continue
            L.append(f"| {target} | {kind} | {label} | {_fmt(d['insns'])} | {_fmt(d['cycles'])} | {d['step_text']} | "
                     f"{d['text']} | {', '.join(d['helpers']) or 'none'} | {_fmt(d.get('cycles_small_mul', []))} |")
    return "\n".join(L)


def write_results(path: Path, text: str) -> None:
    """Replace the fixed-cost section and the cycle model's in ``path``; the rest stays as it is."""
    results_md.write_section(path, "cycle-model", results_md.cycle_model_section(), after="run")
    results_md.write_section(path, SECTION, text)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vectors", type=int, default=1000)
    ap.add_argument("--json")
    ap.add_argument("--before", default=str(ROOT / "benchmarks" / "fixed_cost_before.json"))
    ap.add_argument("--results")
    args = ap.parse_args()
    after = measure_all(args.vectors)
    if args.json:
        Path(args.json).write_text(json.dumps(after, indent=1) + "\n")
    before = json.loads(Path(args.before).read_text()) if args.before and Path(args.before).is_file() else None
    text = markdown(after, before, args.vectors)
    print(text)
    if args.results:
        write_results(Path(args.results), text)
    return 0 if all(d["identical"] for d in after.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
