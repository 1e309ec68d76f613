"""Matrix arithmetic of the discretisation in 256-bit binary floating point, rounded once to float64.

Every number the discretisation hands on (Ad, Bd, Cd, Dd, the spectral radius) reaches the
generated C. Computed with numpy/scipy, its last bits would depend on the BLAS, LAPACK and
scipy build the generator ran on (``scipy.linalg.expm``'s Pade approximant, ``solve`` and
``@`` blocking differ between releases), and so would the C. Here each input float64 is taken
exactly, every operation runs at 256 bits (about 77 decimal digits, far past anything float64
can show), and each result is rounded to the nearest float64 once, at the end. The same inputs
give the same float64 bits with any numpy, scipy, sympy or mpmath version and on any machine,
except for a result within 2^-200 of a float64 rounding boundary (none is known; no finite
precision can exclude every tie).

A private mpmath context holds the precision, so nothing here changes mpmath's global state.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mpmath
import numpy as np

PREC_BITS = 256
_ctx = mpmath.MPContext()
_ctx.prec = PREC_BITS

Matrix = Any   # an mpmath matrix of this module's context (mpmath has no type annotations)


def matrix(rows: Sequence[Sequence[float]] | np.ndarray) -> Matrix:
    """An exact copy of a float64 matrix (every float64 is a 256-bit number exactly)."""
    a = np.asarray(rows, dtype=float)
    m = _ctx.matrix(a.shape[0], a.shape[1])
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            m[i, j] = _ctx.mpf(float(a[i, j]))
    return m


def scalar(x: float):
    return _ctx.mpf(float(x))


def eye(n: int) -> Matrix:
    return _ctx.eye(n)


def zeros(n: int, m: int) -> Matrix:
    return _ctx.zeros(n, m)


def expm(m: Matrix) -> Matrix:
    """The matrix exponential, to the context's precision."""
    return _ctx.expm(m)


def solve(a: Matrix, b: Matrix) -> Matrix:
    """a^-1 b (LU with partial pivoting at 256 bits), one column of b at a time."""
    return hstack(*(_ctx.lu_solve(a, column(b, j)) for j in range(b.cols)))


def block(top_left: Matrix, top_right: Matrix, bottom_left: Matrix, bottom_right: Matrix) -> Matrix:
    """[[top_left, top_right], [bottom_left, bottom_right]]."""
    n, m = top_left.rows, top_right.cols
    out = _ctx.zeros(n + bottom_left.rows, top_left.cols + m)
    for part, (r0, c0) in ((top_left, (0, 0)), (top_right, (0, top_left.cols)),
                           (bottom_left, (n, 0)), (bottom_right, (n, top_left.cols))):
        for i in range(part.rows):
            for j in range(part.cols):
                out[r0 + i, c0 + j] = part[i, j]
    return out


def part(m: Matrix, rows: range, cols: range) -> Matrix:
    """The sub-matrix of the given rows and columns."""
    out = _ctx.zeros(len(rows), len(cols))
    for a, i in enumerate(rows):
        for b, j in enumerate(cols):
            out[a, b] = m[i, j]
    return out


def column(m: Matrix, j: int) -> Matrix:
    return part(m, range(m.rows), range(j, j + 1))


def hstack(*cols: Matrix) -> Matrix:
    out = _ctx.zeros(cols[0].rows, sum(c.cols for c in cols))
    at = 0
    for c in cols:
        for i in range(c.rows):
            for j in range(c.cols):
                out[i, at + j] = c[i, j]
        at += c.cols
    return out


def spectral_radius(m: Matrix) -> float:
    """max |eigenvalue|, rounded once (eigenvalues by mpmath's QR iteration at 256 bits)."""
    values = _ctx.eig(m, left=False, right=False)
    return float(max(abs(v) for v in values))


def exp_float64(x: float) -> float:
    """exp(x) correctly rounded to float64 (the platform's libm need not be)."""
    return float(_ctx.exp(_ctx.mpf(float(x))))


def to_float64(m: Matrix) -> np.ndarray:
    """Each entry rounded to the nearest float64 (mpmath's conversion rounds to nearest)."""
    return np.array([[float(m[i, j]) for j in range(m.cols)] for i in range(m.rows)], dtype=float)
