"""Gain, phase and delay margins of the linearised loop: the emitted discrete law (``codegen.linearise``)
around the plant linearised at the operating pressure, sampled as the loop samples it.

The plant.  At the reference's offset x0, held by the pressure P0 that balances it (eq. 1), a small
pressure change dP moves the muscle as

    m x'' + b x' + k(P0) x = (f1 - k1 x0) dP,    b the mean of the inflating and deflating damping at P0

(its two branches alternate on any motion; friction, the valve's dead band and slew limits and the
sensor's quantum are left out: they have no linearisation), the valve a first-order lag ``valve_tau``
after ``delay`` with the gain ``valve_gain``.  Sampled with the command held over each period and the
delay's fraction exact (the input switches within the period where the delay ends), it is
P(z) = C (zI - Phi)^-1 (G0 z^-l + G1 z^-(l+1)).

The loop.  Broken at the plant's input, L(z) = -K(z) P(z), K the law's transfer function from y to u.
Reported: whether the closed loop is stable (the eigenvalues of the interconnection), the gain crossover
and phase margin (on z = exp(j w T), w up to pi / T), the gain margin (the smallest factor above 1 on the
loop gain that makes it unstable: 1 / |L| where the phase crosses -180 degrees) and the delay margin:
the extra valve delay at which the sampled loop loses stability, found on the interconnection's
eigenvalues (exact for a sampled loop, where PM / w_c is only the continuous-time approximation).

The super-twisting laws are taken at the amplitude of s on the nominal run (``s_amplitude``: sqrt(2)
times its RMS over the settled window), their describing functions there; a smaller amplitude gives
them a higher gain.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from codegen.config import Config
from codegen.linearise import LinearLaw, linearise, sliding_variable
from codegen.operating_point import holding_pressure

from .excitation import excitation
from .plant import delay_split

# what the margins are of, for the summaries and the report
METHOD = ("the emitted law linearised (its super-twisting terms by their describing functions at the amplitude of s "
          "on the nominal run) around the plant linearised at the operating pressure, sampled as the loop samples "
          "it; the delay margin is the extra valve delay at which that loop loses stability")

GRID = 4000                 # frequencies of the response, log-spaced up to pi / T
DELAY_SCAN = 100            # sample periods the delay margin is looked for within
GAIN_SCAN_MAX = 1e4         # the largest gain factor looked at


@dataclass(frozen=True)
class PlantModel:
    """The linearised plant x' = A x + B u, y = C x (u the command, bar; y the position, m)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    pressure: float              # P0, bar
    position: float              # x0, m
    delay: float                 # s


def plant_model(cfg: Config) -> PlantModel:
    """The plant of ``cfg`` linearised at the reference's offset (module docstring)."""
    p = cfg.plant
    x0 = cfg.reference.offset
    p0 = min(max(holding_pressure(p, x0), p.p_min), p.p_max)
    m = p.mass + p.load
    k = p.k0 + p.k1 * p0
    b = 0.5 * ((p.b0i + p.b1i * p0) + (p.b0d + p.b1d * p0))
    force = p.f1 - p.k1 * x0                            # N per bar of pressure
    if p.valve_tau > 0.0:
        A = np.array([[0.0, 1.0, 0.0], [-k / m, -b / m, force / m], [0.0, 0.0, -1.0 / p.valve_tau]])
        B = np.array([[0.0], [0.0], [p.valve_gain / p.valve_tau]])
        C = np.array([[1.0, 0.0, 0.0]])
    else:
        A = np.array([[0.0, 1.0], [-k / m, -b / m]])
        B = np.array([[0.0], [force * p.valve_gain / m]])
        C = np.array([[1.0, 0.0]])
    return PlantModel(A, B, C, p0, x0, p.delay)


@dataclass(frozen=True)
class SampledPlant:
    """x[k+1] = Phi x[k] + G0 u[k - l] + G1 u[k - l - 1], y[k] = C x[k]."""

    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    C: np.ndarray
    lag: int                     # l, whole periods of the delay

    def response(self, z: np.ndarray) -> np.ndarray:
        n = len(self.Phi)
        out = np.empty(len(z), dtype=complex)
        for i, zi in enumerate(z):
            g = self.G0 * zi ** (-self.lag) + self.G1 * zi ** (-self.lag - 1)
            out[i] = (self.C @ np.linalg.solve(zi * np.eye(n) - self.Phi, g)).item()
        return out


