"""The checks made before any work and again just before a swap: whose a folder is (``Owner``),
what ``force`` may replace and what it keeps, a symlinked or unwritable target, the files this
process reads (``reading``: the config) that an output never loses.
"""
from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Callable, Iterable

from ..errors import OutputError
from .fs import norm, parent_of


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


def protected() -> set[tuple[int, int]]:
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


# ------------------------------------------------------------------------------ checks

def refuse(option: str, reason: str) -> OutputError:
    return OutputError(option, reason)


def _check_parent_writable(out: Path, option: str) -> None:
    probe = parent_of(out)
    while not os.path.lexists(probe):
        probe = parent_of(probe)
    if not probe.is_dir():
        raise refuse(option, f"{probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise refuse(option, f"{probe} is not writable")


def _names(names: Iterable[str], most: int = 4) -> str:
    names = sorted(names)
    return ", ".join(names[:most]) + (f" and {len(names) - most} more" if len(names) > most else "")


def claims_of(owner: Owner | Callable | None, folder: Path) -> set[str]:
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


def force_hint(force_flag: str | None, owner: Owner | None = None, folder: Path | None = None) -> str:
    """What ``force_flag`` would do to ``folder``: replace esostc's own files, keep every other."""
    if not force_flag:
        return ""
    if folder is None:
        return f" (give {force_flag} to replace it anyway)"
    try:
        names = set(os.listdir(folder))
    except OSError:
        names = set()
    ours = claims_of(owner, folder)
    mine = names - ours
    what = f"replace esostc's files in it ({_names(ours)})" if ours else "write esostc's files into it"
    kept = f" and keep the {len(mine)} entr{'y' if len(mine) == 1 else 'ies'} esostc did not write " \
           f"({_names(mine)})" if mine else ""
    return f" (give {force_flag} to {what}{kept})"


def check_dir_target(out: Path, owner: Owner | None, force: bool, option: str, force_flag: str | None,
                      shown: Path) -> bool:
    """Refuse what must not be replaced; True when ``out`` exists (a real folder)."""
    try:
        st = os.lstat(out)
    except FileNotFoundError:
        return False
    except OSError as exc:
        raise refuse(option, f"cannot use {shown}: {exc.strerror or exc}") from None
    if stat.S_ISLNK(st.st_mode):
        raise refuse(option, f"{shown} is a symbolic link (to {os.readlink(out)}); esostc does not write "
                              "through links: give the real folder")
    if not stat.S_ISDIR(st.st_mode):
        raise refuse(option, f"{shown} exists and is not a directory")
    if owner is not None and not force:
        reason = owner(out)
        if reason:
            raise refuse(option, f"{reason}; refusing to replace {shown}{force_hint(force_flag, owner, out)}")
    return True


def check_dir(out: str | os.PathLike, owner: Owner | None, *, force: bool = False, option: str = "--out",
              force_flag: str | None = "--force", names: Iterable[str] = ()) -> None:
    """Everything ``staged_dir`` will refuse, checked before any work (nothing is written).
    ``names``: the files the output may hold, when known before the work: one of them that would
    take the place of an entry the swap keeps (the user's, a file being read) is refused now."""
    shown = Path(out)
    out = norm(shown)
    if check_dir_target(out, owner, force, option, force_flag, shown):
        names = set(names)
        if names:
            ours = set(os.listdir(out)) if not force else claims_of(owner, out)
            inputs = protected()
            for name in sorted(names & set(os.listdir(out))):
                refuse_collision(out / name, name in ours, inputs, option, force_flag, shown)
    _check_parent_writable(out, option)


def refuse_collision(entry: Path, ours: bool, inputs: set[tuple[int, int]], option: str,
                      force_flag: str | None, shown: Path) -> None:
    """Refuse a new output file of the name of ``entry`` unless that entry may be replaced."""
    try:
        st = os.lstat(entry)
    except FileNotFoundError:
        return
    if (st.st_dev, st.st_ino) in inputs:
        raise refuse(option, f"{shown / entry.name} is a file esostc is reading or writing its log to (the "
                              f"config?), and the new output has a file of that name; refusing to "
                              f"replace {shown}: give another {option}")
    if not ours:
        raise refuse(option, f"{shown / entry.name} was not written by esostc, and the new output has a file of "
                              f"that name; {force_flag or 'force'} replaces only esostc's own files: move it "
                              f"away or give another {option}")


def check_file(path: str | os.PathLike, *, force: bool = False, option: str = "--out",
               protect: Iterable = (), force_flag: str | None = "--force") -> None:
    """Everything ``staged_file`` will refuse, checked before any work (nothing is written)."""
    shown = Path(path)
    path = norm(shown)
    check_file_target(path, force, option, protect, force_flag, shown)
    parent = parent_of(path)
    if not parent.is_dir():
        raise refuse(option, f"{parent_of(shown)} is not an existing directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise refuse(option, f"{parent_of(shown)} is not writable")


def check_file_target(path: Path, force: bool, option: str, protect: Iterable, force_flag: str | None,
                       shown: Path) -> None:
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise refuse(option, f"cannot use {shown}: {exc.strerror or exc}") from None
    if stat.S_ISLNK(st.st_mode):
        raise refuse(option, f"{shown} is a symbolic link (to {os.readlink(path)}); esostc does not write "
                              "through links")
    if stat.S_ISDIR(st.st_mode):
        raise refuse(option, f"{shown} is a directory")
    if not stat.S_ISREG(st.st_mode):
        raise refuse(option, f"{shown} is not a regular file")
    for item in protect:
        # an input: its path (the config file), or (role, path) naming what it is
        role, p = item if isinstance(item, tuple) else ("config file", item)
        if p is None:
            continue
        try:
            pst = os.stat(p)
        except OSError:
            continue
        if (pst.st_dev, pst.st_ino) == (st.st_dev, st.st_ino):
            raise refuse(option, f"{shown} is the {role} {p}; refusing to overwrite it")
    if not force:
        raise refuse(option, f"{shown} exists" + (f" (use {force_flag} to overwrite)" if force_flag else ""))
