"""The product forms of one term of a sum: each product is formed from 32-bit unsigned partial
products (no 64-bit type, so no library multiply on ARMv6-M); the form is chosen per term from the
precision the term needs, priced by ``FORM_COST`` and ``LITERAL_COST`` (``ops.Term`` lists the forms).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

from .ops import Term, product

FORM_COST = {"zero": 0.0, "shift": 0.3, "mul1": 1.0, "mul2": 2.2, "mul3": 3.5, "mul4": 4.6}
LITERAL_COST = 0.2             # a multiplier above 255 is a literal-pool load (Thumb-1 movs takes 8 bits)


def product_forms(g: float, xlo: int, xhi: int):
    """Ways to form ``g * (x - offset)`` for a raw x in [xlo, xhi] from 32-bit partial products:
    (form, pre, constants, offset, lowest and highest deficit g (x - offset) - product)."""
    out: list[tuple[str, int, tuple[int, ...], int, float, Any]] = [("zero", 0, (0,), xlo, 0.0, g * (xhi - xlo))]
    for a in range(0, (xhi - xlo).bit_length() + 2):
        off = xlo   # one offset per operand: its offset value is formed once for every product
        X = xhi - off
        if X >= 2 ** 32:
            continue
        xr = X >> a
        K = round(g * 2.0 ** a)
        if 0 < K < 2 ** 32:
            d = -(K - g * 2.0 ** a) * xr
            out.append(("shift" if K & (K - 1) == 0 else "mul1", a, (K,), off, min(0.0, d),
                        max(0.0, d) + g * (2 ** a - 1)))
        for j in range(16, 7, -1):          # the finest j with xr * Gl < 2^32 (Gl < 2^j)
            if xr * ((1 << j) - 1) >= 2 ** 32:
                continue
            G = round(g * 2.0 ** (a + j))
            if 0 < G < 2 ** (32 + j):
                d = -(G * 2.0 ** -j - g * 2.0 ** a) * xr
                out.append(("mul2", a, (G >> j, G & ((1 << j) - 1), j), off, min(0.0, d),
                            max(0.0, d) + g * (2 ** a - 1) + 1.0))
            break
    w = max(0, math.frexp(g)[1])
    X = xhi - xlo
    if w <= 16 and X < 2 ** 32:
        z = 32 - w
        G = round(g * 2.0 ** z)
        if 0 < G < 2 ** 32:
            d = -(G * 2.0 ** -z - g) * X
            gl = G & 0xFFFF
            out.append(("mul3", w, (G >> 16, gl), xlo, min(0.0, d),
                        max(0.0, d) + gl * min(X, 65535) * 2.0 ** -z + 2.0))
            if w > 0:      # the fourth partial product: the low halves
                out.append(("mul4", w, (G >> 16, gl), xlo, min(0.0, d), max(0.0, d) + 3.0))
    return out


def choose_product(coef: float, x: str, gamma: float, xlo: int, xhi: int, tol: float) -> Term:
    """The cheapest product form within ``tol`` accumulator units (the most precise where none is)."""
    g = abs(gamma)
    cands = [(FORM_COST[f] + LITERAL_COST * sum(1 for c in k[:2] if c > 255), (hi - lo) / 2.0, f, a, k, off, lo, hi)
             for f, a, k, off, lo, hi in product_forms(g, xlo, xhi)]
    ok = [c for c in cands if c[1] <= tol]
    best = min(ok, key=lambda c: (c[0], c[1])) if ok else min(cands, key=lambda c: (c[1], c[0]))
    _, err, form, a, k, off, lo, hi = best
    t = Term(coef, (x,), form, a, k, off, 1 if gamma > 0 else -1, err, (lo + hi) / 2.0, xhi - xlo)
    if xlo <= 0 <= xhi:
        # centred on the deficit at x = 0, so a sum of zeros is exactly zero (an equilibrium stays
        # one, sgn(0) stays 0): at most the deficit's whole spread instead of half of it
        d0 = g * (0 - off) - product(t, 0)
        t = dataclasses.replace(t, center=d0, err=max(d0 - lo, hi - d0))
    return t
