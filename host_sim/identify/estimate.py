"""Grey-box identification of the three-element muscle model (paper eq. 1-2, with the valve) from logs.

What a position log can tell. Dividing eq. (1) by the moving mass ``m = mass + load`` leaves only
``(f0 - m g) / m``, ``f1 / m``, ``k / m`` and ``b / m``: the mass itself is not separable from a
log of the command and the position. It is taken from the config (the user weighs it), and the
estimates are those parameters times that mass. The input gain ``g0 = f1 / m`` does not depend on it.

Method: an equation-error start (``host_sim.identify.start``) refined by output error,
``scipy.optimize.least_squares`` (trust region reflective, bounds) on the difference between each
logged position and the response of the project's C plant (``host_sim.identify.response``) to the
logged command, in the coordinates of ``host_sim.identify.coordinates`` (the delay continuous: the
C plant places the valve's target switch inside a period, so a fractional delay is a delay). Each
log's start position is a nuisance parameter (the log starts at rest there). The valve's lag and
the fast mechanical pole trade places on a nearly linear muscle (two basins of the cost): when the
first search leaves structure in the residual (more lags outside the whiteness band than noise
would), a second runs from the other basin (``host_sim.identify.start.swapped_start``) and the
lower cost wins.

Uncertainty: the covariance ``sigma^2 (J^T J)^-1`` of the Jacobian at the optimum, ``sigma`` from
the residual, carried to the reported coordinates, gives each key's 95 % interval (multiplicative
for a key reported as its logarithm). A requested key the logs do not excite (its interval wider
than its own magnitude, or a direction of ``J^T J`` that is numerically zero) is refused by name.
``sensor_noise`` is the residual's spread less the sensor's quantisation.
"""
from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import OptimizeResult, least_squares

from codegen.config import Config, PlantConfig
from codegen.errors import ConfigError

from .coordinates import MECHANICAL_KEYS, VALVE_KEYS, X0_UNIT, FitCoordinates, Scale, magnitude
from .fit import Z95, Whiteness, nrmse_fit, whiteness
from .log import BenchLog
from .response import initial_position, measured
from .start import equation_error_start, mechanical_lag, scaled_mechanics, swapped_start

ESTIMABLE_KEYS = MECHANICAL_KEYS + VALVE_KEYS
WIDTH_MAX = 1.0                # a 95 % half-width above this times the value's magnitude: not identified
LOG_WIDTH_MAX = math.log(2.0)  # a key reported as its logarithm known to less than a factor 2: not identified
CONDITION_MIN = 1e-10          # smallest singular value of J over its largest: numerically zero below
MAX_EVALUATIONS = 200          # output-error runs of the residual (each Jacobian costs one run per coordinate more)
# the cap on the plant's RK4 steps per period while searching (host_sim/loop/plant.py's auto_steps takes 4
# where the valve lag is a period or longer, 3 from ten periods on): 2 moves the response by about 1e-9 m
# (0.03 % of a 16-bit sensor's 3 um noise), and the last iterations on the config's integration then
# refine the fit as they did before the plant's integrator changed (benchmarks/identify_goal.py: a cap
# of 4, the same as the config's, left muscle D's g0 3 % off instead of 0.02 %)
FAST_SUBSTEPS = 2
POLISH_EVALUATIONS = 60        # runs of the last iterations, on the config's substeps
# the covariance's Jacobian: central differences at the estimate, this step relative to max(1, |coordinate|).
# least_squares' own (forward differences at sqrt(eps), kept from its last accepted step) moves the response
# by about 1e-10 m, the scale of the integrator's own error, which is not smooth in the parameters (a
# reversal located inside an RK4 step, the branch taken at rest): its std came out 2.3x too small on a
# 15 ms lag (tests/host/test_experiment.py, identify against the Fisher information)
JACOBIAN_STEP = 1e-6
PROGRESS_EVERY = 5.0           # s between two progress lines of the output-error fit
SECOND_BASIN_FRACTION = 0.15   # whiteness lags outside the band above which the other basin is searched too
SCALE_DRIFT_MAX = 4.0          # a common scale moved more than this factor from its start: searched again

