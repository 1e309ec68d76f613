"""``esostc experiment``: design an identification experiment, say what it can identify, write it."""
from __future__ import annotations

from codegen.config import INT_MAX
from esostc import api
from esostc import args as check
from esostc.progress import stages
from host_sim.identify import experiment as design


def run(args) -> int:
    # every argument and the output folder before any work (exit 2, nothing written)
    out = check.output_dir("--out", args.out)
    check.real("--duration", args.duration, design.DURATION_MIN, design.DURATION_MAX)
    check.count("--seed", args.seed, 0, INT_MAX)
    cfg = api.load_config(args.config)
    design.check_experiment_out(out, force=args.force)
    stage = stages(args)
    what = ("the ESO-STC's generated C in the C closed loop" if args.kind == "closed-loop"
            else "the nominal C plant")
    stage(f"designing the {args.kind} experiment ({args.duration:g} s) on {what}")
    program = design.design(cfg, args.kind, args.duration, args.seed)
    stage("computing the Fisher information of the free keys (the C plant, central differences)")
    ident = design.identifiability(cfg, program)
    design.check_identifiable(ident, program)
    design.write_experiment(out, cfg, program, ident, force=args.force)
    lo, hi = program.span
    unit = "m (reference)" if program.r is not None else "bar (command)"
    print(f"experiment {program.kind}: {program.t.size} periods ({program.duration:g} s), seed {program.seed}, "
          f"over [{lo:.4g}, {hi:.4g}] {unit}; nominal position [{program.x.min():.4g}, {program.x.max():.4g}] m")
    print(f"expected std at a position noise of {ident.sigma:.3g} m:")
    rows = [("parameter", "nominal", "expected std", "relative std"), *design.table_rows(ident)]
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    for row in rows:
        print("  " + "  ".join(cell.rjust(w) if i else cell.ljust(w) for i, (cell, w) in enumerate(zip(row, widths))))
    print(f"wrote {args.out}: {', '.join(design.NAMES)}")
    return 0
