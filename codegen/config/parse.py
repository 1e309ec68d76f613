"""Config text -> typed section values: the read limits, TOML, and each value's type.

``read_config_text`` reads a config file as every command does (a regular file of at most
``CONFIG_MAX_BYTES``, UTF-8), ``parse_toml`` makes it raw tables, and ``convert_section`` /
``parse_uncertainty`` turn a raw table into a section's dataclass, refusing an unknown key or a
value of the wrong type in one ``ConfigError`` naming ``section.key``. Bounds are checked after
(``codegen.config.validate``).
"""
from __future__ import annotations

import difflib
import math
import os
import stat
import tomllib
import types
import typing
from dataclasses import fields
from pathlib import Path
from typing import Any

from .. import output
from ..errors import ConfigError, shown
from .schema import INT_MAX, REAL_MAX, REAL_MIN, PlantConfig, UncertaintyConfig

CONFIG_MAX_BYTES = 1 << 20   # a config file is at most 1 MiB (the shipped ones are about 5 kB)


def _read_config_file(p: Path) -> bytes:
    """The bytes of config file ``p``: a regular file (not a FIFO, a device such as /dev/zero, a
    directory) of at most ``CONFIG_MAX_BYTES``, checked before it is opened and again on the open file."""
    def refuse(reason: str) -> ConfigError:
        return ConfigError("--config", f"{p}: {reason}")

    def kind(mode: int) -> str:
        return ("is a directory" if stat.S_ISDIR(mode) else "is a FIFO (named pipe)" if stat.S_ISFIFO(mode)
                else "is a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "is a socket"
                if stat.S_ISSOCK(mode) else "is not a regular file") + "; give a TOML file"

    def too_big(size: int) -> ConfigError:
        return refuse(f"{size} bytes is larger than the {CONFIG_MAX_BYTES // (1 << 20)} MiB a config may have")

    try:
        st = os.stat(p)
        if not stat.S_ISREG(st.st_mode):
            raise refuse(kind(st.st_mode))
        if st.st_size > CONFIG_MAX_BYTES:
            raise too_big(st.st_size)
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
        with os.fdopen(fd, "rb") as fh:
            st = os.fstat(fh.fileno())          # the file opened, not one swapped in after the check
            if not stat.S_ISREG(st.st_mode):
                raise refuse(kind(st.st_mode))
            raw = fh.read(CONFIG_MAX_BYTES + 1)
            output.reading(fh.fileno())         # an output folder holding it keeps it (even with --force)
    except FileNotFoundError:
        raise refuse("no such file") from None
    except OSError as exc:
        raise refuse(str(exc.strerror or exc)) from None
    if len(raw) > CONFIG_MAX_BYTES:
        raise too_big(len(raw))
    return raw


def read_config_text(path: str | Path) -> str:
    """The text of config file ``path``, read as ``load_config`` reads it (a regular file of at most
    ``CONFIG_MAX_BYTES``, UTF-8)."""
    p = Path(path)
    try:
        return _read_config_file(p).decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError("--config", f"{p}: not UTF-8 text") from None


