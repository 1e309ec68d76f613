"""ID.toml: the user's config with the identified plant, written by ``esostc identify``.

The input config's text (tomlkit: its layout and comments kept) with ``[plant]`` holding the
estimates (and the ``sensor_noise`` of the residual), ``[controller] g0`` the identified input gain
``f1 / m``, and in ``[uncertainty]`` each estimated key's 95 % interval widened to at least
``+-[identify] interval_floor`` of the estimate (other keys of ``[uncertainty]`` are kept). A comment
block on top says where each value came from. ``[identification]`` records the same facts for
``esostc report`` (codegen.config.identification: each log's path and sha256, the fits, the
estimates, the residual's verdict); neither holds a date, so the same logs give the same bytes.
"""
from __future__ import annotations

import dataclasses
import os
import tomllib
from collections.abc import Sequence
from pathlib import Path

import tomlkit

from codegen import output
from codegen.config import Config, UncertaintyConfig, parse_config
from codegen.config.identification import SECTION, identification_table
from codegen.config.schema import IdentificationRecord, IdentifiedKey, IdentifiedLog
from codegen.config.write import config_to_toml, without_header_block

from .estimate import Identification, LogFit
from .fit import Z95

HEADER_TITLE = "identified by esostc identify"


def uncertainty_ranges(ident: Identification, floor: float) -> dict[str, tuple[float, float]]:
    """Each estimated key's range: its 95 % interval, widened to at least +-``floor`` of the estimate
    (never below 0 for a key that is not negative, never past the key's bound)."""
    ranges = {}
    for e in ident.estimates:
        low = min(e.low, e.value - floor * abs(e.value))
        high = max(e.high, e.value + floor * abs(e.value))
        if e.value >= 0.0 and e.low >= 0.0:
            low = max(low, 0.0)
        ranges[e.key] = (low, high)
    return ranges


def identified_config(cfg: Config, ident: Identification, floor: float) -> Config:
    """``cfg`` with the identified [plant], [controller] g0 and [uncertainty] ranges."""
    ranges = uncertainty_ranges(ident, floor)
    kept = tuple(r for r in cfg.uncertainty.ranges if r[0] not in ranges)
    unc = UncertaintyConfig(kept + tuple((k, lo, hi) for k, (lo, hi) in ranges.items()))
    estimated = {e.key for e in ident.estimates}
    # g0 follows an identified f1 only (the config's own g0 stays when f1 is not estimated)
    controller = dataclasses.replace(cfg.controller, g0=ident.g0.value) if "f1" in estimated else cfg.controller
    return dataclasses.replace(cfg, plant=ident.plant, controller=controller, uncertainty=unc)


def header_lines(ident: Identification, floor: float, config: str, validation: str | None) -> tuple[str, ...]:
    """The comment block of ID.toml: the logs, how each kind of value was found, the fits."""
    keys = ", ".join(e.key for e in ident.estimates)
    lines = [f"{HEADER_TITLE} from --config {config}",
             "  and the log(s) " + ", ".join(f.source for f in ident.fits)
             + (f" (validation: {validation})" if validation else ""),
             f"[plant] {keys}: output-error estimates",
             "  (least squares on the C plant's response to the logged command);",
             f"  the moving mass mass + load = {ident.mass:.6g} kg is the config's: a position log gives only the "
             "parameters over it",
             f"[plant] sensor_noise = {ident.sensor_noise:.3g} m: the residual's spread ({ident.sigma:.3g} m) less the "
             "sensor's quantisation",
             (f"[controller] g0 = f1 / m = {ident.g0.value:.6g} (m/s^2)/bar, the identified input gain"
              if any(e.key == "f1" for e in ident.estimates) else "[controller] g0: the config's (f1 not estimated)"),
             f"[uncertainty] {keys}: the 95 % intervals (+-{Z95:.2f} sigma, the covariance sigma^2 (J^T J)^-1),",
             f"  at least +-{100 * floor:g} % of the estimate; other keys as in the config",
             "NRMSE fit: " + "; ".join(f"{f.source} {f.fit:.2f} %" for f in ident.fits)
             + (f"; validation {ident.validation.source} {ident.validation.fit:.2f} %" if ident.validation else ""),
             "every other value is the config's"]
    return tuple(lines)


