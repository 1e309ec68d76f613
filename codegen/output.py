"""The one output writer of esostc: folders and single files, replaced atomically, and only when ours.

Every command that writes (``generate``, ``firmware``, ``reproduce``, ``design --out``,
``simulate --csv/--plot``, ``pil --samples``, ``robust --out``, ``verify --keep``) goes through
this module. Pure Python, standard library only.

Staging
    A run builds its output in a *stage container* beside the target: a hidden sibling folder
    ``.<name>.esostc-stage-<8 hex>`` made by one ``mkdir`` with mode ``01700`` (sticky, owner
    only) that holds our marker file ``.esostc-stage`` (JSON: target name, pid, process start
    time, host, purpose) and, under the target's name, the new folder or file. The container is
    what a later run recognises as ours -- by the marker (or, for a container interrupted before
    its marker was written, by that mode and being empty), never by its name alone: a user folder
    named like ours is never touched.

Folder swap (``staged_dir``, ``write_dir``)
    1. Before any work: ``check_dir`` refuses a symlinked target, a target that is not a folder,
       a folder that is not ours (the ``owner`` check: provenance hash of every generated C file,
       or ``.esostc-manifest.json`` with the sha256 of every file) unless ``force``, and a parent
       that is not writable. The refusal says what ``force`` would do (which of esostc's files
       it replaces, which entries it keeps).
    2. Leftovers of interrupted runs for this target are recovered and removed (``recover``).
    3. The new folder is written in the container, a manifest added, every file fsync'ed.
    4. Just before the swap the ownership check is repeated on the target, and the old folder
       must be deletable (every folder in it writable), so a refusal still leaves it untouched.
    5. ``renameat2(RENAME_EXCHANGE)`` swaps the new folder and the target in one step: at every
       instant the target holds the complete old or the complete new output.
    6. The exchanged-out old folder (now inside our container) is checked again: if it changed
       meanwhile (a file added, an edit), the exchange is undone and the run refuses.
    7. The container with the old folder is deleted. If that fails (say, an immutable file),
       the new output stays and a warning names the leftover, which the next run removes.

    What esostc did not write is never lost: just before the swap (step 5) every entry of the
    old folder that its ``Owner`` does not claim -- the user's files and subfolders, the config --
    and every file this process reads (``reading``: the config) or logs to (stdout / stderr) is
    hard-linked into the new folder (the same files, not copies; folders made anew with their
    content linked), so the swap still changes the target in one step. ``force`` therefore
    replaces esostc's own files, edited or not, and keeps all else; a new file that would take
    the name of such an entry is refused. What changed in a kept entry between linking and the
    swap is linked over afterwards (``_catch_up``).

    Fallback where ``renameat2`` is missing or the filesystem refuses the exchange (ENOSYS,
    EINVAL, ENOTSUP): the old folder is renamed into the container (``.esostc-old``) and the new
    one renamed to the target -- both inside our marked container, so a run killed between the
    two renames leaves the target missing for a moment only: ``recover`` (the next run, of any
    command writing that target) renames the old folder back before it does anything else.

Single file (``staged_file``, ``write_file``)
    Written into a stage container beside it, fsync'ed, then installed with ``os.link`` (fails
    if the file appeared meanwhile: never clobbers) or, with ``force``, ``os.replace`` (atomic).
    An existing file is refused without ``force``; the file the run reads its config from
    (``protect``: same inode) is refused even with ``force``; a symlink or folder always.

Kill safety is tested by ``tests/test_output.py``: the process is SIGKILLed before every file
system step of a run (an audit hook; the exchange raises the audit event
``esostc.output.exchange``) and the target must hold the old or the new output byte for byte.
"""
from __future__ import annotations

import ctypes
import errno
import hashlib
import json
import os
import re
import secrets
import shutil
import socket
import stat
import struct
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterable, Iterator

from . import GENERATOR
from .errors import OutputError

try:
    import fcntl
