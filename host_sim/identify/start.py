"""The start of the output-error fit: equation error on the log's smoothed derivatives, then a search.

The log's position is smoothed and differentiated by a Savitzky-Golay filter
(``scipy.signal.savgol_filter``), the valve pressure computed from the command for a candidate
delay (whole periods) and lag, and eq. (1), linear in the mechanical parameters, solved by
``numpy.linalg.lstsq``. The derivative form is chosen over a discrete (ARX) response because its
coefficients are the grey-box keys themselves: the bilinear ``k1 P x`` and ``b1 P x'`` terms and
the damping switch on the sign of ``x'`` have no linear discrete-time form to map back. Every
candidate (the delays of ``DELAY_SEARCH``, the lags of ``LAG_SEARCH``, and the config's own plant)
is simulated, and the one whose response is closest to the log is kept: the whole-period delay search.

The mass term ``m x''`` is a few per cent of eq. (1) on a muscle as damped as the paper's (its fast
pole ``b / m`` is faster than the sample rate), so the derivatives fix the ratios of the
parameters well but their common scale poorly, and that scale trades against the delay: the two
are then searched in turn on the simulated response (``scipy.optimize.minimize_scalar`` over the
scale, the whole periods over the delay).

That trade has a second face: the valve's lag and the fast mechanical pole ``m / b`` both slow the
muscle's fast response, and on a nearly linear muscle the two are almost interchangeable (a long
valve lag behind a stiff, heavily damped muscle, or a short one behind forces several times too
small). ``swapped_start`` is the start in the other basin: the two time constants exchanged, the
common scale then searched again; the output-error fit runs from both and keeps the better.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import lfilter, lfiltic, savgol_filter

from codegen.config import PlantConfig
from codegen.config.schema import VALVE_TAU_MAX

from .coordinates import MECHANICAL_KEYS, key_sign
from .log import BenchLog
from .response import initial_position, measured, rest_pressure

DELAY_SEARCH = 0.01            # s: whole-period delays 0..this tried (and the config's)
LAG_SEARCH = (0.0, 0.003, 0.01, 0.03, 0.1)   # s: valve lags tried (and the config's)
SCALE_SEARCH = (0.1, 10.0)     # the common scale factors searched
SMOOTH_WINDOW = 0.031          # s: the Savitzky-Golay window
SMOOTH_ORDER = 3
SCALE_PASSES = 2               # scale, then delay, searched in turn this many times
SWAP_RATIO_MIN = 1.5           # valve lag and mechanical lag this close: one basin, no swapped start
DAMPING_KEYS = ("b0i", "b0d")  # the damping the mechanical lag is read from (with b1i, b1d)

Progress = Callable[[str], None]


def valve_pressure(plant: PlantConfig, dt: float, u: np.ndarray, delay_periods: int, lag: float,
                   p0: float) -> np.ndarray:
    """The muscle pressure at each sample for a whole-period delay and a lag (the valve's slew limit
    left out: a start needs no more), the valve at ``p0`` before the log."""
    c = np.clip(np.asarray(u, dtype=float), plant.p_min, plant.p_max)
    if delay_periods:
        c = np.concatenate([np.full(delay_periods, p0), c[:-delay_periods]])
    if lag <= 0.0:
        return np.concatenate([[p0], c[:-1]])
    a = math.exp(-dt / lag)
    num, den = [0.0, 1.0 - a], [1.0, -a]
    return lfilter(num, den, c, zi=lfiltic(num, den, [p0], [p0]))[0]


class _Derivatives:
    """One log's smoothed position and its first two derivatives (computed once per log)."""

    def __init__(self, log: BenchLog, plant: PlantConfig, dt: float, window: int):
        y = log.y - plant.sensor_bias
        self.u = log.u
        self.x = savgol_filter(y, window, SMOOTH_ORDER)
        self.v = savgol_filter(y, window, SMOOTH_ORDER, deriv=1, delta=dt)
        self.acc = savgol_filter(y, window, SMOOTH_ORDER, deriv=2, delta=dt)
        self.up, self.down = np.where(self.v >= 0.0, self.v, 0.0), np.where(self.v < 0.0, self.v, 0.0)


