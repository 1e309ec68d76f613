"""The transaction: a folder or a file built in a stage container, then swapped in as the target in
one step (``renameat2`` exchange, or the two-rename fallback), keeping what esostc did not write.
"""
from __future__ import annotations

import errno
import os
import secrets
import shutil
import stat
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator

from . import fs
from .fs import deletable, norm, parent_of
from .guard import (
    Owner,
    check_dir,
    check_dir_target,
    check_file,
    check_file_target,
    claims_of,
    force_hint,
    protected,
    refuse,
    refuse_collision,
)
from .manifest import MANIFEST, write_manifest
from .stage import MARKER, NAME_MAX_PART, OLD, new_container, recover, remove_container, warn


def _open_container(out: Path, shown: Path, purpose: str, option: str) -> Path:
    """A new marked stage container beside ``out``, after recovering an interrupted run's leftovers."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        recover(out)
        return new_container(out, purpose)
    except OSError as exc:
        raise refuse(option, f"cannot write {shown}: {exc.strerror or exc}") from None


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
    out = norm(shown)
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
        fs.fsync_tree(new)
        _swap(c, new, out, owner, force, option, force_flag, shown)
    except OSError as exc:
        raise refuse(option, f"cannot write {shown}: {exc.strerror or exc}") from None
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


def _discard_container(c: Path) -> None:
    """Remove a stage container once the swap is done or has failed (what it cannot, the next run does)."""
    if os.path.lexists(c):
        try:
            remove_container(c)
        except OSError as exc:
            warn(f"could not delete {c} ({exc.strerror or exc}); the next run removes it")


def _swap(c: Path, new: Path, out: Path, owner: Owner | None, force: bool, option: str,
          force_flag: str | None, shown: Path) -> None:
    """Put ``new`` (in container ``c``) at ``out``; afterwards ``c`` holds only what is to delete."""
    for _ in range(5):
        if not check_dir_target(out, owner, force, option, force_flag, shown):
            # no target: install without replacing anything that appeared meanwhile
            try:
                if not fs.renameat2(new, out, fs.RENAME_NOREPLACE):
                    if os.path.lexists(out):
                        continue
                    os.rename(new, out)
            except (FileExistsError, IsADirectoryError, NotADirectoryError):
                continue
            except OSError as exc:
                if exc.errno in (errno.EEXIST, errno.ENOTEMPTY):
                    continue
                raise
            fs.fsync_dir(out.parent)
            return
        why = deletable(out)
        if why:
            raise refuse(option, f"{why}; refusing to replace {shown}")
        keep = _keep(out, new, owner, force, option, force_flag, shown)
        if fs.renameat2(new, out, fs.RENAME_EXCHANGE):
            old, undo = new, lambda: fs.renameat2(new, out, fs.RENAME_EXCHANGE)
        else:                                # fallback: two renames, both inside our container
            old = c / OLD
            os.rename(out, old)
            os.rename(new, out)

            def undo():
                os.rename(out, new)
                os.rename(old, out)
        fs.fsync_dir(out.parent)
        if owner is not None and not force:
            reason = owner(old)
            if reason:                       # the old folder changed since the check: put it back
                undo()
                fs.fsync_dir(out.parent)
                raise refuse(option, f"{reason} (changed while esostc was writing); refusing to replace "
                                      f"{shown}{force_hint(force_flag, owner, out)}")
        _catch_up(old, out, keep)
        return
    raise refuse(option, f"{shown} keeps changing while esostc writes it")


def _keep(out: Path, new: Path, owner: Owner | None, force: bool, option: str, force_flag: str | None,
          shown: Path) -> set[str]:
    """Put into ``new`` (hard links: the same files, not copies) every entry of the old folder
    ``out`` that the swap must not lose: what esostc did not write (``force`` replaces only
    esostc's own files) and the files this process reads or logs to. Refuses, before anything
    changes, a new file that would take the name of one of them. Returns the names kept."""
    names = set(os.listdir(out))
    ours = names if not force else claims_of(owner, out)   # without force, the owner check passed
    inputs = protected()
    keep = set()
    for name in sorted(names):
        try:
            st = os.lstat(out / name)
        except FileNotFoundError:
            continue
        if name in ours and (st.st_dev, st.st_ino) not in inputs:
            continue
        if os.path.lexists(new / name):
            refuse_collision(out / name, False, inputs, option, force_flag, shown)
        try:
            _link_tree(out / name, new / name)
        except OSError as exc:
            raise refuse(option, f"cannot keep {shown / name} (not written by esostc) in the new {shown}: "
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
        rescue = out.parent / f"{out.name[:NAME_MAX_PART]}.esostc-kept-{secrets.token_hex(4)}"
        os.rename(old, rescue)
        warn(f"could not carry all of the old {out.name} over ({exc.strerror or exc}); it is kept as {rescue}")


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
        tmp = dst.parent / f".{dst.name[:NAME_MAX_PART]}.esostc-keep-{secrets.token_hex(4)}"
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
    path = norm(shown)
    protect = tuple(protect)
    check_file(shown, force=force, option=option, protect=protect, force_flag=force_flag)
    try:
        recover(path)
        c = new_container(path, purpose)
    except OSError as exc:
        raise refuse(option, f"cannot write {shown}: {exc.strerror or exc}") from None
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
        check_file_target(path, force, option, protect, force_flag, shown)   # again, just before
        if force:
            os.replace(tmp, path)
        else:
            _link_new(tmp, path, option, force_flag, shown)
        fs.fsync_dir(parent_of(path))
    except OSError as exc:
        raise refuse(option, f"cannot write {shown}: {exc.strerror or exc}") from None
    finally:
        _discard_container(c)


def _link_new(tmp: Path, path: Path, option: str, force_flag: str | None, shown: Path) -> None:
    exists = refuse(option, f"{shown} exists" + (f" (use {force_flag} to overwrite)" if force_flag else ""))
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
        if fs.renameat2(tmp, path, fs.RENAME_NOREPLACE):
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
