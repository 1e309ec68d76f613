"""``esostc reproduce``: the paper's experiments on the simulated muscle, its runs and numbers (nothing
written: ``reproduce_output`` writes the figures, CSV and report.md).

Two plants, both the config's ``[plant]`` with only the valve replaced (its ``valve_tau``,
``delay`` and ``valve_rate`` are set here, not read from the config):

* ``IDEAL``: the ideal valve (the muscle pressure is the command);
* ``REGULATOR``: a Festo VPPM-class proportional pressure regulator, the valve of the paper's rig.
  Such a regulator closes its own pressure loop through a piloted valve; into the volume of a
  20 mm muscle its pressure follows a step like a first-order lag of 10-20 ms, behind a dead
  time of 1-2 ms (the regulator's electronics and the tubing). ``REGULATOR`` takes the middle of
  each (15 ms, 1.5 ms), both inside ``examples/paper.toml``'s ``[uncertainty]`` ranges. No slew
  limit: at 0.25 Hz the reference asks for about 1 bar/s, far below a regulator's flow limit.

On each plant: Table 1 (ESO-STC, STC, PID at the config's load), every controller at the
paper's loads (Fig. 4 and 5), and the paper's four claims judged from those numbers
(``claims``: each verdict computed, never written by hand), on the settled metrics, again on the
whole-run ones (start-up included, as the paper's eq. 36-37) and, settled, with ``NOISE`` of sensor
noise on ``NOISE_SEEDS`` seeds: a verdict that differs between the metrics, or with the noise, or
from seed to seed (a margin below the run-to-run scatter) is reported as such. Then the settled Error_b of every
controller against the valve lag ``LAG_SWEEP`` at the regulator's delay, with the controllers of
a tuned config (``tuned.toml`` beside the config, or ``tuned=``) beside the config's.

Every run is the generated C in the C closed loop, starting bumpless (``<prefix>_init(st, y0,
u0)`` with the muscle at rest held by u0; ``host_sim/loop/csrc/closed_loop.c``). About 100 runs of
8 s at about 7 ms each: one process; a Dask cluster would cost more to start than it saves.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from codegen.config import Config, default_duration
from codegen.constants import KINDS, PAPER_LOADS
from host_sim.loop.simulate import Run, true_disturbance

from .comparison import (
    LABELS,
    PAPER_TABLE1,
    Metrics,
    Simulator,
    fmt_metric,
    metrics,
)


@dataclass(frozen=True)
class Valve:
    """The valve of a reproduce plant: the three [plant] keys it sets."""

    name: str           # key and file-name suffix
    title: str
    valve_tau: float    # s
    delay: float        # s
    valve_rate: float = 0.0   # bar/s, 0: no slew limit

    def apply(self, cfg: Config, valve_tau: float | None = None) -> Config:
        tau = self.valve_tau if valve_tau is None else valve_tau
        return dataclasses.replace(cfg, plant=dataclasses.replace(
            cfg.plant, valve_tau=tau, delay=self.delay, valve_rate=self.valve_rate))

    def describe(self) -> str:
        if not (self.valve_tau or self.delay or self.valve_rate):
            return "the muscle pressure is the command"
        slew = f", slew limit {self.valve_rate:g} bar/s" if self.valve_rate else ", no slew limit"
        return f"first-order lag {self.valve_tau * 1e3:g} ms, transport delay {self.delay * 1e3:g} ms{slew}"


IDEAL = Valve("ideal", "ideal valve", 0.0, 0.0)


# A Festo VPPM-class proportional pressure regulator (the paper's valve): lag 10-20 ms, dead time
# 1-2 ms into a muscle's volume; the middle of each (module docstring).
REGULATOR = Valve("regulator", "pressure regulator", 0.015, 0.0015)


PLANTS = (IDEAL, REGULATOR)


# The class REGULATOR stands for: every lag and delay of these (s), to show how much a verdict
# with the valve lag rests on the regulator's exact figures.
REGULATOR_CLASS = tuple((tau, delay) for tau in (0.010, 0.015, 0.020) for delay in (0.001, 0.0015, 0.002))


LAG_SWEEP = tuple(0.005 * i for i in range(9))     # s: valve lags of the sweep, 0..40 ms


# claim 2: "close" = each settled error within a factor 1.25 (25 %). The paper's Table 1 gives the
# two equal; the smallest gap it does rank (PID's Error_b over the ESO-STC's) is a factor 1.625.
CLOSE = 1.25


DISTURBANCE_AVERAGE = 0.02   # s: moving average of the lumped disturbance before its rate is taken


# the noisy judgement: the sensor noise (m; the top of examples/paper.toml's [uncertainty]) and the seeds
# (plant.seed + 0 .. NOISE_SEEDS - 1) whose spread is the run-to-run scatter a verdict is held against
NOISE = 5e-6
NOISE_SEEDS = 5


TUNED_NAME = "tuned.toml"


@dataclass(frozen=True)
class Finding:
    """One claim on one plant: whether it holds (None: undecidable) and the numbers deciding it."""

    holds: bool | None
    numbers: str


@dataclass(frozen=True)
class Claim:
    number: int
    title: str
    criterion: str
    findings: dict          # plant name -> Finding
    regulators: dict = field(default_factory=dict)   # (valve_tau, delay) of REGULATOR_CLASS -> holds
    whole: dict = field(default_factory=dict)        # plant name -> Finding on the whole-run metrics
    noisy: dict = field(default_factory=dict)        # plant name -> holds per noise seed (settled)

    @property
    def verdict(self) -> str:
        return verdict(self.findings[IDEAL.name].holds, self.findings[REGULATOR.name].holds)

    @property
    def whole_verdict(self) -> str:
        """The verdict on the whole-run metrics (the start-up included)."""
        return verdict(self.whole[IDEAL.name].holds, self.whole[REGULATOR.name].holds)

    def seeds_holding(self, plant: str) -> tuple[int, int]:
        """(seeds on which the claim holds with the noise, seeds deciding it) on ``plant``."""
        decided = [h for h in self.noisy.get(plant, ()) if h is not None]
        return sum(1 for h in decided if h), len(decided)

    @property
    def noisy_verdict(self) -> str:
        """The verdict with the noise: that of every seed when they agree on each plant, else
        ``SCATTER``."""
        held = []
        for p in PLANTS:
            k, n = self.seeds_holding(p.name)
            if n == 0 or n < len(self.noisy.get(p.name, ())):
                held.append(None)
            elif 0 < k < n:
                return SCATTER
            else:
                held.append(k == n)
        return verdict(*held)

    def caveats(self) -> list[str]:
        """What the verdict rests on, where another judgement differs (empty: it stands on all three)."""
        out = []
        if self.whole and self.whole_verdict != self.verdict:
            out.append(f"flips with the metric: {self.whole_verdict} on the whole-run one")
        if self.noisy:
            nv = self.noisy_verdict
            if nv == SCATTER:
                split = ", ".join(f"{p.title} {k} of {n}" for p in PLANTS
                                  for k, n in [self.seeds_holding(p.name)] if 0 < k < n)
                out.append(f"rests on a margin below the run-to-run scatter: with {NOISE * 1e6:g} um of noise it "
                           f"holds on some seeds only ({split})")
            elif nv != self.verdict:
                out.append(f"flips with sensor noise: {nv} with {NOISE * 1e6:g} um")
        return out


VERDICTS = ("supported", "not supported", "supported only with the valve lag",
            "supported only with the ideal valve",
            "undecided (a run shorter than one reference period, or one whose plant diverged)")


SCATTER = "within the run-to-run scatter"


def verdict(ideal: bool | None, regulator: bool | None) -> str:
    """A claim's verdict from whether it holds with the ideal valve and with the regulator."""
    if ideal is None or regulator is None:
        return VERDICTS[4]
    if ideal and regulator:
        return VERDICTS[0]
    if not ideal and not regulator:
        return VERDICTS[1]
    return VERDICTS[2] if regulator else VERDICTS[3]


