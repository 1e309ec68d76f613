"""``esostc misra``: cppcheck's MISRA C:2012 addon over the generated C and the firmware."""
from __future__ import annotations

from codegen import resources
from codegen.errors import UsageError
from esostc import api
from esostc.args import existing_dir
from esostc.progress import stages
from host_sim.checks.misra import check, summary


def run(args) -> int:
    fw = None if args.no_firmware else resources.firmware_dir() if args.firmware is None else \
        existing_dir("--firmware", args.firmware)
    if args.firmware is not None and not any((fw / "src").glob("*.c")):   # (--firmware excludes --no-firmware)
        raise UsageError(f"--firmware: {args.firmware} holds no firmware sources (src/*.c); give the firmware "
                         "folder, or --no-firmware to check only the generated C")
    cfg = api.load_config(args.config)
    rep = check(cfg, fw, stage=stages(args))
    for line in summary(rep):
        print(line)
    return 0 if rep.ok else 1