def _window(dt: float) -> int:
    return max(2 * int(round(SMOOTH_WINDOW / dt / 2.0)) + 1, SMOOTH_ORDER + 2)


def _regression(plant: PlantConfig, dt: float, logs: Sequence[_Derivatives], free_mech: tuple[str, ...],
                delay_periods: int, lag: float) -> dict[str, float]:
    """Eq. (1) solved for the free mechanical keys by least squares on the smoothed derivatives."""
    if not free_mech:
        return {}
    m = plant.mass + plant.load
    window = _window(dt)
    rows, rhs = [], []
    for d in logs:
        p = valve_pressure(plant, dt, d.u, delay_periods, lag, rest_pressure(plant, float(d.x[0])))
        p = savgol_filter(p, window, SMOOTH_ORDER)   # filtered as the position is
        # eq. (1): m x'' + m g = f0 + f1 P - (b0 + b1 P) x' - (k0 + k1 P) x - F_c tanh(x' / v_c), each term's column
        columns = {"f0": np.ones_like(d.x), "f1": p, "k0": -d.x, "k1": -p * d.x, "b0i": -d.up, "b1i": -p * d.up,
                   "b0d": -d.down, "b1d": -p * d.down, "friction": -np.tanh(d.v / plant.friction_velocity)}
        target = m * (d.acc + plant.gravity)
        for key in MECHANICAL_KEYS:
            if key not in free_mech:
                target = target - getattr(plant, key) * columns[key]
        keep = slice(window, -window)       # the filter's edges are extrapolated
        rows.append(np.column_stack([columns[k][keep] for k in free_mech]))
        rhs.append(target[keep])
    if not rows:
        return {}
    solution = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    return {k: float(v) for k, v in zip(free_mech, solution)}


def _feasible(plant: PlantConfig, values: dict[str, float]) -> PlantConfig:
    """``plant`` with ``values``, each within its key's sign (a start from noisy derivatives may leave it:
    a positive key keeps the config's value, a non-negative one goes to 0)."""
    fixed = {}
    for key, v in values.items():
        sign = key_sign(key)
        if sign == "positive" and not v > 0.0:
            v = abs(getattr(plant, key))
        elif sign == "nonneg" and not v >= 0.0:
            v = 0.0
        fixed[key] = v
    return dataclasses.replace(plant, **fixed)