Table = dict   # load (kg) -> controller kind -> Metrics, of one plant


def settled_errors(m: Metrics) -> tuple[float, float]:
    return m.error_a_settled, m.error_b_settled


def whole_errors(m: Metrics) -> tuple[float, float]:
    """Error_a and Error_b over the whole run (the start-up included)."""
    return m.error_a, m.error_b


Errors = Callable[[Metrics], tuple[float, float]]


def all_finite(*xs: float) -> bool:
    return all(math.isfinite(x) for x in xs)


def _pair(m: Metrics, errors: Errors = settled_errors) -> str:
    a, b = errors(m)
    return f"{fmt_metric(a)} / {fmt_metric(b)}"


def pid_worst(table: Table, load: float, errors: Errors = settled_errors) -> Finding:
    """Claim 1: PID's settled Error_a and Error_b each above both the ESO-STC's and the STC's."""
    row = table[load]
    pid, eso, stc = (errors(row[k]) for k in ("pid", "eso-stc", "stc"))
    text = ", ".join(f"{LABELS[k]} {_pair(row[k], errors)}" for k in KINDS) + " m"
    if not all_finite(*pid, *eso, *stc):
        return Finding(None, text)
    return Finding(all(pid[i] > max(eso[i], stc[i]) for i in (0, 1)), text)


