"""The output folder of ``esostc reproduce``: the figures, the CSV time series and ``report.md``, from the
runs and numbers of ``reproduce.run_all``, written as one folder through ``codegen.output``."""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Callable

import numpy as np

from codegen import output
from codegen.config import Config
from codegen.constants import KINDS, PAPER_LOADS
from codegen.discretize import discretize
from host_sim.loop.simulate import true_disturbance

from . import plots
from .comparison import (
    LABELS,
    fmt_metric,
    table_markdown,
    write_csv,
)
from .reproduce import (
    IDEAL,
    LAG_SWEEP,
    NOISE,
    NOISE_SEEDS,
    PLANTS,
    REGULATOR,
    REGULATOR_CLASS,
    TUNED_NAME,
    Claim,
    Finding,
    Results,
    Table,
    Valve,
    all_finite,
    loaded,
    run_all,
    settled_errors,
    worst_errors,
)

REPORT_TITLE = "# esostc: the paper's experiments on the simulated muscle"


MANIFEST_KIND = "report"      # codegen.output: the kind in the report folder's .esostc-manifest.json


report_owner = output.manifest_owner(MANIFEST_KIND)


def check_report_dir(out: Path, force: bool = False) -> None:
    """Refuse an output that is a file or a symlink, or a folder holding anything but a previous
    report, unedited (its manifest lists every file with its sha256), unless ``force``; with
    ``force``, a file of the user's where the report writes one of ``NAMES`` (before the runs)."""
    output.check_dir(Path(out), report_owner, force=force, option="--out", names=NAMES)


def _no_stage(message: str) -> None:
    """The default ``stage`` callback: says nothing (the command layer prints, esostc.progress)."""


def reproduce(cfg: Config, out: Path, duration: float | None = None, force: bool = False,
              tuned: Config | None = None, tuned_path: str | None = None,
              stage: Callable[[str], None] = _no_stage) -> Results:
    """All runs, figures and ``report.md`` into ``out`` (``codegen.output``: staged beside it and
    swapped in atomically as one folder; the ownership check is repeated at the swap).
    ``tuned``: a tuned config whose controllers join the valve-lag sweep; ``stage(message)`` is
    called before each stage."""
    out = Path(out)
    for kind in KINDS:   # a controller the config makes unstable is refused before any stage
        discretize(cfg, kind)
    stage(f"running {', '.join(KINDS)} on {' and '.join(p.title for p in PLANTS)} at loads "
          f"{', '.join(f'{ld:g}' for ld in PAPER_LOADS)} kg, and the valve-lag sweep"
          + (" with the tuned controllers" if tuned is not None else ""))
    res = run_all(cfg, duration, tuned, tuned_path)
    stage(f"drawing the figures and writing {out}")
    with output.staged_dir(out, report_owner, force=force, option="--out", manifest=MANIFEST_KIND,
                           purpose="reproduce") as tmp:
        figures = _figures(res)
        for name, fig in figures.items():
            plots.save(fig, tmp / name)
        for plant in PLANTS:
            for kind in KINDS:
                write_csv(tmp / _run_csv(plant, kind), loaded(plant.apply(cfg), res.load),
                          res.runs[plant.name][res.load][kind])
        write_sweep_csv(tmp / "lag_sweep.csv", res)
        write_regulators_csv(tmp / "regulator_class.csv", res)
        (tmp / "report.md").write_text(report_markdown(res, list(figures)))
    return res


def diverged_markdown(res: Results) -> str:
    """The paragraph report.md opens with when a run's plant diverged (empty otherwise)."""
    div = res.divergences()
    if not div:
        return ""
    return (f"**The plant diverged in {len(div)} of {res.runs_count()} runs** (its state went non-finite): "
            + "; ".join(div) + ". Their metrics are n/a, their curves end where they diverged, and the "
            "claims they decide are undecided.\n\n")


