"""The build cache: compiled cffi modules (``cffi/``), PIL images (``pil/``) and MISRA results
(``misra/``: cppcheck's findings per analysis, ``host_sim.checks.misra``), bounded in size.

Where: ``$ESOSTC_CACHE``, else ``$XDG_CACHE_HOME/esostc``, else ``~/.cache/esostc``.

Verified before use: every module is installed (``os.replace``, never written in place) after a
successful build, and its sha256 recorded beside it (``<module>.sha256``); a module whose bytes
do not match (a build killed while copying, a full disk, a truncated file) is deleted and built
again instead of failing to import.

A MISRA result is one JSON file named by its key (``<sha256>.json``) holding that key: a file
that does not parse or holds another key (a truncated write) is a miss, and is written again.

Bounded: after each build (or stored result) the least recently used entries (a module with its
checksum, one PIL image folder, one MISRA result) are deleted until the cache is at most
``ESOSTC_CACHE_MAX_MB`` MiB (default ``DEFAULT_MAX_MB``); every use of an entry marks it used (its
mtime). The entry just built is never evicted.

Clean after a kill: a build works in ``esostc-cffi-<pid>-<host>-*`` (or ``esostc-pil-...``,
``esostc-misra-...`` for a result being written),
removed when the build ends; a folder of a process that no longer runs (or older than a day)
is removed by the next build. ``esostc cache`` shows the cache, ``esostc cache --clear`` empties it.
Pure standard library (no cffi: ``esostc cache`` imports this only).
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import socket
import stat
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from codegen.errors import ConfigError
from codegen.output import sha256_file

DEFAULT_MAX_MB = 256               # MiB: a default `esostc tune` adds about 18 MB
MAX_ENV = "ESOSTC_CACHE_MAX_MB"
ROOT_ENV = "ESOSTC_CACHE"
STALE_AGE = 24 * 3600.0            # s: a build folder older than this is stale whoever made it
CHECKSUM = ".sha256"
_HOST = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]
PARTS = ("cffi", "pil", "misra")   # the cache's sub-folders, one kind of entry each
RESULT_PARTS = ("misra",)          # the parts holding JSON results (read_result, write_result)
_BUILD_RE = re.compile(r"\Aesostc-(cffi|pil|misra)-(?:(?P<pid>[0-9]+)-(?P<host>[0-9a-f]{8})-)?")
_MODULE_RE = re.compile(r"\A_[A-Za-z0-9_]+_[0-9a-f]{16}\.")     # build_module's names
_PIL_RE = re.compile(r"\A[0-9a-f]{20}\Z")                         # host_sim.firmware.pil's keys
_RESULT_RE = re.compile(r"\A[0-9a-f]{64}\.json\Z")                  # write_result's names


def cache_root() -> Path:
    """The cache folder (not created); ``ESOSTC_CACHE`` naming something that is not a folder is refused."""
    root = Path(os.environ.get(ROOT_ENV) or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "esostc"))
    if root.exists() and not root.is_dir():
        raise ConfigError(_root_variable(), f"the build cache {str(root)[:200]} is not a folder")
    return root


def _root_variable() -> str:
    """The environment variable that placed the cache, for a refusal to name."""
    return ROOT_ENV if os.environ.get(ROOT_ENV) else "XDG_CACHE_HOME"


def make_dir(path: Path) -> Path:
    """``path`` and its parents created (a folder of the cache); a folder that cannot be made is refused,
    naming the cache's variable (the build cache is the only place esostc writes unasked)."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(_root_variable(), f"cannot create the build cache folder {str(path)[:200]}: "
                                            f"{exc.strerror or exc}") from None
    return path


def cache_dir() -> Path:
    """The folder of the compiled modules (created)."""
    return make_dir(cache_root() / "cffi")


