"""The file system steps of the writer that the standard library lacks: ``renameat2`` (an atomic
exchange, a rename that never replaces), fsync of a tree, and whether a folder can be deleted
(Linux inode flags), and how a target path is named (``norm``, ``parent_of``). Tests replace
``renameat2``, ``fsync_tree`` and ``inode_flags`` here.
"""
from __future__ import annotations

import ctypes
import errno
import os
import stat
import struct
import sys
from pathlib import Path

try:
    import fcntl
except ImportError:                     # not on Windows
    fcntl = None  # type: ignore[assignment]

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


def renameat2(src: Path, dst: Path, flags: int) -> bool:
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


def fsync_tree(folder: Path) -> None:
    for root, _dirs, files in os.walk(folder):
        for name in files:
            fd = os.open(os.path.join(root, name), os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        fsync_dir(Path(root))


def fsync_dir(folder: Path) -> None:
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


# Linux inode flags (chattr): an immutable or append-only entry cannot be deleted, even by root
_FS_IOC_GETFLAGS = (2 << 30) | (struct.calcsize("l") << 16) | (ord("f") << 8) | 1
_NO_DELETE_FLAGS = 0x10 | 0x20          # FS_IMMUTABLE_FL | FS_APPEND_FL


def inode_flags(path: str) -> int:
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


def deletable(folder: Path) -> str | None:
    """Why (part of) ``folder`` could not be moved aside and deleted, or None (checked before the
    swap, so that a refusal leaves the old folder untouched)."""
    for root, dirs, files in os.walk(folder):        # links to folders are not followed
        if not os.access(root, os.R_OK | os.W_OK | os.X_OK):
            return f"{root} cannot be deleted (no write permission)"
        for name in [""] + dirs + files:
            p = os.path.join(root, name) if name else root
            st = os.lstat(p)
            if (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)) and inode_flags(p) & _NO_DELETE_FLAGS:
                return f"{p} cannot be deleted (immutable or append-only: chattr)"
    return None


def norm(p: Path) -> Path:
    return Path(os.path.abspath(p)) if p.name in ("", ".", "..") else p


def parent_of(p: Path) -> Path:
    return p.parent if str(p.parent) else Path(".")