def _integrals(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(exp(A h), int_0^h exp(A s) ds B)."""
    n, m = B.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = A * h, B * h
    e = expm(aug)
    return e[:n, :n], e[:n, n:]


def sample_plant(model: PlantModel, T: float, extra_delay: float = 0.0) -> SampledPlant:
    """``model`` sampled at ``T`` with its delay (plus ``extra_delay``), the command held over each period."""
    lag, s = delay_split(model.delay + extra_delay, T)
    phi, _ = _integrals(model.A, model.B, T)
    e_late, g_late = _integrals(model.A, model.B, T - s)       # u[k - l] acts over [s, T)
    _, g_early = _integrals(model.A, model.B, s)               # u[k - l - 1] over [0, s)
    return SampledPlant(phi, g_late, e_late @ g_early, model.C, lag)


def closed_loop_radius(law: LinearLaw, plant: SampledPlant, gain: float = 1.0) -> float:
    """The spectral radius of the loop closed by ``law`` around ``plant`` with ``gain`` on the command."""
    n_p, n_c, d = len(plant.Phi), len(law.A), plant.lag + 1
    n = n_p + n_c + d                                         # plant, law, the past commands u[k-1..k-l-1]
    M = np.zeros((n, n))
    # u[k] = gain (Cc xc + Dc C xp)
    u_row = np.zeros(n)
    u_row[:n_p] = gain * law.D * plant.C[0]
    u_row[n_p:n_p + n_c] = gain * law.C[0]
    past = n_p + n_c

    def command(j: int) -> np.ndarray:                        # the row giving u[k - j]
        return u_row if j == 0 else np.eye(n)[past + j - 1]
    M[:n_p] = plant.Phi @ np.eye(n)[:n_p] + plant.G0 @ command(plant.lag)[None, :] \
        + plant.G1 @ command(plant.lag + 1)[None, :]
    M[n_p:past] = law.A @ np.eye(n)[n_p:past] + law.B @ (plant.C @ np.eye(n)[:n_p])
    M[past] = u_row
    for j in range(1, d):
        M[past + j] = np.eye(n)[past + j - 1]
    return float(np.max(np.abs(np.linalg.eigvals(M))))


@dataclass(frozen=True)
class LoopMargins:
    """The margins of one controller's linearised loop (module docstring); NaN where not defined."""

    kind: str
    stable: bool
    gain_margin: float           # factor (inf: no phase crossover)
    phase_margin: float          # degrees
    crossover: float             # rad/s (NaN: |L| never crosses 1)
    delay_margin: float          # s (inf: none within DELAY_SCAN periods)
    pressure: float              # the operating pressure, bar
    amplitude: float | None      # the amplitude of s the super-twisting terms are taken at

    @property
    def gain_margin_db(self) -> float:
        return 20.0 * math.log10(self.gain_margin) if self.gain_margin > 0.0 else math.nan

    def cells(self) -> tuple[str, str, str, str, str]:
        """Gain margin (dB), phase margin (deg), crossover (rad/s), delay margin (ms) and the s amplitude for
        a table: "-" where one is not defined (an unstable loop, a law without s)."""
        def shown(x: float, spec: str) -> str:
            return "-" if math.isnan(x) else format(x, spec)
        return (shown(self.gain_margin_db, ".3g"), shown(self.phase_margin, ".3g"), shown(self.crossover, ".4g"),
                shown(1e3 * self.delay_margin, ".3g"), "-" if self.amplitude is None else f"{self.amplitude:.3g}")

    def text(self) -> str:
        if not self.stable:
            return "linearised loop UNSTABLE at the operating point"
        gm = "inf" if math.isinf(self.gain_margin) else f"{self.gain_margin_db:.1f} dB"
        dm = "inf" if math.isinf(self.delay_margin) else f"{1e3 * self.delay_margin:.3g} ms"
        pm = "-" if math.isnan(self.phase_margin) else f"{self.phase_margin:.1f} deg at {self.crossover:.4g} rad/s"
        at = "" if self.amplitude is None else f", s amplitude {self.amplitude:.3g}"
        return f"gain margin {gm}, phase margin {pm}, delay margin {dm} (linearised at {self.pressure:.3g} bar{at})"


def s_amplitude(lm, cfg: Config, duration: float) -> float | None:
    """sqrt(2) x the RMS of the law's sliding variable over the settled window of the nominal run without
    sensor noise (None: the law has none)."""
    got = sliding_variable(lm.law)
    if got is None:
        return None
    fn, names = got
    quiet = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, sensor_noise=0.0))
    run = lm.run_c(quiet, duration)
    values = {**run.inputs, **run.states}
    s = np.asarray(fn(*(values[n] for n in names)), dtype=float)[excitation(quiet, duration).settled_from:]
    return float(math.sqrt(2.0) * np.sqrt(np.mean(s * s)))


