"""IEEE-754 binary32: the float32 backend of the generator.

One module per floor, each importing only the ones listed before it:

* ``binary32``: the rounding to binary32 and the shortest ``f`` literal
* ``bounds``: the forward error bound of float32 C against the float64 reference
* ``printer``: the law's expressions as float32 C99 (``Float32Printer``)
* ``command_block``: the sliding-mode chain printed as statements, and what the C prints per step
* ``format``: the ``Float32Format`` object the generator and the host side ask (``FLOAT32``)

This package's namespace holds the names the host side and the tests use (``float32.literal``,
``float32.error_bound``, ...).
"""
from __future__ import annotations

from .binary32 import UNIT_ROUNDOFF, literal, to_float32
from .bounds import error_bound
from .command_block import command_blocks, printed_statements
from .format import FLOAT32, Float32Format
from .printer import Float32Printer, print_expr, print_step

__all__ = ["FLOAT32", "UNIT_ROUNDOFF", "Float32Format", "Float32Printer", "command_blocks", "error_bound", "literal",
           "print_expr", "print_step", "printed_statements", "to_float32"]
