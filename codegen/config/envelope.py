"""[envelope], the operating envelope beside the [reference]: raw table <-> ``EnvelopeConfig``.

Each ``[[envelope.case]]`` is one motion and disturbance (``schema.EnvelopeCase``), or, with keys given as
``[low, high]`` and ``points``, the grid of its points, each a case of its own (``name-1``, ...); the
robust study runs every sampled plant on the [reference] and on each case.  A malformed case is refused
as any section is: one ``ConfigError`` naming the field (``envelope.case[1].force_at``, a grid's point
``envelope.case[0][2].frequency``).
"""
from __future__ import annotations

import dataclasses
import itertools
import math
import re
from typing import Any

import numpy as np

from ..errors import ConfigError, shown
from .parse import convert_section
from .schema import (
    CASE_PLANT_KEYS,
    CASE_RANGE_KEYS,
    ENVELOPE_CASES_MAX,
    ENVELOPE_NAME,
    EnvelopeCase,
    EnvelopeConfig,
    spec_of,
)
from .trajectory import read_trajectory
from .validate import check_fields, validate_plant

SECTION = "envelope"
_NAME = re.compile(ENVELOPE_NAME)


def _case(name: str, raw: Any) -> EnvelopeCase:
    if not isinstance(raw, dict):
        raise ConfigError(name, f"expected a table [[envelope.case]], got {type(raw).__name__} {shown(raw)}")
    for f in dataclasses.fields(EnvelopeCase):
        if spec_of(f).required and f.name not in raw:
            raise ConfigError(f"{name}.{f.name}", "missing (each case is named: its runs.csv columns are "
                                                  "controller@name)")
    case = convert_section(name, EnvelopeCase, raw)
    check_fields(name, case)
    if not _NAME.fullmatch(case.name):
        raise ConfigError(f"{name}.name", f"{shown(case.name)} is not a case name: up to 32 lowercase letters, "
                                          "digits and '-', starting with a letter or digit")
    return case


def _range(name: str, key: str, value: Any) -> tuple[float, float]:
    """A key's ``[low, high]`` (two numbers, low below high)."""
    if (len(value) != 2 or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)
            or not all(math.isfinite(v) for v in value)):
        raise ConfigError(f"{name}.{key}", f"a range is [low, high], two finite numbers; got {shown(value)}")
    lo, hi = float(value[0]), float(value[1])
    if not lo < hi:
        raise ConfigError(f"{name}.{key}", f"the range [{lo:g}, {hi:g}] is empty: low must be below high")
    return lo, hi


def _points(lo: float, hi: float, n: int) -> list[float]:
    """``n`` values evenly over [lo, hi], both ends included (exactly)."""
    return [lo + (hi - lo) * j / (n - 1) if 0 < j < n - 1 else (lo if j == 0 else hi) for j in range(n)]


def _cases(name: str, raw: Any) -> list[EnvelopeCase]:
    """One table's cases: itself, or the grid over its ranged keys (``EnvelopeCase.points``)."""
    if not isinstance(raw, dict):
        return [_case(name, raw)]
    ranged = {k: v for k, v in raw.items() if k in CASE_RANGE_KEYS and isinstance(v, list)}
    for k, v in raw.items():
        if isinstance(v, list) and k not in CASE_RANGE_KEYS:
            raise ConfigError(f"{name}.{k}", f"cannot be a range (those that can: {', '.join(CASE_RANGE_KEYS)})")
    if not ranged:
        case = _case(name, raw)
        if case.points != 1:
            raise ConfigError(f"{name}.points", f"{case.points} points, but no key is a range [low, high] to "
                                                "spread them over")
        return [case]
    spans = {k: _range(name, k, v) for k, v in ranged.items()}
    plain = _case(name, {**raw, **{k: lo for k, (lo, _) in spans.items()}})   # every other key checked once
    if plain.points < 2:
        raise ConfigError(f"{name}.points", f"{', '.join(spans)} given as a range: say how many points of it to "
                                            "run (points = 2 or more)")
    grid = list(itertools.product(*(_points(lo, hi, plain.points) for lo, hi in spans.values())))
    if len(grid) > ENVELOPE_CASES_MAX:
        raise ConfigError(f"{name}.points", f"{plain.points} points over {len(spans)} ranges make {len(grid)} cases: "
                                            f"at most {ENVELOPE_CASES_MAX}")
    out = []
    for j, values in enumerate(grid, start=1):
        label = f"{plain.name}-{j}"
        if not _NAME.fullmatch(label):
            raise ConfigError(f"{name}.name", f"{shown(plain.name)} is too long to number its {len(grid)} points "
                                              f"({label!r}: at most 32 characters)")
        out.append(_case(name, {**raw, **dict(zip(spans, values)), "name": label, "points": 1}))
    return out


