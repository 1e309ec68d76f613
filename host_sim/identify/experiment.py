"""The identification experiment (``esostc experiment``): an excitation safe for the muscle and
informative for the model, and what it can identify.

Open loop (``steps``, ``chirp``, ``prbs``): a valve program ``t, u`` within ``[controller]
u_min..u_max`` and the valve's ``p_min..p_max``, never faster than the slew of the valve
(``[plant] valve_rate``) or of the firmware (``[firmware] valve_slew``), rising and falling over
the pressure span (inflation and deflation damp differently). The span is narrowed until the
nominal plant, simulated on the program, keeps its position inside ``[ranges] y`` and below the
firmware's stroke limit, with a margin (the real muscle is not the nominal one). Closed loop
(``closed-loop``): a multi-sine reference ``t, r`` within ``[ranges] r`` (and its rate bounds)
below the stroke limit, which the configured ESO-STC follows in the simulated closed loop.

Identifiability: the Fisher information ``F = S^T S / sigma^2`` of the position log, ``S`` the
sensitivity of the nominal plant's simulated position to each free parameter (central finite
differences; at a lower bound of 0, the secant from 0 to the key's scale), driven by the command (for
the closed loop, the command the nominal loop computed: identification replays the logged command,
so this is what the log tells). ``sigma`` is ``[plant] sensor_noise``, or one sensor quantum when
that is 0. Every perturbed run starts where the nominal one does (identification takes a run's start
from its log). The simulation is identification's own model run, the project's C plant
(``host_sim/loop/csrc/pma_plant.c``) run open loop through cffi (``host_sim.identify.response``): the
model the log will be fitted with, and a 20 s program in milliseconds where ``PmaPlant`` (Python)
takes about a second, for the 2 n + 1 runs of n keys.

Randomness (the step levels, the binary sequence, the multi-sine phases) comes from
``codegen.sampling.SampleStream``: the files are byte-identical for a seed on any machine.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen import output
from codegen.config import Config, PlantConfig
from codegen.config.schema import IDENTIFY_FREE
from codegen.config.write import config_table
from codegen.errors import ConfigError, DivergedError
from codegen.firmware import stroke_limit
from codegen.operating_point import holding_pressure
from codegen.sampling import SampleStream
from host_sim.loop.plant import params_to_c, static_equilibrium
from host_sim.loop.simulate import LoopModule

from . import response

KINDS = ("steps", "chirp", "prbs", "closed-loop")
DEFAULT_KIND = "chirp"
DEFAULT_DURATION = 20.0          # s, the log identification is sized for (issue 22: 20 s at 1 kHz)
DEFAULT_SEED = 1
DURATION_MIN = 2.0               # s, the shortest log identification takes (host_sim.identify.log)
DURATION_MAX = 600.0             # s, ten minutes at 1 kHz is the longest log read (64 MiB)
DEFAULT_FREE = IDENTIFY_FREE     # [identify] free's default
SENSOR_KEYS = ("sensor_noise", "sensor_bias")   # free keys the position response does not depend on
SIGNED_KEYS = ("f0", "sensor_bias")   # keys without a lower bound of 0
MAX_RELATIVE_STD = 0.5           # above: the experiment cannot identify the key
FD_STEP = 1e-4                   # finite-difference step, a fraction of the parameter's scale
SINGULAR_RCOND = 1e-13           # smallest / largest eigenvalue of the scaled F below: singular
POSITION_MARGIN = 0.05           # the nominal position stays this fraction of the allowed span inside it
SLEW_MARGIN = 0.95               # the program's |du/dt| at most this fraction of the slowest slew limit
MIN_SPAN = 0.05                  # an open-loop program spans at least this fraction of the command range
SCALE_STEPS = 24                 # narrowings of the span (each 10 %) before the stroke refuses
CHIRP_F_LOW = 0.1                # Hz, start of the chirp (below the muscle's slow pole)
CHIRP_F_HIGH = 20.0              # Hz, end of the chirp at least (or the valve's corner 1/(2 pi valve_tau))
NYQUIST_FRACTION = 0.25          # the chirp ends at most at this fraction of the sample rate
PRBS_CLOCK_PERIODS = 4           # control periods of the binary sequence's clock (at least)
STEP_SETTLE = 3.0                # a step level is held this many slow time constants (+-25 %)
MULTISINE_TONES = 8              # closed-loop reference: tones from CHIRP_F_LOW to MULTISINE_F_HIGH
MULTISINE_F_HIGH = 2.0           # Hz
MANIFEST_KIND = "experiment"
NAMES = ("experiment.csv", "README.md", "identifiability.md")


@dataclass(frozen=True)
class Program:
    """An experiment: the command program (open loop) or the reference (closed loop) with the command
    the nominal closed loop computed; ``x`` the nominal position, ``p0`` the pressure at rest before it."""

    kind: str
    seed: int
    t: np.ndarray
    u: np.ndarray
    r: np.ndarray | None
    x: np.ndarray
    p0: float
    span: tuple[float, float]    # the command (open loop) or reference (closed loop) range used

    @property
    def duration(self) -> float:
        return float(self.t.size * (self.t[1] - self.t[0])) if self.t.size > 1 else 0.0


@dataclass(frozen=True)
class Identifiability:
    """The expected standard deviation of each free key from the Fisher information of the experiment."""

    keys: tuple[str, ...]
    nominal: tuple[float, ...]
    std: tuple[float, ...]
    scale: tuple[float, ...]     # what the relative std divides by: |nominal|, or a key's scale at 0
    sigma: float                 # m, the position noise assumed

    @property
    def relative(self) -> tuple[float, ...]:
        return tuple(s / c for s, c in zip(self.std, self.scale))


# ----------------------------------------------------------------------------- simulation

def simulate_position(plant: PlantConfig, dt: float, u: np.ndarray, p0: float,
                      x0: float | None = None) -> np.ndarray:
    """The true position (no quantisation, no noise) at each period of the command ``u``, recorded
    before the period's command is applied, from rest at ``x0`` (None: the static equilibrium of
    ``p0`` on ``plant``): identification's own model run (``host_sim.identify.response``)."""
    start = static_equilibrium(plant, p0) if x0 is None else x0
    x = response.simulate(plant, dt, u, start)
    if not np.all(np.isfinite(x)):
        raise DivergedError("the nominal plant went non-finite on the experiment's program")
    return x


