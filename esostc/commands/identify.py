"""``esostc identify``: the user's muscle from logged experiments, written as a config (ID.toml)."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from codegen import output
from codegen.config import read_config_text
from codegen.config.schema import ControllerConfig, PlantConfig, spec_of
from codegen.errors import ConfigError
from esostc import api
from esostc.args import existing_path, new_file, plots_module
from esostc.progress import stages
from host_sim.identify.estimate import Identification, LogFit, check_free, identify, parse_free
from host_sim.identify.id_config import id_text, identification_record
from host_sim.identify.log import read_log

EXIT_OK, EXIT_POOR_FIT = 0, 1   # 1 too for a residual that is not white (the model leaves structure)
# each estimate's unit as the schema declares it (every [plant] key --free takes, and [controller] g0)
UNITS = {**{f.name: spec_of(f).unit for f in dataclasses.fields(PlantConfig)},
         "g0": next(spec_of(f).unit for f in dataclasses.fields(ControllerConfig) if f.name == "g0")}


def free_keys(values: list[str] | None, default: tuple[str, ...]) -> tuple[str, ...]:
    """The keys of ``--free`` (comma-separated, the option repeatable), else ``default``."""
    if not values:
        return check_free(default, "identify.free")
    return parse_free(values, "--free")


def run(args) -> int:
    # every argument, before any work (exit 2, nothing written)
    config = existing_path("--config", args.config)
    logs = [existing_path("--log", p) for p in args.log]
    validate = existing_path("--validate", args.validate) if args.validate is not None else None
    # the inputs no output may be, each named by its role
    inputs = (("config file", config), *(("--log file", p) for p in logs),
              *((("--validate file", validate),) if validate is not None else ()))
    out = new_file("--out", args.out)
    output.check_file(out, force=args.force, option="--out", protect=inputs)
    plot = new_file("--plot", args.plot, (".png",)) if args.plot is not None else None
    if plot is not None:
        output.check_file(plot, force=args.force, option="--plot", protect=inputs)
        if Path(plot).resolve() == Path(out).resolve():
            raise ConfigError("--plot", f"{plot} is also the --out file")
    figure = plots_module("--plot", "host_sim.identify.figure") if plot is not None else None
    cfg = api.load_config(config)
    base_text = read_config_text(config)
    free = free_keys(args.free, cfg.identify.free)
    bench = [read_log(p, cfg, "--log", args.resample) for p in logs]
    held_out = read_log(validate, cfg, "--validate", args.resample) if validate is not None else None

    stage = stages(args)
    ident = identify(cfg, bench, free, held_out, progress=stage)
    for log in (*bench, *((held_out,) if held_out is not None else ())):
        if log.resampled_from is not None:
            print(f"resampled {log.source} from its period {log.resampled_from:.6g} s to [controller] sample_time "
                  f"{cfg.controller.sample_time:g} s (u held, y{', p' * (log.p is not None)}"
                  f"{', r' * (log.r is not None)} interpolated)")
    for line in summary_lines(ident, cfg.identify.min_fit):
        print(line)
    if figure is not None:
        stage(f"drawing {plot}")
        with output.staged_file(plot, force=args.force, option="--plot", protect=inputs) as tmp:
            figure.save(figure.measured_vs_model(ident, bench, held_out), tmp)
        print(f"wrote {plot}")
    judged = ident.validation if ident.validation is not None else min(ident.fits, key=lambda f: f.fit)
    if judged.fit < cfg.identify.min_fit:
        print(f"the model does not explain this log: {judged.source} fit {judged.fit:.2f} % < [identify] min_fit "
              f"{cfg.identify.min_fit:g} %; {out} not written")
        return EXIT_POOR_FIT
    judged_fits = (*ident.fits, *((ident.validation,) if ident.validation is not None else ()))
    coloured = next((f for f in judged_fits if f.whiteness.coloured), None)
    if coloured is not None and not args.allow_coloured_residual:
        w = coloured.whiteness
        print(f"the residual is not white, the model leaves structure: {coloured.source} has {w.outside} of "
              f"{len(w.autocorrelation)} lags outside +-{w.band:.3g} (more than {w.coloured_limit:g}); {out} not "
              "written (--allow-coloured-residual writes it)")
        return EXIT_POOR_FIT
    record = identification_record(ident, logs, validate, out, cfg.identify.min_fit)   # for esostc report
    text = id_text(cfg, ident, base_text, cfg.identify.interval_floor, str(args.config),
                   str(args.validate) if args.validate is not None else None, record, out=str(out))
    output.write_file(out, text, force=args.force, option="--out", protect=inputs, purpose="identify")
    print(f"wrote {out}")
    return EXIT_OK


def _fit_line(what: str, fit: LogFit) -> str:
    w = fit.whiteness
    return (f"{what} {fit.source}: NRMSE fit {fit.fit:.2f} %; residual whiteness: {w.outside} of "
            f"{len(w.autocorrelation)} lags outside +-{w.band:.3g} (a white residual: about {w.expected_outside:g})")


def summary_lines(ident: Identification, min_fit: float) -> list[str]:
    """What ``esostc identify`` prints: the estimates with their intervals, then each fit."""
    lines = [f"identify: {len(ident.fits)} log(s), {ident.evaluations} runs of the C plant, {ident.seconds:.1f} s; "
             f"the mass is the config's, mass + load = {ident.mass:g} kg (a position log gives only the "
             "parameters over it)",
             f"{'parameter':<22} {'estimate':>12}   95 % interval"]
    f1_estimated = any(e.key == "f1" for e in ident.estimates)
    for e in (*ident.estimates, *((ident.g0,) if f1_estimated else ())):
        name = f"{e.key} ({UNITS[e.key]})"
        lines.append(f"{name:<22} {e.value:>12.6g}   [{e.low:.6g}, {e.high:.6g}]")
    if not f1_estimated:
        lines.append(f"g0 = f1 / m = {ident.g0.value:.6g} (m/s^2)/bar with the config's f1 (not estimated: "
                     "[controller] g0 is kept)")
    lines.append(f"sensor_noise: {ident.sensor_noise:.3g} m (residual {ident.sigma:.3g} m less the quantisation)")
    for key in ident.at_bound:
        lines.append(f"warning: {key} ended at its upper bound {getattr(ident.plant, key):g} {UNITS[key]}: the model "
                     "strains to explain the log, and its interval there is not a confidence interval")
    for fit in ident.fits:
        lines.append(_fit_line("fit", fit))
    if ident.validation is not None:
        lines.append(_fit_line("validation", ident.validation))
    return lines
