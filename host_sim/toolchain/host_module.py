"""cffi build of generated C, exactly as emitted, into an importable module.

The module name carries a hash of every input of the build (sources, headers, cdef,
flags), and built modules are kept in a cache folder, so a module is compiled once per
distinct source and re-imported afterwards.
"""
from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import re
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path
from types import ModuleType

import cffi
import cffi.recompiler as cffi_recompiler

from codegen.errors import BuildError, MissingPackageError
from codegen.targets import STRICT_FLAGS

from . import cache
from .cache import cache_dir

# The strict flags of the project's C standard (codegen.targets.STRICT_FLAGS), plus no FMA
# contraction so the host build rounds like the target profiles (which also pass -ffp-contract=off),
# and hidden symbols: a module's own calls between its sources (the closed loop into the plant) go
# direct, not through the PLT (the cffi wrapper, linked in, still reaches them).
HOST_CFLAGS = ["-O2", "-ffp-contract=off", "-fno-math-errno", "-fvisibility=hidden"]




def cdef_from_header(text: str) -> str:
    """Declarations of a generated header in the form cffi's parser takes (no preprocessor lines,
    no C++ ``extern "C"`` guards)."""
    text = re.sub(r"^#ifdef __cplusplus\n.*?^#endif[^\n]*\n", "", text, flags=re.M | re.S)
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))


def build_module(name: str, cdef: str, sources: list[Path], include_dirs: list[Path],
                 prelude: str, extra_cflags: list[str] | None = None) -> ModuleType:
    """Compile ``sources`` (unmodified) into a cffi module and import it; cached by content
    (``host_sim.toolchain.cache``: a cached module is verified by its checksum before it is loaded, a bad one
    built again; the cache is bounded, least recently used out)."""
    flags = [*STRICT_FLAGS, *HOST_CFLAGS, *(extra_cflags or [])]
    digest = hashlib.sha256()
    for part in [cdef, prelude, " ".join(flags), sys.version, cffi.__version__]:
        digest.update(part.encode("utf-8") + b"\0")
    for src in sources:
        digest.update(Path(src).read_bytes() + b"\0")
    for inc in include_dirs:
        for h in sorted(Path(inc).glob("*.h")):
            digest.update(h.name.encode() + h.read_bytes() + b"\0")
    modname = f"_{name}_{digest.hexdigest()[:16]}"
    if modname in sys.modules:
        return sys.modules[modname]
    out = cache_dir()
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    so_path = out / f"{modname}{suffix}"
    if not cache.verified(so_path):
        _build(modname, name, cdef, sources, include_dirs, prelude, flags, out, so_path)
    try:
        return _load(modname, so_path)
    except ImportError:                 # checksummed yet not loadable (say, a library it needs went away)
        cache.discard(so_path)
        _build(modname, name, cdef, sources, include_dirs, prelude, flags, out, so_path)
        return _load(modname, so_path)


def _build(modname: str, name: str, cdef: str, sources: list[Path], include_dirs: list[Path], prelude: str,
           flags: list[str], out: Path, so_path: Path) -> None:
    """Build the module into ``so_path`` (in a folder of this process, removed when done; one left by a
    killed build is removed by the next), record its checksum, then bound the cache."""
    cache.prune_builds(out)
    incs = [f"-I{Path(i).resolve()}" for i in include_dirs]
    with tempfile.TemporaryDirectory(prefix=cache.build_prefix("cffi"), dir=out) as tmp:
        # The project's sources are compiled on their own with the strict flags (the
        # cffi wrapper itself is not pedantic-clean), then linked into the module.
        objects = []
        for i, src in enumerate(sources):
            obj = Path(tmp) / f"src{i}_{Path(src).stem}.o"
            cmd = [os.environ.get("CC", "gcc"), *flags, "-fPIC", *incs, "-c", str(src), "-o", str(obj)]
            proc = _compiler(cmd)
            if proc.returncode != 0:
                raise BuildError(f"host build of {src} failed:\n{proc.stderr.strip()}")
            objects.append(str(obj))
        # cffi writes the wrapper; gcc compiles and links it here, by absolute paths: ffi.compile would
        # chdir into the build folder for the process's every thread (a tune builds its tuning module in
        # a thread while the main thread builds and writes: one's relative paths, or its folder gone
        # under the other, failed the build)
        ffi = cffi.FFI()
        ffi.cdef(cdef)
        wrapper = Path(tmp) / f"{modname}.c"
        # what ffi.emit_c_code does, without its "generating ..." line on stdout
        cffi_recompiler.recompile(ffi, modname, prelude, c_file=str(wrapper), call_c_compiler=False,
                                  uses_ffiplatform=False, compiler_verbose=0)
        built = Path(tmp) / so_path.name
        cmd = [os.environ.get("CC", "gcc"), "-O2", "-fPIC", "-shared", f"-I{sysconfig.get_paths()['include']}",
               *incs, str(wrapper), *objects, "-lm", "-o", str(built)]
        proc = _compiler(cmd)
        if proc.returncode != 0:
            raise BuildError(f"host build of {name} failed:\n{proc.stderr.strip()}")
        os.replace(built, so_path)      # atomic: a process loading the old file keeps it
        cache.record(so_path)
    cache.evict(keep=so_path)


def _compiler(cmd: list[str]) -> subprocess.CompletedProcess:
    """Run the host C compiler (``CC``, default gcc); a compiler that is not there is one line (exit 2)."""
    try:
        return subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        raise MissingPackageError(f"the host C compiler {cmd[0]} cannot be run ({exc.strerror or exc}): set CC, or "
                                  "scripts/setup.sh installs gcc") from None


def _load(modname: str, so_path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(modname, so_path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sys.modules[modname] = module
    return module


def generated_pair(c_dir: Path, prefix: str) -> tuple[Path, Path]:
    """The generated ``<prefix>.h`` and ``<prefix>.c`` in ``c_dir``, which must both exist."""
    header, source = Path(c_dir) / f"{prefix}.h", Path(c_dir) / f"{prefix}.c"
    for p in (header, source):
        if not p.is_file():
            raise BuildError(f"{p}: generated file missing")
    return header, source


def build_controller(c_dir: Path, prefix: str) -> ModuleType:
    """Build the generated controller ``<prefix>.h/.c`` found in ``c_dir``."""
    header, source = generated_pair(c_dir, prefix)
    cdef = cdef_from_header(header.read_text(encoding="utf-8"))
    return build_module(f"ctrl_{prefix}", cdef, [source], [c_dir], f'#include "{prefix}.h"\n')


def header_macros(c_dir: Path, prefix: str) -> dict[str, float]:
    """The float macros of a generated header (sample time, limits), for the host side."""
    text = (Path(c_dir) / f"{prefix}.h").read_text(encoding="utf-8")
    pat = re.compile(rf"#define\s+({prefix.upper()}_\w+)\s+\(([-+0-9.eE]+)f\)")
    return {m.group(1): float(m.group(2)) for m in pat.finditer(text)}
