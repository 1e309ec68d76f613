"""``esostc generate``: write the controller C of a config (and, with --target, cross-compile it)."""
from __future__ import annotations

from codegen.config import KINDS
from codegen.targets import TARGETS
from esostc import api
from esostc import args as check
from host_sim.toolchain.cross import build_sizes, require_compiler


def run(args) -> int:
    out = check.output_dir("--out", args.out)
    cfg = api.load_config(args.config, target=args.target)
    if cfg.target.name:
        require_compiler(cfg.target.name)     # before DIR is written
    kinds = KINDS if args.controller == "all" else (args.controller,)
    files = api.generate(cfg, out, kinds, with_tests=args.tests, force=args.force)
    for f in files:
        print(f"wrote {out / f.name}")
    if cfg.target.name:
        t = TARGETS[cfg.target.name]
        print(f"target {t.name} ({t.description}), {api.number_format(cfg)}: {t.compiler} {' '.join(t.cflags)}")
        for s in build_sizes(out, t.name):
            print(f"  {s.source:18s} .text {s.text:6d}  .data {s.data:4d}  .bss {s.bss:4d}  bytes")
    return 0
