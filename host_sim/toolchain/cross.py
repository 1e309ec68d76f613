"""Build stage for a target: compile the emitted C with the profile's cross compiler, report size
(``host_sim.toolchain.elf.sizes``: the Berkeley figures of GNU ``size``)."""
from __future__ import annotations

import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from codegen.errors import CrossBuildError, MissingPackageError
from codegen.targets import TARGETS

from .elf import sizes


@dataclass(frozen=True)
class ObjectSize:
    source: str
    text: int
    data: int
    bss: int


def require_compiler(target: str) -> None:
    """A missing cross compiler of ``target`` is one line (exit 2: the machine is not set up)."""
    t = TARGETS[target]
    if shutil.which(t.compiler) is None:
        raise MissingPackageError(f"{t.compiler} not found (scripts/setup.sh installs it)")


def compile_for_target(c_file: Path, target: str, out_obj: Path) -> None:
    t = TARGETS[target]
    require_compiler(target)
    cmd = [t.compiler, *t.cflags, "-c", str(c_file), "-o", str(out_obj)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0 or proc.stderr.strip():
        raise CrossBuildError(f"{t.compiler} on {c_file.name}: {proc.stderr.strip() or 'failed'}")


def build_sizes(c_dir: Path, target: str) -> list[ObjectSize]:
    """Compile every controller source in ``c_dir`` (not the cmocka tests) and return its sizes."""
    out = []
    with tempfile.TemporaryDirectory(prefix="esostc-cross-") as tmp:
        for src in sorted(Path(c_dir).glob("*.c")):
            if src.name.endswith("_test.c"):
                continue
            obj = Path(tmp) / (src.stem + ".o")
            compile_for_target(src, target, obj)
            out.append(ObjectSize(src.name, **sizes(obj)))
    return out