def _bisect(f, lo: float, hi: float, steps: int = 60) -> float:
    """The point of [lo, hi] where the sign of f changes (f(lo) and f(hi) of opposite signs)."""
    flo = f(lo)
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        fmid = f(mid)                        # one evaluation a step: each is a closed loop's eigenvalues
        if (fmid > 0.0) == (flo > 0.0):
            lo, flo = mid, fmid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def loop_margins(kind: str, law: LinearLaw, model: PlantModel, T: float) -> LoopMargins:
    """The margins of ``law`` around ``model`` sampled at ``T``."""
    plant = sample_plant(model, T)
    stable = closed_loop_radius(law, plant) < 1.0

    def loop(w: np.ndarray) -> np.ndarray:
        z = np.exp(1j * w * T)
        return -law.response(z) * plant.response(z)

    w = np.logspace(math.log10(1e-4 * math.pi / T), math.log10(math.pi / T), GRID)
    L = loop(w)
    mag, phase = np.abs(L), np.unwrap(np.angle(L))
    pms, crossings = [], []
    for i in np.nonzero(np.diff(np.sign(mag - 1.0)))[0]:
        wc = _bisect(lambda x: abs(loop(np.array([x]))[0]) - 1.0, w[i], w[i + 1])
        ph = np.angle(loop(np.array([wc]))[0])
        pms.append(math.degrees((ph + math.pi + math.pi) % (2.0 * math.pi) - math.pi))
        crossings.append(wc)
    gms = []
    n_lo = np.floor((phase + math.pi) / (2 * math.pi))
    for i in np.nonzero(np.diff(n_lo))[0]:
        target = -math.pi + 2 * math.pi * max(n_lo[i], n_lo[i + 1])          # the odd multiple of pi crossed
        wp = _bisect(lambda x: np.angle(loop(np.array([x]))[0] * np.exp(-1j * target)), w[i], w[i + 1])
        gms.append(1.0 / abs(loop(np.array([wp]))[0]))
    upper = [g for g in gms if g > 1.0]
    if stable:
        gm = _gain_margin(law, plant, min(upper) if upper else math.inf)
        dm = _delay_margin(law, model, T)
    else:
        gm, dm = math.nan, math.nan
    j = int(np.argmin(pms)) if pms else -1
    return LoopMargins(kind, stable, gm, pms[j] if pms else math.nan, crossings[j] if pms else math.nan, dm,
                       model.pressure, law.amplitude)


def _gain_margin(law: LinearLaw, plant: SampledPlant, estimate: float) -> float:
    """The smallest gain factor above 1 that makes the closed loop unstable (eigenvalues), bracketed around
    the frequency response's ``estimate``; inf when none up to GAIN_SCAN_MAX."""
    grid = np.logspace(0.0, math.log10(GAIN_SCAN_MAX), 400)
    if math.isfinite(estimate):
        grid = np.unique(np.concatenate([grid, [estimate * 0.999, estimate * 1.001]]))
    prev = 1.0
    for g in grid[1:]:
        if closed_loop_radius(law, plant, g) >= 1.0:
            return _bisect(lambda x: closed_loop_radius(law, plant, x) - 1.0, prev, float(g))
        prev = float(g)
    return math.inf


def _delay_margin(law: LinearLaw, model: PlantModel, T: float) -> float:
    """The smallest extra valve delay (s) at which the sampled loop is unstable; inf within DELAY_SCAN
    periods."""
    prev = 0.0
    for k in range(1, 4 * DELAY_SCAN + 1):
        d = k * T / 4.0
        if closed_loop_radius(law, sample_plant(model, T, d)) >= 1.0:
            return _bisect(lambda x: closed_loop_radius(law, sample_plant(model, T, x)) - 1.0, prev, d, 40)
        prev = d
    return math.inf


def controller_margins(lm, cfg: Config, kind: str, duration: float) -> LoopMargins:
    """``loop_margins`` of the controller built in ``lm`` (a ``LoopModule`` of ``kind``) on ``cfg``'s plant,
    its super-twisting terms at the nominal run's s amplitude."""
    law = linearise(lm.law, s_amplitude(lm, cfg, duration))
    return loop_margins(kind, law, plant_model(cfg), cfg.controller.sample_time)
