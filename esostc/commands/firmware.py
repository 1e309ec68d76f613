"""``esostc firmware``: the controller and board_config.h, cross-built into a firmware image."""
from __future__ import annotations

from codegen.boards import BOARDS
from codegen.experiment_program import LEAD_IN_S
from esostc import api
from esostc import args as check
from esostc.progress import stages
from host_sim.firmware.image import build, format_stack
from host_sim.identify.program import read_program


def run(args) -> int:
    out = check.output_dir("--out", args.out)
    cfg = api.load_config(args.config)
    program = read_program(args.experiment, cfg) if args.experiment else None
    res = build(cfg, args.target, out, force=args.force, stage=stages(args), program=program)
    s = res.size
    print(f"firmware {BOARDS[args.target].board}: {res.out}" + (
        f" (experiment mode: plays {args.experiment}, a {program.kind} program of {program.values.size} periods "
        f"after a {LEAD_IN_S:g} s lead-in)" if program is not None else ""))
    print(f"flash {s['flash']} B of {s['flash_size']} ({100.0 * s['flash'] / s['flash_size']:.2f} %)  "
          f"[text {s['text']} + data {s['data']}]")
    print(f"RAM   {s['ram']} B of {s['ram_size']} ({100.0 * s['ram'] / s['ram_size']:.2f} %)  "
          f"[data {s['data']} + bss {s['bss']}, of which {s['stack_reserve']} B reserved stack; "
          f"static data {s['ram_static']} B]")
    for line in format_stack(res.stack):
        print(line)
    print(f"stack margin: {s['stack_reserve'] - res.stack['total']} B of the {s['stack_reserve']} B reserve "
          "(the main loop needs less than the interrupt)")
    print(f"warnings: {len(res.warnings)}")
    for w in res.warnings:
        print(f"  {w}")
    print("wrote " + ", ".join(res.files))
    return 0
