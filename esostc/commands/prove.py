"""``esostc prove``: Frama-C Eva over one step of each generated controller, for every input, and the static
bound on each step's cycles."""
from __future__ import annotations

from codegen.boards import BOARDS
from codegen.constants import KINDS
from esostc import api
from esostc.progress import stages
from host_sim.checks.prove import prove
from host_sim.emulation.cycles import CycleModel, model_for
from host_sim.emulation.emulator import require_unicorn
from host_sim.emulation.timing import step_timing

WCET_VECTORS = 300      # emulated steps the bound is set beside


def timed_targets(target: str | None) -> list[str]:
    """The targets a static bound is computed for: the boards (their clock and cycle budget) whose core has an
    instruction cycle model (``--target``: that one, if it is such a board)."""
    names = [target] if target else sorted(BOARDS)
    return [t for t in names if t in BOARDS and isinstance(model_for(t), CycleModel)]


def run(args) -> int:
    cfg = api.load_config(args.config)
    kinds = KINDS if args.controller == "all" else (args.controller,)
    if timed_targets(args.target):
        require_unicorn()       # the cycle bounds are set beside emulated steps: refused before any work
    stage = stages(args)
    results = prove(cfg, kinds, target=args.target, stage=stage)
    for res in results:
        print(res.line())
    timings = []
    for target in timed_targets(args.target):
        for kind in kinds:
            stage(f"wcet {target} {kind}: the longest path of the compiled step")
            timings.append(step_timing(cfg, kind, target, WCET_VECTORS))
            print(timings[-1].line())
    bad = [r for r in results if not r.proved]
    over = [t for t in timings if not t.within_budget]
    print(f"prove: {len(results) - len(bad)} of {len(results)} harnesses proved, "
          f"{sum(len(r.alarms) for r in results)} alarms, {sum(r.seconds for r in results):.1f} s of Eva; "
          f"{len(timings) - len(over)} of {len(timings)} step bounds within the cycle budget")
    return 1 if bad or over else 0