# ----------------------------------------------------------------------------- limits

def command_range(cfg: Config) -> tuple[float, float]:
    """The commands the program may send: [controller] u_min..u_max within the valve's p_min..p_max."""
    c, p = cfg.controller, cfg.plant
    return max(c.u_min, p.p_min), min(c.u_max, p.p_max)


def position_limits(cfg: Config) -> tuple[float, float]:
    """The nominal position stays inside [ranges] y and the sensor span, below the stroke limit, with
    ``POSITION_MARGIN`` of that span at each end."""
    p = cfg.plant
    lo = max(cfg.ranges.y[0], p.sensor_min)
    hi = min(cfg.ranges.y[1], p.sensor_min + p.sensor_range, stroke_limit(cfg))
    margin = POSITION_MARGIN * (hi - lo)
    return lo + margin, hi - margin


def slew_limit(cfg: Config) -> float:
    """bar/s, the fastest command change the program makes (inf: no slew limit anywhere)."""
    rates = [r for r in (cfg.plant.valve_rate, cfg.firmware.valve_slew) if r > 0.0]
    return SLEW_MARGIN * min(rates) if rates else math.inf


def _rate_limited(u: np.ndarray, rate: float, dt: float) -> np.ndarray:
    """``u`` followed at most ``rate`` bar/s (each step's change cut to ``rate dt``)."""
    if not math.isfinite(rate):
        return u
    out = np.empty_like(u)
    most = rate * dt
    prev = float(u[0])
    for k, target in enumerate(u.tolist()):
        prev = prev + min(max(target - prev, -most), most)
        out[k] = prev
    return out


