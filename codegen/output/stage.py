"""Stage containers: the marked hidden folders beside a target in which a run builds its output,
how a later run tells them from a user's folders (the marker, or mode 01700 and empty), and how it
removes the leftovers of an interrupted run (``recover``, ``probe``).
"""
from __future__ import annotations

import errno
import json
import os
import re
import secrets
import shutil
import socket
import stat
import sys
import time
from pathlib import Path

from .. import GENERATOR
from .fs import norm

MARKER = ".esostc-stage"              # in a stage container: JSON saying whose and what for
_INFIX = ".esostc-stage-"
OLD = ".esostc-old"                  # fallback only: the old folder, aside in the container
_CONTAINER_MODE = 0o1700
NAME_MAX_PART = 200                  # longer target names are cut in the container's name
_HOST = socket.gethostname()
_ACTIVE: set[str] = set()             # containers this process is using right now


def _proc_start(pid: int) -> str | None:
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()[19].decode()
    except (OSError, IndexError):
        return None


def _container_re(target: Path) -> re.Pattern:
    return re.compile(rf"\A\.{re.escape(target.name[:NAME_MAX_PART])}{re.escape(_INFIX)}[0-9a-f]{{8}}\Z")


def new_container(target: Path, purpose: str) -> Path:
    """A fresh, marked stage container beside ``target``."""
    for _ in range(100):
        c = target.parent / f".{target.name[:NAME_MAX_PART]}{_INFIX}{secrets.token_hex(4)}"
        try:
            os.mkdir(c, _CONTAINER_MODE)
        except FileExistsError:
            continue
        os.chmod(c, _CONTAINER_MODE)         # the umask may have cleared bits; the sticky bit stays
        info = {"esostc": "stage", "format": 1, "target": target.name, "pid": os.getpid(),
                "start": _proc_start(os.getpid()), "host": _HOST, "purpose": purpose,
                "created": round(time.time(), 3), "generator": GENERATOR}
        try:
            with open(c / MARKER, "x", encoding="utf-8") as fh:
                fh.write(json.dumps(info) + "\n")
        except FileNotFoundError:            # another run took it for an abandoned one: try again
            continue
        _ACTIVE.add(str(c))
        return c
    raise OSError(errno.EEXIST, "cannot create a stage folder", str(target.parent))


def _read_marker(c: Path) -> dict | None:
    try:
        info = json.loads((c / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    ok = isinstance(info, dict) and info.get("esostc") == "stage" and isinstance(info.get("target"), str) \
        and isinstance(info.get("pid"), int)
    return info if ok else None


def _alive(info: dict, c: Path) -> bool:
    """Is the run that made container ``c`` still running (then it is not a leftover)?"""
    if info.get("host") != _HOST:
        return True                          # another machine's run (a shared folder): not ours to judge
    pid = info["pid"]
    if pid == os.getpid():
        return str(c) in _ACTIVE
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        pass
    start = _proc_start(pid)
    return not (start is not None and info.get("start") is not None and start != info["start"])


def remove_container(c: Path) -> None:
    """Delete container ``c``: its content first, then the marker, then the (then empty) folder,
    so that at every step what is left is still recognisable as ours."""
    _ACTIVE.discard(str(c))
    for name in sorted(os.listdir(c)):
        if name == MARKER:
            continue
        p = c / name
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            os.remove(p)
    if os.path.lexists(c / MARKER):
        os.remove(c / MARKER)
    os.rmdir(c)


def recover(target: str | os.PathLike) -> list[Path]:
    """Finish what interrupted runs left beside ``target``: our stage containers only.

    A container of a run still alive is left alone. A fallback swap interrupted between its two
    renames (target missing, the old folder aside in the container) is undone first. Returns
    the containers removed.
    """
    target = norm(Path(target))
    parent = target.parent
    try:
        names = sorted(os.listdir(parent))
    except OSError:
        return []
    _remove_empty_probes(parent, names)
    pattern, removed = _container_re(target), []
    for name in names:
        if not pattern.match(name):
            continue
        c = parent / name
        try:
            st = os.lstat(c)
        except OSError:
            continue
        if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid():
            continue
        info = _read_marker(c)
        try:
            if info is None:
                # interrupted before its marker was complete: our mode, nothing but the marker
                if (st.st_mode & 0o1077) == 0o1000 and set(os.listdir(c)) <= {MARKER}:
                    if os.path.lexists(c / MARKER):
                        os.remove(c / MARKER)
                    os.rmdir(c)
                    removed.append(c)
                continue
            if info["target"] != target.name or _alive(info, c):
                continue
            old = c / OLD
            if os.path.lexists(old) and not os.path.lexists(target):
                os.rename(old, target)
            remove_container(c)
            removed.append(c)
        except OSError as exc:
            warn(f"cannot remove {c} left by an interrupted run: {exc.strerror or exc}")
    return removed


PROBE = "esostc-probe"                 # the name a probe folder is made for (see ``probe``)


def probe(folder: str | os.PathLike) -> None:
    """Raise OSError when ``folder`` takes no new entry (root passes ``os.access`` everywhere, so
    ask the file system): make and remove an empty stage container there. Kill-safe: a leftover is
    an empty container of ours (mode 01700), which the next write into that folder removes."""
    c = Path(folder) / f".{PROBE}{_INFIX}{secrets.token_hex(4)}"
    os.mkdir(c, _CONTAINER_MODE)
    try:
        os.rmdir(c)
    except FileNotFoundError:            # another run's ``recover`` took it for a leftover
        pass


def _remove_empty_probes(parent: Path, names: list[str]) -> None:
    pattern = _container_re(Path(PROBE))
    for name in names:
        if pattern.match(name):
            try:
                st = os.lstat(parent / name)
                if stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid() and (st.st_mode & 0o1077) == 0o1000:
                    os.rmdir(parent / name)     # only ever an empty folder
            except OSError:
                pass


def warn(message: str) -> None:
    print(f"esostc: warning: {message}", file=sys.stderr)
