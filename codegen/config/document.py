"""The whole config: ``Config``, built from raw tables (``parse_config``) or a file (``load_config``).

Every problem with a configuration is reported as a ``ConfigError`` that names the
offending field (``section.key``) and says why, so the CLI can print one line and
exit with status 2 before anything is written.
"""
from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..targets import resolve_number_format
from .envelope import parse_envelope, validate_envelope
from .identification import parse_identification
from .parse import convert_section, did_you_mean, parse_toml, parse_uncertainty, plant_key_kinds, read_config_text
from .schema import (
    REQUIRED_CONTROLLER_KEYS,
    SECTIONS,
    TABLE_SECTIONS,
    ControllerConfig,
    EnvelopeConfig,
    FirmwareConfig,
    IdentificationRecord,
    IdentifyConfig,
    PidConfig,
    PlantConfig,
    RangesConfig,
    ReferenceConfig,
    RobustConfig,
    StcConfig,
    TargetConfig,
    TuneConfig,
    UncertaintyConfig,
    VerifyConfig,
)
from .validate import validate, validate_firmware, validate_identify, validate_robust, validate_tune
from .write import config_table, table_value


def check_section_name(name: str) -> None:
    """Refuse a section name that is none of the config's (a file's table or ``with_changes``' keyword)."""
    if name not in SECTIONS and name not in TABLE_SECTIONS:
        known = [*SECTIONS, *TABLE_SECTIONS]
        raise ConfigError(name, f"unknown section{did_you_mean(name, known)} (known: {', '.join(known)})")