def stc_close(table: Table, load: float = 0.0, errors: Errors = settled_errors) -> Finding:
    """Claim 2: at ``load``, the STC's settled Error_a and Error_b each within CLOSE of the ESO-STC's."""
    eso, stc = errors(table[load]["eso-stc"]), errors(table[load]["stc"])
    pair = f"ESO-STC {_pair(table[load]['eso-stc'], errors)}, STC {_pair(table[load]['stc'], errors)} m"
    if not all_finite(*eso, *stc) or min(*eso, *stc) <= 0.0:
        return Finding(None, pair)
    ratios = [stc[i] / eso[i] for i in (0, 1)]
    text = (f"{pair}: "
            f"STC / ESO-STC = {ratios[0]:.3g} (Error_a), {ratios[1]:.3g} (Error_b)")
    return Finding(all(max(r, 1.0 / r) <= CLOSE for r in ratios), text)


def worst_errors(table: Table, kind: str, loads, errors: Errors = settled_errors) -> tuple[float, float]:
    vals = [errors(table[ld][kind]) for ld in loads]
    return (max(v[0] for v in vals), max(v[1] for v in vals)) if all_finite(*(x for v in vals for x in v)) \
        else (math.nan, math.nan)


def eso_most_robust(table: Table, loads=PAPER_LOADS, errors: Errors = settled_errors) -> Finding:
    """Claim 3: the ESO-STC's worst settled Error_a and worst Error_b over the loads each below the
    STC's and the PID's (robust performance over the load range)."""
    worst = {k: worst_errors(table, k, loads, errors) for k in KINDS}
    text = "worst over the loads: " + ", ".join(
        f"{LABELS[k]} {fmt_metric(worst[k][0])} / {fmt_metric(worst[k][1])}" for k in KINDS) + " m"
    growth = []
    for k in KINDS:
        b0, b1 = errors(table[loads[0]][k])[1], errors(table[loads[-1]][k])[1]
        if all_finite(b0, b1) and b0 > 0.0:
            growth.append(f"{LABELS[k]} {100.0 * (b1 / b0 - 1.0):+.1f} %")
    if growth:
        text += f"; Error_b from {loads[0]:g} to {loads[-1]:g} kg: " + ", ".join(growth)
    if not all_finite(*(x for w in worst.values() for x in w)):
        return Finding(None, text)
    eso = worst["eso-stc"]
    return Finding(all(eso[i] < min(worst["stc"][i], worst["pid"][i]) for i in (0, 1)), text)


def error_grows(table: Table, loads=PAPER_LOADS, errors: Errors = settled_errors) -> Finding:
    """Claim 4: the ESO-STC's settled Error_a and Error_b each increase from each load to the next."""
    vals = [errors(table[ld]["eso-stc"]) for ld in loads]
    text = "ESO-STC " + ", ".join(f"{ld:g} kg {fmt_metric(a)} / {fmt_metric(b)}"
                                  for ld, (a, b) in zip(loads, vals)) + " m"
    if not all_finite(*(x for v in vals for x in v)):
        return Finding(None, text)
    return Finding(all(vals[j + 1][i] > vals[j][i] for j in range(len(vals) - 1) for i in (0, 1)), text)


def _paper_gap() -> float:
    """The smallest ratio between the paper's Table 1 figures of two controllers it ranks."""
    return min(max(a, b) / min(a, b) for k1, p1 in PAPER_TABLE1.items() for k2, p2 in PAPER_TABLE1.items()
               if k1 < k2 and p1 != p2 for a, b in zip(p1, p2))


