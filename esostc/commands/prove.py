"""``esostc prove``: Frama-C Eva over one step of each generated controller, for every input."""
from __future__ import annotations

from codegen.constants import KINDS
from esostc import api
from esostc.progress import stages
from host_sim.checks.prove import prove


def run(args) -> int:
    cfg = api.load_config(args.config)
    kinds = KINDS if args.controller == "all" else (args.controller,)
    results = prove(cfg, kinds, target=args.target, stage=stages(args))
    for res in results:
        print(res.line())
    bad = [r for r in results if not r.proved]
    print(f"prove: {len(results) - len(bad)} of {len(results)} harnesses proved, "
          f"{sum(len(r.alarms) for r in results)} alarms, {sum(r.seconds for r in results):.1f} s of Eva")
    return 1 if bad else 0