Progress = Callable[[str], None]


def _quiet(message: str) -> None:
    """The progress function that says nothing."""


@dataclass(frozen=True)
class Estimate:
    """One estimated [plant] key: its value, standard deviation and 95 % interval."""

    key: str
    value: float
    std: float
    low: float
    high: float
    start: float                # the start of the output-error fit


@dataclass(frozen=True)
class LogFit:
    """How the identified model explains one log."""

    source: str
    fit: float                  # NRMSE fit, %
    y_model: np.ndarray         # the model's measurement (true position + the sensor's bias)
    residual: np.ndarray        # y - y_model
    whiteness: Whiteness
    x0: float                   # the start position fitted for this log, m


@dataclass(frozen=True)
class Identification:
    """What ``identify`` found: the plant with the estimates, their intervals, and the fits."""

    plant: PlantConfig          # the config's [plant] with the estimated keys (and sensor_noise) replaced
    estimates: tuple[Estimate, ...]
    g0: Estimate                # f1 / m, (m/s^2)/bar
    mass: float                 # mass + load of the config, kg: the scale of every estimate
    sigma: float                # residual standard deviation, m
    sensor_noise: float         # sigma less the quantisation, m
    fits: tuple[LogFit, ...]
    validation: LogFit | None
    start_delay: float          # s, the whole-period delay the start chose
    start_lag: float            # s, the valve lag it chose
    evaluations: int            # runs of the residual by least squares
    seconds: float
    at_bound: tuple[str, ...] = ()   # keys the fit left at their upper bound (the model strains to explain the log)

    def estimate(self, key: str) -> Estimate:
        return next(e for e in self.estimates if e.key == key)


def check_free(keys: Sequence[str], field: str = "--free") -> tuple[str, ...]:
    """``keys`` as the set to estimate: each an estimable [plant] key, once (``ConfigError(field)``)."""
    free: list[str] = []
    for key in keys:
        if key in ("mass", "load"):
            raise ConfigError(field, f"{key} is not separable from a position log (eq. 1 divided by the mass "
                                     "leaves only the parameters over it): weigh it and set [plant] mass, load")
        if key not in ESTIMABLE_KEYS:
            raise ConfigError(field, f"{key!r} is not a key identify estimates (one of {', '.join(ESTIMABLE_KEYS)})")
        if key in free:
            raise ConfigError(field, f"{key} is named twice")
        free.append(key)
    if not free:
        raise ConfigError(field, "names no key to estimate")
    return tuple(free)


def parse_free(values: Sequence[str], field: str = "--free") -> tuple[str, ...]:
    """The keys named in ``values`` (each comma-separated, as ``--free`` is given), checked by ``check_free``."""
    return check_free([k.strip() for v in values for k in v.split(",") if k.strip()], field)


def fit_start_position(plant: PlantConfig, dt: float, log: BenchLog) -> float:
    """The start position that makes ``plant``'s response closest to ``log`` (what a validation log
    needs: where it starts is a fact of the experiment, not of the model)."""
    x_start = initial_position(log.y, plant)
    res = least_squares(lambda c: log.y - measured(plant, dt, log.u, log.y, x_start + c[0] * X0_UNIT), [0.0],
                        x_scale="jac", max_nfev=30)
    return x_start + float(res.x[0]) * X0_UNIT


def log_fit(plant: PlantConfig, dt: float, log: BenchLog, x0: float | None = None) -> LogFit:
    """``plant``'s fit to ``log`` from ``x0`` (None: the best start position)."""
    x0 = fit_start_position(plant, dt, log) if x0 is None else x0
    y_model = measured(plant, dt, log.u, log.y, x0)
    residual = log.y - y_model
    return LogFit(log.source, nrmse_fit(log.y, y_model), y_model, residual, whiteness(residual), x0)