def claims(tables: dict, load: float, regulators: dict | None = None, noisy: dict | None = None) -> list[Claim]:
    """The paper's four claims judged on ``tables`` (plant name -> Table; also on their whole-run metrics);
    ``load`` is Table 1's; ``regulators``: (valve_tau, delay) -> Table of the regulator class, judged
    alike; ``noisy``: plant name -> one Table per noise seed, judged on each."""
    def on_each(f, *a):
        return {p.name: f(tables[p.name], *a) for p in PLANTS}
    found = [
        Claim(1, "PID is the worst", "PID's settled Error_a and Error_b each larger than both the ESO-STC's "
              "and the STC's (Table 1 analogue)", on_each(pid_worst, load)),
        Claim(2, "the STC is close to the ESO-STC without load", f"at 0 kg the STC's settled Error_a and "
              f"Error_b each within a factor {CLOSE:g} of the ESO-STC's (the paper's Table 1 has them equal; "
              f"the smallest gap it ranks, PID's Error_b over the ESO-STC's, is a factor {_paper_gap():.3g})",
              on_each(stc_close, 0.0)),
        Claim(3, "the ESO-STC is more robust under load", "over the loads "
              + ", ".join(f"{ld:g}" for ld in PAPER_LOADS) + " kg the ESO-STC's worst settled Error_a and worst "
              "Error_b each smaller than the STC's and the PID's", on_each(eso_most_robust)),
        Claim(4, "the error grows with the load", "the ESO-STC's settled Error_a and Error_b each increase "
              "from " + " to ".join(f"{ld:g}" for ld in PAPER_LOADS) + " kg", on_each(error_grows)),
    ]
    judges = ((pid_worst, (load,)), (stc_close, (0.0,)), (eso_most_robust, ()), (error_grows, ()))
    for c, (judge, a) in zip(found, judges):
        c.regulators.update({key: judge(t, *a).holds for key, t in (regulators or {}).items()})
        c.whole.update({p.name: judge(tables[p.name], *a, errors=whole_errors) for p in PLANTS})
        c.noisy.update({name: tuple(judge(t, *a).holds for t in seeds) for name, seeds in (noisy or {}).items()})
    return found


def _state(run: Run, name: str) -> np.ndarray:
    """A controller state in the model's unit (however the law stores it)."""
    model_state = getattr(run, "model_state", None)
    return model_state(name) if model_state is not None else run.states[name]