def output_cost(plant: PlantConfig, dt: float, logs: Sequence[BenchLog]) -> float:
    """The sum of squared misses of ``plant``'s response from each log's first position (inf for a candidate
    whose response blows up: compared, not warned about)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return sum(float(np.sum((log.y - measured(plant, dt, log.u, log.y, initial_position(log.y, plant))) ** 2))
                   for log in logs)


def scaled_mechanics(plant: PlantConfig, free_mech: tuple[str, ...], factor: float) -> PlantConfig:
    """The free mechanical keys times ``factor`` (f0 as ``f0 - m g``): with all of them free, the same
    static balance and slow response, and a fast mechanical pole ``b / m`` ``factor`` times faster."""
    mg = (plant.mass + plant.load) * plant.gravity
    return dataclasses.replace(plant, **{k: (mg + factor * (plant.f0 - mg)) if k == "f0" else factor * getattr(plant, k)
                                         for k in free_mech})


def _best_scale(plant: PlantConfig, dt: float, logs: Sequence[BenchLog], free_mech: tuple[str, ...]) -> PlantConfig:
    """``plant`` scaled (``scaled_mechanics``) by the factor, within ``SCALE_SEARCH``, whose response is closest."""
    if not free_mech:
        return plant
    found = minimize_scalar(lambda s: output_cost(scaled_mechanics(plant, free_mech, math.exp(s)), dt, logs),
                            bounds=(math.log(SCALE_SEARCH[0]), math.log(SCALE_SEARCH[1])), method="bounded",
                            options={"xatol": 0.01})
    candidate = scaled_mechanics(plant, free_mech, math.exp(float(found.x)))
    return candidate if output_cost(candidate, dt, logs) < output_cost(plant, dt, logs) else plant


def _best_delay(plant: PlantConfig, dt: float, logs: Sequence[BenchLog], delays: Sequence[float]) -> PlantConfig:
    costs = [output_cost(dataclasses.replace(plant, delay=d), dt, logs) for d in delays]
    return dataclasses.replace(plant, delay=delays[int(np.nanargmin(costs))])


def equation_error_start(plant: PlantConfig, dt: float, logs: Sequence[BenchLog], free: tuple[str, ...],
                         progress: Progress) -> tuple[PlantConfig, float, float]:
    """``(plant, delay, lag)``: the start, and the whole-period delay and the lag the equation-error
    candidates chose (module docstring)."""
    free_mech = tuple(k for k in free if k in MECHANICAL_KEYS)
    delays = [plant.delay]
    if "delay" in free:
        delays = sorted({*(k * dt for k in range(int(round(DELAY_SEARCH / dt)) + 1)), round(plant.delay / dt) * dt})
    lags = sorted({*LAG_SEARCH, plant.valve_tau}) if "valve_tau" in free else [plant.valve_tau]
    progress(f"start: equation error for {len(delays)} delays x {len(lags)} valve lags, each simulated")
    window = _window(dt)
    derivatives = [_Derivatives(log, plant, dt, window) for log in logs if log.y.shape[0] > 2 * window]
    best_cost, start = output_cost(plant, dt, logs), plant   # the config's own plant is a candidate too
    for delay in delays:
        for lag in lags:
            values = _regression(plant, dt, derivatives, free_mech, int(round(delay / dt)), lag)
            candidate = dataclasses.replace(_feasible(plant, values), delay=delay, valve_tau=lag)
            cost = output_cost(candidate, dt, logs)
            if math.isfinite(cost) and cost < best_cost:
                best_cost, start = cost, candidate
    chosen = (start.delay, start.valve_tau)
    progress("start: the parameters' common scale and the delay, on the simulated response")
    for _ in range(SCALE_PASSES):
        start = _best_scale(start, dt, logs, free_mech)
        if "delay" in free:
            start = _best_delay(start, dt, logs, delays)
    return start, chosen[0], chosen[1]


def mechanical_lag(plant: PlantConfig) -> float:
    """``m / b``, s: the time constant of the fast mechanical pole at mid-range pressure, the
    inflating and deflating damping averaged (inf without damping)."""
    p = 0.5 * (plant.p_min + plant.p_max)
    damping = 0.5 * (plant.b0i + plant.b1i * p + plant.b0d + plant.b1d * p)
    return (plant.mass + plant.load) / damping if damping > 0.0 else math.inf


def swapped_start(plant: PlantConfig, dt: float, logs: Sequence[BenchLog], free: tuple[str, ...]) -> PlantConfig | None:
    """The start in the other basin of the valve-lag / mechanical-pole trade (module docstring):
    ``valve_tau`` set to ``plant``'s mechanical lag and the free mechanical keys scaled so that the
    mechanical lag becomes ``plant``'s valve lag, then the common scale searched at that lag. None
    when the fit cannot move both (valve_tau, f1 and a damping key free) or the two lags are too
    alike to be two basins."""
    free_mech = tuple(k for k in free if k in MECHANICAL_KEYS)
    if "valve_tau" not in free or "f1" not in free_mech or not any(k in free_mech for k in DAMPING_KEYS):
        return None
    lag, valve = mechanical_lag(plant), max(plant.valve_tau, dt)
    if not (math.isfinite(lag) and lag <= VALVE_TAU_MAX) or max(lag / valve, valve / lag) < SWAP_RATIO_MIN:
        return None
    swapped = dataclasses.replace(scaled_mechanics(plant, free_mech, lag / valve), valve_tau=lag)
    return _best_scale(swapped, dt, logs, free_mech)
