"""Checks of the command-line arguments, shared by the commands, made before any work.

Every check raises ``ConfigError(option, reason)`` (exit 2, one line, nothing written).  The
numbers follow the bounds of the config (``codegen.config``): a duration covers at least one
control period and at most ``DURATION_MAX`` s; a count has a stated range; a real value is
finite.  Paths are checked for what the file system would refuse later, after the work: an
overlong name, a missing or unwritable folder, an output folder that is the current one.
"""
from __future__ import annotations

import importlib
import math
import os
from contextlib import contextmanager
from pathlib import Path

from codegen import output
from codegen.config import Config, check_duration, check_real
from codegen.errors import ConfigError, MissingPackageError, OutputError

NAME_MAX = 255        # bytes of one path component (Linux, macOS, Windows)
PATH_MAX = 4096       # bytes of a whole path (Linux)
STAGING_EXTRA = 24    # an output folder is staged beside itself as ".<name>.esostc-XXXXXXXX"


def duration(opt: str, value: float | None, cfg: Config) -> float | None:
    """A run length: at least one control period of ``cfg``, at most DURATION_MAX (None: the default)."""
    return None if value is None else check_duration(opt, value, cfg)


def count(opt: str, value: int | None, lo: int, hi: int) -> int | None:
    """An integer argument in ``lo..hi`` (None: not given)."""
    if value is not None and not lo <= value <= hi:
        raise ConfigError(opt, f"must be in {lo}..{hi}, got {value}")
    return value


def real(opt: str, value: float | None, lo: float = -math.inf, hi: float = math.inf) -> float | None:
    """A finite real argument within the config's magnitudes and in ``[lo, hi]`` (None: not given)."""
    if value is None:
        return None
    check_real(opt, value)
    if not lo <= value <= hi:
        raise ConfigError(opt, f"must be in [{lo:g}, {hi:g}], got {value:g}")
    return value


def _fits(opt: str, path: Path, extra: int = 0) -> None:
    text = os.fsencode(str(path))
    if len(text) > PATH_MAX:
        raise ConfigError(opt, f"path of {len(text)} bytes is longer than {PATH_MAX}")
    for part in path.parts:
        limit = NAME_MAX - (extra if part == path.name else 0)
        if len(os.fsencode(part)) > limit:
            raise ConfigError(opt, f"file name {part!r} is longer than {limit} bytes"
                              + (" (esostc stages the output beside it under a longer name)" if extra else ""))


def existing_path(opt: str, value: str) -> Path:
    """An input path (a config, a base): only its length is checked here, reading reports the rest."""
    path = Path(value)
    _fits(opt, path)
    return path


def existing_dir(opt: str, value: str) -> Path:
    """An input folder that must exist."""
    path = existing_path(opt, value)
    if not path.exists():
        raise ConfigError(opt, f"{path}: no such folder")
    if not path.is_dir():
        raise ConfigError(opt, f"{path}: not a folder")
    return path


def output_dir(opt: str, value: str) -> Path:
    """An output folder esostc replaces as a whole: not the current folder, nor one holding it."""
    path = Path(value)
    _fits(opt, path, STAGING_EXTRA)
    full = Path(os.path.abspath(path))
    cwd = Path(os.path.abspath(os.getcwd()))
    if full == cwd or full in cwd.parents:
        raise ConfigError(opt, f"{value!r} is the current folder or holds it; esostc replaces the output "
                               "folder as a whole: give a subfolder (e.g. --out gen)")
    base = full.parent
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise ConfigError(opt, f"{base} is not a directory")
    _probe(opt, base)
    return full if path.name in ("", ".", "..") else path   # "a/b/..": a name to stage beside


def new_file(opt: str, value: str, suffixes: tuple[str, ...] = ()) -> Path:
    """An output file: a fitting name (with one of ``suffixes``), in an existing folder that takes a file."""
    path = Path(value)
    _fits(opt, path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise ConfigError(opt, f"{path.name!r} does not end in {' or '.join(suffixes)} (the file written is "
                               f"{suffixes[0][1:].upper()})")
    if path.is_dir():
        raise ConfigError(opt, f"{path} is a directory")
    parent = path.parent
    if not parent.is_dir():
        raise ConfigError(opt, f"folder {parent} does not exist")
    _probe(opt, parent)
    return path


def output_files(outputs: tuple[tuple[str, Path | None], ...], force: bool, config: str) -> None:
    """The output files of a command, (option, path or None) each: an existing one only with
    ``force``, never the config itself, and each a file of its own (an OutputError naming the later)."""
    for opt, path in outputs:
        if path is not None:
            output.check_file(path, force=force, option=opt, protect=(config,))
    for i, (opt, path) in enumerate(outputs):
        for other, earlier in outputs[:i]:
            if path is not None and earlier is not None and os.path.abspath(path) == os.path.abspath(earlier):
                raise OutputError(opt, f"{path} is also the {other} file")


def _probe(opt: str, folder: Path) -> None:
    """Refuse a folder that takes no new file (root passes os.access everywhere: ask the file system;
    ``codegen.output.probe`` is kill-safe: what a killed probe leaves, the next write removes)."""
    try:
        output.probe(folder)
    except OSError as exc:
        raise ConfigError(opt, f"cannot write into {folder}: {exc.strerror or exc}") from None


@contextmanager
def writing(opt: str, path: Path):
    """Around the write of an output file: an OSError becomes one line naming the option."""
    try:
        yield
    except OSError as exc:
        raise OutputError(opt, f"cannot write {path}: {exc.strerror or exc}") from None


def plots_module(opt: str, module: str = "host_sim.studies.plots"):
    """``module``, one that draws with matplotlib, imported only by what draws figures; refused in one
    line when matplotlib is not installed, before any work."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingPackageError(f"{opt} needs matplotlib, which is not installed ({exc}): "
                                  "pip install matplotlib (scripts/setup.sh installs it)") from None
