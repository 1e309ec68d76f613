"""Pure-Python model of the pneumatic muscle actuator plant (host simulation only).

Plant (paper.md, eq. 1-2; SI units, pressure in bar)::

    m x'' + b(P, dir) x' + (k0 + k1 P) x = f0 + f1 P - m g,      m = mass + load
    b = b0i + b1i P  while inflating  (x' >= 0)
    b = b0d + b1d P  while deflating  (x' <  0)

Valve: ``P' = (clamp(u_cmd, p_min, p_max) - P) / valve_tau``. The command is held over a
control period (zero-order hold), so inside a period the pressure is the exact lag solution
``P(s) = Pc + (P(0) - Pc) exp(-s / valve_tau)``; ``valve_tau <= 0`` is an ideal valve
(``P = Pc`` over the whole period).

Integration: classical RK4 with ``cfg.substeps`` equal steps per control period. At each RK
stage the pressure is the exact lag value at the stage time, and the damping branch is chosen
from the sign of that stage's velocity (so the inflate/deflate switch is evaluated per stage).

Sensor: ``counts = clamp(floor(x / q + 0.5), 0, 2**bits - 1)``, ``q = sensor_range / 2**bits``;
``y = counts * q + sensor_bias + sensor_noise * n`` with ``n ~ N(0, 1)`` drawn (only when
``sensor_noise > 0``) from :class:`SplitMix64` - splitmix64 -> uniform in (0, 1] -> Box-Muller
(cosine branch, two uniforms per normal).

This module and ``host_sim/csrc/pma_plant.c`` implement the same algorithm with the same
floating-point operation order and the same libm calls (``math``, not numpy), so on one host
the two agree bit for bit when the C is built without FP contraction (``-ffp-contract=off``).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from codegen.config import PlantConfig

__all__ = [
    "PmaPlant",
    "SplitMix64",
    "static_equilibrium",
    "params_to_c",
    "CSRC_DIR",
    "C_HEADER",
    "C_SOURCE",
    "c_cdef",
    "c_x0",
]

CSRC_DIR = Path(__file__).resolve().parent / "csrc"
C_HEADER = CSRC_DIR / "pma_plant.h"
C_SOURCE = CSRC_DIR / "pma_plant.c"

_MASK64 = 0xFFFFFFFFFFFFFFFF
_TWO_PI = 6.283185307179586  # == 2 * math.pi, the same literal as PMA_TWO_PI in the C
_TWO_M53 = 1.0 / 9007199254740992.0  # 2**-53


class SplitMix64:
    """splitmix64 generator with the uniform and normal draws of ``pma_plant.c``."""

    def __init__(self, seed: int):
        self.state = int(seed) & _MASK64

    def next_u64(self) -> int:
        self.state = (self.state + 0x9E3779B97F4A7C15) & _MASK64
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
        return z ^ (z >> 31)

    def uniform(self) -> float:
        """Uniform in (0, 1]: ((z >> 11) + 1) * 2**-53."""
        return float((self.next_u64() >> 11) + 1) * _TWO_M53

    def normal(self) -> float:
        """Standard normal, Box-Muller cosine branch: sqrt(-2 log u1) cos(2 pi u2)."""
        u1 = self.uniform()
        u2 = self.uniform()
        return math.sqrt(-2.0 * math.log(u1)) * math.cos(_TWO_PI * u2)


def static_equilibrium(cfg: PlantConfig, pressure: float) -> float:
    """Rest position at constant pressure: (f0 + f1 P - m g) / (k0 + k1 P), m = mass + load."""
    m = cfg.mass + cfg.load
    mg = m * cfg.gravity
    return ((cfg.f0 + cfg.f1 * pressure) - mg) / (cfg.k0 + cfg.k1 * pressure)


def params_to_c(cfg: PlantConfig) -> dict[str, Any]:
    """Field values of ``pma_plant_params_t`` for ``cfg``.

    Usable directly with cffi: ``ffi.new("pma_plant_params_t *", params_to_c(cfg))``.
    ``x0`` is not a parameter of the C struct: pass ``c_x0(cfg.x0)`` (NaN for None) to
    ``pma_plant_init``.
    """
    return {
        "mass": float(cfg.mass),
        "load": float(cfg.load),
        "f0": float(cfg.f0),
        "f1": float(cfg.f1),
        "k0": float(cfg.k0),
        "k1": float(cfg.k1),
        "b0i": float(cfg.b0i),
        "b1i": float(cfg.b1i),
        "b0d": float(cfg.b0d),
        "b1d": float(cfg.b1d),
        "gravity": float(cfg.gravity),
        "valve_tau": float(cfg.valve_tau),
        "p_min": float(cfg.p_min),
        "p_max": float(cfg.p_max),
        "sensor_range": float(cfg.sensor_range),
        "sensor_bits": int(cfg.sensor_bits),
        "sensor_noise": float(cfg.sensor_noise),
        "sensor_bias": float(cfg.sensor_bias),
        "seed": int(cfg.seed) & _MASK64,
        "substeps": int(cfg.substeps),
    }


def c_x0(x0: float | None) -> float:
    """The ``x0`` argument of ``pma_plant_init``: NaN selects the static equilibrium."""
    return math.nan if x0 is None else float(x0)


def c_cdef() -> str:
    """The declarations of ``pma_plant.h`` between its CDEF markers, for ``FFI.cdef()``."""
    text = C_HEADER.read_text(encoding="utf-8")
    begin = text.index("/* CDEF-BEGIN */") + len("/* CDEF-BEGIN */")
    end = text.index("/* CDEF-END */")
    return text[begin:end]


class PmaPlant:
    """PMA plant advanced one control period at a time (see the module docstring).

    ``step(u)`` holds the command ``u`` (bar) for one period ``dt`` and integrates with RK4,
    ``cfg.substeps`` steps per period, the valve lag solved exactly and the velocity-sign
    damping switch evaluated at every RK stage. ``measure()`` returns one sensor sample.
    """

    def __init__(self, cfg: PlantConfig, dt: float):
        if not dt > 0.0:
            raise ValueError(f"dt must be positive, got {dt}")
        if cfg.substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {cfg.substeps}")
        if not 1 <= cfg.sensor_bits <= 32:
            raise ValueError(f"sensor_bits must be in 1..32, got {cfg.sensor_bits}")
        self.cfg = cfg
        self.dt = float(dt)
        self._n = int(cfg.substeps)
        self._m = cfg.mass + cfg.load
        self._mg = self._m * cfg.gravity
        self._q = cfg.sensor_range / math.ldexp(1.0, cfg.sensor_bits)
        self._max_count = math.ldexp(1.0, cfg.sensor_bits) - 1.0
        self._ideal = not (cfg.valve_tau > 0.0)
        # Lag decay factors exp(-s_j / tau) at the half-substep nodes s_j = dt j / (2 n),
        # j = 1..2n (the C computes the same expressions on the fly).
        if self._ideal:
            self._decay: list[float] = []
        else:
            two_n = 2 * self._n
            self._decay = [
                math.exp(-(self.dt if j == two_n else self.dt * float(j) / float(two_n)) / cfg.valve_tau)
                for j in range(two_n + 1)
            ]
        self.rng = SplitMix64(cfg.seed)
        self._x = 0.0
        self._xdot = 0.0
        self._p = 0.0
        self.reset(cfg.x0, 0.0)

    # -- state ---------------------------------------------------------------------------
    def reset(self, x0: float | None = None, p0: float = 0.0) -> None:
        """At rest with pressure clamp(p0, p_min, p_max), at ``x0`` or (None) at the static
        equilibrium of that pressure; reseeds the noise generator with ``cfg.seed``."""
        p = self._clamp(float(p0))
        self._p = p
        self._x = static_equilibrium(self.cfg, p) if x0 is None else float(x0)
        self._xdot = 0.0
        self.rng = SplitMix64(self.cfg.seed)

    def set_state(self, x: float, xdot: float, pressure: float) -> None:
        """Overwrite position, velocity and pressure (not clamped); the generator is kept."""
        self._x = float(x)
        self._xdot = float(xdot)
        self._p = float(pressure)

    @property
    def x(self) -> float:
        return self._x

    @property
    def xdot(self) -> float:
        return self._xdot

    @property
    def pressure(self) -> float:
        return self._p

    static_equilibrium = staticmethod(static_equilibrium)

    # -- dynamics ------------------------------------------------------------------------
    def _clamp(self, u: float) -> float:
        if u < self.cfg.p_min:
            u = self.cfg.p_min
        if u > self.cfg.p_max:
            u = self.cfg.p_max
        return u

    def acceleration(self, x: float, v: float, p: float) -> float:
        """x'' at position x, velocity v (selects the damping branch) and pressure p."""
        c = self.cfg
        b = (c.b0i + c.b1i * p) if v >= 0.0 else (c.b0d + c.b1d * p)
        return ((((c.f0 + c.f1 * p) - self._mg) - b * v) - (c.k0 + c.k1 * p) * x) / self._m

    def step(self, u_cmd: float) -> None:
        """Advance one control period with ``u_cmd`` (bar) held constant."""
        n = self._n
        h = self.dt / float(n)
        hh = 0.5 * h
        h6 = h / 6.0
        pc = self._clamp(float(u_cmd))
        p_start = self._p
        ideal = self._ideal
        decay = self._decay
        acc = self.acceleration
        x = self._x
        v = self._xdot
        pa = pc if ideal else p_start
        pb = pa
        pe = pa
        for i in range(n):
            if not ideal:
                pb = pc + (p_start - pc) * decay[2 * i + 1]
                pe = pc + (p_start - pc) * decay[2 * i + 2]
            k1x = v
            k1v = acc(x, v, pa)
            k2x = v + hh * k1v
            k2v = acc(x + hh * k1x, k2x, pb)
            k3x = v + hh * k2v
            k3v = acc(x + hh * k2x, k3x, pb)
            k4x = v + h * k3v
            k4v = acc(x + h * k3x, k4x, pe)
            x = x + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            v = v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            pa = pe
        self._x = x
        self._xdot = v
        self._p = pe

    # -- sensor --------------------------------------------------------------------------
    @property
    def quantum(self) -> float:
        """Sensor resolution, sensor_range / 2**sensor_bits (m)."""
        return self._q

    def counts(self, x: float | None = None) -> int:
        """ADC counts of position ``x`` (default: the current position); no bias, no noise."""
        if x is None:
            x = self._x
        r = math.floor(x / self._q + 0.5) if math.isfinite(x / self._q) else (math.inf if x > 0 else 0.0)
        if not r >= 0.0:
            r = 0.0
        if r > self._max_count:
            r = self._max_count
        return int(r)

    def measure(self) -> float:
        """One measurement: quantised position + bias + noise (advances the generator)."""
        y = float(self.counts()) * self._q + self.cfg.sensor_bias
        if self.cfg.sensor_noise > 0.0:
            y = y + self.cfg.sensor_noise * self.rng.normal()
        return y
