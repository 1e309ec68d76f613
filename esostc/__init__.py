"""esostc: symbolic ESO-STC controller -> discretised law -> verified embedded C.

The public API (``load_config``, ``generate``, ``verify``, ``simulate``, ``render``) is defined
in ``esostc.api``. It is resolved here on first use, so that the command line
(``esostc --version``, ``--help``) does not import the generator and the simulator.
``PAPER_CONFIG`` is the path of the shipped example config examples/paper.toml
(``codegen.resources.example_config("paper")``, looked up on first use).
"""
from __future__ import annotations

import importlib

from codegen import __version__

__all__ = ["PAPER_CONFIG", "__version__", "generate", "load_config", "render", "run_robust", "simulate", "verify"]
_API = {"generate", "load_config", "render", "run_robust", "simulate", "verify"}


def __getattr__(name: str):
    if name in _API:
        return getattr(importlib.import_module("esostc.api"), name)
    if name == "PAPER_CONFIG":   # the paper's controller and plant, as shipped (examples/paper.toml)
        return importlib.import_module("codegen.resources").example_config("paper")
    raise AttributeError(f"module 'esostc' has no attribute {name!r}")