def identify(cfg: Config, logs: Sequence[BenchLog], free: Sequence[str], validate: BenchLog | None = None,
             progress: Progress = _quiet) -> Identification:
    """Estimate the ``free`` [plant] keys of ``cfg`` from ``logs`` (module docstring); ``validate``:
    a log kept out of the fit, on which the result is judged."""
    began = time.monotonic()
    free = check_free(free)
    if not logs:
        raise ConfigError("--log", "no log given")
    for log in logs:
        _check_moves(log, "--log")
    if validate is not None:
        _check_moves(validate, "--validate")
    dt = cfg.controller.sample_time
    base = cfg.plant
    # the search on a coarser integration (FAST_SUBSTEPS), the last iterations on the config's own
    fast = dataclasses.replace(base, substeps=min(base.substeps, FAST_SUBSTEPS))
    start, start_delay, start_lag = equation_error_start(fast, dt, logs, free, progress)
    origin = start
    oe = _OutputError(logs, dt, progress)
    progress(f"output error: least squares over {', '.join(free)} and {len(logs)} start position(s)")
    coords = FitCoordinates(start, free, dt, [initial_position(log.y, base) for log in logs])
    res = oe.fit(coords, coords.initial(), fast.substeps, MAX_EVALUATIONS)
    # the valve lag and the mechanical pole trade (host_sim.identify.start): when the first search leaves
    # structure in the residual, the other basin too, the lower cost kept
    found, x0s = coords.plant(res.x)
    other = swapped_start(found, dt, logs, free) if _leaves_structure(res.fun, logs) else None

    def again(restart: PlantConfig, why: str) -> None:
        """One more search from ``restart`` (the start positions found kept), the lower cost kept."""
        nonlocal start, coords, res
        progress(f"output error: again {why}")
        again_coords = FitCoordinates(restart, free, dt, x0s)
        again_res = oe.fit(again_coords, again_coords.initial(), fast.substeps, MAX_EVALUATIONS)
        if again_res.cost < res.cost:
            start, coords, res = restart, again_coords, again_res

    if other is not None:
        again(other, f"from the other basin, valve_tau {1e3 * other.valve_tau:.3g} ms (the first ended at "
                     f"{1e3 * found.valve_tau:.3g} ms)")
    # the common scale slides along the delay (its fast pole b / m trades against it, coordinates.py): a
    # search that still leaves structure and ran the scale far from the equation-error start is run once
    # more with that start's mechanical lag and delay, the valve lag it found kept
    found, x0s = coords.plant(res.x)
    drift = mechanical_lag(found) / mechanical_lag(origin)
    if _leaves_structure(res.fun, logs) and drift > 0.0 and max(drift, 1.0 / drift) > SCALE_DRIFT_MAX:
        third = dataclasses.replace(scaled_mechanics(found, tuple(k for k in free if k in MECHANICAL_KEYS), drift),
                                    delay=origin.delay)
        again(third, f"at the start's mechanical lag and delay (the search ended at {drift:.3g}x that lag)")
    if fast.substeps != base.substeps:
        progress(f"output error: the last iterations at [plant] substeps = {base.substeps}")
        res = oe.fit(coords, res.x, base.substeps, POLISH_EVALUATIONS)
    plant, x0s = coords.plant(res.x)
    plant = dataclasses.replace(plant, substeps=base.substeps)
    n = res.fun.shape[0]
    sigma = math.sqrt(float(res.fun @ res.fun) / max(n - res.x.shape[0], 1))
    names = list(free) + [f"the start of {log.source or 'the log'}" for log in logs]
    _check_excited(res.jac, names)          # a direction the fit itself found flat is refused
    cov_fit = _covariance(oe.jacobian(coords, res.x, base.substeps), sigma, names)
    g = coords.reporting_jacobian(res.x)
    cov = g @ cov_fit @ g.T
    reported = coords.reported_coordinates(res.x)
    estimates = tuple(_estimate(rep, float(reported[i]), math.sqrt(max(cov[i, i], 0.0)), getattr(start, rep.key))
                      for i, rep in enumerate(coords.reported))
    _check_identified(estimates, coords.reported, plant, dt, logs)
    quantum = base.sensor_range / math.ldexp(1.0, base.sensor_bits)
    noise = math.sqrt(max(sigma ** 2 - quantum ** 2 / 12.0, 0.0))
    plant = dataclasses.replace(plant, sensor_noise=noise)
    fits = tuple(log_fit(plant, dt, log, x0) for log, x0 in zip(logs, x0s))
    checked = log_fit(plant, dt, validate) if validate is not None else None
    m = base.mass + base.load
    f1 = next((e for e in estimates if e.key == "f1"), None)
    g0 = (Estimate("g0", f1.value / m, f1.std / m, f1.low / m, f1.high / m, f1.start / m) if f1 is not None
          else Estimate("g0", base.f1 / m, 0.0, base.f1 / m, base.f1 / m, base.f1 / m))
    at_bound = tuple(rep.key for rep in coords.reported
                     if math.isfinite(rep.upper) and getattr(plant, rep.key) >= rep.upper * (1.0 - 1e-9))
    return Identification(plant, estimates, g0, m, sigma, noise, fits, checked, start_delay, start_lag,
                          oe.runs, time.monotonic() - began, at_bound)


