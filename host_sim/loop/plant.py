"""Pure-Python model of the pneumatic muscle actuator plant (host simulation only).

Plant (paper.md, eq. 1-2; SI units, pressure in bar)::

    m x'' + b(P, dir) x' + (k0 + k1 P) x = f0 + f1 P - m g,      m = mass + load
    b = b0i + b1i P  while inflating  (x' >= 0)
    b = b0d + b1d P  while deflating  (x' <  0)

Valve. The command is a zero-order-hold signal, ``u(t) = u[k]`` on ``[kT, (k+1)T)``, seen by the
valve through the transport delay ``D = cfg.delay`` (not rounded to ``T``) and the clamp:
``c(t) = clamp(u(t - D), p_min, p_max)``, with ``u(t) = p_init`` (the clamped pressure of the last
:meth:`PmaPlant.reset`) for ``t < 0``. With ``D = nd T + s_sw`` (``0 <= s_sw < T``) the target in
period ``k`` is ``clamp(u[k-nd-1])`` on ``[0, s_sw)`` and ``clamp(u[k-nd])`` on ``[s_sw, T)``: at
most one switch per period. A delay within ``1e-9 T`` of a whole number of periods is that whole
number (no switch). The plant keeps the last ``DELAY_HISTORY`` commands, so ``nd <=
DELAY_HISTORY - 2`` (the constructor refuses more).

The pressure follows the target with the lag ``valve_tau`` and the slew limit ``R =
valve_rate`` (0: none): ``P' = clamp((c - P) / valve_tau, -R, R)``, solved exactly on each piece
of constant target ``c`` from ``P0`` (``e = c - P0``, ``sg = sign(e)``, ``s`` = time into the
piece):

* ``R = 0``, ``valve_tau > 0``: ``P = c + (P0 - c) exp(-s / valve_tau)`` (the plain lag);
* ``R = 0``, ``valve_tau = 0``: ``P = c`` (ideal valve, jumps to each new target);
* ``R > 0``, ``valve_tau > 0``, ``|e| > R valve_tau``: the ramp ``P = P0 + sg R s`` while
  ``s < s1 = (|e| - R valve_tau) / R``, then ``P = c - sg R valve_tau exp(-(s - s1) / valve_tau)``
  (continuous slope at ``s1``); ``|e| <= R valve_tau``: the plain lag (never faster than ``R``);
* ``R > 0``, ``valve_tau = 0``: the ramp while ``s < s1 = |e| / R``, then ``P = c``.

Across a target switch the pressure is continuous (the next piece starts from ``P(s_sw)``),
except for the ideal valve. With ``R > 0``, ``|P(t2) - P(t1)| <= R |t2 - t1|``.

Integration: classical RK4 with ``cfg.substeps`` equal steps per control period. At each RK
stage the pressure is the exact valve pressure at the stage time, and the damping branch is
chosen from the sign of that stage's velocity (so the inflate/deflate switch is evaluated per
stage). The RK4 step that contains a target switch is split at the switch into two RK4 steps;
a switch on a step boundary splits nothing.

Sensor: span ``[sensor_min, sensor_min + sensor_range]``, ``q = sensor_range / 2**bits``,
``counts = clamp(floor((x - sensor_min) / q + 0.5), 0, 2**bits - 1)``;
``y = (sensor_min + counts * q) + sensor_bias + sensor_noise * n`` with ``n ~ N(0, 1)`` drawn
(only when ``sensor_noise > 0``) from :class:`SplitMix64` - splitmix64 -> uniform in (0, 1] ->
Box-Muller (cosine branch, two uniforms per normal).

This module and ``host_sim/loop/csrc/pma_plant.c`` implement the same algorithm with the same
floating-point operation order and the same libm calls (``math``, not numpy), so on one host
the two agree bit for bit when the C is built without FP contraction (``-ffp-contract=off``).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from codegen.config import PlantConfig
from host_sim.toolchain.cdef import marked_cdef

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
    "DELAY_HISTORY",
    "delay_split",
]

CSRC_DIR = Path(__file__).resolve().parent / "csrc"
C_HEADER = CSRC_DIR / "pma_plant.h"
C_SOURCE = CSRC_DIR / "pma_plant.c"

_MASK64 = 0xFFFFFFFFFFFFFFFF
_TWO_PI = 6.283185307179586  # == 2 * math.pi, the same literal as PMA_TWO_PI in the C
_TWO_M53 = 1.0 / 9007199254740992.0  # 2**-53
DELAY_HISTORY = PlantConfig.DELAY_HISTORY  # commands kept (== PMA_PLANT_HISTORY, pma_plant_t.u_hist)
_DELAY_SNAP = 1e-9  # periods (PMA_DELAY_SNAP)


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
        "valve_rate": float(cfg.valve_rate),
        "delay": float(cfg.delay),
        "p_min": float(cfg.p_min),
        "p_max": float(cfg.p_max),
        "sensor_min": float(cfg.sensor_min),
        "sensor_range": float(cfg.sensor_range),
        "sensor_bits": int(cfg.sensor_bits),
        "sensor_noise": float(cfg.sensor_noise),
        "sensor_bias": float(cfg.sensor_bias),
        "seed": int(cfg.seed) & _MASK64,
        "substeps": int(cfg.substeps),
    }


def delay_split(delay: float, dt: float) -> tuple[int, float]:
    """``(nd, s_sw)``: the delay as ``nd`` whole periods plus the switch instant ``s_sw`` in
    ``[0, dt)`` (0: no switch); within ``1e-9`` periods of a whole number it is that number.
    Zero, negative or NaN delays are 0; raises ValueError above ``DELAY_HISTORY - 2`` periods
    (the C cuts such a delay to that many periods)."""
    r = float(delay) / float(dt)
    if not r > 0.0:
        return 0, 0.0
    if r > float(DELAY_HISTORY - 2):
        raise ValueError(f"delay {delay} s is {r:.6g} periods of {dt} s; at most {DELAY_HISTORY - 2} are kept")
    whole = float(math.floor(r + 0.5))
    if abs(r - whole) <= _DELAY_SNAP:
        return int(whole), 0.0
    whole = float(math.floor(r))
    return int(whole), float(delay) - whole * float(dt)


def c_x0(x0: float | None) -> float:
    """The ``x0`` argument of ``pma_plant_init``: NaN selects the static equilibrium."""
    return math.nan if x0 is None else float(x0)


def c_cdef() -> str:
    """The declarations of ``pma_plant.h`` between its CDEF markers, for ``FFI.cdef()``."""
    return marked_cdef(C_HEADER)


class PmaPlant:
    """PMA plant advanced one control period at a time (see the module docstring).

    ``step(u)`` holds the command ``u`` (bar) for one period ``dt`` and integrates with RK4,
    ``cfg.substeps`` steps per period, the valve (delay, lag, slew limit) solved exactly and the velocity-sign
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
        self._delay_n, self._delay_s = delay_split(cfg.delay, self.dt)
        two_n = 2 * self._n
        # period times of the half-substep nodes j = 0..2n (the C computes them on the fly)
        self._node = [self.dt if j == two_n else self.dt * float(j) / float(two_n) for j in range(two_n + 1)]
        self.rng = SplitMix64(cfg.seed)
        self._x = 0.0
        self._xdot = 0.0
        self._p = 0.0
        self._hist = [0.0] * DELAY_HISTORY
        self._head = 0
        self.reset(cfg.x0, 0.0)

    # -- state ---------------------------------------------------------------------------
    def reset(self, x0: float | None = None, p0: float = 0.0) -> None:
        """At rest with pressure clamp(p0, p_min, p_max), at ``x0`` or (None) at the static
        equilibrium of that pressure; reseeds the noise generator with ``cfg.seed`` and fills the
        command history with that pressure (the valve input before the first command)."""
        p = self._clamp(float(p0))
        self._p = p
        self._hist = [p] * DELAY_HISTORY
        self._head = 0
        self._x = static_equilibrium(self.cfg, p) if x0 is None else float(x0)
        self._xdot = 0.0
        self.rng = SplitMix64(self.cfg.seed)

    def set_state(self, x: float, xdot: float, pressure: float) -> None:
        """Overwrite position, velocity and pressure (not clamped); the generator and the
        command history are kept."""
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

    # Valve pieces: (mode, t0, p0, c, sg, s1), see the module docstring; mode 0 ideal, 1 lag,
    # 2 ramp then lag, 3 ramp then hold (SEG_IDEAL .. SEG_RAMP in the C).
    def _seg(self, t0: float, p0: float, c: float) -> tuple:
        rate = self.cfg.valve_rate
        tau = self.cfg.valve_tau
        e = c - p0
        ae = abs(e)
        sg = -1.0 if e < 0.0 else 1.0
        s1 = 0.0
        if rate > 0.0:
            if tau > 0.0:
                if ae > rate * tau:
                    mode = 2
                    s1 = (ae - rate * tau) / rate
                else:
                    mode = 1
            else:
                mode = 3
                s1 = ae / rate
        else:
            mode = 1 if tau > 0.0 else 0
        return (mode, t0, p0, c, sg, s1)

    @staticmethod
    def _seg_initial(seg: tuple) -> float:
        return seg[3] if seg[0] == 0 else seg[2]

    def _seg_pressure(self, seg: tuple, t: float) -> float:
        """Exact valve pressure at period time ``t`` on the piece ``seg``."""
        mode, t0, p0, c, sg, s1 = seg
        if mode == 0:
            return c
        s = t - t0
        tau = self.cfg.valve_tau
        if mode == 1:
            return c + (p0 - c) * math.exp(-s / tau)
        rate = self.cfg.valve_rate
        if s < s1:
            return p0 + sg * (rate * s)
        if mode == 2:
            return c - sg * (rate * tau) * math.exp(-(s - s1) / tau)
        return c

    def _rk4(self, x: float, v: float, h: float, pa: float, pb: float, pe: float) -> tuple[float, float]:
        acc = self.acceleration
        hh = 0.5 * h
        h6 = h / 6.0
        k1x = v
        k1v = acc(x, v, pa)
        k2x = v + hh * k1v
        k2v = acc(x + hh * k1x, k2x, pb)
        k3x = v + hh * k2v
        k3v = acc(x + hh * k2x, k3x, pb)
        k4x = v + h * k3v
        k4v = acc(x + h * k3x, k4x, pe)
        return (x + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
                v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v))

    def step(self, u_cmd: float) -> None:
        """Advance one control period with ``u_cmd`` (bar) held constant (the valve sees it
        after ``cfg.delay``)."""
        n = self._n
        h = self.dt / float(n)
        node = self._node
        hist = self._hist
        length = DELAY_HISTORY
        s_sw = self._delay_s
        pending = s_sw > 0.0
        self._head = (self._head + 1) % length
        hist[self._head] = self._clamp(float(u_cmd))
        c_b = hist[(self._head + length - self._delay_n) % length]
        c_a = hist[(self._head + length - self._delay_n - 1) % length] if pending else c_b
        seg_p = self._seg_pressure
        rk4 = self._rk4
        x = self._x
        v = self._xdot
        seg = self._seg(0.0, self._p, c_a)
        pa = self._seg_initial(seg)
        pe = pa
        for i in range(n):
            t0 = node[2 * i]
            t1 = node[2 * i + 2]
            if pending and s_sw <= t0:  # the switch falls on this step's start
                seg = self._seg(s_sw, pa, c_b)
                pa = self._seg_initial(seg)
                pending = False
            if pending and s_sw < t1:  # split this step at the switch
                ha = s_sw - t0
                hb = t1 - s_sw
                pb = seg_p(seg, t0 + 0.5 * ha)
                pe = seg_p(seg, s_sw)
                x, v = rk4(x, v, ha, pa, pb, pe)
                seg = self._seg(s_sw, pe, c_b)
                pa = self._seg_initial(seg)
                pb = seg_p(seg, s_sw + 0.5 * hb)
                pe = seg_p(seg, t1)
                x, v = rk4(x, v, hb, pa, pb, pe)
                pending = False
            else:
                pb = seg_p(seg, node[2 * i + 1])
                pe = seg_p(seg, t1)
                x, v = rk4(x, v, h, pa, pb, pe)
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
        """ADC counts of position ``x`` (default: the current position) on the span
        ``[sensor_min, sensor_min + sensor_range]``; no bias, no noise."""
        if x is None:
            x = self._x
        z = (x - self.cfg.sensor_min) / self._q
        r = math.floor(z + 0.5) if math.isfinite(z) else (math.inf if z > 0 else 0.0)
        if not r >= 0.0:
            r = 0.0
        if r > self._max_count:
            r = self._max_count
        return int(r)

    def measure(self) -> float:
        """One measurement: quantised position + bias + noise (advances the generator)."""
        y = (self.cfg.sensor_min + float(self.counts()) * self._q) + self.cfg.sensor_bias
        if self.cfg.sensor_noise > 0.0:
            y = y + self.cfg.sensor_noise * self.rng.normal()
        return y
