"""The checks of a typed config: each key's bounds from its metadata, then the rules between keys.

``check_fields`` checks one section against the ``Spec`` of each of its keys (``codegen.config.schema``:
sign, interval, choices), so a bound is written once. The rules that involve several keys or
sections (limits inside the valve's clamp, the reference inside the declared ranges, the sensor
span, the observer's speed against the sample time, sampled plants of [uncertainty]) follow by
hand. Every refusal is a ``ConfigError(section.key, reason)``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

from ..errors import ConfigError, shown
from .prefix import validate_prefix, validate_prefixes
from .schema import (
    DELAY_HISTORY,
    DURATION_MAX,
    MIN_DURATION,
    OBSERVER_WT_MAX,
    ROBUST_DURATION_MAX,
    ROBUST_SETTLED_STEPS_MIN,
    RUN_STEPS_MAX,
    SENSOR_BIAS_MAX,
    SENSOR_NOISE_MAX,
    RobustConfig,
    Spec,
    UncertaintyConfig,
    spec_of,
)


def _interval(s: Spec) -> str:
    if isinstance(s.lo, int) and isinstance(s.hi, int):
        return f"{s.lo}..{s.hi}"
    return f"{'(' if s.lo_open else '['}{s.lo:g}, {s.hi:g}{')' if s.hi_open else ']'}"


def _value(s: Spec) -> str:
    return "{v:" + s.fmt + "}"


def _note(s: Spec) -> str:
    return f" ({s.note})" if s.note else ""


def _below(s: Spec, v: Any) -> bool:
    return s.lo is not None and (v <= s.lo if s.lo_open else v < s.lo)


def _above(s: Spec, v: Any) -> bool:
    return s.hi is not None and (v >= s.hi if s.hi_open else v > s.hi)


def refusal(s: Spec, v: Any) -> str | None:
    """Why value ``v`` breaks the rules of ``s`` (None: it keeps them); an unset value (None) keeps them."""
    if v is None:
        return None
    if s.sign == "positive" and not v > 0.0:
        return f"must be positive, got {v}"
    if s.sign == "nonneg" and v < 0.0:
        return ("must not be negative" + _note(s) + ", got " + _value(s)).format(v=v)
    if s.too_high and _above(s, v):
        return s.too_high.format(v=v, lo=s.lo, hi=s.hi, unit=s.unit)
    if s.too_low and _below(s, v):
        return s.too_low.format(v=v, lo=s.lo, hi=s.hi, unit=s.unit)
    if not (s.too_low or s.too_high) and (_below(s, v) or _above(s, v)):
        unit = f" {s.unit}" if s.unit and isinstance(s.lo, int) else ""
        return (f"must be {s.what} {_interval(s)}{unit}{_note(s)}, got " + _value(s)).format(v=v)
    if s.choices and v not in s.choices and not (s.empty_ok and v == ""):
        if isinstance(v, str):
            return f"{shown(v)} is not one of {', '.join(s.choices)}"
        return f"must be {s.what} {' or '.join(str(c) for c in s.choices)}, got {v}"
    return None


def check_fields(section: str, values: Any) -> None:
    """Each key of one section against its Spec, in the order the section declares them."""
    for f in dataclasses.fields(values):
        reason = refusal(spec_of(f), getattr(values, f.name))
        if reason is not None:
            raise ConfigError(f"{section}.{f.name}", reason)


def validate(cfg: Any) -> None:
    """Every section the controller C depends on, and [plant], [verify], [target]."""
    c = cfg.controller
    check_fields("controller", c)
    # The observer's speed: w = max(beta1/3, sqrt(beta2/3), cbrt(beta3)) is the bandwidth of a triple
    # pole and bounds every pole within a factor of 6.  Beyond w T = OBSERVER_WT_MAX the discrete
    # observer is exp(-w T) ~ 0 to float64 and its matrices lose the structure the emitted form relies on.
    speeds = {"beta1": c.beta1 / 3.0, "beta2": math.sqrt(c.beta2 / 3.0), "beta3": c.beta3 ** (1.0 / 3.0)}
    fastest = max(speeds, key=lambda k: speeds[k])
    if speeds[fastest] * c.sample_time > OBSERVER_WT_MAX:
        raise ConfigError(f"controller.{fastest}", f"the observer is too fast for sample_time {c.sample_time:g} s: its "
                                                   f"bandwidth max(beta1/3, sqrt(beta2/3), cbrt(beta3)) = "
                                                   f"{speeds[fastest]:.4g} rad/s times sample_time is "
                                                   f"{speeds[fastest] * c.sample_time:.4g} > {OBSERVER_WT_MAX:g}")
    if not c.u_min < c.u_max:
        raise ConfigError("controller.u_min", f"must be below controller.u_max ({c.u_min} >= {c.u_max})")
    validate_prefix("controller.prefix", c.prefix)

    check_fields("stc", cfg.stc)
    check_fields("pid", cfg.pid)
    validate_prefix("stc.prefix", cfg.stc.prefix)
    validate_prefix("pid.prefix", cfg.pid.prefix)
    validate_prefixes(cfg)

    check_fields("ranges", cfg.ranges)
    _validate_reference(cfg)
    validate_plant(cfg)
    check_fields("target", cfg.target)
    check_fields("verify", cfg.verify)
    check_duration("verify.duration", cfg.verify.duration, cfg)


def _validate_reference(cfg: Any) -> None:
    ref, T = cfg.reference, cfg.controller.sample_time
    check_fields("reference", ref)
    f_lo, f_hi = 2.0 / DURATION_MAX, 0.5 / T
    if not f_lo <= ref.frequency <= f_hi:
        raise ConfigError("reference.frequency", f"must be in [{f_lo:g}, {f_hi:g}] Hz (two periods within "
                                                 f"{DURATION_MAX:g} s, at most half the sample rate), "
                                                 f"got {ref.frequency:g}")
    # the reference and its derivatives must lie in their declared ranges: the fixed-point step
    # limits each input to its range on entry, so a reference outside would be tracked clipped
    w = 2.0 * math.pi * ref.frequency
    reach = {"r": ("reference.amplitude", "m", ref.offset - ref.amplitude, ref.offset + ref.amplitude),
             "r_dot": ("reference.frequency", "m/s", -ref.amplitude * w, ref.amplitude * w),
             "r_ddot": ("reference.frequency", "m/s^2", -ref.amplitude * w * w, ref.amplitude * w * w)}
    for key, (name, unit, lo, hi) in reach.items():
        r_lo, r_hi = getattr(cfg.ranges, key)
        if lo < r_lo - 1e-12 or hi > r_hi + 1e-12:
            what = "the reference spans" if key == "r" else f"the reference's {key} spans"
            raise ConfigError(name, f"{what} [{lo:.6g}, {hi:.6g}] {unit}, outside ranges.{key} "
                                    f"[{r_lo:g}, {r_hi:g}]: change [reference] or widen ranges.{key}")


def validate_plant(cfg: Any) -> None:
    """[plant] on its own and against [controller] and [ranges]."""
    p, c = cfg.plant, cfg.controller
    check_fields("plant", p)
    if p.delay / c.sample_time > DELAY_HISTORY - 2:
        raise ConfigError("plant.delay", f"{p.delay} s is {p.delay / c.sample_time:.6g} control periods; the plant "
                                         f"keeps at most {DELAY_HISTORY - 2} "
                                         f"(delay <= {(DELAY_HISTORY - 2) * c.sample_time:.6g} s)")
    if not p.p_min < p.p_max:
        raise ConfigError("plant.p_min", f"must be below plant.p_max ({p.p_min} >= {p.p_max})")
    if c.u_min < p.p_min:
        raise ConfigError("controller.u_min", f"{c.u_min} bar is below the valve's plant.p_min ({p.p_min} bar): "
                                              "the command limits must lie inside [plant.p_min, plant.p_max]")
    if c.u_max > p.p_max:
        raise ConfigError("controller.u_max", f"{c.u_max} bar is above the valve's plant.p_max ({p.p_max} bar): "
                                              "the command limits must lie inside [plant.p_min, plant.p_max]")
    y_lo, y_hi = cfg.ranges.y
    span = f"[{p.sensor_min:g}, {p.sensor_min + p.sensor_range:g}] m"
    if p.sensor_min > y_lo + 1e-12:   # 1e-12 m forgives decimal rounding of the sum
        raise ConfigError("plant.sensor_min", f"the sensor span {span} does not cover ranges.y "
                                              f"[{y_lo:g}, {y_hi:g}] m: needs plant.sensor_min <= {y_lo:g}")
    if p.sensor_min + p.sensor_range < y_hi - 1e-12:
        raise ConfigError("plant.sensor_range", f"the sensor span {span} does not cover ranges.y "
                                                f"[{y_lo:g}, {y_hi:g}] m: needs plant.sensor_range >= "
                                                f"{y_hi - p.sensor_min:g}")
    lo, hi = p.sensor_min, p.sensor_min + p.sensor_range
    if p.x0 is not None and not lo - 1e-12 <= p.x0 <= hi + 1e-12:
        raise ConfigError("plant.x0", f"{p.x0:g} m is outside the sensor span {span} (plant.sensor_min, "
                                      "plant.sensor_range): the muscle would start where the sensor cannot read it")
    if p.sensor_noise > SENSOR_NOISE_MAX * p.sensor_range:
        raise ConfigError("plant.sensor_noise", f"{p.sensor_noise:g} m is not well below the sensor span "
                                                f"{p.sensor_range:g} m: at most "
                                                f"{SENSOR_NOISE_MAX * p.sensor_range:g} m "
                                                f"({100 * SENSOR_NOISE_MAX:g} % of plant.sensor_range)")
    if abs(p.sensor_bias) > SENSOR_BIAS_MAX * p.sensor_range:
        raise ConfigError("plant.sensor_bias", f"{p.sensor_bias:g} m is not well below the sensor span "
                                               f"{p.sensor_range:g} m: |bias| at most "
                                               f"{SENSOR_BIAS_MAX * p.sensor_range:g} m "
                                               f"({100 * SENSOR_BIAS_MAX:g} % of plant.sensor_range)")


def check_duration(name: str, duration: float, cfg: Any) -> float:
    """A closed-loop run length: finite, at least one control period, at most DURATION_MAX and
    RUN_STEPS_MAX periods.  ``name`` is the setting or the argument (``--duration``) it came from."""
    T = cfg.controller.sample_time
    if not (math.isfinite(duration) and T <= duration <= DURATION_MAX):
        raise ConfigError(name, f"must be in [{T:g}, {DURATION_MAX:g}] s (at least one control period, "
                                f"controller.sample_time), got {duration:g}")
    if duration / T > RUN_STEPS_MAX:
        raise ConfigError(name, f"{duration:g} s is {duration / T:.0f} control periods, more than {RUN_STEPS_MAX} "
                                f"(at T = {T:g} s: at most {RUN_STEPS_MAX * T:g} s)")
    return duration


def validate_firmware(cfg: Any) -> None:
    """[firmware] on its own and against the other sections; what depends on the target board
    (its clocks, the sample rate they take, the sensor's plausible band around the reference)
    is checked by ``codegen.firmware.board_values`` when a firmware is built."""
    fw, ref = cfg.firmware, cfg.reference
    check_fields("firmware", fw)
    if fw.stroke_limit is not None and not fw.stroke_limit > ref.offset + abs(ref.amplitude):
        raise ConfigError("firmware.stroke_limit", f"{fw.stroke_limit:g} m is not above the reference's maximum "
                                                   f"{ref.offset + abs(ref.amplitude):g} m: the firmware would vent "
                                                   "while following it")


def robust_duration(cfg: Any) -> float:
    """Run length of the robust study: [robust] duration, else [verify] duration."""
    return cfg.robust.duration if cfg.robust.duration is not None else cfg.verify.duration


def check_robust_duration(cfg: Any) -> float:
    """The study's run length, refused unless it covers a reference period and some settled steps, and
    every [[envelope.case]]'s events and settling (``check_envelope_times``)."""
    dur, period, T = robust_duration(cfg), 1.0 / cfg.reference.frequency, cfg.controller.sample_time
    shortest = period + ROBUST_SETTLED_STEPS_MIN * T
    if not shortest <= dur <= ROBUST_DURATION_MAX:
        origin = "" if cfg.robust.duration is not None else " (the default, verify.duration)"
        raise ConfigError("robust.duration", f"must be in [{shortest:g}, {ROBUST_DURATION_MAX:g}] s (one reference "
                                             f"period and {ROBUST_SETTLED_STEPS_MIN} sample periods to settle on), "
                                             f"got {dur:g}{origin}")
    check_envelope_times(cfg, dur)
    return dur


def check_envelope_times(cfg: Any, dur: float) -> None:
    """Each [[envelope.case]]'s step, force and settling inside a ``dur`` s run."""
    T = cfg.controller.sample_time
    for i, c in enumerate(cfg.envelope.cases):
        name = cfg.envelope.source_field(i)
        if c.reference == "trajectory":
            end = cfg.envelope.trajectory(c).end
            if end < (int(round(dur / T)) - 1) * T - 1e-12:
                raise ConfigError(f"{name}.trajectory", f"{c.trajectory} ends at {end:g} s, before the end of the "
                                                        f"study's {dur:g} s run")
        elif c.reference != "sine" and c.step_at + c.step_rise > dur:
            raise ConfigError(f"{name}.step_at", f"the step ends at {c.step_at + c.step_rise:g} s, after the "
                                                 f"study's {dur:g} s run")
        if c.force != "none" and c.force_at is not None and not c.force_at < dur:
            raise ConfigError(f"{name}.force_at", f"{c.force_at:g} s is not inside the study's {dur:g} s run")
        settled = c.settles_at(cfg.reference)
        if not settled + ROBUST_SETTLED_STEPS_MIN * T <= dur:
            key = "settled_after" if c.settled_after is not None else ("frequency" if c.reference == "sine"
                                                                       else "step_at")
            raise ConfigError(f"{name}.{key}", f"the case settles at {settled:g} s, which leaves less than "
                                               f"{ROBUST_SETTLED_STEPS_MIN} sample periods of the study's {dur:g} s "
                                               "run to judge (a longer [robust] duration, or settled_after)")


def validate_robust(cfg: Any) -> None:
    """[robust] and [uncertainty]; runs after ``validate`` (it re-validates sampled plants with it)."""
    r = cfg.robust
    check_fields("robust", r)
    if r.duration is not None:   # the default ([verify] duration) is checked when a study starts
        check_robust_duration(cfg)

    # Every sampled plant must be a valid [plant]: each bound on its own, then each pair of bounds
    # of two keys (the plant's rules involve at most two keys, e.g. p_min < p_max, and are monotone,
    # so the corners of the box decide).
    base = dataclasses.replace(cfg, robust=RobustConfig(), uncertainty=UncertaintyConfig())

    def check(values: dict, blame: str, also: str = "") -> None:
        try:
            validate(dataclasses.replace(base, plant=dataclasses.replace(cfg.plant, **values)))
        except ConfigError as exc:
            where = "" if exc.field == f"plant.{blame}" else f" ({exc.field})"
            raise ConfigError(f"uncertainty.{blame}", f"{values[blame]:g}{also} is not a valid plant.{blame}"
                                                      f"{where}: {exc.reason}") from None

    ranges = cfg.uncertainty.ranges
    for key, lo, hi in ranges:
        for v in (lo, hi):
            check({key: v}, key)
    for i, (ka, loa, hia) in enumerate(ranges):
        for kb, lob, hib in ranges[i + 1:]:
            for va in (loa, hia):
                for vb in (lob, hib):
                    check({ka: va, kb: vb}, kb, f" with uncertainty.{ka} at {va:g}")


def validate_tune(cfg: Any) -> None:
    check_fields("tune", cfg.tune)


def validate_identify(cfg: Any, real_plant_keys: tuple[str, ...]) -> None:
    """[identify]: its bounds, and ``free`` naming real-valued [plant] keys (``real_plant_keys``)."""
    ident = cfg.identify
    check_fields("identify", ident)
    if not ident.free:
        raise ConfigError("identify.free", "names no key: identify needs at least one [plant] key to estimate")
    for key in ident.free:
        if key not in real_plant_keys:
            raise ConfigError("identify.free", f"{shown(key)} is not a real-valued [plant] key (those are: "
                                               f"{', '.join(real_plant_keys)})")


def default_duration(cfg: Any) -> float:
    """Default closed-loop run: two periods of the reference, at least ``MIN_DURATION`` seconds."""
    return max(MIN_DURATION, 2.0 / cfg.reference.frequency)