def parse_envelope(raw: Any, source: str = "") -> EnvelopeConfig:
    """The [envelope] of a parsed TOML document (``ConfigError`` naming the field); a table with ranges
    becomes its grid's cases; each trajectory file is read (relative to the folder of ``source``, the
    config's path)."""
    if not isinstance(raw, dict):
        raise ConfigError(SECTION, f"expected a table [envelope], got {type(raw).__name__}")
    for key in raw:
        if key != "case":
            raise ConfigError(f"{SECTION}.{key}", "unknown key (known: case, one [[envelope.case]] table per case)")
    cases_raw = raw.get("case", [])
    if not isinstance(cases_raw, list):
        raise ConfigError(f"{SECTION}.case", f"expected [[envelope.case]] tables, got {type(cases_raw).__name__}")
    cases: list[EnvelopeCase] = []
    sources: list[tuple[int, int]] = []
    for i, table in enumerate(cases_raw):
        got = _cases(f"{SECTION}.case[{i}]", table)
        cases += got
        sources += [(i, j) for j in range(1, len(got) + 1)] if len(got) > 1 else [(i, 0)]   # a grid: 2 or more
        if len(cases) > ENVELOPE_CASES_MAX:
            raise ConfigError(f"{SECTION}.case", f"{len(cases)} cases: at most {ENVELOPE_CASES_MAX} (each is a run "
                                                 "per sample and controller)")
    names = [c.name for c in cases]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise ConfigError(f"{SECTION}.case[{sources[i][0]}].name", f"{shown(n)} names two cases")
    trajectories: dict[str, Any] = {}
    for i, c in enumerate(cases):
        name = f"{SECTION}.case[{sources[i][0]}]"
        if (c.reference == "trajectory") != bool(c.trajectory):
            raise ConfigError(f"{name}.trajectory", "is the file of reference = \"trajectory\": give both or neither"
                              if c.trajectory else "missing: reference = \"trajectory\" follows the CSV file it names")
        if c.reference == "trajectory":
            for key in ("amplitude", "offset", "frequency"):
                if getattr(c, key) is not None:
                    raise ConfigError(f"{name}.{key}", "is not used by reference = \"trajectory\" (the file "
                                                       "gives the motion)")
        if c.trajectory and c.trajectory not in trajectories:
            trajectories[c.trajectory] = read_trajectory(name, c.trajectory, source)
    return EnvelopeConfig(tuple(cases), tuple(sources), tuple(trajectories.values()))


def envelope_table(env: EnvelopeConfig) -> dict[str, Any]:
    """``env`` as the raw table it is read from (``parse_envelope`` gives it back); keys at None left out, a
    grid written as its cases."""
    if not isinstance(env, EnvelopeConfig):
        raise ConfigError(SECTION, f"expected an EnvelopeConfig, got {type(env).__name__}")
    return {"case": [{f.name: getattr(c, f.name) for f in dataclasses.fields(c)
                      if getattr(c, f.name) is not None and not (f.name == "points" and c.points == 1)
                      and not (f.name == "trajectory" and not c.trajectory)}
                     for c in env.cases]}