@dataclass(frozen=True)
class ObserverLimit:
    """What limits the ESO-STC, from the config's gains and the settled ideal-valve run."""

    poles: tuple            # observer poles, rad/s
    slow: float             # the slowest (real) pole, rad/s
    c1: float
    b1_b3: float            # beta1 / beta3, s^2
    noise_gain: float       # beta2 / g0, bar/m
    quantum: float          # sensor count, m
    noise: float            # sensor noise standard deviation, m
    h_max: float            # peak rate of the lumped disturbance (averaged), m/s^3
    v_err: float            # measured max |x2 - x2_hat|, m/s
    error_b: float          # ESO-STC settled Error_b, m
    stc_error_b: float      # STC settled Error_b, m

    @classmethod
    def of(cls, cfg: Config, run: Run, eso: Metrics, stc: Metrics) -> "ObserverLimit":
        c = cfg.controller
        poles = np.roots([1.0, c.beta1, c.beta2, c.beta3])
        poles = tuple(sorted(poles, key=lambda p: (abs(p.real), p.imag)))
        sel = run.t >= 1.0 / cfg.reference.frequency - 1e-12
        h_max = v_err = math.nan
        n = max(1, int(round(DISTURBANCE_AVERAGE / c.sample_time)))
        if np.count_nonzero(sel) > 2 * n + 2:
            d = np.convolve(true_disturbance(cfg, run), np.ones(n) / n, mode="same")
            h = np.gradient(d, c.sample_time)[sel][n:-n]
            h_max = float(np.max(np.abs(h)))
            v_err = float(np.max(np.abs(run.xdot - _state(run, "x2_hat"))[sel]))
        p = cfg.plant
        return cls(poles, float(poles[0].real), c.c1, c.beta1 / c.beta3, c.beta2 / c.g0,
                   p.sensor_range / 2 ** p.sensor_bits, p.sensor_noise, h_max, v_err,
                   eso.error_b_settled, stc.error_b_settled)

    def markdown(self) -> str:
        poles = ", ".join(f"{z.real:.3g}" if abs(z.imag) < 1e-9 else f"{z.real:.3g} +/- {z.imag:.4g}j"
                          for z in self.poles if z.imag >= 0.0)
        v_pred = self.b1_b3 * self.h_max
        noise = (f"; the sensor noise of {self.noise:g} m rms becomes {self.noise * self.noise_gain:.3g} bar rms"
                 if self.noise > 0.0 else "")
        return f"""The STC baseline is the same law with the same gains, its velocity from a filtered difference
of the position and no disturbance estimate: where the ESO-STC loses to it, the difference is the
extended state observer's. From the config's gains:

- **Slow observer pole.** The roots of `s^3 + beta1 s^2 + beta2 s + beta3` are {poles} rad/s.
  The slow one, {self.slow:.3g} rad/s (time constant {-1e3 / self.slow:.3g} ms), is
  {self.c1 / -self.slow:.3g} times slower than the sliding surface (c1 = {self.c1:g} 1/s, 1/c1 =
  {1e3 / self.c1:.3g} ms): the disturbance estimate trails what the surface is asked to follow.
- **Velocity estimate.** For a lumped disturbance changing at the rate h, the observer's velocity
  error settles to (beta1/beta3) h = {self.b1_b3:.4g} s^2 times h. On the settled ideal-valve run h
  ({DISTURBANCE_AVERAGE * 1e3:g} ms average of the plant's d*) peaks at {self.h_max:.3g} m/s^3: predicted
  {v_pred:.3g} m/s, measured max |x2 - x2_hat| {self.v_err:.3g} m/s. The surface turns it into a
  position error of about (velocity error) / c1 = {v_pred / self.c1:.3g} m, against the ESO-STC's
  settled Error_b of {fmt_metric(self.error_b)} m; the STC's filtered difference makes {fmt_metric(self.stc_error_b)} m.
- **Sensor noise.** The `-beta2 e` term of eq. (23) puts beta2/g0 = {self.noise_gain:.4g} bar/m of the
  measurement straight into the command: one sensor count ({self.quantum:.4g} m) moves it by
  {self.quantum * self.noise_gain:.3g} bar{noise}."""


@dataclass
class Results:
    cfg: Config
    duration: float
    load: float                             # Table 1's load (the config's)
    tables: dict                            # plant name -> Table
    runs: dict                              # plant name -> load -> kind -> Run
    sweep: dict                             # series label -> (settled Error_b per LAG_SWEEP, tuned?)
    tuned: str | None = None                # the tuned config's path, when its controllers ran
    tuned_same: tuple = ()                  # kinds of the tuned config equal to the config's
    regulators: dict = field(default_factory=dict)   # (valve_tau, delay) of REGULATOR_CLASS -> Table
    noisy: dict = field(default_factory=dict)        # plant name -> one Table per noise seed (NOISE)
    claims: list = field(default_factory=list)
    observer: ObserverLimit | None = None

    def table1(self, plant: str) -> list[Metrics]:
        return [self.tables[plant][self.load][k] for k in KINDS]

    def divergences(self) -> list[str]:
        """Each run of the tables whose plant state went non-finite: where, and when."""
        return [f"{p.title}, {LABELS[k]}, load {ld:g} kg, at t = {run.diverged_at:g} s"
                for p in PLANTS for ld, by_kind in self.runs[p.name].items() for k, run in by_kind.items()
                if run.diverged_at is not None]

    def runs_count(self) -> int:
        return sum(len(by_kind) for p in PLANTS for by_kind in self.runs[p.name].values())


def default_tuned(cfg: Config) -> Path | None:
    """``tuned.toml`` beside the config (``examples/tuned.toml`` for the default), when it exists."""
    if not cfg.source:
        return None
    p = Path(cfg.source).resolve().parent / TUNED_NAME
    return p if p.is_file() and p != Path(cfg.source).resolve() else None