def parse_toml(text: str, p: Path) -> dict[str, Any]:
    """The raw tables of config text read from ``p`` (named in the messages)."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("--config", f"{p}: TOML syntax error: {exc}") from None
    except RecursionError:   # tomllib parses nested arrays and inline tables recursively
        raise ConfigError("--config", f"{p}: TOML nesting too deep (arrays or inline tables)") from None
    except ValueError as exc:   # e.g. an integer of more than sys.get_int_max_str_digits() digits
        raise ConfigError("--config", f"{p}: TOML value out of range: {exc}") from None


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_real(name: str, x: float) -> float:
    """A real setting (or numeric argument) must be finite and 0 or of a magnitude in [REAL_MIN, REAL_MAX]."""
    if not math.isfinite(x):
        raise ConfigError(name, f"must be finite, got {x}")
    if abs(x) > REAL_MAX or 0.0 < abs(x) < REAL_MIN:
        raise ConfigError(name, f"{x:g} is out of range: a value is 0 or of magnitude {REAL_MIN:g} to {REAL_MAX:g} "
                                "(so every constant derived from it is finite in float32)")
    return x


def _as_float(name: str, v: Any) -> float:
    if not _is_number(v):
        raise ConfigError(name, f"expected a number, got {type(v).__name__} {shown(v)}")
    try:
        x = float(v)
    except OverflowError:   # an integer beyond float64
        raise ConfigError(name, f"{shown(v)} is out of range: a value is 0 or of magnitude {REAL_MIN:g} to "
                                f"{REAL_MAX:g}") from None
    return check_real(name, x)


def _as_int(name: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(name, f"expected an integer, got {type(v).__name__} {shown(v)}")
    if abs(v) > INT_MAX:
        raise ConfigError(name, f"{shown(v)} is out of range (at most {INT_MAX}, 64 bits)")
    return v


def _as_bool(name: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(name, f"expected true or false, got {type(v).__name__} {shown(v)}")
    return v


def _optional_int(cls: type, key: str) -> bool:
    """Whether field ``key`` of ``cls`` is ``int | None`` (an integer setting whose default is None)."""
    try:
        hint = typing.get_type_hints(cls).get(key)
    except (NameError, TypeError):
        return False
    return set(typing.get_args(hint)) == {int, type(None)}


def _as_str(name: str, v: Any) -> str:
    if not isinstance(v, str):
        raise ConfigError(name, f"expected a string, got {type(v).__name__} {shown(v)}")
    return v


def _as_range(name: str, v: Any) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise ConfigError(name, f"expected [min, max], got {shown(v)}")
    lo, hi = _as_float(name, v[0]), _as_float(name, v[1])
    if not lo < hi:
        raise ConfigError(name, f"min must be below max, got [{lo}, {hi}]")
    return (lo, hi)


def _as_names(name: str, v: Any) -> tuple[str, ...]:
    """A list of names (e.g. [identify] free): strings, each once."""
    if not isinstance(v, list):
        raise ConfigError(name, f"expected a list of names, got {type(v).__name__} {shown(v)}")
    names = tuple(_as_str(name, x) for x in v)
    for i, x in enumerate(names):
        if x in names[:i]:
            raise ConfigError(name, f"{shown(x)} is listed twice")
    return names


def did_you_mean(word: str, known) -> str:
    """``; did you mean 'x'?`` for the known name closest to a misspelt ``word`` (empty if none is close)."""
    close = difflib.get_close_matches(word, list(known), n=1) if len(word) <= 100 else []
    return f"; did you mean {close[0]!r}?" if close else ""


def convert_section(section: str, cls: type, table: Any) -> Any:
    if not isinstance(table, dict):
        raise ConfigError(section, f"expected a table [{section}], got {type(table).__name__}")
    known = {f.name: f for f in fields(cls)}
    for key in table:
        if key not in known:
            raise ConfigError(f"{section}.{key}", f"unknown key{did_you_mean(key, known)} (known: {', '.join(known)})")
    values: dict[str, Any] = {}
    for key, raw in table.items():
        name = f"{section}.{key}"
        default = known[key].default
        if isinstance(default, tuple) and default and isinstance(default[0], str):
            values[key] = _as_names(name, raw)
        elif isinstance(default, tuple):
            values[key] = _as_range(name, raw)
        elif isinstance(default, str):
            values[key] = _as_str(name, raw)
        elif isinstance(default, bool):
            values[key] = _as_bool(name, raw)
        elif (isinstance(default, int) and not isinstance(default, float)) or _optional_int(cls, key):
            values[key] = _as_int(name, raw)
        else:
            values[key] = _as_float(name, raw)
    return cls(**values)


def plant_key_kinds() -> dict[str, str]:
    """Each [plant] key with its kind: "real" (sampleable), "integer" or "other"."""
    try:
        hints = typing.get_type_hints(PlantConfig)
    except (NameError, TypeError):  # an annotation that does not evaluate: fall back to the defaults
        hints = {}
    kinds = {}
    for f in fields(PlantConfig):
        hint = hints.get(f.name, type(f.default))
        args = set(typing.get_args(hint)) if isinstance(hint, types.UnionType) or \
            typing.get_origin(hint) is typing.Union else {hint}
        if hint is bool or bool in args:
            kinds[f.name] = "other"
        elif float in args and args <= {float, int, type(None)}:
            kinds[f.name] = "real"
        elif int in args and args <= {int, type(None)}:
            kinds[f.name] = "integer"
        else:
            kinds[f.name] = "other"
    return kinds


def parse_uncertainty(table: Any) -> UncertaintyConfig:
    if not isinstance(table, dict):
        raise ConfigError("uncertainty", f"expected a table [uncertainty], got {type(table).__name__}")
    kinds = plant_key_kinds()
    real = ", ".join(k for k, v in kinds.items() if v == "real")
    ranges = []
    for key, raw in table.items():
        name = f"uncertainty.{key}"
        if key not in kinds:
            raise ConfigError(name, f"not a [plant] key (sampleable: {real})")
        if kinds[key] == "integer":
            raise ConfigError(name, f"plant.{key} is an integer setting and cannot be sampled (sampleable: {real})")
        if kinds[key] != "real":
            raise ConfigError(name, f"plant.{key} is not numeric and cannot be sampled (sampleable: {real})")
        if not isinstance(raw, list) or len(raw) != 2:
            raise ConfigError(name, f"expected [low, high], got {raw!r}")
        lo, hi = _as_float(name, raw[0]), _as_float(name, raw[1])
        if lo > hi:
            raise ConfigError(name, f"low must not exceed high, got [{lo}, {hi}]")
        ranges.append((key, lo, hi))
    return UncertaintyConfig(tuple(ranges))