def _log_path(log: str | Path, out: str | Path) -> str:
    """``log`` as ID.toml names it: relative to ID.toml's folder (absolute where no relative path leads there)."""
    try:
        return Path(os.path.relpath(os.path.abspath(log), os.path.dirname(os.path.abspath(out)))).as_posix()
    except ValueError:   # another drive
        return Path(os.path.abspath(log)).as_posix()


def _logged(role: str, fit: LogFit, path: str | Path, out: str | Path) -> IdentifiedLog:
    w = fit.whiteness
    return IdentifiedLog(role, _log_path(path, out), output.sha256_file(Path(path)), fit.fit, fit.x0, w.outside,
                         len(w.autocorrelation), w.band)


def identification_record(ident: Identification, logs: Sequence[str | Path], validate: str | Path | None,
                          out: str | Path, min_fit: float) -> IdentificationRecord:
    """The [identification] record of ``ident`` (``logs``, ``validate``: the files it was found from and
    judged on; ``out``: ID.toml, which the paths are relative to)."""
    fits = [_logged("fit", fit, path, out) for fit, path in zip(ident.fits, logs)]
    if ident.validation is not None and validate is not None:
        fits.append(_logged("validation", ident.validation, validate, out))
    judged = (*ident.fits, *((ident.validation,) if ident.validation is not None else ()))
    f1_estimated = any(e.key == "f1" for e in ident.estimates)
    keys = tuple(IdentifiedKey(e.key, e.value, e.low, e.high, e.key in ident.at_bound)
                 for e in (*ident.estimates, *((ident.g0,) if f1_estimated else ())))
    verdict = "coloured" if any(f.whiteness.coloured for f in judged) else "white"
    return IdentificationRecord(free=tuple(e.key for e in ident.estimates), min_fit=min_fit, mass=ident.mass,
                                residual_std=ident.sigma, sensor_noise=ident.sensor_noise, residual=verdict,
                                estimates=keys, logs=tuple(fits))


def _record_table(record: IdentificationRecord) -> tomlkit.items.Table:
    """[identification] as ID.toml lays it out: the scalars, an inline table per estimate, a table per log."""
    raw = identification_table(record)
    table = tomlkit.table()
    table.comment("what esostc identify found, for esostc report (no other command reads it)")
    for key, value in raw.items():
        if key not in ("estimates", "logs"):
            table.add(key, value)
    estimates = tomlkit.table()
    for key, values in raw["estimates"].items():
        inline = tomlkit.inline_table()
        inline.update({k: v for k, v in values.items() if k != "at_bound" or v})
        estimates.add(key, inline)
    table.add("estimates", estimates)
    logs = tomlkit.aot()
    for values in raw["logs"]:
        one = tomlkit.table()
        one.update(values)
        logs.append(one)
    table.add("logs", logs)
    return table


def id_text(cfg: Config, ident: Identification, base_text: str, floor: float, config: str,
            validation: str | None = None, record: IdentificationRecord | None = None, out: str | None = None) -> str:
    """ID.toml's text, checked by parsing it back to the identified config (with ``record``, its
    [identification], replacing the base's), read from ``out`` (where it is written)."""
    new = identified_config(cfg, ident, floor)
    text = config_to_toml(new, header_lines(ident, floor, config, validation),
                          without_header_block(base_text, HEADER_TITLE), out=out)
    doc = tomlkit.parse(text)
    if "uncertainty" not in doc:
        doc.add("uncertainty", tomlkit.table())
    table = doc["uncertainty"]
    estimated = {e.key for e in ident.estimates}
    for key, lo, hi in new.uncertainty.ranges:
        if key in estimated:
            table[key] = [lo, hi]
            table[key].comment(f"identified: 95 % interval, at least +-{100 * floor:g} %")
    if SECTION in doc:
        doc.remove(SECTION)
    if record is not None:
        doc.add(SECTION, _record_table(record))
    text = tomlkit.dumps(doc)
    back = parse_config(tomllib.loads(text), source=cfg.source if out is None else out)
    if back.plant != new.plant or back.controller != new.controller or back.identification != record or \
            set(back.uncertainty.ranges) != set(new.uncertainty.ranges):
        raise RuntimeError("id_text: the written config does not read back as the identified one")
    return text
