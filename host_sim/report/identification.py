"""The report's Identification section, for a config written by ``esostc identify`` (its [identification]).

The numbers are the record's, as identify printed them: the estimates with their 95 % intervals,
each log's NRMSE fit and residual whiteness, the verdict. The figure of measured against model
response is redrawn the way ``identify --plot`` draws it (``host_sim.identify.figure``): each log
read again (``host_sim.identify.log.read_log``) and the identified plant run on its command from
the start position the fit found (``host_sim.identify.estimate.log_fit``). A log is drawn only
while its file is where the record says, with the same sha256; otherwise one sentence says which
log is missing or changed, and the numbers stand alone.
"""
from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path

import matplotlib.pyplot as plt

from codegen import output
from codegen.config import Config, ControllerConfig, PlantConfig
from codegen.config.identification import GAIN_KEY
from codegen.config.schema import IdentificationRecord, IdentifiedLog, spec_of
from codegen.errors import ConfigError
from host_sim.identify.estimate import LogFit, log_fit
from host_sim.identify.figure import logs_against_model
from host_sim.identify.fit import Whiteness
from host_sim.identify.log import BenchLog, read_log

from .records import EstimateRow, Figure, IdentificationInfo, IdentifiedLogRow

FIGURE_NAME = "identification.png"
EDITED_RELATIVE = 1e-9    # a [plant] value this close to its estimate is the one identify wrote
_UNITS = {f.name: spec_of(f).unit for f in dataclasses.fields(PlantConfig)}
_UNITS[GAIN_KEY] = next(spec_of(f).unit for f in dataclasses.fields(ControllerConfig) if f.name == GAIN_KEY)


def _edited_keys(cfg: Config, record: IdentificationRecord) -> list[str]:
    """The estimated keys whose [plant] value is not the estimate (identify writes the plant's value, which
    the reported estimate matches to rounding: ``EDITED_RELATIVE``)."""
    return [e.key for e in record.estimates if e.key in record.free
            and not math.isclose(getattr(cfg.plant, e.key), e.estimate, rel_tol=EDITED_RELATIVE)]


def identified_plant(cfg: Config, record: IdentificationRecord) -> PlantConfig:
    """The plant identify found: ``cfg``'s [plant] (what identify wrote), a key edited since back at its
    estimate."""
    edited = set(_edited_keys(cfg, record))
    found = {e.key: e.estimate for e in record.estimates if e.key in edited}
    return dataclasses.replace(cfg.plant, **found)


def log_file(cfg: Config, log: IdentifiedLog) -> Path:
    """Where the record's log is: its path, relative to the config's folder."""
    path = Path(log.path)
    return path if path.is_absolute() else Path(cfg.source or ".").parent / path


def _edited(cfg: Config, record: IdentificationRecord) -> list[str]:
    """A sentence per [plant] value that is no longer the one identify wrote."""
    edited = _edited_keys(cfg, record)
    notes = [f"[plant] {e.key} is {getattr(cfg.plant, e.key):.6g} in this config, not the identified "
             f"{e.estimate:.6g}: it was edited after identify (the figure shows the identified plant)."
             for e in record.estimates if e.key in edited]
    mass = cfg.plant.mass + cfg.plant.load
    if not math.isclose(mass, record.mass, rel_tol=EDITED_RELATIVE):
        notes.append(f"[plant] mass + load is {mass:.6g} kg in this config, not the {record.mass:.6g} kg the "
                     "estimates are scaled to.")
    return notes


def _read_again(cfg: Config, i: int, log: IdentifiedLog) -> tuple[BenchLog | None, str]:
    """The record's ``i``-th log read again, or why not (one sentence)."""
    path = log_file(cfg, log)
    what = f"The {'validation ' if log.role == 'validation' else ''}log {log.path}"
    if not path.is_file():
        return None, f"{what} is no longer at {path}, so its measured and model response are not drawn."
    if output.sha256_file(path) != log.sha256:
        return None, f"{what} has changed since identify (its sha256 differs), so its response is not drawn."
    try:
        bench = read_log(path, cfg, f"identification.logs[{i}].path", resample=True)
    except ConfigError as exc:
        return None, f"{what} no longer reads as a log of this config ({exc.reason}), so it is not drawn."
    return dataclasses.replace(bench, source=log.path), ""   # titled as the record and the table name it


def _figure(pairs: list[tuple[BenchLog, LogFit, str]], sigma: float) -> Figure:
    fig = logs_against_model(pairs, sigma)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})   # no timestamp: the same bytes
    plt.close(fig)
    return Figure(FIGURE_NAME, "Measured and model response",
                  "Each log's measured position against the identified plant's response to its logged command "
                  "(the start position the fit found), and the residual with its +-2 sigma band: the figure of "
                  "esostc identify --plot.", buf.getvalue())


def identification_info(cfg: Config) -> IdentificationInfo | None:
    """The section of ``cfg``'s [identification] record (None: the config has none)."""
    record = cfg.identification
    if record is None:
        return None
    plant = identified_plant(cfg, record)
    notes = _edited(cfg, record)
    pairs: list[tuple[BenchLog, LogFit, str]] = []
    for i, log in enumerate(record.logs):
        bench, why = _read_again(cfg, i, log)
        if bench is None:
            notes.append(why)
            continue
        fit = log_fit(plant, cfg.controller.sample_time, bench, log.x0)
        pairs.append((bench, fit, "validation: " if log.role == "validation" else ""))
    rows = [EstimateRow(e.key, _UNITS.get(e.key, ""), e.estimate, e.low, e.high, e.at_bound)
            for e in record.estimates]
    # how many lags a white residual leaves the band by chance, as identify says it
    logs = [IdentifiedLogRow(log.role, log.path, log.fit, log.lags_outside, log.lags, log.band,
                             Whiteness((0.0,) * log.lags, log.band).expected_outside) for log in record.logs]
    validation = [row for row in logs if row.role == "validation"]
    judged = validation[0] if validation else min(logs, key=lambda row: row.fit)
    g0_note = "" if any(e.key == GAIN_KEY for e in record.estimates) else \
        f"g0 = f1 / m = {cfg.plant.f1 / record.mass:.6g} {_UNITS[GAIN_KEY]} with the config's f1 (not estimated: " \
        "[controller] g0 is kept)"
    return IdentificationInfo(rows, logs, judged, record.min_fit, record.mass, record.residual_std,
                              record.sensor_noise, record.residual, g0_note, notes,
                              _figure(pairs, record.residual_std) if pairs else None)


__all__ = ["FIGURE_NAME", "identification_info", "identified_plant", "log_file"]
