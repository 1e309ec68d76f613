"""[identification], the record ``esostc identify`` writes into ID.toml: raw table <-> ``IdentificationRecord``.

The record is read back by ``esostc report`` only; every other command loads a config that holds
one unchanged (a user editing [plant] by hand leaves it as it was). A malformed record is refused
as any section is, one ``ConfigError`` naming the field (``identification.logs[1].sha256``).
"""
from __future__ import annotations

import dataclasses
import re
from typing import Any

from ..errors import ConfigError, shown
from .parse import convert_section, plant_key_kinds
from .schema import IdentificationRecord, IdentifiedKey, IdentifiedLog, spec_of
from .validate import check_fields

SECTION = "identification"
GAIN_KEY = "g0"         # the input gain f1 / m: estimated with f1, not a [plant] key
_SHA256 = re.compile(r"[0-9a-f]{64}")


def _table(name: str, raw: Any) -> dict:
    if not isinstance(raw, dict):
        raise ConfigError(name, f"expected a table, got {type(raw).__name__} {shown(raw)}")
    return raw


def _typed(name: str, cls: type, raw: Any, nested: tuple[str, ...] = ()) -> Any:
    """``raw`` as a ``cls``: every required key present (the nested tables, ``nested``, handled by the caller)."""
    table = _table(name, raw)
    for f in dataclasses.fields(cls):
        if spec_of(f).required and f.name not in table:
            raise ConfigError(f"{name}.{f.name}", "missing (the record is written by esostc identify)")
    value = convert_section(name, cls, {k: v for k, v in table.items() if k not in nested})
    check_fields(name, value)
    return value


def _estimate(name: str, key: str, raw: Any) -> IdentifiedKey:
    if "key" in _table(name, raw):
        raise ConfigError(f"{name}.key", "unknown key (the estimate's key is the table's name)")
    e = dataclasses.replace(_typed(name, IdentifiedKey, raw), key=key)
    if not e.low <= e.estimate <= e.high:
        raise ConfigError(name, f"the estimate {e.estimate:g} is not inside its interval [{e.low:g}, {e.high:g}]")
    return e


def _log(name: str, raw: Any) -> IdentifiedLog:
    log = _typed(name, IdentifiedLog, raw)
    if not log.path:
        raise ConfigError(f"{name}.path", "is empty: the log file's path")
    if not _SHA256.fullmatch(log.sha256):
        raise ConfigError(f"{name}.sha256", f"expected 64 lowercase hex digits, got {shown(log.sha256)}")
    return log


def parse_identification(raw: Any) -> IdentificationRecord:
    """The [identification] record of a parsed TOML document (``ConfigError`` naming the field)."""
    record = _typed(SECTION, IdentificationRecord, raw, nested=("estimates", "logs"))
    table = raw
    real = [k for k, kind in plant_key_kinds().items() if kind == "real"]
    for key in record.free:
        if key not in real:
            raise ConfigError(f"{SECTION}.free", f"{shown(key)} is not a real-valued [plant] key")
    estimates_raw = _table(f"{SECTION}.estimates", table.get("estimates", {}))
    estimates = tuple(_estimate(f"{SECTION}.estimates.{k}", k, v) for k, v in estimates_raw.items())
    known = [e.key for e in estimates]
    for key in known:
        if key not in (*record.free, GAIN_KEY):
            raise ConfigError(f"{SECTION}.estimates.{key}", f"is not one of the free keys ({', '.join(record.free)})")
    for key in record.free:
        if key not in known:
            raise ConfigError(f"{SECTION}.estimates.{key}", "missing: every free key has its estimate")
    logs_raw = table.get("logs")
    if not isinstance(logs_raw, list) or not logs_raw:
        raise ConfigError(f"{SECTION}.logs", "expected one [[identification.logs]] table per log, got "
                                             f"{shown(logs_raw) if logs_raw is not None else 'none'}")
    logs = tuple(_log(f"{SECTION}.logs[{i}]", v) for i, v in enumerate(logs_raw))
    roles = [log.role for log in logs]
    if "fit" not in roles:
        raise ConfigError(f"{SECTION}.logs", "names no log of role \"fit\" (the logs the plant was estimated from)")
    if roles.count("validation") > 1:
        raise ConfigError(f"{SECTION}.logs", "names more than one validation log")
    return dataclasses.replace(record, estimates=estimates, logs=logs)


def identification_table(record: IdentificationRecord) -> dict[str, Any]:
    """``record`` as the raw table it is read from (``parse_identification`` gives it back)."""
    if not isinstance(record, IdentificationRecord):
        raise ConfigError(SECTION, f"expected an IdentificationRecord, got {type(record).__name__}")
    table: dict[str, Any] = {f.name: getattr(record, f.name) for f in dataclasses.fields(record)
                             if f.name not in ("estimates", "logs")}
    table["free"] = list(record.free)
    table["estimates"] = {e.key: {"estimate": e.estimate, "low": e.low, "high": e.high, "at_bound": e.at_bound}
                          for e in record.estimates}
    table["logs"] = [dataclasses.asdict(log) for log in record.logs]
    return table