FIGURES = {
    "fig1_observer.png": "Fig. 1 analogue, observer estimate vs measured position and the estimated vs true "
                         "lumped disturbance (ideal valve)",
    "fig2_tracking.png": "Fig. 2 analogue, ESO-STC tracking and error (ideal valve)",
    "fig4_controllers.png": "Fig. 4 analogue, ESO-STC vs STC vs PID, ideal valve",
    "fig4_controllers_regulator.png": "Fig. 4 analogue, ESO-STC vs STC vs PID, pressure regulator",
    "fig5_loads.png": "Fig. 5 analogue, ESO-STC under loads of 0, 1.5 and 2.5 kg, ideal valve",
    "fig5_loads_regulator.png": "Fig. 5 analogue, ESO-STC under loads, pressure regulator",
    "valve_command.png": "Valve command of each controller (ideal valve)",
    "lag_sweep.png": "Settled Error_b of each controller against the valve lag",
}


def _run_csv(plant: Valve, kind: str) -> str:
    """The name of the time series of ``kind`` on ``plant`` at the configured load."""
    return f"run_{kind}{'' if plant is IDEAL else f'_{plant.name}'}.csv"


# every file ``reproduce`` writes (codegen.output adds its manifest): with --force, one of them in the
# place of a file of the user's is refused before the runs, not after them
NAMES = (*FIGURES, *(_run_csv(plant, kind) for plant in PLANTS for kind in KINDS), "lag_sweep.csv",
         "regulator_class.csv", "report.md")


def _figures(res: Results) -> dict:
    cfg, load = res.cfg, res.load
    figures = {}
    for plant in PLANTS:
        suffix = "" if plant is IDEAL else f"_{plant.name}"
        runs = res.runs[plant.name]
        pc = plant.apply(cfg)
        if plant is IDEAL:
            eso = runs[load]["eso-stc"]
            figures["fig1_observer.png"] = plots.observer(pc, eso, true_disturbance(loaded(pc, load), eso))
            figures["fig2_tracking.png"] = plots.tracking(pc, eso)
        fig4 = plots.controllers(pc, {LABELS[k]: r for k, r in runs[load].items()})
        fig5 = plots.loads(pc, {f"{ld:g} kg": runs[ld]["eso-stc"] for ld in PAPER_LOADS})
        for fig in (fig4, fig5):
            fig.axes[0].set_title(f"{fig.axes[0].get_title()} ({plant.title})")
        figures[f"fig4_controllers{suffix}.png"] = fig4
        figures[f"fig5_loads{suffix}.png"] = fig5
        if plant is IDEAL:
            figures["valve_command.png"] = plots.commands(pc, {LABELS[k]: r for k, r in runs[load].items()})
    figures["lag_sweep.png"] = plots.lag_sweep(LAG_SWEEP, res.sweep, REGULATOR.delay, REGULATOR.valve_tau)
    return {name: figures[name] for name in FIGURES}


def write_sweep_csv(path: Path, res: Results) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["valve_tau_s", "delay_s", *(f"{label} error_b_settled_m" for label in res.sweep)])
        for i, lag in enumerate(LAG_SWEEP):
            w.writerow([f"{lag:.6f}", f"{REGULATOR.delay:.6f}", *(f"{v[i]:.9e}" for v, _ in res.sweep.values())])


def write_regulators_csv(path: Path, res: Results) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["valve_tau_s", "delay_s", "load_kg", "controller", "error_a_m", "error_b_m",
                    "error_a_settled_m", "error_b_settled_m"])
        for (tau, delay), table in res.regulators.items():
            for ld, row in table.items():
                for k, m in row.items():
                    w.writerow([f"{tau:.6f}", f"{delay:.6f}", f"{ld:g}", k, *(f"{x:.9e}" for x in (
                        m.error_a, m.error_b, m.error_a_settled, m.error_b_settled))])