def max_bytes() -> int:
    """The size bound, from ``ESOSTC_CACHE_MAX_MB`` (a whole number of MiB, at least 1)."""
    text = os.environ.get(MAX_ENV, "").strip()
    if not text:
        return DEFAULT_MAX_MB << 20
    if not text.isdigit() or not 1 <= int(text) <= 1 << 30:
        raise ConfigError(MAX_ENV, f"must be a whole number of MiB in 1..{1 << 30}, got {text[:40]!r}")
    return int(text) << 20


def build_prefix(kind: str) -> str:
    """The name prefix of a build folder of this process (``kind``: cffi, pil or misra)."""
    return f"esostc-{kind}-{os.getpid()}-{_HOST}-"


# --------------------------------------------------------------------------- checksums

def record(module: Path) -> None:
    """Write the checksum of the installed ``module`` beside it (atomically)."""
    side = module.with_name(module.name + CHECKSUM)
    tmp = side.with_name(f".{side.name}.{os.getpid()}")
    tmp.write_text(sha256_file(module) + "\n", encoding="ascii")
    os.replace(tmp, side)


def verified(module: Path) -> bool:
    """Is ``module`` in the cache, whole (its recorded checksum matches)? A good one is marked used;
    a bad one is left for the build that replaces it (atomically: another process may be loading it)."""
    side = module.with_name(module.name + CHECKSUM)
    try:
        ok = sha256_file(module) == side.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError):
        return False
    if ok:
        touch(side)
    return ok


def discard(module: Path) -> None:
    """Delete a cached module and its checksum (what is missing already is fine)."""
    for p in (module, module.with_name(module.name + CHECKSUM)):
        try:
            os.remove(p)
        except FileNotFoundError:
            pass


def touch(path: Path) -> None:
    try:
        os.utime(path)
    except OSError:
        pass


# ------------------------------------------------------------------------------ entries

@dataclass(frozen=True)
class Entry:
    paths: tuple[Path, ...]       # deleted together
    size: int                     # bytes
    used: float                   # last use (mtime)
    part: str                     # its sub-folder (PARTS)


def _tree_size(path: Path) -> int:
    total = 0
    for root, _dirs, files in os.walk(path):
        for name in files:
            try:
                total += os.lstat(os.path.join(root, name)).st_size
            except OSError:
                pass
    return total


def _names(folder: Path) -> list[str]:
    """The sorted names in ``folder``; none when it is missing or unreadable."""
    try:
        return sorted(os.listdir(folder))
    except OSError:
        return []


def entries(root: Path | None = None) -> list[Entry]:
    """Every cache entry: a module with its checksum, a PIL image folder."""
    root = cache_root() if root is None else root
    found = []
    cffi = root / "cffi"
    for name in _names(cffi):
        if not _MODULE_RE.match(name) or name.endswith(CHECKSUM):
            continue
        p, side = cffi / name, cffi / (name + CHECKSUM)
        try:
            st = os.lstat(p)
        except OSError:
            continue
        size, used = st.st_size, st.st_mtime
        try:
            sst = os.lstat(side)
            size, used = size + sst.st_size, max(used, sst.st_mtime)
        except OSError:
            pass
        found.append(Entry((p, side), size, used, "cffi"))
    pil = root / "pil"
    for name in _names(pil):
        p = pil / name
        if _PIL_RE.match(name) and p.is_dir() and not p.is_symlink():
            found.append(Entry((p,), _tree_size(p), p.stat().st_mtime, "pil"))
    for part in RESULT_PARTS:
        folder = root / part
        for name in _names(folder):
            if not _RESULT_RE.match(name):
                continue
            p = folder / name
            try:
                st = os.lstat(p)
            except OSError:
                continue
            if stat.S_ISREG(st.st_mode):        # of the lstat: a regular file, no link
                found.append(Entry((p,), st.st_size, st.st_mtime, part))
    return found


def _delete(entry: Entry) -> None:
    for p in entry.paths:
        try:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                os.remove(p)
        except FileNotFoundError:
            pass


