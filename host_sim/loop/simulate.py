"""Closed-loop simulation of a generated controller on the PMA plant.

Two loops with the same order of operations:
  * ``run_c``: the whole run in C (``csrc/closed_loop.c``: the generated controller,
    unmodified, and ``csrc/pma_plant.c``), one cffi call per run;
  * ``run_python``: stepped from Python (the plant in Python, the controller either the
    cffi build or the float64 reference), for debugging and for the reference loop.
"""
from __future__ import annotations

import dataclasses
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from codegen.config import Config, PlantConfig
from codegen.config.schema import EnvelopeCase
from codegen.constants import PAPER_LOADS
from codegen.discretize import DiscreteLaw
from codegen.emit import write_output
from codegen.formats import Lowered, StateRanges
from codegen.operating_point import holding_pressure
from codegen.pipeline import Rendered, as_float32, render_full
from codegen.reference import Float64Reference

from .closed_loop_module import build_closed_loop
from .excitation import Excitation, case_config, excitation, sine
from .plant import PmaPlant, c_x0, params_to_c


@dataclass
class Run:
    t: np.ndarray
    r: np.ndarray
    x: np.ndarray        # true position, m
    y: np.ndarray        # measured position, m
    u: np.ndarray        # command, bar
    states: dict         # controller state before each step
    inputs: dict         # what the controller was given (y, r, r_dot, r_ddot)
    xdot: np.ndarray | None = None      # true velocity, m/s
    pressure: np.ndarray | None = None  # muscle pressure, bar
    scaled: tuple = ()                  # the law's scaled_states (stored = model / g)
    diverged_at: float | None = None    # s, time of the first non-finite plant state (None: finite throughout)

    @property
    def diverged(self) -> bool:
        return self.diverged_at is not None

    def finite_part(self) -> slice:
        """The samples before the plant's state went non-finite (the whole run when it did not)."""
        return slice(0, len(self.t) if self.diverged_at is None else int(first_nonfinite(self.x, self.xdot,
                                                                                               self.pressure)))

    def model_state(self, name: str) -> np.ndarray:
        """A controller state in the model's name and unit (d_hat = g0 d_bar, v = g0 v_bar where
        the law stores them scaled, ``codegen.transform``), whichever way the law stores it."""
        for stored, model_name, g in self.scaled:
            if model_name == name:
                return np.asarray(self.states[stored], dtype=float) * g
        return self.states[name]


def first_nonfinite(*series) -> int:
    """Index of the first sample where any of the plant's state series (position, velocity,
    pressure; None skipped) is NaN or infinite; the length of the series when none is."""
    n = len(series[0])
    bad = np.zeros(n, dtype=bool)
    for s in series:
        if s is not None:
            bad |= ~np.isfinite(np.asarray(s, dtype=float))
    return int(np.argmax(bad)) if bad.any() else n


def divergence_time(t: np.ndarray, *series) -> float | None:
    """The time of the first non-finite sample of the plant state (None when the run stayed finite)."""
    k = first_nonfinite(*series)
    return None if k == len(t) else float(t[k])