def loads_markdown(table: Table, loads=PAPER_LOADS) -> str:
    lines = ["| load (kg) | controller | Error_a (m) | Error_b (m) | Error_a after 1st period (m) | "
             "Error_b after 1st period (m) |", "|---|---|---|---|---|---|"]
    for ld in loads:
        for k in KINDS:
            m = table[ld][k]
            lines.append(f"| {ld:g} | {LABELS[k]} | {fmt_metric(m.error_a)} | {fmt_metric(m.error_b)} | "
                         f"{fmt_metric(m.error_a_settled)} | {fmt_metric(m.error_b_settled)} |")
    return "\n".join(lines)


def sweep_markdown(res: Results) -> str:
    labels = list(res.sweep)
    lines = ["| valve lag (ms) | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for i, lag in enumerate(LAG_SWEEP):
        lines.append(f"| {lag * 1e3:g} | " + " | ".join(fmt_metric(res.sweep[lb][0][i]) for lb in labels) + " |")
    return "\n".join(lines)


def sweep_summary(res: Results) -> str:
    """Which of the config's controllers has the lowest settled Error_b at each lag, as ranges."""
    best = []
    for i in range(len(LAG_SWEEP)):
        vals = {lb: v[i] for lb, (v, tuned) in res.sweep.items() if not tuned and math.isfinite(v[i])}
        best.append(min(vals, key=vals.get) if vals else None)
    spans, start = [], 0
    for i in range(1, len(best) + 1):
        if i == len(best) or best[i] != best[start]:
            lo, hi = LAG_SWEEP[start] * 1e3, LAG_SWEEP[i - 1] * 1e3
            where = f"{lo:g} ms" if lo == hi else f"{lo:g}-{hi:g} ms"
            spans.append(f"{best[start] or 'none (runs too short)'} at {where}")
            start = i
    return "Lowest settled Error_b of the three: " + "; ".join(spans) + "."


def holds_word(f: Finding) -> str:
    return "n/a" if f.holds is None else ("holds" if f.holds else "fails")


def class_range() -> str:
    taus = sorted({t for t, _ in REGULATOR_CLASS})
    delays = sorted({d for _, d in REGULATOR_CLASS})
    return (f"lag {taus[0] * 1e3:g}-{taus[-1] * 1e3:g} ms, delay {delays[0] * 1e3:g}-{delays[-1] * 1e3:g} ms")


def holds_count(c: Claim) -> str:
    """On how many regulators of the class claim ``c`` holds ("n/a" if the runs decide none)."""
    decided = [h for h in c.regulators.values() if h is not None]
    return f"{sum(decided)} of {len(c.regulators)}" if decided else "n/a"


def noise_words(c: Claim) -> str:
    """The noisy judgement of claim ``c``: its verdict and on how many seeds it holds per plant."""
    seeds = ", ".join(f"{p.title} {k} of {n}" for p in PLANTS for k, n in [c.seeds_holding(p.name)])
    return f"{c.noisy_verdict} (holds on {seeds} seeds)"


def claims_markdown(res: Results) -> str:
    head = (f"| claim | criterion (settled metrics, after the 1st period) | {IDEAL.title} | "
            f"{REGULATOR.title} | verdict | holds on the regulators of the class ({class_range()}) | "
            f"verdict on the whole-run metrics | verdict with {NOISE * 1e6:g} um of sensor noise "
            f"({NOISE_SEEDS} seeds) |\n"
            "|---|---|---|---|---|---|---|---|")
    rows = [f"| {c.number}. {c.title} | {c.criterion} | {holds_word(c.findings[IDEAL.name])} | "
            f"{holds_word(c.findings[REGULATOR.name])} | **{c.verdict}** | {holds_count(c)} | {c.whole_verdict} | "
            f"{noise_words(c)} |" for c in res.claims]
    detail = []
    for c in res.claims:
        lines = [f"**{c.number}. {_cap(c.title)}: {c.verdict}.**"]
        for p in PLANTS:
            f = c.findings[p.name]
            lines.append(f"- {p.title}: {holds_word(f)}; {f.numbers}{_why(res, c, p) if f.holds is False else ''}.")
        held = [h for h in c.regulators.values() if h is not None]
        if held and any(held) and not all(held):
            lines.append(f"- Not settled by the regulator class: it holds on {sum(1 for h in held if h)} of its "
                         f"{len(c.regulators)} regulators (table below).")
        for p in PLANTS:
            w = c.whole[p.name]
            lines.append(f"- On the whole-run metrics, {p.title}: {holds_word(w)}; {w.numbers}.")
        lines += [f"- **The verdict {caveat}.**" for caveat in c.caveats()]
        detail.append("\n".join(lines))
    return "\n".join([head, *rows]) + "\n\n" + "\n\n".join(detail)


def regulators_markdown(res: Results) -> str:
    lines = ["| valve lag (ms) | delay (ms) | " + " | ".join(f"claim {c.number}" for c in res.claims) + " |",
             "|---|---|" + "---|" * len(res.claims)]
    for tau, delay in REGULATOR_CLASS:
        words = ["n/a" if c.regulators.get((tau, delay)) is None else
                 ("holds" if c.regulators[(tau, delay)] else "fails") for c in res.claims]
        mark = " (the regulator above)" if (tau, delay) == (REGULATOR.valve_tau, REGULATOR.delay) else ""
        lines.append(f"| {tau * 1e3:g}{mark} | {delay * 1e3:g} | " + " | ".join(words) + " |")
    return "\n".join(lines)


def _why(res: Results, c: Claim, plant: Valve) -> str:
    """Why claim ``c`` fails on ``plant``, from the same numbers: the ESO-STC against the STC."""
    table = res.tables[plant.name]
    if c.number == 3:
        eso, stc = worst_errors(table, "eso-stc", PAPER_LOADS), worst_errors(table, "stc", PAPER_LOADS)
    else:
        row = table[0.0 if c.number == 2 else res.load]
        eso, stc = settled_errors(row["eso-stc"]), settled_errors(row["stc"])
    if not all_finite(*eso, *stc) or c.number == 4:
        return ""
    if eso[0] > stc[0] or eso[1] > stc[1]:
        return (" - the ESO-STC loses to the STC, the same law and gains without the observer: "
                "the observer limit below")
    if c.number == 2:
        return " - in the ESO-STC's favour: here the observer pays off"
    return ""


def _cap(text: str) -> str:
    return text[:1].upper() + text[1:]


def pressure_rate(res: Results, plant: Valve = REGULATOR) -> float:
    """The largest settled |dP/dt| (bar/s) of the muscle pressure over ``plant``'s Table 1 runs."""
    rates = [0.0]
    for run in res.runs[plant.name][res.load].values():
        sel = run.t >= 1.0 / res.cfg.reference.frequency - 1e-12
        if np.count_nonzero(sel) > 1:
            rates.append(float(np.max(np.abs(np.diff(run.pressure[sel])))) / res.cfg.controller.sample_time)
    return max(rates)


def report_markdown(res: Results, figures) -> str:
    text = _report_markdown(res, figures)
    warning = diverged_markdown(res)
    return text.replace(REPORT_TITLE + "\n\n", REPORT_TITLE + "\n\n" + warning, 1) if warning else text


def _report_markdown(res: Results, figures) -> str:
    cfg, c, duration = res.cfg, res.cfg.controller, res.duration
    ref = cfg.reference
    table1 = "\n\n".join(f"### {_cap(p.title)}: {p.describe()}\n\n{table_markdown(res.table1(p.name))}"
                          for p in PLANTS)
    loads_tables = "\n\n".join(f"### {_cap(p.title)}\n\n{loads_markdown(res.tables[p.name])}" for p in PLANTS)
    if res.tuned is None:
        tuned = (f"No tuned config ran (none given, and no `{TUNED_NAME}` beside the config): the sweep has "
                 "the config's controllers only.")
    else:
        tuned = (f"Dashed (\"tuned\"): the controllers of `{res.tuned}` on the same plants"
                 + (f" ({', '.join(LABELS[k] for k in res.tuned_same)} equal to the config's, not repeated)"
                    if res.tuned_same else "") + ".")
    valve = cfg.plant
    ignored = ("" if not (valve.valve_tau or valve.delay or valve.valve_rate) else
               f" The config's own valve (lag {valve.valve_tau:g} s, delay {valve.delay:g} s, slew "
               f"{valve.valve_rate:g} bar/s) is not used: reproduce sets the valve of each plant.")
    slew = ("" if REGULATOR.valve_rate else
            f" No slew limit: once settled the runs move the pressure by at most {pressure_rate(res):.3g} bar/s, "
            "well within what a regulator of this class delivers into a muscle's volume.")
    return f"""{REPORT_TITLE}

The config's plant (for `examples/paper.toml` the nominal muscle of the paper's rig; sensor
{cfg.plant.sensor_range * 1e3:g} mm over {cfg.plant.sensor_bits} bits, noise {cfg.plant.sensor_noise:g} m),
with two valves:

- **{IDEAL.title}**: {IDEAL.describe()};
- **{REGULATOR.title}**: {REGULATOR.describe()}. The paper's rig has a Festo VPPM
  proportional pressure regulator; a regulator of this class closes its own pressure loop
  through a piloted valve and, into the volume of a 20 mm muscle, follows a pressure step like a
  first-order lag of 10-20 ms behind a dead time of 1-2 ms. We take the middle of each.{slew}{ignored}

Sample time {c.sample_time:g} s, reference `x1d = {ref.amplitude:g} sin(2 pi {ref.frequency:g} t) + {ref.offset:g}` m
for {duration:g} s. Each controller is esostc's generated C, run in the C closed loop, and starts
bumpless: at rest at the first measurement, with the pressure that holds the muscle there
(`<prefix>_init(st, y0, u0)`: the ESO's disturbance estimate, the STC's and the PID's integral
balance it). ESO-STC gains: beta = {c.beta1:g}, {c.beta2:g}, {c.beta3:g}; c1 = {c.c1:g}, k1 = {c.k1:g},
k2 = {c.k2:g}, g0 = {c.g0:g}; discretisation {c.discretization}.

## The paper's claims

Judged on the settled metrics (after the first period of the reference, leaving out the
start-up, where the observer and the integrals settle) of the tables below; judged again on the
whole-run metrics (the paper's eq. 36-37 over the whole run, start-up included) and, settled, with
{NOISE * 1e6:g} um of sensor noise on each of {NOISE_SEEDS} noise seeds. A verdict that differs between
the metrics, or with the noise, is said to flip; one that differs from seed to seed rests on a
margin below the run-to-run scatter.

{claims_markdown(res)}

### How much rests on the regulator

The same four judgements on each regulator of the class ({class_range()}); their errors
are in `regulator_class.csv`.

{regulators_markdown(res)}

### The observer limit

{res.observer.markdown()}

## Table 1 analogue: tracking errors (eq. 36, 37)

The paper's figures are from the hardware rig; ours are from the simulated muscle, so they
compare in order, not in value. Load {res.load:g} kg.

{table1}

## Fig. 4 and 5 analogues: every controller under loads

{loads_tables}

## Settled Error_b against the valve lag

Each controller at valve lags of {LAG_SWEEP[0] * 1e3:g}-{LAG_SWEEP[-1] * 1e3:g} ms with the regulator's
transport delay of {REGULATOR.delay * 1e3:g} ms (load {res.load:g} kg); settled Error_b (m). {tuned}

{sweep_markdown(res)}

{sweep_summary(res)}

![lag sweep](lag_sweep.png)

## Figures

{chr(10).join(f"- {FIGURES[name]}: ![{name[:-4]}]({name})" for name in figures)}

Time series: {", ".join(f"`run_{k}{'' if p is IDEAL else '_' + p.name}.csv`" for p in PLANTS for k in KINDS)};
the sweep: `lag_sweep.csv`.
"""