except ImportError:                     # not on Windows
    fcntl = None  # type: ignore[assignment]

MARKER = ".esostc-stage"              # in a stage container: JSON saying whose and what for
MANIFEST = ".esostc-manifest.json"    # in a manifest folder: every file with its sha256
MANIFEST_FORMAT = 1
_INFIX = ".esostc-stage-"
_OLD = ".esostc-old"                  # fallback only: the old folder, aside in the container
_CONTAINER_MODE = 0o1700
_NAME_MAX_PART = 200                  # longer target names are cut in the container's name
_HOST = socket.gethostname()
_ACTIVE: set[str] = set()             # containers this process is using right now



class Owner:
    """Which entries of an output folder esostc wrote.

    Called on a folder: ``None`` when it holds only esostc's own unedited output, else the reason
    (naming the first entry that is not). ``claims(folder)``: the names of the entries (top level)
    that esostc wrote, edited or not -- what ``force`` may replace; every other entry is the
    user's and is kept. A plain callable works as an ``Owner`` that claims nothing.
    """

    def __init__(self, check: Callable[[Path], "str | None"], claims: Callable[[Path], "set[str]"]):
        self.check, self.claims = check, claims

    def __call__(self, folder: Path) -> str | None:
        return self.check(folder)


_INPUTS: set[tuple[int, int]] = set()   # (st_dev, st_ino) of the files this process reads (configs)


def reading(path: str | os.PathLike | int) -> None:
    """Note a file this process reads (a config; a path or an open descriptor): an output folder
    that holds it keeps it, even where it is esostc's own output and even with ``force``."""
    try:
        st = os.fstat(path) if isinstance(path, int) else os.stat(path)
    except OSError:
        return
    if stat.S_ISREG(st.st_mode):
        _INPUTS.add((st.st_dev, st.st_ino))


def _protected() -> set[tuple[int, int]]:
    """The files an output folder never loses: the inputs read, and where stdout / stderr are
    redirected to files (a log being written)."""
    out = set(_INPUTS)
    for fd in (1, 2):
        try:
            st = os.fstat(fd)
        except OSError:
            continue
        if stat.S_ISREG(st.st_mode):
            out.add((st.st_dev, st.st_ino))
    return out


# ------------------------------------------------------------------------------- renameat2

_AT_FDCWD = -100
RENAME_NOREPLACE = 1
RENAME_EXCHANGE = 2
_UNSUPPORTED = (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP)
_renameat2_fn = None
_have_renameat2: bool | None = None      # tests set False to exercise the fallback


def _renameat2_function():
    global _renameat2_fn, _have_renameat2
    if _have_renameat2 is None:
        try:
            fn = ctypes.CDLL(None, use_errno=True).renameat2
            fn.argtypes = (ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint)
            fn.restype = ctypes.c_int
            _renameat2_fn, _have_renameat2 = fn, True
        except (OSError, AttributeError, TypeError):
            _have_renameat2 = False
    return _renameat2_fn if _have_renameat2 else None


def _renameat2(src: Path, dst: Path, flags: int) -> bool:
    """``renameat2(src, dst, flags)``; False when this OS or filesystem does not have it."""
    fn = _renameat2_function()
    if fn is None:
        return False
    sys.audit("esostc.output.exchange" if flags == RENAME_EXCHANGE else "esostc.output.noreplace",
              str(src), str(dst))
    if fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) == 0:
        return True
    err = ctypes.get_errno()
    if err in _UNSUPPORTED:
        return False
    raise OSError(err, os.strerror(err), str(src), None, str(dst))


# --------------------------------------------------------------------- stage containers

def _proc_start(pid: int) -> str | None:
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()[19].decode()
    except (OSError, IndexError):
        return None


def _container_re(target: Path) -> re.Pattern:
    return re.compile(rf"\A\.{re.escape(target.name[:_NAME_MAX_PART])}{re.escape(_INFIX)}[0-9a-f]{{8}}\Z")