def _slow_time_constant(plant: PlantConfig, pressure: float) -> float:
    """s, the slowest mode of the muscle's linearisation at ``pressure`` (the larger damping)."""
    m = plant.mass + plant.load
    k = plant.k0 + plant.k1 * pressure
    b = max(plant.b0i + plant.b1i * pressure, plant.b0d + plant.b1d * pressure)
    roots = np.roots([m, b, k])
    return 1.0 / float(np.min(np.abs(roots.real)))


# ----------------------------------------------------------------------------- programs

def _steps(t: np.ndarray, rng: SampleStream, lo: float, hi: float, dwell: float) -> np.ndarray:
    """Levels held ``dwell`` (+-25 %), alternately in the upper and the lower half of the span, the
    first the top: every step after the first reverses the direction."""
    u = np.empty(t.size)
    dt = float(t[1] - t[0])
    k, upper = 0, True
    while k < t.size:
        frac = 1.0 if k == 0 else (rng.uniform(0.5, 1.0) if upper else rng.uniform(0.0, 0.5))
        hold = max(1, int(round(dwell * rng.uniform(0.75, 1.25) / dt)))
        u[k:k + hold] = lo + (hi - lo) * frac
        k += hold
        upper = not upper
    return u


def _chirp(t: np.ndarray, lo: float, hi: float, f_high: float, rate: float) -> np.ndarray:
    """An exponential sweep from CHIRP_F_LOW to ``f_high`` about the span's middle, its amplitude cut
    where the slew limit would clip the sine."""
    duration = float(t[-1] + (t[1] - t[0]))
    sweep = duration / math.log(f_high / CHIRP_F_LOW)
    freq = CHIRP_F_LOW * np.exp(t / sweep)
    phase = 2.0 * math.pi * CHIRP_F_LOW * sweep * (np.exp(t / sweep) - 1.0)
    half = 0.5 * (hi - lo)
    amp = np.minimum(half, rate / (2.0 * math.pi * freq)) if math.isfinite(rate) else np.full(t.size, half)
    return lo + half + amp * np.sin(phase)


