"""[envelope], the operating envelope beside the [reference]: raw table <-> ``EnvelopeConfig``.

Each ``[[envelope.case]]`` is one motion and disturbance (``schema.EnvelopeCase``); the robust study
runs every sampled plant on the [reference] and on each case.  A malformed case is refused as any
section is: one ``ConfigError`` naming the field (``envelope.case[1].force_at``).
"""
from __future__ import annotations

import dataclasses
import math
import re
from typing import Any

from ..errors import ConfigError, shown
from .parse import convert_section
from .schema import CASE_PLANT_KEYS, ENVELOPE_CASES_MAX, ENVELOPE_NAME, EnvelopeCase, EnvelopeConfig, spec_of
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


def parse_envelope(raw: Any) -> EnvelopeConfig:
    """The [envelope] of a parsed TOML document (``ConfigError`` naming the field)."""
    if not isinstance(raw, dict):
        raise ConfigError(SECTION, f"expected a table [envelope], got {type(raw).__name__}")
    for key in raw:
        if key != "case":
            raise ConfigError(f"{SECTION}.{key}", "unknown key (known: case, one [[envelope.case]] table per case)")
    cases_raw = raw.get("case", [])
    if not isinstance(cases_raw, list):
        raise ConfigError(f"{SECTION}.case", f"expected [[envelope.case]] tables, got {type(cases_raw).__name__}")
    if len(cases_raw) > ENVELOPE_CASES_MAX:
        raise ConfigError(f"{SECTION}.case", f"{len(cases_raw)} cases: at most {ENVELOPE_CASES_MAX} (each is a run "
                                             "per sample and controller)")
    cases = tuple(_case(f"{SECTION}.case[{i}]", v) for i, v in enumerate(cases_raw))
    names = [c.name for c in cases]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise ConfigError(f"{SECTION}.case[{i}].name", f"{shown(n)} names two cases")
    return EnvelopeConfig(cases)


def envelope_table(env: EnvelopeConfig) -> dict[str, Any]:
    """``env`` as the raw table it is read from (``parse_envelope`` gives it back); keys at None left out."""
    if not isinstance(env, EnvelopeConfig):
        raise ConfigError(SECTION, f"expected an EnvelopeConfig, got {type(env).__name__}")
    return {"case": [{f.name: getattr(c, f.name) for f in dataclasses.fields(c) if getattr(c, f.name) is not None}
                     for c in env.cases]}


# the quintic step 10 s^3 - 15 s^4 + 6 s^5 over s in [0, 1]: its largest slope and curvature
QUINTIC_SLOPE_MAX = 1.875
QUINTIC_CURVATURE_MAX = 10.0 / 3.0 ** 0.5


def case_motion(cfg: Any, c: EnvelopeCase) -> tuple[tuple[float, float], float, float]:
    """((lowest, highest) position, largest |velocity|, largest |acceleration|) of a case's reference."""
    amp, off, freq = c.motion(cfg.reference)
    if c.reference == "sine":
        w = 2.0 * math.pi * freq
        return (off - abs(amp), off + abs(amp)), abs(amp) * w, abs(amp) * w * w
    lo, hi = sorted((off, off + amp))
    return (lo, hi), QUINTIC_SLOPE_MAX * abs(amp) / c.step_rise, QUINTIC_CURVATURE_MAX * abs(amp) / c.step_rise ** 2


def validate_envelope(cfg: Any) -> None:
    """The rules between a case and the other sections: its reference (position, velocity and
    acceleration) inside [ranges] r, r_dot, r_ddot (what the generated code is verified on), its noise
    and friction valid [plant] values. Its times against the study's run: ``validate.check_robust_duration``
    (at load when [robust] duration is set, else when a study starts, as the duration itself)."""
    rg = cfg.ranges
    for i, c in enumerate(cfg.envelope.cases):
        name = f"{SECTION}.case[{i}]"
        (lo, hi), vel, acc = case_motion(cfg, c)
        if lo < rg.r[0] or hi > rg.r[1]:
            raise ConfigError(f"{name}.amplitude", f"the case's reference moves over [{lo:g}, {hi:g}] m, outside "
                                                   f"ranges.r [{rg.r[0]:g}, {rg.r[1]:g}] m")
        what = "frequency" if c.reference == "sine" else "step_rise"
        if vel > max(-rg.r_dot[0], rg.r_dot[1]) or acc > max(-rg.r_ddot[0], rg.r_ddot[1]):
            raise ConfigError(f"{name}.{what}", f"the case's reference reaches {vel:g} m/s and {acc:g} m/s^2, outside "
                                                f"ranges.r_dot {list(rg.r_dot)} or ranges.r_ddot {list(rg.r_ddot)}")
        if c.reference == "sine":
            f = c.motion(cfg.reference)[2]
            if not f <= 0.5 / cfg.controller.sample_time:
                raise ConfigError(f"{name}.frequency", f"{f:g} Hz is above half the sample rate")
        if c.force == "none" and c.force_amplitude != 0.0:
            raise ConfigError(f"{name}.force_amplitude", "is set but force is \"none\" (say step or sine)")
        for key in CASE_PLANT_KEYS:
            value = getattr(c, key)
            if value is not None:
                try:
                    validate_plant(dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, **{key: value})))
                except ConfigError as exc:
                    raise ConfigError(f"{name}.{key}", f"{value:g} is not a valid plant.{key}: {exc.reason}") from None