def evict(keep: Path | None = None, limit: int | None = None) -> list[Entry]:
    """Delete the least recently used entries until the cache is within ``limit`` bytes (default
    ``max_bytes()``); the entry holding ``keep`` is never deleted. Returns the entries deleted."""
    limit = max_bytes() if limit is None else limit
    found = entries()
    total = sum(e.size for e in found)
    gone = []
    for e in sorted(found, key=lambda e: e.used):
        if total <= limit:
            break
        if keep is not None and keep in e.paths:
            continue
        try:
            _delete(e)
        except OSError:
            continue
        total -= e.size
        gone.append(e)
    return gone


# ------------------------------------------------------------------------------ results

def _result_path(part: str, key: str) -> Path:
    if part not in RESULT_PARTS or not re.fullmatch(r"[0-9a-f]{64}", key):
        raise ValueError(f"not a result of the cache: {part}/{key}")
    return cache_root() / part / f"{key}.json"


def read_result(part: str, key: str) -> Any:
    """The value stored under ``key`` (a sha256 hex digest) in ``part``, marked used; None when there
    is none, or only a damaged one (it is replaced by the next write)."""
    path = _result_path(part, key)
    try:
        held = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not isinstance(held, dict) or held.get("key") != key or "value" not in held:
        return None
    touch(path)
    return held["value"]


def write_result(part: str, key: str, value: Any) -> Path:
    """Store ``value`` (JSON data) under ``key`` in ``part`` (atomically: written in a build folder
    of this process, then renamed into place), then bound the cache, keeping it."""
    path = _result_path(part, key)
    make_dir(path.parent)
    prune_builds(path.parent)
    with tempfile.TemporaryDirectory(prefix=build_prefix(part), dir=path.parent) as tmp:
        staged = Path(tmp) / path.name
        staged.write_text(json.dumps({"key": key, "value": value}, sort_keys=True), encoding="utf-8")
        os.replace(staged, path)
    evict(keep=path)
    return path


# ------------------------------------------------------------------------ build folders

def process_alive(pid: int) -> bool:
    """Whether a process ``pid`` runs on this machine (one that exists but is not ours counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        pass
    return True


def prune_builds(folder: Path) -> list[Path]:
    """Remove the build folders in ``folder`` left by killed builds: of a process of this host that
    no longer runs, or older than a day. Returns those removed."""
    removed: list[Path] = []
    now = time.time()
    for name in _names(folder):
        m = _BUILD_RE.match(name)
        if not m:
            continue
        p = folder / name
        try:
            st = os.lstat(p)
        except OSError:
            continue
        if not os.path.isdir(p) or os.path.islink(p):
            continue
        dead = m.group("pid") is not None and m.group("host") == _HOST and int(m.group("pid")) != os.getpid() \
            and not process_alive(int(m.group("pid")))
        if dead or now - st.st_mtime > STALE_AGE:
            shutil.rmtree(p, ignore_errors=True)
            if not os.path.lexists(p):
                removed.append(p)
    return removed


# ------------------------------------------------------------------------------ the command

def usage() -> tuple[int, int, int]:
    """(entries, bytes in entries, bytes in everything under the cache folder)."""
    root = cache_root()
    found = entries(root)
    return len(found), sum(e.size for e in found), _tree_size(root) if root.is_dir() else 0


def usage_by_part() -> dict[str, tuple[int, int]]:
    """{part: (entries, bytes)} for every part of PARTS (empty ones too)."""
    out = {part: (0, 0) for part in PARTS}
    for e in entries():
        n, size = out[e.part]
        out[e.part] = (n + 1, size + e.size)
    return out


def clear() -> tuple[int, int]:
    """Delete every entry and every build folder not in use; (entries, bytes) deleted. Only what
    esostc puts there is touched (a cache folder pointed at a folder of other files keeps them)."""
    found = entries()
    for e in found:
        _delete(e)
    root = cache_root()
    for sub in PARTS:
        prune_builds(root / sub)
    return len(found), sum(e.size for e in found)