def _leaves_structure(residual: np.ndarray, logs: Sequence[BenchLog]) -> bool:
    """Whether the residual of some log leaves more than ``SECOND_BASIN_FRACTION`` of its whiteness
    lags outside the band (a white one: about 1 in 20, more than 3 in 1.6 % of logs)."""
    ends = np.cumsum([log.y.shape[0] for log in logs])[:-1]
    return any(w.outside > SECOND_BASIN_FRACTION * len(w.autocorrelation)
               for w in (whiteness(part) for part in np.split(residual, ends)))


class _OutputError:
    """The output-error least squares on ``logs``: every run of the C plant counted, progress every
    ``PROGRESS_EVERY`` seconds."""

    def __init__(self, logs: Sequence[BenchLog], dt: float, progress: Progress):
        self.logs, self.dt, self.progress = logs, dt, progress
        self.runs, self.last = 0, time.monotonic()

    def residual(self, c: np.ndarray, coords: FitCoordinates, substeps: int) -> np.ndarray:
        plant, x0s = coords.plant(c)
        plant = dataclasses.replace(plant, substeps=substeps)
        self.runs += 1
        out = np.concatenate([log.y - measured(plant, self.dt, log.u, log.y, x0) for log, x0 in zip(self.logs, x0s)])
        if time.monotonic() - self.last > PROGRESS_EVERY:
            self.last = time.monotonic()
            self.progress(f"output error: {self.runs} runs of the C plant, residual "
                          f"{math.sqrt(np.mean(out ** 2)):.3g} m")
        return out

    def jacobian(self, coords: FitCoordinates, c: np.ndarray, substeps: int) -> np.ndarray:
        """d residual / d coordinate at ``c``: central differences of step ``JACOBIAN_STEP`` max(1, |c_i|),
        one-sided (inward) at a bound."""
        lower, upper = coords.bounds()
        base = self.residual(c, coords, substeps)
        cols = []
        for i in range(c.shape[0]):
            h = JACOBIAN_STEP * max(1.0, abs(float(c[i])))
            up, down = c.copy(), c.copy()
            up[i] = min(c[i] + h, upper[i])
            down[i] = max(c[i] - h, lower[i])
            f_up = self.residual(up, coords, substeps) if up[i] > c[i] else base
            f_down = self.residual(down, coords, substeps) if down[i] < c[i] else base
            cols.append((f_up - f_down) / (up[i] - down[i]))
        return np.stack(cols, axis=1)

    def fit(self, coords: FitCoordinates, c0: np.ndarray, substeps: int, max_nfev: int) -> OptimizeResult:
        """``scipy.optimize.least_squares`` from ``c0`` (clipped to the bounds) in ``coords``."""
        lower, upper = coords.bounds()
        x0 = np.clip(c0, lower, upper)
        # a candidate whose response blows up is a step the search rejects, not a warning for the user
        with np.errstate(over="ignore", invalid="ignore"):
            try:
                return least_squares(self.residual, x0, bounds=(lower, upper), x_scale="jac",
                                     method="trf", max_nfev=max_nfev, args=(coords, substeps))
            except ValueError:      # least_squares refuses a start whose residual is not finite
                if np.all(np.isfinite(self.residual(x0, coords, substeps))):
                    raise
                raise ConfigError("--log", "the model's response to the logs is not finite at the search's start "
                                           "(the plant blew up on their commands): check the logs' u and y columns "
                                           "and the config's [plant]") from None


