"""``esostc reproduce``: the paper's experiments on the simulated muscle (figures, tables, report.md)."""
from __future__ import annotations

import importlib

from codegen import resources
from codegen.discretize import discretize
from codegen.errors import ConfigError, DivergedError
from esostc import api
from esostc import args as check
from esostc.progress import stages
from host_sim.studies import comparison as experiments
from host_sim.studies.reproduce import PLANTS, default_tuned


def _load_tuned(path):
    try:
        cfg = api.load_config(path)
        discretize(cfg)       # the law reproduce runs: an observer it refuses is --tuned's, before any stage
        return cfg
    except ConfigError as exc:
        if exc.field == "--config":
            raise ConfigError("--tuned", exc.reason) from None
        raise ConfigError(exc.field, f"{exc.reason} (in --tuned {path})") from None


def run(args) -> int:
    out = check.output_dir("--out", args.out)
    check.plots_module("reproduce")   # the figures need matplotlib: say so before any work
    reproduce = importlib.import_module("host_sim.studies.reproduce_output")
    cfg = api.load_config(resources.example_config("paper") if args.config is None else args.config)
    tuned_path = check.existing_path("--tuned", args.tuned) if args.tuned is not None else default_tuned(cfg)
    tuned = _load_tuned(tuned_path) if tuned_path is not None else None
    check.duration("--duration", args.duration, cfg)
    reproduce.check_report_dir(out, force=args.force)
    res = reproduce.reproduce(cfg, out, args.duration, force=args.force, tuned=tuned,
                              tuned_path=None if tuned_path is None else str(tuned_path), stage=stages(args))
    for plant in PLANTS:
        print(f"Table 1 analogue, {plant.title}: {plant.describe()} (simulated muscle; paper: hardware)")
        print(experiments.table_markdown(res.table1(plant.name)))
        print()
    print("The paper's claims (settled metrics):")
    for c in res.claims:
        holds = ", ".join(f"{p.title} {reproduce.holds_word(c.findings[p.name])}" for p in PLANTS)
        print(f"  {c.number}. {c.title}: {c.verdict} ({holds}; holds on {reproduce.holds_count(c)} regulators "
              f"of the class, {reproduce.class_range()})")
        print(f"     whole-run metrics: {c.whole_verdict}; with {reproduce.NOISE * 1e6:g} um of sensor noise: "
              f"{reproduce.noise_words(c)}")
        for caveat in c.caveats():
            print(f"     the verdict {caveat}")
    print(reproduce.sweep_summary(res))
    print(f"wrote {out / 'report.md'} and its figures")
    div = res.divergences()
    if div:   # a result, written; but not the paper's experiments on a plant the loops hold: exit 1
        raise DivergedError(f"reproduce: the plant diverged in {len(div)} of {res.runs_count()} runs (the first: "
                            f"{div[0]}); report.md lists them, their metrics are n/a")
    return 0
