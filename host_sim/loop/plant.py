"""Pure-Python model of the pneumatic muscle actuator plant (host simulation only).

Plant (the paper's eq. 1-2; SI units, pressure in bar)::

    m x'' + b(P, dir) x' + (k0 + k1 P) x = f0 + f1 P - m g + F_ext - F_c tanh(x' / v_c),   m = mass + load
    b = b0i + b1i P  while inflating  (x' >= 0)
    b = b0d + b1d P  while deflating  (x' <  0)

``F_ext``: an external force held over each period (:meth:`PmaPlant.set_force`, 0 unless set);
``F_c = cfg.friction``: Coulomb friction smoothed over ``v_c = cfg.friction_velocity`` (its slope
``F_c / v_c`` at rest counts as a pole of the step rule below).

Valve. The command is a zero-order-hold signal, ``u(t) = u[k]`` on ``[kT, (k+1)T)``, seen by the
valve through the transport delay ``D = cfg.delay`` (not rounded to ``T``), its gain ``G =
cfg.valve_gain`` (pressure delivered per pressure commanded) and the clamp:
``c(t) = clamp(G u(t - D), p_min, p_max)``, then, with a hysteresis band ``H = cfg.valve_backlash``,
moved only once it leaves the band around the target (``c' = c - H/2`` above ``c' + H/2``, ``c +
H/2`` below ``c' - H/2``, else kept; applied as each command enters the delay line), with ``u(t) =
p_init`` (the clamped pressure of the last :meth:`PmaPlant.reset`) for ``t < 0``. With ``D = nd T +
s_sw`` (``0 <= s_sw < T``) the target in period ``k`` is ``clamp(u[k-nd-1])`` on ``[0, s_sw)`` and
``clamp(u[k-nd])`` on ``[s_sw, T)``: at most one switch per period. A delay within ``1e-9 T`` of a
whole number of periods is that whole number (no switch). The plant keeps the last
``DELAY_HISTORY`` commands, so ``nd <= DELAY_HISTORY - 2`` (the constructor refuses more).

The pressure follows the target with the lag ``valve_tau`` and the slew limit ``R =
valve_rate`` (0: none) while filling, ``valve_rate_exhaust`` while exhausting (None: the same):
``P' = clamp((c - P) / valve_tau, -R, R)``, solved exactly on each piece of constant target ``c``
from ``P0`` (``e = c - P0``, ``sg = sign(e)``, ``s`` = time into the piece):

* ``R = 0``, ``valve_tau > 0``: ``P = c + (P0 - c) exp(-s / valve_tau)`` (the plain lag);
* ``R = 0``, ``valve_tau = 0``: ``P = c`` (ideal valve, jumps to each new target);
* ``R > 0``, ``valve_tau > 0``, ``|e| > R valve_tau``: the ramp ``P = P0 + sg R s`` while
  ``s < s1 = (|e| - R valve_tau) / R``, then ``P = c - sg R valve_tau exp(-(s - s1) / valve_tau)``
  (continuous slope at ``s1``); ``|e| <= R valve_tau``: the plain lag (never faster than ``R``);
* ``R > 0``, ``valve_tau = 0``: the ramp while ``s < s1 = |e| / R``, then ``P = c``.

Across a target switch the pressure is continuous (the next piece starts from ``P(s_sw)``),
except for the ideal valve. With ``R > 0``, ``|P(t2) - P(t1)| <= R |t2 - t1|``.

Integration (the algorithm of ``pma_plant.h``, "Mechanics"): the period is cut at the target
switch and where a slew ramp ends. On a piece of constant pressure (ideal valve, a ramp's hold, a
lag at its target) without friction each damping branch is a linear oscillator with constant coefficients, solved
exactly, and the velocity's zero is solved in closed form, where the other branch takes over. On a
piece of varying pressure (lag, ramp): :func:`auto_steps` equal classical RK4 steps per period
(``min(substeps, max(n0, ceil(4 T / valve_tau), ceil(T max(b / m, sqrt(k / m)))))``, n0 = 3 on a lag
of ten periods or more, else 4), the branch
fixed per step; a step whose velocity reverses is restarted at the zero of its cubic Hermite
interpolant (:func:`hermite_zero`) and finished on the other branch. Against DOP853 with events:
rounding on an ideal valve, below 1e-9 m for a lag of 1 ms and more (9.5e-10 m the worst measured, the
nominal muscle behind a 1 ms lag on 4 steps; 6.6e-10 m on the 3 steps of a lag of ten periods or more;
tests/host/test_plant_accuracy.py).
The stiffness is read through :meth:`PmaPlant.stiffness` (a subclass may change it).

Sensor: span ``[sensor_min, sensor_min + sensor_range]``, ``q = sensor_range / 2**bits``,
``counts = clamp(floor((x - sensor_min) / q + 0.5), 0, 2**bits - 1)``;
``y = (sensor_min + counts * q) + sensor_bias + sensor_noise * n`` with ``n ~ N(0, 1)`` drawn
(only when ``sensor_noise > 0``) from :class:`SplitMix64` - splitmix64 -> uniform in (0, 1] ->
Box-Muller (two uniforms per pair: the cosine branch, then the sine branch at the next draw).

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
    "auto_steps",
    "piece_steps",
    "hermite_zero",
]

CSRC_DIR = Path(__file__).resolve().parent / "csrc"
C_HEADER = CSRC_DIR / "pma_plant.h"
C_SOURCE = CSRC_DIR / "pma_plant.c"

_MASK64 = 0xFFFFFFFFFFFFFFFF
_TWO_PI = 6.283185307179586  # == 2 * math.pi, the same literal as PMA_TWO_PI in the C
_TWO_M53 = 1.0 / 9007199254740992.0  # 2**-53
DELAY_HISTORY = PlantConfig.DELAY_HISTORY  # commands kept (== PMA_PLANT_HISTORY, pma_plant_t.u_hist)
_DELAY_SNAP = 1e-9  # periods (PMA_DELAY_SNAP)
_PI = 3.141592653589793  # == math.pi, PMA_PI in the C
_STEP_SLACK = 1e-9  # steps: a count this close above a whole number is that number (PMA_STEP_SLACK)
AUTO_STEPS = 4  # RK4 steps per period where the pressure varies (PMA_AUTO_STEPS)
LONG_LAG_STEPS = 3  # ... or this many on a lag of LONG_LAG periods or more (PMA_LONG_LAG_STEPS)
LONG_LAG = 10.0  # (PMA_LONG_LAG)
LAG_STEPS_PER_TAU = 4.0  # at least this many per valve time constant (PMA_LAG_STEPS_PER_TAU)
STIFF_STEP = 1.0  # and a step at most this over the fastest pole's rate (PMA_STIFF_STEP)
EVENTS_MAX = 8  # velocity reversals located per constant-pressure piece (PMA_EVENTS_MAX)
HERMITE_ITERATIONS = 6  # Newton steps locating a reversal inside an RK4 step (PMA_HERMITE_ITERATIONS)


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

    def _polar(self) -> tuple[float, float]:
        """Box-Muller's polar form of one draw: (r, a) = (sqrt(-2 log u1), 2 pi u2), u1 drawn first."""
        u1 = self.uniform()
        u2 = self.uniform()
        return math.sqrt(-2.0 * math.log(u1)), _TWO_PI * u2

    def normal(self) -> float:
        """Standard normal, Box-Muller cosine branch: sqrt(-2 log u1) cos(2 pi u2)."""
        r, a = self._polar()
        return r * math.cos(a)

    def normal_pair(self) -> tuple[float, float]:
        """Both Box-Muller branches of one draw: (r cos a, r sin a)."""
        r, a = self._polar()
        return r * math.cos(a), r * math.sin(a)


