"""A counterexample to a box's one-step invariance, found by running the compiled step.

Where Eva's intervals say a state may leave its entry range after one step, that is either the
intervals' over-approximation or the law itself.  ``leaving_states`` tells the two apart for the
states it can: it runs the generated step, built with cffi exactly as emitted, from states and
inputs inside the box (every vertex, then seeded random points) and keeps, per state, the start
whose successor lies furthest outside its range.  A start found is a proof that the box is not an
invariant of the law (the step computed it); none found leaves the question to the intervals.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from host_sim.toolchain.host_module import build_controller

RANDOM_POINTS = 2000
SEED = 25
MAX_VERTICES = 4096       # 12 dimensions; beyond, random points only


@dataclass(frozen=True)
class Witness:
    """A start in the box whose successor leaves it: ``value`` of ``state`` after one step."""

    state: str
    value: float
    limits: tuple[float, float]
    start: dict[str, float]       # the state's members and the inputs, in the C's units (raw for fixed point)

    def __str__(self) -> str:
        return f"{self.state} = {self.value:.6g} from a start in the ranges"


def _inward(lo: float, hi: float, integer: bool) -> tuple[float, float]:
    """The range's ends as the C holds them, rounded inwards (a start is then inside the range)."""
    if integer:
        return float(np.ceil(lo)), float(np.floor(hi))
    a, b = np.float32(lo), np.float32(hi)
    a = a if float(a) >= lo else np.nextafter(a, np.float32(np.inf))     # compared in float64
    b = b if float(b) <= hi else np.nextafter(b, np.float32(-np.inf))
    return float(a), float(b)


def _points(box: dict[str, tuple[float, float]], integer: bool):
    """The box's vertices, then seeded uniform points (integers where the C takes raw values)."""
    names = list(box)
    ends = [_inward(*box[n], integer) for n in names]
    lo = np.array([a for a, _ in ends])
    hi = np.array([b for _, b in ends])
    if 2 ** len(names) <= MAX_VERTICES:
        for corner in itertools.product((0, 1), repeat=len(names)):
            yield dict(zip(names, np.where(np.array(corner) == 1, hi, lo)))
    rng = np.random.default_rng(SEED)
    for _ in range(RANDOM_POINTS):
        p = lo + rng.random(len(names)) * (hi - lo)
        yield dict(zip(names, np.floor(p) if integer else p))


def leaving_states(c_dir: Path, prefix: str, states: dict[str, tuple[float, float]],
                   inputs: dict[str, tuple[float, float]], input_order: list[str], integer: bool,
                   candidates: list[str]) -> dict[str, Witness]:
    """Per state of ``candidates``, the start (states within ``states``, inputs within ``inputs``) whose
    successor lies furthest outside its range, where one does; ``integer``: the C takes raw integers."""
    lib, ffi = (m := build_controller(c_dir, prefix)).lib, m.ffi
    step = getattr(lib, f"{prefix}_step")
    st = ffi.new(f"{prefix}_state_t *")
    cast = int if integer else float
    best: dict[str, tuple[float, Witness]] = {}
    for p in _points({**states, **inputs}, integer):
        for n in states:
            setattr(st, n, cast(p[n]))
        step(st, *(cast(p[n]) for n in input_order))
        for n in candidates:
            v = float(getattr(st, n))
            lo, hi = states[n]
            excess = max(lo - v, v - hi)
            if excess > 0 and (n not in best or excess > best[n][0]):
                best[n] = (excess, Witness(n, v, (lo, hi), {k: float(x) for k, x in p.items()}))
    return {n: w for n, (_, w) in best.items()}