def _check_moves(log: BenchLog, field: str) -> None:
    """ConfigError for a log whose position never changes: a railed or disconnected sensor, or a muscle that
    did not move, tells nothing of the plant (the fit would divide by its zero response)."""
    y = np.asarray(log.y, dtype=float)
    if y.size and not np.ptp(y) > 0.0:
        name = f"{log.source}: " if log.source else ""
        raise ConfigError(field, f"{name}the position never moves (y = {y[0]:g} m in every row): nothing to identify "
                                 "(a railed or disconnected sensor reads one value); log a run where the muscle moves")


def _check_excited(jac: np.ndarray, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """ConfigError when a direction of ``jac`` is numerically zero, naming the parameter that carries it
    most: the logs do not excite it. Else ``jac``'s singular values and right singular vectors."""
    _, s, vt = np.linalg.svd(np.asarray(jac, dtype=float), full_matrices=False)
    if s.size == 0 or not s[0] > 0.0:
        raise ConfigError("--log", f"the logs do not excite {names[0]}: the response does not depend on it")
    if s[-1] < CONDITION_MIN * s[0]:
        worst = names[int(np.argmax(np.abs(vt[-1])))]
        raise ConfigError("--log", f"too little excitation to identify {worst}: the response barely changes with "
                                   "it (or with a combination of it and the others); drop it from --free or log a "
                                   "richer experiment (esostc experiment)")
    return s, vt


def _covariance(jac: np.ndarray, sigma: float, names: list[str]) -> np.ndarray:
    """``sigma^2 (J^T J)^-1`` by the SVD of J (refused by ``_check_excited`` when J is flat)."""
    s, vt = _check_excited(jac, names)
    return (vt.T / s ** 2) @ vt * sigma ** 2


def _estimate(scale: Scale, coordinate: float, std: float, start: float) -> Estimate:
    """The estimate at its reported ``coordinate`` with that coordinate's standard deviation."""
    value = scale.value(coordinate)
    low, high = scale.value(coordinate - Z95 * std), scale.value(coordinate + Z95 * std)
    slope = value if scale.log else scale.unit
    return Estimate(scale.key, value, std * abs(slope), max(low, scale.lower), min(high, scale.upper), start)


def _check_identified(estimates: Sequence[Estimate], scales: Sequence[Scale], plant: PlantConfig, dt: float,
                      logs: Sequence[BenchLog]) -> None:
    """Refuse, naming them, the keys whose interval says the logs do not determine them."""
    vague = []
    for e, s in zip(estimates, scales):
        if not math.isfinite(e.std):
            wide = True
        elif s.log:
            wide = Z95 * e.std / max(e.value, 1e-300) > LOG_WIDTH_MAX
        else:
            wide = Z95 * e.std > WIDTH_MAX * max(abs(e.value), magnitude(e.key, plant, dt))
        if wide:
            vague.append(f"{e.key} ({e.value:.4g} +- {Z95 * e.std:.3g})")
    if vague:
        names = ", ".join(log.source or "the log" for log in logs)
        raise ConfigError("--log", f"{names}: too little excitation to identify {'; '.join(vague)}: drop it from "
                                   "--free or log a richer experiment (esostc experiment)")