def _sweep(sim: Simulator, cfg: Config, kinds, duration: float) -> dict[str, list[float]]:
    return {k: [metrics(c, k, c.plant.load, sim.module(k).run_c(c, duration)).error_b_settled
                for c in (REGULATOR.apply(cfg, lag) for lag in LAG_SWEEP)] for k in kinds}


SHARED = ("sample_time", "u_min", "u_max", "number_format")    # [controller] keys the baselines use


def same_controller(a: Config, b: Config, kind: str) -> bool:
    """Whether ``kind`` is the same controller in both configs (its generated C would be)."""
    if kind == "eso-stc":
        return a.codegen_hash(kind) == b.codegen_hash(kind)
    section = "stc" if kind == "stc" else "pid"
    return (getattr(a, section) == getattr(b, section) and a.ranges == b.ranges and a.target == b.target
            and all(getattr(a.controller, k) == getattr(b.controller, k) for k in SHARED))


def run_all(cfg: Config, duration: float | None = None, tuned: Config | None = None,
            tuned_path: str | None = None) -> Results:
    """Every run and every number of the report (nothing written)."""
    sim = Simulator(cfg)
    dur = duration if duration is not None else default_duration(cfg)
    load = cfg.plant.load
    loads = sorted({load, *PAPER_LOADS})
    tables: dict = {}
    runs: dict = {}
    for plant in PLANTS:
        pc = plant.apply(cfg)
        runs[plant.name] = {ld: {k: sim.module(k).run_c(loaded(pc, ld), dur)
                                 for k in KINDS} for ld in loads}
        tables[plant.name] = {ld: {k: metrics(loaded(pc, ld), k, ld, r) for k, r in by_kind.items()}
                              for ld, by_kind in runs[plant.name].items()}
    regulators = {}
    for tau, delay in REGULATOR_CLASS:
        if (tau, delay) == (REGULATOR.valve_tau, REGULATOR.delay):
            regulators[(tau, delay)] = tables[REGULATOR.name]
            continue
        pc = dataclasses.replace(REGULATOR, delay=delay).apply(cfg, tau)
        regulators[(tau, delay)] = table_at_loads(sim, pc, loads, dur)
    noisy = {plant.name: [table_at_loads(sim, noisy_plant(plant.apply(cfg), i), loads, dur)
                          for i in range(NOISE_SEEDS)] for plant in PLANTS}
    sweep = {LABELS[k]: (v, False) for k, v in _sweep(sim, cfg, KINDS, dur).items()}
    same: tuple = ()
    if tuned is not None:
        # the tuned controllers on the config's plant and reference
        hybrid = dataclasses.replace(tuned, plant=cfg.plant, reference=cfg.reference)
        differ = tuple(k for k in KINDS if not same_controller(hybrid, cfg, k))
        same = tuple(k for k in KINDS if k not in differ)
        tuned_sweep = _sweep(Simulator(hybrid), hybrid, differ, dur)
        sweep.update({f"{LABELS[k]} (tuned)": (v, True) for k, v in tuned_sweep.items()})
    res = Results(cfg, dur, load, tables, runs, sweep, tuned_path if tuned is not None else None, same,
                  regulators=regulators, noisy=noisy)
    res.claims = claims(tables, load, regulators, noisy)
    ideal = IDEAL.apply(cfg)
    res.observer = ObserverLimit.of(loaded(ideal, load), runs[IDEAL.name][load]["eso-stc"],
                                    tables[IDEAL.name][load]["eso-stc"], tables[IDEAL.name][load]["stc"])
    return res


def noisy_plant(cfg: Config, i: int) -> Config:
    """``cfg`` with ``NOISE`` of sensor noise from the seed plant.seed + ``i``."""
    return dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, sensor_noise=NOISE,
                                                              seed=cfg.plant.seed + i))


def table_at_loads(sim: Simulator, cfg: Config, loads, duration: float) -> Table:
    """The Table of every controller at ``loads`` on ``cfg``'s plant (its valve, noise and seed)."""
    return {ld: {k: metrics(c, k, ld, sim.module(k).run_c(c, duration)) for k in KINDS}
            for ld, c in ((ld, loaded(cfg, ld)) for ld in loads)}


def loaded(cfg: Config, load: float) -> Config:
    return dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, load=float(load)))