@dataclass(frozen=True)
class Config:
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    stc: StcConfig = field(default_factory=StcConfig)
    pid: PidConfig = field(default_factory=PidConfig)
    ranges: RangesConfig = field(default_factory=RangesConfig)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    verify: VerifyConfig = field(default_factory=VerifyConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    # the robust study's sections: what is simulated, not what is emitted (not in codegen_hash)
    robust: RobustConfig = field(default_factory=RobustConfig)
    uncertainty: UncertaintyConfig = field(default_factory=UncertaintyConfig)
    tune: TuneConfig = field(default_factory=TuneConfig)   # esostc tune (not in codegen_hash)
    firmware: FirmwareConfig = field(default_factory=FirmwareConfig)   # the board (not in codegen_hash)
    identify: IdentifyConfig = field(default_factory=IdentifyConfig)   # esostc identify (not in codegen_hash)
    identification: IdentificationRecord | None = None   # what identify found, for report (not in codegen_hash)
    envelope: EnvelopeConfig = field(default_factory=EnvelopeConfig)   # robust's cases (not in codegen_hash)
    source: str = ""  # path the config was read from (not part of the hash)

    def with_changes(self, **sections: Any) -> Config:
        """A copy with the given keys changed, validated by the rules of a config file::

            cfg.with_changes(controller={"k1": 9.5}, plant={"load": 1.5, "x0": None})

        Each keyword is a section and maps keys to new values (None: the key's default);
        ``uncertainty`` maps [plant] keys to ``(low, high)`` (None: not sampled).  A bad value
        raises ``ConfigError`` naming ``section.key``, as loading the file would."""
        table = config_table(self)
        for section, changes in sections.items():
            check_section_name(section)
            if not isinstance(changes, dict):
                raise ConfigError(section, f"expected a dict of keys to change, got {type(changes).__name__}")
            target = table.setdefault(section, {})
            for key, value in changes.items():
                if value is None:
                    target.pop(key, None)
                else:
                    target[key] = table_value(value)
        return parse_config(table, source=self.source if isinstance(self.source, str) else "")

    def codegen_hash(self, kind: str = "eso-stc") -> str:
        """SHA-256 of everything the emitted C of ``kind`` depends on (canonical JSON)."""
        payload: dict[str, Any] = {
            "kind": kind,
            "controller": dataclasses.asdict(self.controller),
            "ranges": dataclasses.asdict(self.ranges),
            "target": dataclasses.asdict(self.target),
        }
        if resolve_number_format(self.controller.number_format, self.target.name or None) == "fixed":
            # fixed-point ranges are widened by a closed-loop simulation of the plant
            plant = dataclasses.asdict(self.plant)
            for key, default in PLANT_KEYS_ADDED.items():   # at their default the model is the one before them
                if plant[key] == default:
                    del plant[key]
            payload["plant"] = plant
            payload["verify_duration"] = self.verify.duration
        if kind == "stc":
            payload["stc"] = dataclasses.asdict(self.stc)
        elif kind == "pid":
            payload["pid"] = dataclasses.asdict(self.pid)
        text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


# [plant] keys added after configs were hashed, with the value that leaves the plant as it was: left out
# of the hash at that value, so an existing fixed-point config keeps its hash (and its files their header)
PLANT_KEYS_ADDED = {"friction": 0.0, "friction_velocity": 0.001, "valve_gain": 1.0, "valve_rate_exhaust": None,
                    "valve_backlash": 0.0}


# Configs parse_config accepted, by repr (which tells 1 from 1.0 and True, unlike ==): check_config of one of
# them (each command's config, handed on to the API) costs a lookup, not a second validation (~50 ms)
_VALIDATED: dict[str, Config] = {}
_VALIDATED_MAX = 64


def check_config(cfg: Config) -> Config:
    """``cfg`` validated by the rules of a config file (a Config built or changed in code gets no less):
    the equal Config, or a ``ConfigError`` naming the field."""
    try:
        known = _VALIDATED.get(repr(cfg))
    except Exception:   # noqa: BLE001 -- a field whose repr fails: validated below, which names it
        known = None
    if known is not None:
        return known
    if not isinstance(cfg, Config):
        raise ConfigError("cfg", f"expected an esostc Config (esostc.load_config), got {type(cfg).__name__}")
    table = config_table(cfg)
    return parse_config(table, source=cfg.source if isinstance(cfg.source, str) else "")


def parse_config(data: dict, source: str = "") -> Config:
    """Build and validate a Config from a parsed TOML document."""
    for key in data:
        check_section_name(key)
    if "controller" not in data:
        raise ConfigError("controller", "missing section [controller] (gains and sample_time are required)")
    if isinstance(data["controller"], dict):
        table = data["controller"]
        for key in REQUIRED_CONTROLLER_KEYS:
            if key not in table:
                unknown = [k for k in table if k not in ControllerConfig.__dataclass_fields__ and len(k) <= 100]
                near = difflib.get_close_matches(key, unknown, n=1)
                hint = f"; the unknown key {near[0]!r} looks like a misspelling of it" if near else ""
                raise ConfigError(f"controller.{key}", f"missing (required: no default gain is assumed){hint}")
    parts = {name: convert_section(name, cls, data.get(name, {})) for name, cls in SECTIONS.items()}
    found = parse_identification(data["identification"]) if "identification" in data else None
    cfg = Config(**parts, uncertainty=parse_uncertainty(data.get("uncertainty", {})), identification=found,
                 envelope=parse_envelope(data.get("envelope", {}), source), source=source)
    validate(cfg)
    validate_firmware(cfg)
    validate_robust(cfg)
    validate_envelope(cfg)
    validate_tune(cfg)
    validate_identify(cfg, tuple(k for k, kind in plant_key_kinds().items() if kind == "real"))
    if len(_VALIDATED) >= _VALIDATED_MAX:
        _VALIDATED.pop(next(iter(_VALIDATED)))
    _VALIDATED[repr(cfg)] = cfg
    return cfg


def load_config(path: str | Path) -> Config:
    """Read, parse and validate a TOML config file."""
    p = Path(path)
    return parse_config(parse_toml(read_config_text(p), p), source=str(p))
