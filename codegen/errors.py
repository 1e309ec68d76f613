"""The one error hierarchy of esostc.

Every stage raises a subclass of ``EsostcError``; the command layer (``esostc.cli``) maps the
classes to exit codes in one place. Errors that are the user's to fix (a config value, an
argument, an output path) carry the field they concern, so they print as one line
``field: reason``.
"""
from __future__ import annotations

import re

SHOWN_MAX = 60        # characters of one value echoed from the input (``shown``)
WORD_MAX = 300        # characters of any one word of a message (a path, a value not passed through shown)
MESSAGE_MAX = 1000    # characters of a whole message

_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029]")   # what would break the line
_LONG_WORD = re.compile(r"\S{%d,}" % (WORD_MAX + 1))


def clip(text: str, limit: int = SHOWN_MAX) -> str:
    """``text`` on one line (control characters escaped), cut to ``limit`` characters with an ellipsis."""
    text = _CONTROL.sub(lambda m: repr(m.group())[1:-1], str(text))
    return text if len(text) <= limit else text[:limit - 3] + "..."


def shown(value: object) -> str:
    """A value as an error message shows it: its repr, one line, at most ``SHOWN_MAX`` characters."""
    try:
        text = repr(value)
    except (RecursionError, ValueError):   # a deeply nested list; an int too long for repr
        text = f"<{type(value).__name__}>"
    return clip(text)


def _middle_cut(word: str) -> str:
    keep = (WORD_MAX - 3) // 2
    return word[:keep] + "..." + word[-keep:]


def one_line(message: str) -> str:
    """What every message of bad input passes through (ConfigError, OutputError, UsageError): one
    line (control characters escaped), a word longer than ``WORD_MAX`` cut in its middle (a path
    keeps its start and its file name), the whole cut to ``MESSAGE_MAX``.  Values echoed from the
    input go through ``shown`` first, which cuts them to ``SHOWN_MAX``.  (A tool's error, e.g. a
    compiler's diagnostics in a BuildError, keeps its lines.)"""
    text = _CONTROL.sub(lambda m: repr(m.group())[1:-1], str(message))
    return clip(_LONG_WORD.sub(lambda m: _middle_cut(m.group()), text), MESSAGE_MAX)


class EsostcError(Exception):
    """Base of every error esostc reports without a traceback."""


class _FieldError(EsostcError):
    def __init__(self, field_name: str, reason: str):
        field_name, reason = clip(field_name, SHOWN_MAX - 1), one_line(reason)
        super().__init__(f"{field_name}: {reason}")
        self.field = field_name
        self.reason = reason


class ConfigError(_FieldError):
    """A configuration value is missing, malformed or unsafe (exit 2)."""


class UsageError(EsostcError):
    """A command-line argument is malformed or out of range (exit 2); the message starts with the
    option it concerns (``--duration: ...``)."""

    def __init__(self, message: str):
        super().__init__(one_line(message))


class OutputError(_FieldError):
    """The output location cannot be (over)written safely (exit 2)."""


class MissingPackageError(EsostcError):
    """A Python package the command needs (e.g. matplotlib for figures) is not installed (exit 2:
    the machine is not set up, as for a missing cppcheck)."""


class BuildError(EsostcError):
    """A compiler, linker or build tool is missing or refused the code (exit 1)."""


class CrossBuildError(BuildError):
    """The cross compiler is missing or refused the code (exit 1)."""


class EmulateError(EsostcError):
    """The instruction-set emulation of a target build failed (exit 1)."""


class MisraError(EsostcError):
    """cppcheck is missing or did not run to completion (exit 1)."""


class PilError(EsostcError):
    """A processor-in-the-loop session failed; ``run`` keeps the samples received so far (exit 1)."""

    def __init__(self, message: str, run: object = None):
        super().__init__(message)
        self.run = run


class ClusterError(EsostcError):
    """The Dask cluster of a study failed while it ran (every worker lost, a task that kills its
    workers); ``result`` keeps what finished (exit 1)."""

    def __init__(self, message: str, result: object = None):
        super().__init__(one_line(message))
        self.result = result


class DivergedError(EsostcError):
    """The simulated plant went non-finite during a run (exit 1: a result, not bad input)."""

    def __init__(self, message: str):
        super().__init__(one_line(message))
