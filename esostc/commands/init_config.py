"""``esostc init-config``: write a shipped example config, for a user without the source tree."""
from __future__ import annotations

from codegen import output, resources
from esostc.args import existing_path


def run(args) -> int:
    out = existing_path("--out", args.out)          # a file name the file system takes
    output.check_file(out, force=args.force, option="--out")
    source = resources.example_config(args.example)
    output.write_file(out, source.read_bytes(), force=args.force, option="--out", purpose="init-config")
    print(f"wrote {out} (examples/{source.name}); next: esostc generate --config {out} --out gen")
    return 0