def static_equilibrium(cfg: PlantConfig, pressure: float) -> float:
    """Rest position at constant pressure: (f0 + f1 P - m g) / (k0 + k1 P), m = mass + load."""
    m = cfg.mass + cfg.load
    mg = m * cfg.gravity
    return ((cfg.f0 + cfg.f1 * pressure) - mg) / (cfg.k0 + cfg.k1 * pressure)


def params_to_c(cfg: PlantConfig, fixed_grid: bool = False) -> dict[str, Any]:
    """Field values of ``pma_plant_params_t`` for ``cfg``.

    Usable directly with cffi: ``ffi.new("pma_plant_params_t *", params_to_c(cfg))``.
    ``x0`` is not a parameter of the C struct: pass ``c_x0(cfg.x0)`` (NaN for None) to
    ``pma_plant_init``. ``fixed_grid``: the C's former integrator (``substeps`` RK4 steps a
    period), only to measure what the present one saves (benchmarks/plant_speed.py); this
    module does not implement it.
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
        "friction": float(cfg.friction),
        "friction_velocity": float(cfg.friction_velocity),
        "valve_gain": float(cfg.valve_gain),
        "valve_tau": float(cfg.valve_tau),
        "valve_rate": float(cfg.valve_rate),
        "valve_rate_exhaust": -1.0 if cfg.valve_rate_exhaust is None else float(cfg.valve_rate_exhaust),
        "valve_backlash": float(cfg.valve_backlash),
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
        "fixed_grid": 1 if fixed_grid else 0,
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


def auto_steps(cfg: PlantConfig, dt: float) -> int:
    """RK4 steps per control period on a piece whose pressure varies: AUTO_STEPS (LONG_LAG_STEPS on a
    lag of LONG_LAG periods or more), more for a valve
    lag shorter than LAG_STEPS_PER_TAU steps or a pole faster than STIFF_STEP over a step (a light
    mass), at most ``cfg.substeps``."""
    m = cfg.mass + cfg.load
    b_max = _larger(_larger(cfg.b0i + cfg.b1i * cfg.p_min, cfg.b0i + cfg.b1i * cfg.p_max),
                    _larger(cfg.b0d + cfg.b1d * cfg.p_min, cfg.b0d + cfg.b1d * cfg.p_max))
    k_max = _larger(cfg.k0 + cfg.k1 * cfg.p_min, cfg.k0 + cfg.k1 * cfg.p_max)
    rate = _larger(b_max / m, math.sqrt(_larger(k_max, 0.0) / m))  # the fastest pole, 1/s
    if cfg.friction > 0.0:  # the smoothed friction's slope at rest
        rate = _larger(rate, cfg.friction / (m * cfg.friction_velocity))
    base = float(LONG_LAG_STEPS) if cfg.valve_tau >= LONG_LAG * dt else float(AUTO_STEPS)
    n = _larger(base, float(math.ceil(dt * rate / STIFF_STEP - _STEP_SLACK)))
    if cfg.valve_tau > 0.0:
        n = _larger(n, float(math.ceil(dt / (cfg.valve_tau / LAG_STEPS_PER_TAU) - _STEP_SLACK)))
    return max(1, min(int(n), int(cfg.substeps)))


def _larger(a: float, b: float) -> float:
    return b if b > a else a


def piece_steps(steps: int, span: float, dt: float) -> int:
    """Equal RK4 steps on ``span`` seconds of a period ``dt`` taking ``steps`` per period."""
    n = int(math.ceil(float(steps) * span / dt - _STEP_SLACK))
    return n if n > 1 else 1


def hermite_zero(v0: float, v1: float, m0: float, m1: float, inflating: bool) -> float:
    """Where in [0, 1] the cubic Hermite interpolant of the velocity over one step (values v0,
    v1, slopes m0, m1 per unit of the step) is zero, v0 on the branch's side and v1 past it:
    Newton from the secant, kept inside the bracket (bisection otherwise), HERMITE_ITERATIONS
    times."""
    c2 = (3.0 * (v1 - v0) - 2.0 * m0) - m1
    c3 = (2.0 * (v0 - v1) + m0) + m1
    lo = 0.0
    hi = 1.0
    th = v0 / (v0 - v1)
    for _ in range(HERMITE_ITERATIONS):
        f = v0 + th * (m0 + th * (c2 + th * c3))
        if f == 0.0:
            break
        if (f > 0.0) == inflating:  # still on the branch's side
            lo = th
        else:
            hi = th
        fp = m0 + th * (2.0 * c2 + 3.0 * (th * c3))
        nxt = th - f / fp if fp != 0.0 else lo
        th = nxt if lo < nxt < hi else 0.5 * (lo + hi)
    return th


class PmaPlant:
    """PMA plant advanced one control period at a time (see the module docstring).

    ``step(u)`` holds the command ``u`` (bar) for one period ``dt``: the valve (delay, lag, slew
    limit) solved exactly, the mechanics exactly where the pressure is constant and by RK4 where it
    varies, the damping branch switched where the velocity reverses. ``measure()`` returns one
    sensor sample.
    """

    def __init__(self, cfg: PlantConfig, dt: float):
        if not dt > 0.0:
            raise ValueError(f"dt must be positive, got {dt}")
        if cfg.substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {cfg.substeps}")  # the cap of auto_steps
        if not 1 <= cfg.sensor_bits <= 32:
            raise ValueError(f"sensor_bits must be in 1..32, got {cfg.sensor_bits}")
        self.cfg = cfg
        self.dt = float(dt)
        self._steps = auto_steps(cfg, self.dt)
        self._m = cfg.mass + cfg.load
        self._mg = self._m * cfg.gravity
        self._inv_m = 1.0 / self._m
        self._f_ext = 0.0
        self._backlash = 0.0
        self._q = cfg.sensor_range / math.ldexp(1.0, cfg.sensor_bits)
        self._max_count = math.ldexp(1.0, cfg.sensor_bits) - 1.0
        self._delay_n, self._delay_s = delay_split(cfg.delay, self.dt)
        self.rng = SplitMix64(cfg.seed)
        self._spare: float | None = None   # the sine branch of the last Box-Muller pair, not drawn yet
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
        self._backlash = p
        self._hist = [p] * DELAY_HISTORY
        self._head = 0
        self._x = static_equilibrium(self.cfg, p) if x0 is None else float(x0)
        self._xdot = 0.0
        self.rng = SplitMix64(self.cfg.seed)
        self._spare = None

    def set_force(self, force: float) -> None:
        """The external force (N, + lifts the load) from the next step on, held until set again."""
        self._f_ext = float(force)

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

    def stiffness(self, p: float) -> float:
        """k0 + k1 P (N/m); the one place the integrator reads the stiffness."""
        return self.cfg.k0 + self.cfg.k1 * p

    def acceleration(self, x: float, v: float, p: float) -> float:
        """x'' at position x, velocity v (selects the damping branch: v >= 0 inflating) and pressure p."""
        return self._accel(x, v, p, v >= 0.0)

    def _accel(self, x: float, v: float, p: float, inflating: bool) -> float:
        """x'' on the given damping branch."""
        c = self.cfg
        b = (c.b0i + c.b1i * p) if inflating else (c.b0d + c.b1d * p)
        f = (((c.f0 + c.f1 * p) - self._mg) - b * v) - self.stiffness(p) * x
        if self._f_ext != 0.0:  # skipped when off: the plain model's operations, bit for bit
            f = f + self._f_ext
        if c.friction > 0.0:
            f = f - c.friction * math.tanh(v / c.friction_velocity)
        return f * self._inv_m

    def _inflating(self, x: float, v: float, p: float) -> bool:
        """The damping branch of the motion from (x, v): the sign of v, at v = 0 that of the
        acceleration (where the velocity is about to go)."""
        if v > 0.0:
            return True
        if v < 0.0:
            return False
        return ((((self.cfg.f0 + self.cfg.f1 * p) - self._mg) - self.stiffness(p) * x) + self._f_ext) >= 0.0

    # Valve pieces: (mode, t0, p0, c, sg, s1, rate), see the module docstring; mode 0 ideal, 1 lag,
    # 2 ramp then lag, 3 ramp then hold (SEG_IDEAL .. SEG_RAMP in the C); rate: the piece's slew limit.
    def _rate(self, sg: float) -> float:
        """The slew limit of a piece moving in direction ``sg``: valve_rate filling, valve_rate_exhaust
        (unless None) exhausting."""
        ex = self.cfg.valve_rate_exhaust
        return ex if sg < 0.0 and ex is not None and ex >= 0.0 else self.cfg.valve_rate

    def _seg(self, t0: float, p0: float, c: float) -> tuple:
        tau = self.cfg.valve_tau
        e = c - p0
        ae = abs(e)
        sg = -1.0 if e < 0.0 else 1.0
        s1 = 0.0
        rate = self._rate(sg)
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
        return (mode, t0, p0, c, sg, s1, rate)

    def _seg_pressure(self, seg: tuple, t: float) -> float:
        """Exact valve pressure at period time ``t`` on the piece ``seg``."""
        mode, t0, p0, c, sg, s1, rate = seg
        if mode == 0:
            return c
        s = t - t0
        tau = self.cfg.valve_tau
        if mode == 1:
            return c + (p0 - c) * math.exp(-s / tau)
        if s < s1:
            return p0 + sg * (rate * s)
        if mode == 2:
            return c - sg * (rate * tau) * math.exp(-(s - s1) / tau)
        return c

    def _exact(self, x: float, v: float, p: float, span: float) -> tuple[float, float]:
        """Advance ``span`` seconds at the constant pressure ``p``: the exact solution of the
        linear oscillator of each damping branch, the velocity's zeros found in closed form and
        the branch switched there (at most ``EVENTS_MAX`` per call)."""
        c = self.cfg
        k = self.stiffness(p)
        force = ((c.f0 + c.f1 * p) - self._mg) + self._f_ext if self._f_ext != 0.0 else (c.f0 + c.f1 * p) - self._mg
        xe = force / k
        w = k / self._m
        y = x - xe
        left = span
        for i in range(EVENTS_MAX + 1):
            inflating = v > 0.0 or (v == 0.0 and y <= 0.0)  # at v = 0 the acceleration is -w y
            b = (c.b0i + c.b1i * p) if inflating else (c.b0d + c.b1d * p)
            al = 0.5 * (b / self._m)
            d2 = al * al - w
            den = w * y + al * v
            # v(s) = exp(-al s) (C(s) v - S(s) den): the zero where S / C = v / den
            s = left
            se = math.inf
            if d2 > 0.0:
                d = math.sqrt(d2)
                if den != 0.0:
                    r = d * (v / den)
                    if 0.0 < r < 1.0:
                        se = math.atanh(r) / d
            elif d2 < 0.0:
                d = math.sqrt(-d2)
                if den != 0.0:
                    q = v / den
                    se = (math.atan(d * q) if q > 0.0 else _PI + math.atan(d * q)) / d
                elif v != 0.0:
                    se = (0.5 * _PI) / d
            else:
                d = 0.0
                if den != 0.0 and v / den > 0.0:
                    se = v / den
            event = i < EVENTS_MAX and se < left
            if event:
                s = se
            decay = math.exp(-al * s)
            if d2 > 0.0:
                ch = math.cosh(d * s)
                sh = math.sinh(d * s) / d
            elif d2 < 0.0:
                ch = math.cos(d * s)
                sh = math.sin(d * s) / d
            else:
                ch = 1.0
                sh = s
            y, v = decay * (ch * y + sh * (al * y + v)), decay * (ch * v - sh * den)
            if not event:
                break
            v = 0.0  # the event: the velocity's zero, where the other branch takes over
            left = left - s
        return y + xe, v

    def _rk4(self, x: float, v: float, h: float, pa: float, pb: float, pe: float,
             inflating: bool) -> tuple[float, float, float]:
        """One classical RK4 step on one damping branch; also returns the start's acceleration."""
        acc = self._accel
        hh = 0.5 * h
        h6 = h / 6.0
        k1x = v
        k1v = acc(x, v, pa, inflating)
        k2x = v + hh * k1v
        k2v = acc(x + hh * k1x, k2x, pb, inflating)
        k3x = v + hh * k2v
        k3v = acc(x + hh * k2x, k3x, pb, inflating)
        k4x = v + h * k3v
        k4v = acc(x + h * k3x, k4x, pe, inflating)
        return (x + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
                v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v), k1v)

    def _varying(self, seg: tuple, ta: float, tb: float, x: float, v: float) -> tuple[float, float]:
        """Advance from period time ``ta`` to ``tb`` on a piece whose pressure varies: equal RK4
        steps, the branch fixed per step; a step whose velocity reverses is restarted at the
        zero of its Hermite cubic and finished on the other branch."""
        seg_p = self._seg_pressure
        rk4 = self._rk4
        span = tb - ta
        n = piece_steps(self._steps, span, self.dt)
        mode, t0, p0, c, sg, s1, rate = seg
        tau = self.cfg.valve_tau
        # on a lag the nodes' exp(-s / tau) follow each other by the factor of half a step
        expo = mode == 1 or (mode == 2 and not ta - t0 < s1)
        amp = e = q = 0.0
        if expo:
            s0 = ta - t0 if mode == 1 else (ta - t0) - s1
            amp = p0 - c if mode == 1 else -(sg * (rate * tau))
            e = math.exp(-s0 / tau)
            q = math.exp(-(0.5 * (span / float(n))) / tau)
        t = ta
        pa = c + amp * e if expo else seg_p(seg, ta)
        for i in range(n):
            t1 = tb if i + 1 == n else ta + span * float(i + 1) / float(n)
            h = t1 - t
            e_mid = e * q
            pm = c + amp * e_mid if expo else seg_p(seg, t + 0.5 * h)
            pe = c + amp * (e_mid * q) if expo else seg_p(seg, t1)
            inflating = self._inflating(x, v, pa)
            x1, v1, a0 = rk4(x, v, h, pa, pm, pe, inflating)
            if (v1 < 0.0) if inflating else (v1 > 0.0):
                a1 = self._accel(x1, v1, pe, inflating)
                he = h * hermite_zero(v, v1, h * a0, h * a1, inflating)
                te = t + he
                pt = seg_p(seg, te)
                x, v, _ = rk4(x, v, he, pa, seg_p(seg, t + 0.5 * he), pt, inflating)
                hr = t1 - te
                x, v, _ = rk4(x, 0.0, hr, pt, seg_p(seg, te + 0.5 * hr), pe, not inflating)
            else:
                x, v = x1, v1
            t = t1
            pa = pe
            e = e_mid * q
        return x, v

    def _piece(self, seg: tuple, ta: float, tb: float, x: float, v: float) -> tuple[float, float]:
        """Advance from ``ta`` to ``tb`` inside the valve piece ``seg`` (no ramp end inside)."""
        mode, t0, p0, c, _, s1, _ = seg
        constant = mode == 0 or (mode == 3 and not ta - t0 < s1) or (mode == 1 and p0 == c)
        if constant and self.stiffness(c) > 0.0 and not self.cfg.friction > 0.0:
            return self._exact(x, v, c, tb - ta)
        return self._varying(seg, ta, tb, x, v)

    def _advance(self, seg: tuple, ta: float, tb: float, x: float, v: float) -> tuple[float, float]:
        """Advance from ``ta`` to ``tb`` on the valve piece ``seg``, split where its ramp ends."""
        mode, t0, _, _, _, s1, _ = seg
        if mode >= 2:
            te = t0 + s1
            if ta < te < tb:
                x, v = self._piece(seg, ta, te, x, v)
                ta = te
        return self._piece(seg, ta, tb, x, v)

    def step(self, u_cmd: float) -> None:
        """Advance one control period with ``u_cmd`` (bar) held constant (the valve sees it
        after ``cfg.delay``)."""
        hist = self._hist
        length = DELAY_HISTORY
        s_sw = self._delay_s
        pending = s_sw > 0.0
        self._head = (self._head + 1) % length
        target = self._clamp(self.cfg.valve_gain * float(u_cmd))
        if self.cfg.valve_backlash > 0.0:  # the valve moves its target only beyond half the band
            half = 0.5 * self.cfg.valve_backlash
            if target > self._backlash + half:
                self._backlash = target - half
            elif target < self._backlash - half:
                self._backlash = target + half
            target = self._backlash
        hist[self._head] = target
        c_b = hist[(self._head + length - self._delay_n) % length]
        c_a = hist[(self._head + length - self._delay_n - 1) % length] if pending else c_b
        x = self._x
        v = self._xdot
        seg = self._seg(0.0, self._p, c_a)
        ta = 0.0
        if pending:  # the target switches at s_sw: the next piece starts from P(s_sw)
            x, v = self._advance(seg, 0.0, s_sw, x, v)
            seg = self._seg(s_sw, self._seg_pressure(seg, s_sw), c_b)
            ta = s_sw
        x, v = self._advance(seg, ta, self.dt, x, v)
        self._x = x
        self._xdot = v
        self._p = self._seg_pressure(seg, self.dt)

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

    def _normal(self) -> float:
        """The sensor's next standard normal: Box-Muller's cosine branch, then the pair's sine branch."""
        if self._spare is not None:
            n, self._spare = self._spare, None
            return n
        n, self._spare = self.rng.normal_pair()
        return n

    def measure(self) -> float:
        """One measurement: quantised position + bias + noise (advances the generator)."""
        y = (self.cfg.sensor_min + float(self.counts()) * self._q) + self.cfg.sensor_bias
        if self.cfg.sensor_noise > 0.0:
            y = y + self.cfg.sensor_noise * self._normal()
        return y
