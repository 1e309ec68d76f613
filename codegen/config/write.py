"""Config -> raw tables -> TOML text: the inverse of ``codegen.config.parse``.

``config_table`` gives a Config as the parsed TOML document it would be read from (so a Config
changed in code is validated as a file would be); ``config_to_toml`` writes it with tomlkit, and
an edited base keeps its comments and layout.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import fields
from typing import Any

import tomlkit

from ..errors import ConfigError
from .envelope import envelope_table
from .identification import identification_table
from .schema import SECTIONS, UncertaintyConfig
from .trajectory import rebased


def table_value(v: Any) -> Any:
    """A value of a dataclass field as a config file would hold it (tuples as lists, numpy scalars as numbers)."""
    if isinstance(v, (tuple, list)):
        return [table_value(x) for x in v]
    if isinstance(v, numbers.Integral) and not isinstance(v, (bool, int)) and type(v).__module__ == "numpy":
        return int(v)
    if isinstance(v, numbers.Real) and not isinstance(v, (bool, int, float)) and type(v).__module__ == "numpy":
        return float(v)
    return v


def config_table(cfg: Any) -> dict[str, Any]:
    """``cfg`` (a Config: ``check_config`` says so first) as the parsed TOML document it would be read
    from (keys at None left out)."""
    table: dict[str, Any] = {}
    for name, cls in SECTIONS.items():
        section = getattr(cfg, name)
        if not isinstance(section, cls):
            raise ConfigError(name, f"expected a {cls.__name__}, got {type(section).__name__}")
        table[name] = {f.name: table_value(getattr(section, f.name)) for f in fields(cls)
                       if not (getattr(section, f.name) is None and f.default is None)}   # None: not set
    unc = cfg.uncertainty
    ranges = unc.ranges if isinstance(unc, UncertaintyConfig) else None
    if not isinstance(ranges, tuple) or not all(isinstance(r, tuple) and len(r) == 3 and isinstance(r[0], str)
                                                for r in ranges):
        raise ConfigError("uncertainty", "expected an UncertaintyConfig of (plant key, low, high) ranges")
    table["uncertainty"] = {key: table_value([lo, hi]) for key, lo, hi in ranges}
    if cfg.identification is not None:
        table["identification"] = identification_table(cfg.identification)
    if cfg.envelope.cases:
        table["envelope"] = envelope_table(cfg.envelope)
    return table


def _toml_item(name: str, v):
    if isinstance(v, bool):
        return v   # [firmware] disable_valve_on_fault
    if isinstance(v, float) and not math.isfinite(v):
        raise ValueError(f"{name}: non-finite value {v}")
    if isinstance(v, tuple):
        return [_toml_item(name, x) for x in v]
    if isinstance(v, (int, float, str)):
        return v
    raise TypeError(f"{name}: cannot write {type(v).__name__}")


def without_header_block(text: str, title: str) -> str:
    """``text`` without the leading comment block a writer put there under ``# title`` (so that a
    file written by tune or identify can be the base of the next run without its block twice)."""
    if not text.startswith(f"# {title}"):
        return text
    lines = text.splitlines(keepends=True)
    for i, line in enumerate(lines):
        if not line.startswith("#"):
            return "".join(lines[i + 1 if not line.strip() else i:])
    return ""


def moved_config(cfg: Any, out: str) -> Any:
    """``cfg`` as it reads back from a file written to ``out`` (``config_to_toml(..., out=out)``): its
    trajectory paths relative to ``out``'s folder, and ``out`` its source."""
    def move(path: str) -> str:
        return rebased(path, cfg.source, out) if path else path
    env = cfg.envelope
    env = dataclasses.replace(env, cases=tuple(dataclasses.replace(c, trajectory=move(c.trajectory))
                                               for c in env.cases),
                              trajectories=tuple(dataclasses.replace(t, path=move(t.path)) for t in env.trajectories))
    return dataclasses.replace(cfg, envelope=env, source=out)


def config_to_toml(cfg: Any, header: tuple[str, ...] = (), base_text: str | None = None,
                   out: str | None = None) -> str:
    """TOML text of ``cfg``.

    Without ``base_text``: every section with every key spelled out (``None`` keys as comments).
    With ``base_text`` (the TOML ``cfg`` was derived from): that text with only the values that
    differ replaced, comments and layout kept. ``header`` lines become a comment block on top.
    ``out``: where the text will be written; the [[envelope.case]] trajectory files, relative to the
    folder of ``cfg.source``, are written relative to ``out``'s folder (the file it reads them from).
    """
    def moved(path: str) -> str:
        return rebased(path, cfg.source, out) if out is not None else path

    doc = tomlkit.parse(base_text) if base_text is not None else tomlkit.document()
    for section in SECTIONS:
        obj = getattr(cfg, section)
        if section not in doc:
            if base_text is not None and all(getattr(obj, f.name) == f.default for f in dataclasses.fields(obj)):
                continue                      # the base left this section to its defaults
            doc.add(section, tomlkit.table())
        table = doc[section]
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            name = f"{section}.{f.name}"
            if v is None:
                if base_text is None:
                    table.add(tomlkit.comment(f"{f.name} = (unset: default)"))
                continue
            if f.name in table:
                old = table[f.name]
                old_v = old.unwrap() if hasattr(old, "unwrap") else old
                old_v = tuple(old_v) if isinstance(old_v, list) else old_v
                if old_v != v or type(old_v) is not type(v):
                    width = len(old.as_string()) + len(old.trivia.comment_ws) if hasattr(old, "trivia") else 0
                    table[f.name] = _toml_item(name, v)
                    new = table[f.name]
                    if width and old.trivia.comment and hasattr(new, "trivia"):   # keep the comment's column
                        new.trivia.comment_ws = " " * max(1, width - len(new.as_string()))
            elif base_text is None or v != f.default:
                table[f.name] = _toml_item(name, v)
    if base_text is None and cfg.uncertainty.ranges:
        doc.add("uncertainty", tomlkit.item({key: [lo, hi] for key, lo, hi in cfg.uncertainty.ranges}))
    if base_text is None and cfg.envelope.cases:
        cases = tomlkit.aot()
        for case in envelope_table(cfg.envelope)["case"]:
            case = {**case, "trajectory": moved(case["trajectory"])} if "trajectory" in case else case
            cases.append(tomlkit.item({k: _toml_item(f"envelope.{k}", v) for k, v in case.items()}))
        doc.add("envelope", tomlkit.table(is_super_table=True))
        doc["envelope"].add("case", cases)
    elif out is not None and isinstance(doc.get("envelope"), dict):
        for table in doc["envelope"].get("case", []):
            if isinstance(table, dict) and isinstance(table.get("trajectory"), str):
                table["trajectory"] = moved(str(table["trajectory"]))
    text = tomlkit.dumps(doc)
    if header:
        text = "".join(f"# {h}\n" if h else "#\n" for h in header) + "\n" + text.lstrip("\n")
    return text