def _new_container(target: Path, purpose: str) -> Path:
    """A fresh, marked stage container beside ``target``."""
    for _ in range(100):
        c = target.parent / f".{target.name[:_NAME_MAX_PART]}{_INFIX}{secrets.token_hex(4)}"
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


def _remove(c: Path) -> None:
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
    target = _norm(Path(target))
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
            old = c / _OLD
            if os.path.lexists(old) and not os.path.lexists(target):
                os.rename(old, target)
            _remove(c)
            removed.append(c)
        except OSError as exc:
            _warn(f"cannot remove {c} left by an interrupted run: {exc.strerror or exc}")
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


def _warn(message: str) -> None:
    print(f"esostc: warning: {message}", file=sys.stderr)


# ------------------------------------------------------------------------------ checks

def _norm(p: Path) -> Path:
    return Path(os.path.abspath(p)) if p.name in ("", ".", "..") else p


def _parent(p: Path) -> Path:
    return p.parent if str(p.parent) else Path(".")


def _refuse(option: str, reason: str) -> OutputError:
    return OutputError(option, reason)


def _check_parent_writable(out: Path, option: str) -> None:
    probe = _parent(out)
    while not os.path.lexists(probe):
        probe = _parent(probe)
    if not probe.is_dir():
        raise _refuse(option, f"{probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise _refuse(option, f"{probe} is not writable")


def check_parent_writable(out: str | os.PathLike, option: str = "--out") -> None:
    """The nearest existing ancestor of ``out`` must be a writable directory."""
    _check_parent_writable(_norm(Path(out)), option)


def _names(names: Iterable[str], most: int = 4) -> str:
    names = sorted(names)
    return ", ".join(names[:most]) + (f" and {len(names) - most} more" if len(names) > most else "")


def _claims(owner: Owner | Callable | None, folder: Path) -> set[str]:
    """The entries of ``folder`` esostc wrote (``Owner.claims``); a plain callable claims nothing,
    ``None`` (the caller has decided) every entry."""
    try:
        names = set(os.listdir(folder))
    except OSError:
        return set()
    if owner is None:
        return names
    claims = getattr(owner, "claims", None)
    if claims is None:
        return set()
    # esostc writes plain files only: a folder or a link in the place of one is the user's
    return {n for n in set(claims(folder)) & names if _plain_file(folder / n)}


def _plain_file(p: Path) -> bool:
    try:
        return stat.S_ISREG(os.lstat(p).st_mode)
    except OSError:
        return False


def _force_hint(force_flag: str | None, owner: Owner | None = None, folder: Path | None = None) -> str:
    """What ``force_flag`` would do to ``folder``: replace esostc's own files, keep every other."""
    if not force_flag:
        return ""
    if folder is None:
        return f" (give {force_flag} to replace it anyway)"
    try:
        names = set(os.listdir(folder))
    except OSError:
        names = set()
    ours = _claims(owner, folder)
    mine = names - ours
    what = f"replace esostc's files in it ({_names(ours)})" if ours else "write esostc's files into it"
    kept = f" and keep the {len(mine)} entr{'y' if len(mine) == 1 else 'ies'} esostc did not write " \
           f"({_names(mine)})" if mine else ""
    return f" (give {force_flag} to {what}{kept})"


def _check_dir_target(out: Path, owner: Owner | None, force: bool, option: str, force_flag: str | None,
                      shown: Path) -> bool:
    """Refuse what must not be replaced; True when ``out`` exists (a real folder)."""
    try:
        st = os.lstat(out)
    except FileNotFoundError:
        return False
    except OSError as exc:
        raise _refuse(option, f"cannot use {shown}: {exc.strerror or exc}") from None
    if stat.S_ISLNK(st.st_mode):
        raise _refuse(option, f"{shown} is a symbolic link (to {os.readlink(out)}); esostc does not write "
                              "through links: give the real folder")
    if not stat.S_ISDIR(st.st_mode):
        raise _refuse(option, f"{shown} exists and is not a directory")
    if owner is not None and not force:
        reason = owner(out)
        if reason:
            raise _refuse(option, f"{reason}; refusing to replace {shown}{_force_hint(force_flag, owner, out)}")
    return True


def check_dir(out: str | os.PathLike, owner: Owner | None, *, force: bool = False, option: str = "--out",
              force_flag: str | None = "--force", names: Iterable[str] = ()) -> None:
    """Everything ``staged_dir`` will refuse, checked before any work (nothing is written).
    ``names``: the files the output may hold, when known before the work: one of them that would
    take the place of an entry the swap keeps (the user's, a file being read) is refused now."""
    shown = Path(out)
    out = _norm(shown)
    if _check_dir_target(out, owner, force, option, force_flag, shown):
        names = set(names)
        if names:
            ours = set(os.listdir(out)) if not force else _claims(owner, out)
            inputs = _protected()
            for name in sorted(names & set(os.listdir(out))):
                _refuse_collision(out / name, name in ours, inputs, option, force_flag, shown)
    _check_parent_writable(out, option)


def _refuse_collision(entry: Path, ours: bool, inputs: set[tuple[int, int]], option: str,
                      force_flag: str | None, shown: Path) -> None:
    """Refuse a new output file of the name of ``entry`` unless that entry may be replaced."""
    try:
        st = os.lstat(entry)
    except FileNotFoundError:
        return
    if (st.st_dev, st.st_ino) in inputs:
        raise _refuse(option, f"{shown / entry.name} is a file esostc is reading or writing its log to (the "
                              f"config?), and the new output has a file of that name; refusing to "
                              f"replace {shown}: give another {option}")
    if not ours:
        raise _refuse(option, f"{shown / entry.name} was not written by esostc, and the new output has a file of "
                              f"that name; {force_flag or 'force'} replaces only esostc's own files: move it "
                              f"away or give another {option}")


def check_file(path: str | os.PathLike, *, force: bool = False, option: str = "--out",
               protect: Iterable = (), force_flag: str | None = "--force") -> None:
    """Everything ``staged_file`` will refuse, checked before any work (nothing is written)."""
    shown = Path(path)
    path = _norm(shown)
    _check_file_target(path, force, option, protect, force_flag, shown)
    parent = _parent(path)
    if not parent.is_dir():
        raise _refuse(option, f"{_parent(shown)} is not an existing directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise _refuse(option, f"{_parent(shown)} is not writable")


def _check_file_target(path: Path, force: bool, option: str, protect: Iterable, force_flag: str | None,
                       shown: Path) -> None:
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise _refuse(option, f"cannot use {shown}: {exc.strerror or exc}") from None
    if stat.S_ISLNK(st.st_mode):
        raise _refuse(option, f"{shown} is a symbolic link (to {os.readlink(path)}); esostc does not write "
                              "through links")
    if stat.S_ISDIR(st.st_mode):
        raise _refuse(option, f"{shown} is a directory")
    if not stat.S_ISREG(st.st_mode):
        raise _refuse(option, f"{shown} is not a regular file")
    for p in protect:
        if p is None:
            continue
        try:
            pst = os.stat(p)
        except OSError:
            continue
        if (pst.st_dev, pst.st_ino) == (st.st_dev, st.st_ino):
            raise _refuse(option, f"{shown} is the config file {p}; refusing to overwrite it")
    if not force:
        raise _refuse(option, f"{shown} exists" + (f" (use {force_flag} to overwrite)" if force_flag else ""))


# Linux inode flags (chattr): an immutable or append-only entry cannot be deleted, even by root
_FS_IOC_GETFLAGS = (2 << 30) | (struct.calcsize("l") << 16) | (ord("f") << 8) | 1
_NO_DELETE_FLAGS = 0x10 | 0x20          # FS_IMMUTABLE_FL | FS_APPEND_FL


def _inode_flags(path: str) -> int:
    if fcntl is None or not sys.platform.startswith("linux"):
        return 0
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return 0
    try:
        return struct.unpack("i", fcntl.ioctl(fd, _FS_IOC_GETFLAGS, bytes(8))[:4])[0]
    except OSError:                     # a filesystem without such flags
        return 0
    finally:
        os.close(fd)


def _deletable(folder: Path) -> str | None:
    """Why (part of) ``folder`` could not be moved aside and deleted, or None (checked before the
    swap, so that a refusal leaves the old folder untouched)."""
    for root, dirs, files in os.walk(folder):        # links to folders are not followed
        if not os.access(root, os.R_OK | os.W_OK | os.X_OK):
            return f"{root} cannot be deleted (no write permission)"
        for name in [""] + dirs + files:
            p = os.path.join(root, name) if name else root
            st = os.lstat(p)
            if (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)) and _inode_flags(p) & _NO_DELETE_FLAGS:
                return f"{p} cannot be deleted (immutable or append-only: chattr)"
    return None


# ----------------------------------------------------------------------------- manifests

def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_manifest(folder: Path, kind: str) -> None:
    """``.esostc-manifest.json``: every file of ``folder`` (flat) with its sha256."""
    files = {}
    for entry in sorted(folder.iterdir()):
        if entry.name == MANIFEST:
            continue
        if entry.is_symlink() or not entry.is_file():
            raise ValueError(f"{entry}: a manifest folder holds plain files only")
        files[entry.name] = sha256_file(entry)
    doc = {"esostc_manifest": MANIFEST_FORMAT, "kind": kind, "generator": GENERATOR, "files": files}
    with open(folder / MANIFEST, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(json.dumps(doc, indent=1, sort_keys=True) + "\n")


def check_manifest(folder: Path, kind: str) -> str | None:
    """None when ``folder`` is empty or holds exactly files its manifest lists, unedited."""
    entries = sorted(folder.iterdir())
    if not entries:
        return None
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        listed = doc["files"]
        ok = doc.get("esostc_manifest") == MANIFEST_FORMAT and isinstance(listed, dict)
    except (OSError, ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
        ok = False
    if not ok:
        return f"{folder} is not empty and holds no {MANIFEST} of esostc {kind} output"
    if doc.get("kind") != kind:
        return f"{folder} holds esostc {doc.get('kind')} output, not {kind} output"
    for entry in entries:
        if entry.name == MANIFEST:
            continue
        want = listed.get(entry.name)
        if want is None:
            return f"{entry} is not part of esostc's {kind} output"
        if entry.is_symlink() or not entry.is_file() or sha256_file(entry) != want:
            return f"{entry} was changed since esostc wrote it"
    return None


def manifest_claims(folder: Path) -> set[str]:
    """The files the manifest of ``folder`` lists (edited or not), and the manifest itself."""
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        listed = doc["files"]
        if doc.get("esostc_manifest") != MANIFEST_FORMAT or not isinstance(listed, dict):
            return set()
    except (OSError, ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
        return set()
    return {MANIFEST} | {n for n in listed if isinstance(n, str)}


def manifest_owner(kind: str) -> Owner:
    """The ownership check of a folder written with ``manifest=kind``."""
    return Owner(lambda folder: check_manifest(folder, kind), manifest_claims)


# --------------------------------------------------------------------------------- folders

def _fsync_tree(folder: Path) -> None:
    for root, _dirs, files in os.walk(folder):
        for name in files:
            fd = os.open(os.path.join(root, name), os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        _fsync_dir(Path(root))


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _open_container(out: Path, shown: Path, purpose: str, option: str) -> Path:
    """A new marked stage container beside ``out``, after recovering an interrupted run's leftovers."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        recover(out)
        return _new_container(out, purpose)
    except OSError as exc:
        raise _refuse(option, f"cannot write {shown}: {exc.strerror or exc}") from None


@contextmanager
def staged_dir(out: str | os.PathLike, owner: Owner | None, *, force: bool = False, option: str = "--out",
               manifest: str | None = None, purpose: str = "output",
               force_flag: str | None = "--force") -> Iterator[Path]:
    """Build the new folder in the yielded path; on a clean exit it replaces ``out`` atomically.

    ``owner`` decides whether an existing ``out`` may be replaced (``None``: the caller has
    decided); ``manifest`` (a kind) adds ``.esostc-manifest.json`` and should then pair with
    ``owner=manifest_owner(kind)``. On an exception nothing changes and the stage is removed.
    """
    shown = Path(out)
    out = _norm(shown)
    check_dir(shown, owner, force=force, option=option, force_flag=force_flag)
    c = _open_container(out, shown, purpose, option)
    try:
        new = c / out.name
        mask = os.umask(0)
        os.umask(mask)
        os.mkdir(new, 0o777 & ~mask)
        yield new
        if manifest is not None:
            write_manifest(new, manifest)
        _fsync_tree(new)
        _swap(c, new, out, owner, force, option, force_flag, shown)
    except OSError as exc:
        raise _refuse(option, f"cannot write {shown}: {exc.strerror or exc}") from None
    finally:
        _discard_container(c)


def write_dir(out: str | os.PathLike, files: Iterable[tuple[str, str | bytes]], owner: Owner | None, *,
              force: bool = False, option: str = "--out", manifest: str | None = None, purpose: str = "output",
              force_flag: str | None = "--force") -> None:
    """Write ``(name, text or bytes)`` files as the folder ``out`` (all or nothing, atomically)."""
    with staged_dir(out, owner, force=force, option=option, manifest=manifest, purpose=purpose,
                    force_flag=force_flag) as stage:
        for name, data in files:
            if not name or "/" in name or os.sep in name or name in (".", "..", MANIFEST, MARKER):
                raise ValueError(f"bad output file name {name!r}")
            if isinstance(data, bytes):
                with open(stage / name, "wb") as fh:
                    fh.write(data)
            else:
                with open(stage / name, "w", encoding="utf-8", newline="\n") as fh:
                    fh.write(data)


def install_dir(stage: str | os.PathLike, out: str | os.PathLike, owner: Owner | None = None, *,
                force: bool = False, option: str = "--out", purpose: str = "output") -> None:
    """Swap an already built folder ``stage`` (a sibling of ``out``) in as ``out``.

    For callers that build their own staging folder; new code uses ``staged_dir``. ``owner``
    ``None`` means the caller has checked ownership itself (the swap still refuses a symlink).
    """
    shown, stage = Path(out), Path(stage)
    out = _norm(shown)
    check_dir(shown, owner, force=force, option=option)
    c = _open_container(out, shown, purpose, option)
    try:
        new = c / out.name
        os.rename(stage, new)
        _fsync_tree(new)
        _swap(c, new, out, owner, force, option, "--force", shown)
    except OSError as exc:
        raise _refuse(option, f"cannot write {shown}: {exc.strerror or exc}") from None
    finally:
        _discard_container(c)


def _discard_container(c: Path) -> None:
    """Remove a stage container once the swap is done or has failed (what it cannot, the next run does)."""
    if os.path.lexists(c):
        try:
            _remove(c)
        except OSError as exc:
            _warn(f"could not delete {c} ({exc.strerror or exc}); the next run removes it")


def _swap(c: Path, new: Path, out: Path, owner: Owner | None, force: bool, option: str,
          force_flag: str | None, shown: Path) -> None:
    """Put ``new`` (in container ``c``) at ``out``; afterwards ``c`` holds only what is to delete."""
    for _ in range(5):
        if not _check_dir_target(out, owner, force, option, force_flag, shown):
            # no target: install without replacing anything that appeared meanwhile
            try:
                if not _renameat2(new, out, RENAME_NOREPLACE):
                    if os.path.lexists(out):
                        continue
                    os.rename(new, out)
            except (FileExistsError, IsADirectoryError, NotADirectoryError):
                continue
            except OSError as exc:
                if exc.errno in (errno.EEXIST, errno.ENOTEMPTY):
                    continue
                raise
            _fsync_dir(out.parent)
            return
        why = _deletable(out)
        if why:
            raise _refuse(option, f"{why}; refusing to replace {shown}")
        keep = _keep(out, new, owner, force, option, force_flag, shown)
        if _renameat2(new, out, RENAME_EXCHANGE):
            old, undo = new, lambda: _renameat2(new, out, RENAME_EXCHANGE)
        else:                                # fallback: two renames, both inside our container
            old = c / _OLD
            os.rename(out, old)
            os.rename(new, out)

            def undo():
                os.rename(out, new)
                os.rename(old, out)
        _fsync_dir(out.parent)
        if owner is not None and not force:
            reason = owner(old)
            if reason:                       # the old folder changed since the check: put it back
                undo()
                _fsync_dir(out.parent)
                raise _refuse(option, f"{reason} (changed while esostc was writing); refusing to replace "
                                      f"{shown}{_force_hint(force_flag, owner, out)}")
        _catch_up(old, out, keep)
        return
    raise _refuse(option, f"{shown} keeps changing while esostc writes it")


def _keep(out: Path, new: Path, owner: Owner | None, force: bool, option: str, force_flag: str | None,
          shown: Path) -> set[str]:
    """Put into ``new`` (hard links: the same files, not copies) every entry of the old folder
    ``out`` that the swap must not lose: what esostc did not write (``force`` replaces only
    esostc's own files) and the files this process reads or logs to. Refuses, before anything
    changes, a new file that would take the name of one of them. Returns the names kept."""
    names = set(os.listdir(out))
    ours = names if not force else _claims(owner, out)   # without force, the owner check passed
    inputs = _protected()
    keep = set()
    for name in sorted(names):
        try:
            st = os.lstat(out / name)
        except FileNotFoundError:
            continue
        if name in ours and (st.st_dev, st.st_ino) not in inputs:
            continue
        if os.path.lexists(new / name):
            _refuse_collision(out / name, False, inputs, option, force_flag, shown)
        try:
            _link_tree(out / name, new / name)
        except OSError as exc:
            raise _refuse(option, f"cannot keep {shown / name} (not written by esostc) in the new {shown}: "
                                  f"{exc.strerror or exc}; move it away or give another {option}") from None
        keep.add(name)
    return keep


def _link_tree(src: Path, dst: Path) -> None:
    """``dst`` as the same entry as ``src``: files hard-linked (their inode, so an open log or
    config stays the file at the path), links copied, folders made anew with their content linked."""
    st = os.lstat(src)
    if stat.S_ISLNK(st.st_mode):
        os.symlink(os.readlink(src), dst)
    elif stat.S_ISREG(st.st_mode):
        os.link(src, dst, follow_symlinks=False)
    elif stat.S_ISDIR(st.st_mode):
        os.mkdir(dst, 0o700)
        for name in sorted(os.listdir(src)):
            _link_tree(src / name, dst / name)
        shutil.copystat(src, dst, follow_symlinks=False)
        if (st.st_uid, st.st_gid) != (os.getuid(), os.getgid()):
            try:
                os.chown(dst, st.st_uid, st.st_gid)
            except OSError:
                pass
    else:
        raise OSError(errno.EPERM, "not a file, folder or symbolic link", str(src))


def _catch_up(old: Path, out: Path, keep: set[str]) -> None:
    """After the swap: what changed in the kept entries of the old folder (now ``old``) between
    linking and swapping -- a file added, replaced by an editor's save -- is linked into ``out``.
    If that fails, the old folder is moved beside ``out`` (a plain folder: no run deletes it)."""
    try:
        for name in sorted(keep):
            _sync(old / name, out / name)
    except OSError as exc:
        rescue = out.parent / f"{out.name[:_NAME_MAX_PART]}.esostc-kept-{secrets.token_hex(4)}"
        os.rename(old, rescue)
        _warn(f"could not carry all of the old {out.name} over ({exc.strerror or exc}); it is kept as {rescue}")


def _sync(src: Path, dst: Path) -> None:
    sst = os.lstat(src)
    try:
        dst_st = os.lstat(dst)
    except FileNotFoundError:
        _link_tree(src, dst)
        return
    if stat.S_ISDIR(sst.st_mode) and stat.S_ISDIR(dst_st.st_mode):
        for name in sorted(os.listdir(src)):
            _sync(src / name, dst / name)
    elif (sst.st_dev, sst.st_ino) != (dst_st.st_dev, dst_st.st_ino) and stat.S_ISREG(sst.st_mode) \
            and stat.S_ISREG(dst_st.st_mode):
        tmp = dst.parent / f".{dst.name[:_NAME_MAX_PART]}.esostc-keep-{secrets.token_hex(4)}"
        os.link(src, tmp, follow_symlinks=False)
        os.replace(tmp, dst)


# ------------------------------------------------------------------------------ one file

@contextmanager
def staged_file(path: str | os.PathLike, *, force: bool = False, option: str = "--out",
                protect: Iterable = (), purpose: str = "file",
                force_flag: str | None = "--force") -> Iterator[Path]:
    """Write the new file at the yielded path (same name, in a stage beside it); on a clean exit
    it is installed as ``path``: ``os.link`` (never clobbers), or ``os.replace`` with ``force``."""
    shown = Path(path)
    path = _norm(shown)
    protect = tuple(protect)
    check_file(shown, force=force, option=option, protect=protect, force_flag=force_flag)
    try:
        recover(path)
        c = _new_container(path, purpose)
    except OSError as exc:
        raise _refuse(option, f"cannot write {shown}: {exc.strerror or exc}") from None
    try:
        tmp = c / path.name
        yield tmp
        if not tmp.is_file():
            raise RuntimeError(f"staged_file: nothing was written for {shown}")
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        _check_file_target(path, force, option, protect, force_flag, shown)   # again, just before
        if force:
            os.replace(tmp, path)
        else:
            _link_new(tmp, path, option, force_flag, shown)
        _fsync_dir(_parent(path))
    except OSError as exc:
        raise _refuse(option, f"cannot write {shown}: {exc.strerror or exc}") from None
    finally:
        _discard_container(c)


def _link_new(tmp: Path, path: Path, option: str, force_flag: str | None, shown: Path) -> None:
    exists = _refuse(option, f"{shown} exists" + (f" (use {force_flag} to overwrite)" if force_flag else ""))
    try:
        os.link(tmp, path)                   # atomic, and fails if path appeared meanwhile
        return
    except FileExistsError:
        raise exists from None
    except OSError as exc:                   # no hard links on this filesystem
        if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK,
                             errno.ENOSYS, errno.EACCES):
            raise
    try:
        if _renameat2(tmp, path, RENAME_NOREPLACE):
            return
    except FileExistsError:
        raise exists from None
    if os.path.lexists(path):                # last resort: a small window between test and rename
        raise exists
    os.rename(tmp, path)


def write_file(path: str | os.PathLike, data: str | bytes, *, force: bool = False, option: str = "--out",
               protect: Iterable = (), purpose: str = "file", force_flag: str | None = "--force") -> None:
    """Write ``data`` as the file ``path`` (atomically; an existing file only with ``force``)."""
    with staged_file(path, force=force, option=option, protect=protect, purpose=purpose,
                     force_flag=force_flag) as tmp:
        if isinstance(data, bytes):
            with open(tmp, "wb") as fh:
                fh.write(data)
        else:
            with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(data)
