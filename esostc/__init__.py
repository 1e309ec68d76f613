"""esostc: symbolic ESO-STC controller -> discretised law -> verified embedded C.

The public API (``load_config``, ``generate``, ``verify``, ``simulate``, ``render``,
``run_robust``, ``tune_config``, ``check_config``) is defined in ``esostc.api``. It is resolved
here on first use, so that the command line (``esostc --version``, ``--help``) does not import
the generator and the simulator. The error classes (``EsostcError`` and its subclasses
``ConfigError``, ``UsageError``, ``OutputError``, ...) are those of ``codegen.errors``: every
error the API raises is an ``EsostcError``. ``PAPER_CONFIG`` is the path of the shipped example
config examples/paper.toml (``codegen.resources.example_config("paper")``, looked up on first use);
``StudyInterrupted`` the ``KeyboardInterrupt`` a study raises on Ctrl-C, carrying the finished runs.
"""
from __future__ import annotations

import importlib

from codegen import __version__
from codegen import errors as _errors

_API = {"check_config", "experiment", "generate", "identify", "load_config", "render", "run_robust", "simulate",
        "tune_config", "verify"}
# every public error class of codegen.errors (EsostcError and its subclasses)
_ERRORS = sorted(name for name, obj in vars(_errors).items() if not name.startswith("_") and isinstance(obj, type)
                 and issubclass(obj, _errors.EsostcError))
globals().update({name: getattr(_errors, name) for name in _ERRORS})
__all__ = ["PAPER_CONFIG", "StudyInterrupted", "__version__", *sorted(_API), *_ERRORS]


def __getattr__(name: str):
    if name in _API:
        return getattr(importlib.import_module("esostc.api"), name)
    if name == "PAPER_CONFIG":   # the paper's controller and plant, as shipped (examples/paper.toml)
        return importlib.import_module("codegen.resources").example_config("paper")
    if name == "StudyInterrupted":   # a study stopped by Ctrl-C (a KeyboardInterrupt carrying .result)
        return importlib.import_module("host_sim.studies.robust").StudyInterrupted
    raise AttributeError(f"module 'esostc' has no attribute {name!r}")