def _prbs(t: np.ndarray, rng: SampleStream, lo: float, hi: float, clock: int) -> np.ndarray:
    """A random binary sequence between the span's ends, a new level drawn every ``clock`` periods."""
    draws = rng.uniform(size=(t.size + clock - 1) // clock)
    levels = np.where(draws < 0.5, lo, hi)
    return np.repeat(levels, clock)[:t.size]


def _open_loop_shape(cfg: Config, kind: str, t: np.ndarray, seed: int, lo: float, hi: float) -> np.ndarray:
    dt = cfg.controller.sample_time
    rng = SampleStream(seed)       # the same draws for every span tried: only the scale changes
    rate = slew_limit(cfg)
    if kind == "steps":
        dwell = min(STEP_SETTLE * _slow_time_constant(cfg.plant, lo), float(t[-1]) / 4.0)
        u = _steps(t, rng, lo, hi, max(dwell, 10.0 * dt))
    elif kind == "chirp":
        tau = cfg.plant.valve_tau
        f_high = max(CHIRP_F_HIGH, 1.0 / (2.0 * math.pi * tau) if tau > 0.0 else 0.0)
        u = _chirp(t, lo, hi, min(f_high, NYQUIST_FRACTION / dt), rate)
    else:
        clock = max(PRBS_CLOCK_PERIODS, int(math.ceil(2.0 * (cfg.plant.valve_tau + cfg.plant.delay) / dt)))
        u = _prbs(t, rng, lo, hi, clock)
    return np.clip(_rate_limited(u, rate, dt), lo, hi)


def _open_loop(cfg: Config, kind: str, t: np.ndarray, seed: int) -> Program:
    """The open-loop program, its span narrowed until the nominal position stays within the limits."""
    u_lo, u_hi = command_range(cfg)
    x_lo, x_hi = position_limits(cfg)
    plant, dt = cfg.plant, cfg.controller.sample_time
    lo, hi = u_lo, u_hi
    try:      # the static balance first: the pressures that hold the muscle at the limits
        hi = min(hi, max(lo, holding_pressure(plant, x_hi))) if static_equilibrium(plant, hi) > x_hi else hi
        lo = max(lo, min(hi, holding_pressure(plant, x_lo))) if static_equilibrium(plant, lo) < x_lo else lo
    except ZeroDivisionError:
        pass
    for _ in range(SCALE_STEPS):
        if hi - lo < MIN_SPAN * (u_hi - u_lo):
            break
        u = _open_loop_shape(cfg, kind, t, seed, lo, hi)
        x = simulate_position(plant, dt, u, float(u[0]))
        over, under = float(x.max()) > x_hi, float(x.min()) < x_lo
        if not (over or under):
            return Program(kind, seed, t, u, None, x, float(u[0]), (lo, hi))
        shrink = 0.1 * (hi - lo)
        hi, lo = (hi - shrink if over else hi), (lo + shrink if under else lo)
    raise ConfigError("firmware.stroke_limit",
                      f"the nominal muscle leaves the positions [{x_lo:g}, {x_hi:g}] m ([ranges] y, the stroke limit "
                      f"{stroke_limit(cfg):g} m, {100 * POSITION_MARGIN:g} % margin) on any {kind} program spanning "
                      f"{100 * MIN_SPAN:g} % of the commands [{u_lo:g}, {u_hi:g}] bar: no safe open-loop experiment "
                      "(try --kind closed-loop)")


def reference_range(cfg: Config) -> tuple[float, float]:
    """m, where the closed-loop reference goes: [ranges] r below the stroke limit less its margin."""
    lo, hi = cfg.ranges.r
    return lo, min(hi, stroke_limit(cfg) - cfg.firmware.STROKE_MARGIN)


def _multisine(cfg: Config, t: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r, r_dot, r_ddot: MULTISINE_TONES log-spaced tones of random phase, scaled into the reference
    range and the rate bounds of [ranges]."""
    rng = SampleStream(seed)
    lo, hi = reference_range(cfg)
    w = 2.0 * math.pi * np.geomspace(CHIRP_F_LOW, MULTISINE_F_HIGH, MULTISINE_TONES)
    phases = 2.0 * math.pi * rng.uniform(size=MULTISINE_TONES)
    arg = np.outer(t, w) + phases
    shape = np.sin(arg).sum(axis=1)
    d1, d2 = (np.cos(arg) * w).sum(axis=1), -(np.sin(arg) * w * w).sum(axis=1)
    centred = shape - 0.5 * (shape.max() + shape.min())
    scale = min(0.5 * (hi - lo) / max(float(np.abs(centred).max()), 1e-300),
                min(abs(b) for b in cfg.ranges.r_dot) / float(np.abs(d1).max()),
                min(abs(b) for b in cfg.ranges.r_ddot) / float(np.abs(d2).max()))
    return 0.5 * (lo + hi) + scale * centred, scale * d1, scale * d2


CLOSED_LOOP_FITS = 4        # closed-loop runs at most, the reference shrunk about its centre after each overshoot
CLOSED_LOOP_SHRINK = 0.95   # ... to this fraction of what would just have fitted


def _closed_loop(cfg: Config, t: np.ndarray, seed: int) -> Program:
    """The configured ESO-STC's generated C on the nominal plant, following the multi-sine; where the
    muscle overshoots the positions it may take, the multi-sine is shrunk about its centre and run again
    (``CLOSED_LOOP_FITS`` runs at most), so the tracking error has room."""
    r_full, rd_full, rdd_full = _multisine(cfg, t, seed)
    loop = LoopModule.build(cfg, "eso-stc")
    ffi, lib = loop.ffi, loop.lib
    c, plant = cfg.controller, cfg.plant
    n = t.size
    x_lo, x_hi = position_limits(cfg)
    centre = 0.5 * (float(r_full.max()) + float(r_full.min()))

    def ptr(a: np.ndarray):
        return ffi.cast("double *", ffi.from_buffer(a))

    scale = 1.0
    for _ in range(CLOSED_LOOP_FITS):
        r = np.ascontiguousarray(centre + scale * (r_full - centre))
        rd, rdd = np.ascontiguousarray(scale * rd_full), np.ascontiguousarray(scale * rdd_full)
        p0 = response.rest_pressure(plant, float(r[0]))
        x, xdot, pres, y, u = (np.empty(n) for _ in range(5))
        lib.closed_loop_run(ffi.new("pma_plant_params_t *", params_to_c(plant)), c.sample_time, float(r[0]), p0,
                            ptr(r), ptr(rd), ptr(rdd), n, ptr(x), ptr(xdot), ptr(pres), ptr(y), ptr(u), ffi.NULL,
                            ffi.NULL, ffi.NULL)
        if not np.all(np.isfinite(x)):
            raise DivergedError("the nominal closed loop went non-finite on the experiment's reference")
        if x.max() <= x_hi and x.min() >= x_lo:
            break
        if not x_lo < centre < x_hi:
            break
        over = max((float(x.max()) - centre) / (x_hi - centre), (centre - float(x.min())) / (centre - x_lo))
        scale *= CLOSED_LOOP_SHRINK / over
    if x.max() > x_hi or x.min() < x_lo:
        raise ConfigError("ranges.r", f"the nominal closed loop reaches [{x.min():.4g}, {x.max():.4g}] m on the "
                                      f"reference, outside the positions [{x_lo:g}, {x_hi:g}] m it may take")
    # what identification replays: the logged command on the model, from rest at the first pressure
    replay = simulate_position(plant, c.sample_time, u, p0)
    return Program("closed-loop", seed, t, u, r, replay, p0, (float(r.min()), float(r.max())))


def design(cfg: Config, kind: str = DEFAULT_KIND, duration: float = DEFAULT_DURATION,
           seed: int = DEFAULT_SEED) -> Program:
    """The experiment of ``kind`` over ``duration`` s at the control period, deterministic from ``seed``."""
    if kind not in KINDS:
        raise ConfigError("--kind", f"{kind!r} is not an experiment ({', '.join(KINDS)})")
    dt = cfg.controller.sample_time
    t = np.arange(int(round(duration / dt))) * dt
    if kind == "closed-loop":
        return _closed_loop(cfg, t, seed)
    return _open_loop(cfg, kind, t, seed)


# ----------------------------------------------------------------------------- Fisher information

def free_keys(cfg: Config) -> tuple[str, ...]:
    """The keys identification estimates, ``[identify] free``, less the sensor's (the position
    response does not depend on them)."""
    return tuple(k for k in cfg.identify.free if k not in SENSOR_KEYS)


def key_scale(cfg: Config, key: str) -> float:
    """What a key's std is relative to: |nominal|, or at a nominal of 0 the scale of its kind (a period
    for the valve's times, m g for a force, k0 / p_max per bar, the critical damping 2 sqrt(k0 m))."""
    p = cfg.plant
    value = float(getattr(p, key))
    if value != 0.0:
        return abs(value)
    m = p.mass + p.load
    if key in ("valve_tau", "delay"):
        return cfg.controller.sample_time
    if key == "f0":
        return m * p.gravity
    if key == "k1":
        return p.k0 / p.p_max if p.p_max > 0.0 else p.k0
    if key.startswith("b"):
        return 2.0 * math.sqrt(p.k0 * m) / (p.p_max if key in ("b1i", "b1d") and p.p_max > 0.0 else 1.0)
    return 1.0


def noise_sigma(plant: PlantConfig) -> float:
    """m, the position noise: [plant] sensor_noise, or one quantum of the sensor when it is 0."""
    return plant.sensor_noise if plant.sensor_noise > 0.0 else plant.sensor_range / 2.0 ** plant.sensor_bits


def identifiability(cfg: Config, program: Program, keys: Sequence[str] | None = None) -> Identifiability:
    """The expected std of each key from F = S^T S / sigma^2 (module docstring); no refusal here."""
    keys = tuple(keys) if keys is not None else free_keys(cfg)
    plant, dt = cfg.plant, cfg.controller.sample_time
    scales = np.array([key_scale(cfg, k) for k in keys])
    sens = np.empty((program.t.size, len(keys)))
    x0 = float(program.x[0])      # identification starts each run where its log starts
    for j, key in enumerate(keys):
        value = float(getattr(plant, key))
        if value - FD_STEP * scales[j] >= 0.0 or key in SIGNED_KEYS:
            h = FD_STEP * scales[j]
            up = simulate_position(dataclasses.replace(plant, **{key: value + h}), dt, program.u, program.p0, x0)
            down = simulate_position(dataclasses.replace(plant, **{key: value - h}), dt, program.u, program.p0, x0)
            sens[:, j] = (up - down) / (2.0 * h) * scales[j]
        else:        # at the bound 0 (an ideal valve, no delay): the secant from 0 to the key's scale
            up = simulate_position(dataclasses.replace(plant, **{key: value + scales[j]}), dt, program.u,
                                   program.p0, x0)
            sens[:, j] = up - program.x
    sigma = noise_sigma(plant)
    fisher = sens.T @ sens / sigma ** 2        # of the scaled keys (key / scale)
    evals, evecs = np.linalg.eigh(fisher)
    if not evals[-1] > 0.0 or evals[0] <= SINGULAR_RCOND * evals[-1]:
        worst = int(np.argmax(np.abs(evecs[:, 0])))
        std = tuple(math.inf if j == worst else math.nan for j in range(len(keys)))
    else:
        cov = (evecs / evals) @ evecs.T
        std = tuple(float(math.sqrt(max(cov[j, j], 0.0)) * scales[j]) for j in range(len(keys)))
    return Identifiability(keys, tuple(float(getattr(plant, k)) for k in keys), std, tuple(map(float, scales)),
                           sigma)


def check_identifiable(ident: Identifiability, program: Program) -> None:
    """Refuse (ConfigError naming the worst key) when a key's relative std exceeds MAX_RELATIVE_STD or
    F is singular."""
    rel = [math.inf if not math.isfinite(r) else r for r in ident.relative]
    j = int(np.argmax(rel))
    if rel[j] > MAX_RELATIVE_STD:
        what = "the Fisher information is singular" if math.isinf(rel[j]) else f"relative std {100 * rel[j]:.3g} %"
        raise ConfigError(f"--kind {program.kind}",
                          f"the experiment cannot identify {ident.keys[j]} ({what}; at most "
                          f"{100 * MAX_RELATIVE_STD:g} %) over {program.duration:g} s at the sensor noise "
                          f"{ident.sigma:.3g} m: try a longer --duration or another --kind")


# ----------------------------------------------------------------------------- output

def config_hash(cfg: Config) -> str:
    """sha256 of the parsed config (its tables as canonical JSON): the same settings, the same hash."""
    text = json.dumps(config_table(cfg), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def csv_text(cfg: Config, program: Program) -> str:
    """experiment.csv: ``# `` lines (kind, seed, config hash), the header, one repr-exact row per period."""
    column = "r" if program.r is not None else "u"
    values = program.r if program.r is not None else program.u
    lines = [f"# esostc experiment: kind {program.kind}, seed {program.seed}, {program.t.size} periods of "
             f"{cfg.controller.sample_time!r} s",
             f"# config: {cfg.source or '(in memory)'}, sha256 {config_hash(cfg)}",
             "# " + ("r: the reference (m) the controller follows at t (s)" if column == "r" else
                     "u: the valve command (bar) to send at t (s), held for one period"),
             f"t,{column}"]
    lines.extend(f"{t!r},{v!r}" for t, v in zip(program.t.tolist(), values.tolist()))
    return "\n".join(lines) + "\n"


def table_rows(ident: Identifiability) -> list[tuple[str, str, str, str]]:
    return [(k, f"{n:.6g}", f"{s:.3g}", f"{100 * r:.3g} %")
            for k, n, s, r in zip(ident.keys, ident.nominal, ident.std, ident.relative)]


def identifiability_text(ident: Identifiability, program: Program) -> str:
    rows = table_rows(ident)
    lines = ["# What this experiment can identify", "",
             f"Expected standard deviation of each free [plant] key after identifying a log of this {program.kind} "
             f"experiment ({program.duration:g} s), from the Fisher information of the nominal plant at a position "
             f"noise of {ident.sigma:.3g} m (one sensor quantum when [plant] sensor_noise is 0). A relative std is "
             "the std over |nominal| (over the key's scale where the nominal is 0); above "
             f"{100 * MAX_RELATIVE_STD:g} % the experiment is refused.", "",
             "| parameter | nominal | expected std | relative std |", "|---|---|---|---|"]
    lines.extend(f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows)
    return "\n".join(lines) + "\n"


def readme_text(cfg: Config, program: Program) -> str:
    lo, hi = program.span
    closed = program.r is not None
    what = (f"the reference r (m) in [{lo:g}, {hi:g}] that the configured ESO-STC follows" if closed else
            f"the valve command u (bar) in [{lo:g}, {hi:g}], held for one control period each")
    start = (f"under the controller at r = {float(program.r[0])!r} m" if program.r is not None else
             f"at the command u = {float(program.u[0])!r} bar")
    steps = [f"1. Start from rest, the muscle {start}, "
             "and wait until the position no longer moves.",
             f"2. Play `experiment.csv` row by row at the control period {cfg.controller.sample_time:g} s: {what}. "
             "Keep the firmware's fault checks and plausibility monitor on; a fault ends the experiment.",
             "3. Log every period, as the board's telemetry streams it: `t` (s), `u` (bar, the command sent to the "
             "valve), `y` (m, the measured position), and when you have them `p` (bar, a measured muscle pressure) "
             "and `r` (m, the reference): the log format `t,u,y[,p][,r]` of docs/identification.md.",
             "4. Identify: `esostc identify --config CONFIG --log LOG.csv --out ID.toml`."]
    return "\n".join([f"# Identification experiment: {program.kind}", "",
                      f"{program.t.size} periods ({program.duration:g} s), seed {program.seed}, for the config "
                      f"{cfg.source or '(in memory)'} (sha256 {config_hash(cfg)[:16]}...). The nominal muscle stays "
                      f"within [{float(program.x.min()):.4g}, {float(program.x.max()):.4g}] m on it.", "",
                      "## On the bench", "", *steps, "",
                      "What the log can identify: identifiability.md.", ""])


def check_experiment_out(out: str | Path, force: bool = False) -> None:
    """Refuse, before any work, an --out that is not a previous experiment's (unless ``force``)."""
    output.check_dir(out, output.manifest_owner(MANIFEST_KIND), force=force, option="--out", names=NAMES)


def write_experiment(out: str | Path, cfg: Config, program: Program, ident: Identifiability,
                     force: bool = False) -> tuple[str, ...]:
    """experiment.csv, README.md and identifiability.md as the folder ``out`` (all or nothing)."""
    files = (("experiment.csv", csv_text(cfg, program)), ("README.md", readme_text(cfg, program)),
             ("identifiability.md", identifiability_text(ident, program)))
    output.write_dir(out, files, output.manifest_owner(MANIFEST_KIND), force=force, option="--out",
                     manifest=MANIFEST_KIND, purpose="experiment")
    return NAMES