def reference_signal(cfg: Config, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (34): r = A sin(2 pi f t) + B and its first two derivatives."""
    ref = cfg.reference
    return sine(t, ref.amplitude, ref.offset, ref.frequency)


class TrackedRun(Protocol):
    """What the tracking metrics read of a run: the sample times, the reference and the position."""

    t: np.ndarray
    r: np.ndarray
    x: np.ndarray


def tracking_errors(run: TrackedRun, start: float = 0.0) -> tuple[float, float]:
    """Eq. (36), (37): Error_a = mean |x1d - x1|, Error_b = max |x1d - x1| over t >= start (NaN,
    NaN when the run ends before ``start``). The one definition of the tracking metrics."""
    sel = run.t >= start - 1e-12
    if not sel.any():
        return math.nan, math.nan
    with np.errstate(all="ignore"):      # a diverged run: NaN, and no warning lines
        err = np.abs(run.r[sel] - run.x[sel])
        return float(err.mean()), float(err.max())


def initial_pressure(plant: PlantConfig, x: float) -> float:
    """Pressure holding the muscle at rest at x (static balance of eq. 1)."""
    return holding_pressure(plant, x)


def _start(cfg: Config, plant: PlantConfig, r0: float) -> tuple[float, float]:
    x0 = plant.x0 if plant.x0 is not None else r0
    return x0, min(max(initial_pressure(plant, x0), plant.p_min), plant.p_max)


def with_load(cfg: Config, load: float | None) -> Config:
    if load is None:
        return cfg
    return dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, load=float(load)))


def time_base(cfg: Config, duration: float):
    T = cfg.controller.sample_time
    n = int(round(duration / T))
    t = np.arange(n) * T
    return t, reference_signal(cfg, t)


def run_python(cfg: Config, step: Callable, init: Callable, get_state: Callable, duration: float) -> Run:
    """Python-stepped loop: plant in Python, controller given as callables; ``init(y0, u0)`` gets
    the first measurement and the pressure holding the muscle at rest (bumpless start)."""
    T = cfg.controller.sample_time
    t, (r, rd, rdd) = time_base(cfg, duration)
    n = len(t)
    plant = PmaPlant(cfg.plant, T)
    x0, p0 = _start(cfg, cfg.plant, float(r[0]))
    plant.reset(x0=x0, p0=p0)
    init(plant.measure(), plant.pressure)
    xs, ys, us, vs, ps = (np.empty(n) for _ in range(5))
    hist: dict = {}
    for k in range(n):
        y = plant.measure()
        st = get_state()
        for nm, val in st.items():
            hist.setdefault(nm, np.empty(n))[k] = val
        xs[k], ys[k], vs[k], ps[k] = plant.x, y, plant.xdot, plant.pressure
        u = step(y, r[k], rd[k], rdd[k])
        us[k] = u
        plant.step(u)
    return Run(t, r, xs, ys, us, hist, {"y": ys, "r": r, "r_dot": rd, "r_ddot": rdd}, vs, ps,
               diverged_at=divergence_time(t, xs, vs, ps))


class LoopModule:
    """A cffi build of one generated controller with the C plant and C loop.

    ``lowered`` (a ``codegen.pipeline.Rendered`` or any ``Lowered``) says how values cross the C
    interface in the build's number format."""

    def __init__(self, module, lowered: Lowered):
        self.module = module
        self.ffi, self.lib = module.ffi, module.lib
        self.lowered = lowered
        self.law = lowered.law
        # the inputs of a run depend on the config's reference, the run's length and the envelope case
        # only: computed once per (reference, T, duration, case) for the many runs of a study
        self._references: dict[tuple, Excitation] = {}

    @classmethod
    def build(cls, cfg: Config, kind: str = "eso-stc") -> "LoopModule":
        return cls.build_rendered(rendered_for(cfg, kind))

    @classmethod
    def build_rendered(cls, r: Rendered) -> "LoopModule":
        """The cffi build of the files of ``r``."""
        with tempfile.TemporaryDirectory(prefix="esostc-sim-") as tmp:
            write_output(list(r.files), Path(tmp) / "c")
            module = build_closed_loop(Path(tmp) / "c", r.law.prefix, fixed=r.fmt.integer)
        return cls(module, r)

    def to_c(self, name: str, v: float):
        """The argument the C takes for the real value ``v`` of ``name``."""
        return self.lowered.to_c(name, v)

    def state_value(self, name: str, raw) -> float:
        """The real value of what the C stores (or returns) for ``name``."""
        return self.lowered.from_c(name, raw)

    def run_c(self, cfg: Config, duration: float, coefficients=None, case: EnvelopeCase | None = None) -> Run:
        """The whole run in C: one call. ``coefficients`` (a cffi pointer) is for a tuning build
        (``closed_loop.h``: CTRL_TUNABLE); None for any other.  ``case``: an ``[[envelope.case]]`` to
        run instead of the [reference] (its reference, force, friction and noise)."""
        ffi, lib = self.ffi, self.lib
        T = cfg.controller.sample_time
        cfg = case_config(cfg, case)
        ex = self._excitation(cfg, duration, case)
        t, r, rd, rdd = ex.t, ex.r, ex.r_dot, ex.r_ddot
        n = len(t)
        x0, p0 = _start(cfg, cfg.plant, float(r[0]))
        params = ffi.new("pma_plant_params_t *", params_to_c(cfg.plant))
        x, xdot, pres, y, u = (np.empty(n) for _ in range(5))
        nst = int(lib.closed_loop_state_words())
        st = np.empty(n * nst, dtype=self.lowered.fmt.state_dtype)
        r_c, rd_c, rdd_c = (np.ascontiguousarray(a, dtype=float) for a in (r, rd, rdd))

        def ptr(a, ctype):
            return ffi.cast(ctype, ffi.from_buffer(a))

        lib.closed_loop_run(params, T, c_x0(x0), p0, ptr(r_c, "double *"), ptr(rd_c, "double *"),
                            ptr(rdd_c, "double *"), n, ptr(x, "double *"), ptr(xdot, "double *"),
                            ptr(pres, "double *"), ptr(y, "double *"),
                            ptr(u, "double *"), ffi.from_buffer(st), ffi.NULL if coefficients is None else coefficients,
                            ffi.NULL if ex.force is None else ptr(ex.force, "double *"))
        st = st.reshape(n, nst).astype(float)
        states = {s.name: self.state_value(s.name, st[:, i]) for i, s in enumerate(self.law.states)}
        inputs = {"y": y, "r": r, "r_dot": rd, "r_ddot": rdd}
        return Run(t, r, x, y, u, states, inputs, xdot, pres, self.law.scaled_states,
                   divergence_time(t, x, xdot, pres))

    def _excitation(self, cfg: Config, duration: float, case: EnvelopeCase | None) -> Excitation:
        """The run's inputs (``excitation``), kept per reference, period, length and case."""
        key = (cfg.reference, cfg.controller.sample_time, duration, case)
        got = self._references.get(key)
        if got is None:
            got = self._references[key] = excitation(cfg, duration, case)
        return got

    def run_metrics(self, cfg: Config, duration: float, coefficients=None,
                    case: EnvelopeCase | None = None) -> tuple[np.ndarray, float | None]:
        """The run of ``run_c`` reduced in C to the five robust metrics, without traces: (metrics,
        diverged_at). The metrics are those of ``host_sim.studies.robust.run_metrics`` on the traced
        run, bit for bit (numpy's pairwise sums, reproduced in the loop), ``diverged_at`` the time of
        the first non-finite plant state (None: finite)."""
        ffi, lib = self.ffi, self.lib
        T = cfg.controller.sample_time
        cfg = case_config(cfg, case)
        ex = self._excitation(cfg, duration, case)
        n = len(ex.r)
        x0, p0 = _start(cfg, cfg.plant, float(ex.r[0]))
        params = ffi.new("pma_plant_params_t *", params_to_c(cfg.plant))
        metrics = np.empty(5)

        def ptr(a):
            return ffi.cast("double *", ffi.from_buffer(a))

        k = int(lib.closed_loop_metrics(params, T, c_x0(x0), p0, ptr(ex.r), ptr(ex.r_dot), ptr(ex.r_ddot), n,
                                        ex.settled_from, ptr(metrics),
                                        ffi.NULL if coefficients is None else coefficients,
                                        ffi.NULL if ex.force is None else ptr(ex.force)))
        return metrics, (None if k == n else float(k * T))

    def run_python(self, cfg: Config, duration: float) -> Run:
        """The same run stepped from Python, calling the generated step through cffi each period."""
        ffi, lib, law = self.ffi, self.lib, self.law
        st = ffi.new(f"{law.prefix}_state_t *")
        step = getattr(lib, f"{law.prefix}_step")
        init = getattr(lib, f"{law.prefix}_init")
        names = [s.name for s in law.states]
        q, out = self.to_c, law.output.name
        run = run_python(cfg, lambda y, r, rd, rdd: self.state_value(out, step(st, q("y", y), q("r", r),
                                                                            q("r_dot", rd), q("r_ddot", rdd))),
                         lambda y0, u0: init(st, q("y", y0), q(out, u0)),
                         lambda: {nm: self.state_value(nm, getattr(st, nm)) for nm in names}, duration)
        run.scaled = law.scaled_states
        return run


def true_disturbance(cfg: Config, run: Run) -> np.ndarray:
    """The lumped disturbance d* = x2' - g0 u of eq. (3) along a run, from the plant's state.

    ``u`` here is the muscle pressure the plant actually has (equal to the command with an
    ideal valve), so this is what the ESO's d_hat estimates.
    """
    p = cfg.plant
    m = p.mass + p.load
    b = np.where(run.xdot >= 0.0, p.b0i + p.b1i * run.pressure, p.b0d + p.b1d * run.pressure)
    acc = (p.f0 + p.f1 * run.pressure - m * p.gravity - b * run.xdot - (p.k0 + p.k1 * run.pressure) * run.x) / m
    return acc - cfg.controller.g0 * run.pressure


def run_reference(cfg: Config, law: DiscreteLaw, duration: float) -> Run:
    """The float64 reference controller in the Python loop."""
    ref = Float64Reference(law)
    holder: dict = {}

    def init(y0, u0):
        holder["st"] = {k: float(v) for k, v in ref.initial_state(y0, u0).items()}

    def step(y, r, rd, rdd):
        u, nxt, _ = ref.step(holder["st"], {"y": y, "r": r, "r_dot": rd, "r_ddot": rdd})
        holder["st"] = {k: float(v) for k, v in nxt.items()}
        return float(u)

    run = run_python(cfg, step, init, lambda: dict(holder["st"]), duration)
    run.scaled = law.scaled_states
    return run


class ClosedLoopRanges:
    """The host's range provider (``codegen.pipeline.RangeProvider``): the state ranges the float32
    build of the same law visits in closed loop on the plant, at the configured load and the paper's
    loads (what a fixed-point format is scaled for).

    It keeps the float32 builds it made (``float32_loop``), so a caller that also runs that build
    (verify's fixed-point comparison loop) renders and builds it once."""

    def __init__(self) -> None:
        self._loops: dict[tuple[Config, str], LoopModule] = {}

    def float32_loop(self, cfg: Config, kind: str = "eso-stc") -> LoopModule:
        """The float32 build of ``cfg``'s law without a target (``pipeline.as_float32``)."""
        key = (as_float32(cfg), kind)
        if key not in self._loops:
            self._loops[key] = LoopModule.build_rendered(render_full(*key))
        return self._loops[key]

    def __call__(self, cfg: Config, kind: str = "eso-stc") -> StateRanges:
        lm = self.float32_loop(cfg, kind)
        float_cfg = as_float32(cfg)
        ranges: dict[str, tuple[float, float]] = {}
        for load in sorted({cfg.plant.load, *PAPER_LOADS}):
            run = lm.run_c(with_load(float_cfg, load), cfg.verify.duration)
            for name, values in run.states.items():
                lo, hi = float(values.min()), float(values.max())
                old = ranges.get(name, (lo, hi))
                ranges[name] = (min(old[0], lo), max(old[1], hi))
        # a state the float32 law stores scaled (d_bar = d_hat / g0) also under its model name, so a
        # law that stores it unscaled finds its range
        for stored, name, g in lm.law.scaled_states:
            lo, hi = ranges[stored]
            ranges.setdefault(name, (lo * g, hi * g))
        return StateRanges.from_dict(ranges)


def closed_loop_state_ranges(cfg: Config, kind: str = "eso-stc") -> StateRanges:
    """The closed-loop state ranges of ``ClosedLoopRanges``, from a build made for this call."""
    return ClosedLoopRanges()(cfg, kind)


def rendered_for(cfg: Config, kind: str = "eso-stc", ranges: ClosedLoopRanges | None = None) -> Rendered:
    """``codegen.pipeline.render_full`` with the host's range provider (``ranges``: one whose
    float32 builds the caller reuses; by default a new one)."""
    return render_full(cfg, kind, ranges if ranges is not None else ClosedLoopRanges())