# the quintic step 10 s^3 - 15 s^4 + 6 s^5 over s in [0, 1]: its largest slope and curvature
QUINTIC_SLOPE_MAX = 1.875
QUINTIC_CURVATURE_MAX = 10.0 / 3.0 ** 0.5
# the ramp: constant velocity between two blends of RAMP_BLEND of its time each, the velocity following
# the quintic over each blend; over a move of height A in time T its velocity is A / ((1 - RAMP_BLEND) T)
RAMP_BLEND = 0.25


def case_motion(cfg: Any, c: EnvelopeCase) -> tuple[tuple[float, float], float, float]:
    """((lowest, highest) position, largest |velocity|, largest |acceleration|) of a case's reference."""
    if c.reference == "trajectory":
        tr = cfg.envelope.trajectory(c)
        T = cfg.controller.sample_time
        times = np.concatenate([np.arange(int(tr.end / T) + 1) * T, np.asarray(tr.t)])
        r, rd, rdd = tr.evaluate(np.clip(times, 0.0, tr.end))
        return (float(r.min()), float(r.max())), float(np.abs(rd).max()), float(np.abs(rdd).max())
    amp, off, freq = c.motion(cfg.reference)
    if c.reference == "sine":
        w = 2.0 * math.pi * freq
        return (off - abs(amp), off + abs(amp)), abs(amp) * w, abs(amp) * w * w
    lo, hi = sorted((off, off + amp))
    if c.reference == "ramp":
        speed = abs(amp) / ((1.0 - RAMP_BLEND) * c.step_rise)
        return (lo, hi), speed, QUINTIC_SLOPE_MAX * speed / (RAMP_BLEND * c.step_rise)
    return (lo, hi), QUINTIC_SLOPE_MAX * abs(amp) / c.step_rise, QUINTIC_CURVATURE_MAX * abs(amp) / c.step_rise ** 2


def validate_envelope(cfg: Any) -> None:
    """The rules between a case and the other sections: its reference (position, velocity and
    acceleration) inside [ranges] r, r_dot, r_ddot (what the generated code is verified on), its noise
    and friction valid [plant] values. Its times against the study's run: ``validate.check_robust_duration``
    (at load when [robust] duration is set, else when a study starts, as the duration itself)."""
    rg = cfg.ranges
    for i, c in enumerate(cfg.envelope.cases):
        name = cfg.envelope.source_field(i)
        (lo, hi), vel, acc = case_motion(cfg, c)
        if lo < rg.r[0] or hi > rg.r[1]:
            key = "trajectory" if c.reference == "trajectory" else "amplitude"
            raise ConfigError(f"{name}.{key}", f"the case's reference moves over [{lo:g}, {hi:g}] m, outside "
                                               f"ranges.r [{rg.r[0]:g}, {rg.r[1]:g}] m")
        what = {"sine": "frequency", "trajectory": "trajectory"}.get(c.reference, "step_rise")
        if vel > max(-rg.r_dot[0], rg.r_dot[1]) or acc > max(-rg.r_ddot[0], rg.r_ddot[1]):
            raise ConfigError(f"{name}.{what}", f"the case's reference reaches {vel:g} m/s and {acc:g} m/s^2, outside "
                                                f"ranges.r_dot {list(rg.r_dot)} or ranges.r_ddot {list(rg.r_ddot)}")
        if c.reference == "sine":
            f = c.motion(cfg.reference)[2]
            if not f <= 0.5 / cfg.controller.sample_time:
                raise ConfigError(f"{name}.frequency", f"{f:g} Hz is above half the sample rate")
        if c.force == "none" and c.force_amplitude != 0.0:
            raise ConfigError(f"{name}.force_amplitude", "is set but force is \"none\" (say step or sine)")
        if c.force == "none" and c.force_at is not None:
            raise ConfigError(f"{name}.force_at", "is set but force is \"none\" (say step or sine)")
        for key in CASE_PLANT_KEYS:
            value = getattr(c, key)
            if value is not None:
                try:
                    validate_plant(dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, **{key: value})))
                except ConfigError as exc:
                    raise ConfigError(f"{name}.{key}", f"{value:g} is not a valid plant.{key}: {exc.reason}") from None
