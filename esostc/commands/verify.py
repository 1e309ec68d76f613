"""``esostc verify``: the generated C against the float64 reference (and, with --target, the emulated target)."""
from __future__ import annotations

from codegen.config import VECTORS_MAX
from codegen.errors import OutputError
from esostc import api
from esostc import args as check
from esostc.progress import stages
from host_sim.checks.verify import Check
from host_sim.emulation import bit_exact as emulate
from host_sim.emulation.emulator import require_unicorn
from host_sim.toolchain.cross import require_compiler


def run(args) -> int:
    check.count("--vectors", args.vectors, 100, VECTORS_MAX)
    check.count("--emulate-vectors", args.emulate_vectors, 10, VECTORS_MAX)
    keep = check.output_dir("--keep", args.keep) if args.keep else None
    cfg = api.load_config(args.config, target=args.target, vectors=args.vectors)
    if cfg.target.name:         # the emulated run comes last: what it needs is checked before any work
        require_compiler(cfg.target.name)
        require_unicorn()
    stage = stages(args)
    try:
        result, law = api.verify(cfg, kind=args.controller, keep=keep, stage=stage)
    except OutputError as exc:   # the writer names the option of `generate`; here the folder is --keep
        if exc.field != "--out":
            raise
        raise OutputError("--keep", exc.reason) from None
    print(f"verify {cfg.source or 'config'}: {law.prefix}, {law.method} at T = {law.sample_time:g} s, "
          f"{api.number_format(cfg)} C against the float64 reference")
    for line in result.lines:
        print(line)
    if cfg.target.name:
        stage(f"cross-compiling for {cfg.target.name} and running {args.emulate_vectors} vectors in the "
              "instruction-set emulator")
        rep = emulate.compare_with_host(cfg, args.controller, cfg.target.name, args.emulate_vectors)
        for line in rep.lines():
            print(line)
        result.checks.append(Check(f"emulated {cfg.target.name} bit-identical", 0.0 if rep.passed else 1.0,
                                   0.0, rep.passed))
    print("for every input, not only these vectors: esostc prove --config F proves the step free of run-time "
          "errors and its command within the limits (Frama-C Eva)")
    bad = [c for c in result.checks if not c.ok]
    for c in bad:
        print(f"FAIL {c.name}: {c.value:.4g} > {c.limit:.4g} {c.note}".rstrip())
    print(f"{'PASS' if not bad else 'FAIL'}: {len(result.checks) - len(bad)} of {len(result.checks)} checks passed")
    return 0 if not bad else 1
