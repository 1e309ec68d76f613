"""What a closed-loop run is driven by: the reference with its two derivatives and the external force,
from the config's [reference] or from one ``[[envelope.case]]`` (``codegen.config.schema.EnvelopeCase``).

One plain structure, ``Excitation``, handed to the C loop (``LoopModule.run_c``, ``run_metrics``); the
force is held over each period, as the plant takes it (``pma_plant_set_force``).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from codegen.config import Config
from codegen.config.envelope import RAMP_BLEND
from codegen.config.schema import CASE_PLANT_KEYS, EnvelopeCase


@dataclass(frozen=True, eq=False)
class Excitation:
    """The inputs of one run of ``n`` periods: C-contiguous float64 arrays."""

    t: np.ndarray               # s, sample times k T
    r: np.ndarray               # m
    r_dot: np.ndarray           # m/s
    r_ddot: np.ndarray          # m/s^2
    force: np.ndarray | None    # N over each period; None: none
    settled_from: int           # first sample of the settled metrics


def sine(t: np.ndarray, amplitude: float, offset: float, frequency: float):
    """Eq. (34): A sin(2 pi f t) + B and its first two derivatives."""
    wt = 2.0 * math.pi * frequency
    return (amplitude * np.sin(wt * t) + offset, amplitude * wt * np.cos(wt * t),
            -amplitude * wt * wt * np.sin(wt * t))


def _quintic(t: np.ndarray, at: float, rise: float):
    """0 -> 1 over [at, at + rise], zero slope and curvature at both ends: (s, s', s'')."""
    z = np.clip((t - at) / rise, 0.0, 1.0)
    inside = (t > at) & (t < at + rise)
    s = z ** 3 * (10.0 - 15.0 * z + 6.0 * z * z)
    ds = np.where(inside, 30.0 * z * z * (1.0 - z) ** 2 / rise, 0.0)
    dds = np.where(inside, 60.0 * z * (1.0 - z) * (1.0 - 2.0 * z) / rise ** 2, 0.0)
    return s, ds, dds


def _quintic_area(t: np.ndarray, at: float, rise: float) -> np.ndarray:
    """The integral of ``_quintic``'s step from ``at`` to ``t``: rise (2.5 z^4 - 3 z^5 + z^6), then 1 a second."""
    z = np.clip((t - at) / rise, 0.0, 1.0)
    return rise * z ** 4 * (2.5 - 3.0 * z + z * z) + np.maximum(t - at - rise, 0.0)


def _ramp(t: np.ndarray, at: float, duration: float):
    """0 -> 1 over [at, at + duration] at constant speed between two blends of RAMP_BLEND of the time: the
    speed is ``speed`` times a quintic step up minus one down (zero speed and acceleration at both ends),
    the position its integral: (s, s', s'')."""
    tb = RAMP_BLEND * duration
    speed = 1.0 / (duration - tb)            # the blends cover half their time's distance at full speed
    down = at + duration - tb
    up_s, up_ds, _ = _quintic(t, at, tb)
    down_s, down_ds, _ = _quintic(t, down, tb)
    return (speed * (_quintic_area(t, at, tb) - _quintic_area(t, down, tb)), speed * (up_s - down_s),
            speed * (up_ds - down_ds))


def _first_at(t: np.ndarray, when: float) -> int:
    sel = t >= when - 1e-12
    return int(np.argmax(sel)) if sel.any() else len(t)


def excitation(cfg: Config, duration: float, case: EnvelopeCase | None = None) -> Excitation:
    """The run's inputs: the [reference] sine (``case`` None; settled after its first period, no force)
    or ``case``'s reference and force."""
    T = cfg.controller.sample_time
    n = int(round(duration / T))
    t = np.arange(n) * T
    ref = cfg.reference
    force = None
    if case is None:
        r, rd, rdd = sine(t, ref.amplitude, ref.offset, ref.frequency)
        settled = 1.0 / ref.frequency
    else:
        amp, off, freq = case.motion(ref)
        if case.reference == "sine":
            r, rd, rdd = sine(t, amp, off, freq)
        elif case.reference == "trajectory":
            r, rd, rdd = cfg.envelope.trajectory(case).evaluate(t)
        else:
            shape = _ramp if case.reference == "ramp" else _quintic
            s, ds, dds = shape(t, case.step_at, case.step_rise)
            r, rd, rdd = off + amp * s, amp * ds, amp * dds
        at = case.force_start(n * T)
        if case.force == "step":
            ramp = (np.clip((t - at) / case.force_rise, 0.0, 1.0) if case.force_rise > 0.0
                    else (t >= at - 1e-12).astype(float))
            force = case.force_amplitude * ramp
        elif case.force == "sine":
            force = np.where(t >= at - 1e-12,
                             case.force_amplitude * np.sin(2.0 * math.pi * case.force_frequency * (t - at)), 0.0)
        settled = case.settles_at(ref)
    arrays = (np.ascontiguousarray(a, dtype=float) for a in (r, rd, rdd))
    return Excitation(t, *arrays, None if force is None else np.ascontiguousarray(force, dtype=float),
                      _first_at(t, settled))


def case_config(cfg: Config, case: EnvelopeCase | None) -> Config:
    """``cfg`` with the plant keys ``case`` replaces (friction, sensor_noise); ``cfg`` itself for None."""
    if case is None:
        return cfg
    changes = {k: getattr(case, k) for k in CASE_PLANT_KEYS if getattr(case, k) is not None}
    return dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, **changes)) if changes else cfg
