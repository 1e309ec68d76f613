"""The identification goals of issue 22, measured in one run: muscles other than the paper's identified.

Run: python3 benchmarks/identify_goal.py [--results]

Each muscle differs from examples/paper.toml's in its forces, stiffness, damping and moving mass,
has a valve lag of 5-30 ms, a delay of 0-3 ms and 3-5 um of noise on the 16-bit sensor. Its logs
are 20 s at 1 kHz to fit and 5 s to validate: open loop, `esostc experiment`'s program
(host_sim.identify.experiment.design from the paper's config, as the user would design it) played
on the muscle by the C plant and its sensor (host_sim.identify.response); closed loop, `esostc
simulate --log` of the paper's ESO-STC on a config holding the muscle (the validation log follows
another reference frequency and noise seed). Every log is read back through the log checks
(host_sim.identify.log.read_log), then identified from the paper's config (its mass, 2.9 kg: the
true forces, stiffnesses and dampings scaled to it are what a position log can tell) with the
default [identify] free keys, and the written [uncertainty] (host_sim.identify.id_config) is
checked against the scaled truth. Printed per muscle: validation NRMSE fit, g0 error, valve_tau
and delay error, whether every true value is inside its written interval, the residual whiteness
(lags outside the band of the fit and the validation log: more than half, and identify refuses to
write), identify's wall time (20 s fit log and the 5 s validation); then one verdict per goal.
`--results` writes the figures into benchmarks/RESULTS.md (its "identify-goal" section; the other
sections stay as they are).

Then the issue's muscle whose stiffness is not linear in pressure, k0 + k1 P + k2 P^2 (outside the
model: [plant] has only k0 + k1 P), simulated by a plant of the benchmark's own
(benchmarks/nonlinear_muscle.py): its prbs logs identified by `esostc identify` (with
--allow-coloured-residual: the residual of a model without the curvature is not white), the
written ID.toml tuned by `esostc tune` (a reduced budget), the tuned gains judged by the robust
study (host_sim.studies.robust, what `esostc robust` judges) on the identified plant and its
[uncertainty], and their generated C (the cffi build) stepped from Python against the true
non-linear muscle at the paper's loads, judged by the same [robust] spec. Exit status 1 when any
goal is missed.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import os
import platform
import re
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))          # the checkout's packages first (also when run from a worktree)

import nonlinear_muscle  # noqa: E402
import results_md  # noqa: E402

from codegen.config import Config, PlantConfig, load_config  # noqa: E402
from codegen.config.write import config_to_toml  # noqa: E402
from codegen.constants import PAPER_LOADS  # noqa: E402
from esostc import cli  # noqa: E402
from host_sim.identify import experiment  # noqa: E402
from host_sim.identify.estimate import Identification, identify  # noqa: E402
from host_sim.identify.fit import COLOURED_FRACTION, WHITENESS_LAGS  # noqa: E402
from host_sim.identify.id_config import uncertainty_ranges  # noqa: E402
from host_sim.identify.log import BenchLog, read_log, write_log  # noqa: E402
from host_sim.identify.response import simulate_measured  # noqa: E402
from host_sim.loop.plant import static_equilibrium  # noqa: E402
from host_sim.loop.simulate import LoopModule  # noqa: E402
from host_sim.studies.robust import METRICS, meets_spec, run_metrics, run_robust  # noqa: E402

MARKER = "identify-goal"               # its section of RESULTS.md (benchmarks/results_md.py)
FIT_SECONDS, CHECK_SECONDS = 20.0, 5.0
GOAL_FIT, GOAL_G0, GOAL_TAU_MS, GOAL_TAU_REL, GOAL_DELAY_MS, GOAL_SECONDS = 95.0, 0.05, 2.0, 0.20, 1.0, 30.0
FORCE_KEYS = ("f1", "k0", "k1", "b0i", "b1i", "b0d", "b1d")   # scale with the mass (f0 too, with gravity)
CLOSED_LOOP_CHECK_FREQUENCY = 0.4      # Hz, the validation run's reference (the config's: 0.25 Hz)
GOAL_NONLINEAR_FIT = 90.0
# the muscle whose stiffness is not linear in pressure: the paper's muscle behind a 15 ms valve and
# a 1 ms delay, its stiffness k0 + k1 P + K2 P^2; K2 = -380 N/(m bar^2) is about the strongest
# curvature that keeps the stiffness rising up to p_max = 6 bar (k1 + 2 K2 6 > 0), as a muscle's does
K2 = -380.0
NONLINEAR_TAU, NONLINEAR_DELAY, NONLINEAR_NOISE, NONLINEAR_SEED, NONLINEAR_LOG = 0.015, 0.001, 4e-6, 18, "prbs"
TUNE_BUDGET, TUNE_SAMPLES = 60, 24     # esostc tune's reduced budget for it (defaults: [tune] 240, 48)
SETTLED_A, SETTLED_B = METRICS.index("error_a_settled"), METRICS.index("error_b_settled")


@dataclass(frozen=True)
class Muscle:
    name: str
    log: str                           # an experiment kind (open loop) or "simulate" (closed loop)
    factors: dict[str, float]          # [plant] key -> factor on the paper's value
    mass: float                        # kg, the true moving mass
    valve_tau: float
    delay: float
    noise: float
    seed: int


MUSCLES = (
    Muscle("A", "prbs", {"f1": 1.3, "k0": 1.1, "b0i": 1.35}, 2.0, 0.010, 0.002, 3e-6, 11),
    Muscle("B", "chirp", {"f1": 0.8, "k0": 1.2, "k1": 0.9, "b0d": 1.2}, 4.0, 0.025, 0.0005, 5e-6, 12),
    Muscle("C", "steps", {"f0": 0.9, "f1": 1.1, "b0i": 0.8, "k1": 1.15}, 3.5, 0.005, 0.003, 4e-6, 13),
    Muscle("D", "simulate", {"f1": 1.15, "k0": 0.9, "b0i": 1.2}, 2.5, 0.015, 0.001, 4e-6, 14),
    Muscle("E", "simulate", {"f1": 0.9, "k0": 1.1, "b0d": 0.85}, 3.2, 0.030, 0.0, 3e-6, 15),
    # B's muscle behind a faster valve: whether B's miss is the chirp against a long valve lag
    Muscle("F", "chirp", {"f1": 0.8, "k0": 1.2, "k1": 0.9, "b0d": 1.2}, 4.0, 0.010, 0.0005, 5e-6, 16),
    Muscle("G", "simulate", {"f0": 0.95, "f1": 1.05, "k1": 0.8, "b0i": 0.9}, 3.0, 0.020, 0.003, 5e-6, 17),
)


def true_plant(nominal: PlantConfig, muscle: Muscle) -> PlantConfig:
    values = {k: f * getattr(nominal, k) for k, f in muscle.factors.items()}
    return dataclasses.replace(nominal, **values, mass=muscle.mass, load=0.0, valve_tau=muscle.valve_tau,
                               delay=muscle.delay, sensor_noise=muscle.noise, sensor_bits=16, seed=muscle.seed)


def scaled_truth(truth: PlantConfig, config_mass: float, key: str) -> float:
    """What the config's mass makes of the true value: eq. (1) over the mass is what a log tells."""
    m = truth.mass + truth.load
    if key == "f0":
        return config_mass * truth.gravity + (truth.f0 - m * truth.gravity) * config_mass / m
    if key in FORCE_KEYS:
        return getattr(truth, key) * config_mass / m
    return float(getattr(truth, key))


def open_loop_log(cfg: Config, truth: PlantConfig, kind: str, seconds: float, seed: int, path: Path) -> Path:
    program = experiment.design(cfg, kind, seconds, seed)
    _, y = simulate_measured(dataclasses.replace(truth, seed=seed), cfg.controller.sample_time, program.u,
                             static_equilibrium(truth, program.p0))
    write_log(path, BenchLog(program.t, program.u, y, None, None, ""), [f"{kind} seed {seed} on a simulated muscle"])
    return path


def closed_loop_log(cfg: Config, truth: PlantConfig, seconds: float, frequency: float, seed: int, path: Path) -> Path:
    """`esostc simulate --log` of the config's controller on the muscle ``truth``."""
    muscle_cfg = dataclasses.replace(cfg, plant=dataclasses.replace(truth, seed=seed),
                                     reference=dataclasses.replace(cfg.reference, frequency=frequency))
    cfg_path = path.with_suffix(".toml")
    cfg_path.write_text(config_to_toml(muscle_cfg), encoding="utf-8")
    with contextlib.redirect_stdout(io.StringIO()):
        rc = cli.main(["simulate", "--config", str(cfg_path), "--duration", str(seconds), "--log", str(path),
                       "--quiet"])
    if rc != 0:
        raise RuntimeError(f"esostc simulate --log exited {rc} on muscle {cfg_path}")
    return path


def logs_of(cfg: Config, truth: PlantConfig, muscle: Muscle, tmp: Path) -> tuple[BenchLog, BenchLog]:
    fit_path, check_path = tmp / f"{muscle.name}-fit.csv", tmp / f"{muscle.name}-check.csv"
    if muscle.log == "simulate":
        fit = closed_loop_log(cfg, truth, FIT_SECONDS, cfg.reference.frequency, muscle.seed, fit_path)
        check = closed_loop_log(cfg, truth, CHECK_SECONDS, CLOSED_LOOP_CHECK_FREQUENCY, muscle.seed + 100, check_path)
    else:
        fit = open_loop_log(cfg, truth, muscle.log, FIT_SECONDS, muscle.seed, fit_path)
        check = open_loop_log(cfg, truth, muscle.log, CHECK_SECONDS, muscle.seed + 100, check_path)
    return read_log(fit, cfg), read_log(check, cfg, "--validate")


def measure(cfg: Config, muscle: Muscle, tmp: Path) -> dict:
    truth = true_plant(cfg.plant, muscle)
    fit_log, check_log = logs_of(cfg, truth, muscle, tmp)
    began = time.monotonic()
    ident: Identification = identify(cfg, [fit_log], cfg.identify.free, check_log)
    seconds = time.monotonic() - began
    ranges = uncertainty_ranges(ident, cfg.identify.interval_floor)
    outside = [k for k, (lo, hi) in ranges.items() if not lo <= scaled_truth(truth, ident.mass, k) <= hi]
    g0_true = truth.f1 / (truth.mass + truth.load)
    tau_err = ident.plant.valve_tau - truth.valve_tau
    assert ident.validation is not None
    judged = (*ident.fits, ident.validation)
    return {"muscle": muscle, "fit": ident.validation.fit, "g0": (ident.g0.value - g0_true) / g0_true,
            "tau_ms": 1e3 * tau_err, "tau_rel": tau_err / truth.valve_tau,
            "delay_ms": 1e3 * (ident.plant.delay - truth.delay), "outside": outside, "seconds": seconds,
            "lags_outside": [f.whiteness.outside for f in judged],
            "coloured": any(f.whiteness.coloured for f in judged)}


def nonlinear_truth(nominal: PlantConfig) -> PlantConfig:
    return dataclasses.replace(nominal, valve_tau=NONLINEAR_TAU, delay=NONLINEAR_DELAY, sensor_noise=NONLINEAR_NOISE,
                               sensor_bits=16, seed=NONLINEAR_SEED)


def nonlinear_log(cfg: Config, truth: PlantConfig, seconds: float, seed: int, path: Path) -> Path:
    program = experiment.design(cfg, NONLINEAR_LOG, seconds, seed)
    y = nonlinear_muscle.open_loop_log(dataclasses.replace(truth, seed=seed), K2, cfg.controller.sample_time,
                                       program.u, program.p0)
    write_log(path, BenchLog(program.t, program.u, y, None, None, ""),
              [f"{NONLINEAR_LOG} seed {seed} on a simulated muscle of stiffness k0 + k1 P + k2 P^2, "
               f"k2 = {K2:g} N/(m bar^2)"])
    return path


def esostc(*args: str) -> tuple[int, str]:
    """``esostc ARGS`` in this process: exit status and stdout."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = cli.main([str(a) for a in args])
    return rc, out.getvalue()


FIT_LINE = re.compile(r"^(fit|validation) \S+: NRMSE fit (\S+) %; residual whiteness: (\d+) of", re.M)


def settled(cfg: Config, runs: list[np.ndarray]) -> tuple[float, float, bool]:
    """The worst settled Error_a and Error_b of the metric rows ``runs``, and whether all meet [robust]."""
    m = np.array(runs)
    worst_a, worst_b = float(np.max(m[:, SETTLED_A])), float(np.max(m[:, SETTLED_B]))
    return worst_a, worst_b, bool(meets_spec(cfg, m).all())


def on_true_muscle(cfg: Config, truth: PlantConfig) -> dict:
    """``cfg``'s generated ESO-STC (its cffi build) on the true non-linear muscle at each paper load."""
    loop = LoopModule.build(cfg)
    rows = []
    for load in PAPER_LOADS:
        true_cfg = dataclasses.replace(cfg, plant=dataclasses.replace(truth, load=load))
        rows.append(run_metrics(true_cfg, nonlinear_muscle.closed_loop(true_cfg, K2, loop, cfg.robust.duration)))
    worst_a, worst_b, ok = settled(cfg, rows)
    return {"error_a": worst_a, "error_b": worst_b, "ok": ok}


def measure_nonlinear(cfg: Config, tmp: Path) -> dict:
    """The non-linear muscle: identify, tune, robust on the identified plant, then the true muscle."""
    truth = nonlinear_truth(cfg.plant)
    fit_log = nonlinear_log(cfg, truth, FIT_SECONDS, NONLINEAR_SEED, tmp / "N-fit.csv")
    check_log = nonlinear_log(cfg, truth, CHECK_SECONDS, NONLINEAR_SEED + 100, tmp / "N-check.csv")
    id_path, tuned_path = tmp / "N-id.toml", tmp / "N-tuned.toml"
    rc, out = esostc("identify", "--config", ROOT / "examples" / "paper.toml", "--log", fit_log, "--validate",
                     check_log, "--out", id_path, "--allow-coloured-residual", "--quiet")
    fits = {what: (float(fit), int(lags)) for what, fit, lags in FIT_LINE.findall(out)}
    if rc != 0:
        print(out, file=sys.stderr)
        return {"identify_rc": rc, "fits": fits, "truth": truth}
    identified = load_config(id_path)
    began = time.monotonic()
    rc, tune_out = esostc("tune", "--config", id_path, "--out", tuned_path, "--budget", TUNE_BUDGET, "--samples",
                          TUNE_SAMPLES, "--workers", 2, "--quiet")
    tune_seconds = time.monotonic() - began
    if rc != 0:
        print(tune_out, file=sys.stderr)
        return {"identify_rc": 0, "fits": fits, "truth": truth, "identified": identified, "tune_rc": rc}
    tuned = load_config(tuned_path)
    study = run_robust(tuned, ("eso-stc",), workers=2, progress=False)
    robust_a, robust_b, robust_ok = settled(tuned, list(study.metrics["eso-stc"]))
    return {"identify_rc": 0, "fits": fits, "truth": truth, "identified": identified, "tune_rc": 0,
            "tune_seconds": tune_seconds, "tuned": tuned, "robust_samples": study.samples,
            "robust_failures": study.failures("eso-stc"), "robust_a": robust_a, "robust_b": robust_b,
            "robust_ok": robust_ok and study.failures("eso-stc") == 0,
            "true_start": on_true_muscle(identified, truth), "true_tuned": on_true_muscle(tuned, truth)}


def nonlinear_goals(n: dict) -> list[tuple[str, str, bool]]:
    """(goal, measured, met) of the muscle whose stiffness is not linear in pressure."""
    nan = (float("nan"), 0)
    (fit, fit_lags), (valid, valid_lags) = n["fits"].get("fit", nan), n["fits"].get("validation", nan)
    measured = (f"{valid:.2f} % (fit log {fit:.2f} %); residual lags outside, fit / validation: {fit_lags} / "
                f"{valid_lags} of {WHITENESS_LAGS}")
    if max(fit_lags, valid_lags) > COLOURED_FRACTION * WHITENESS_LAGS:
        measured += ": not white, identify writes ID.toml only with --allow-coloured-residual"
    rows = [(f"validation fit >= {GOAL_NONLINEAR_FIT:g} %", measured,
             n["identify_rc"] == 0 and valid >= GOAL_NONLINEAR_FIT)]
    if n["identify_rc"] != 0:
        return rows + [("esostc identify writes ID.toml", f"exit {n['identify_rc']}", False)]
    if n["tune_rc"] != 0:
        return rows + [("esostc tune writes TUNED.toml", f"exit {n['tune_rc']}", False)]
    spec = n["tuned"].robust
    limits = f"(spec {spec.error_a_max:g} m, {spec.error_b_max:g} m)"
    rows.append(("the tuned controller meets [robust] on the identified plant and its [uncertainty]",
                 f"{n['robust_samples'] - n['robust_failures']} of {n['robust_samples']} samples within; worst settled "
                 f"Error_a {n['robust_a']:.3e} m, Error_b {n['robust_b']:.3e} m {limits}", n["robust_ok"]))
    t = n["true_tuned"]
    rows.append((f"the tuned controller meets [robust] on the true non-linear muscle (loads "
                 f"{', '.join(f'{x:g}' for x in PAPER_LOADS)} kg)",
                 f"worst settled Error_a {t['error_a']:.3e} m, Error_b {t['error_b']:.3e} m {limits}", t["ok"]))
    return rows


def nonlinear_section(n: dict, cfg: Config) -> list[str]:
    truth = n["truth"]
    miss, rel = nonlinear_muscle.straight_line_miss(truth.k0, truth.k1, K2, truth.p_max)
    lines = ["", "### The muscle whose stiffness is not linear in pressure", "",
             f"The paper's muscle (mass {truth.mass:g} kg) behind a {1e3 * truth.valve_tau:g} ms valve and a "
             f"{1e3 * truth.delay:g} ms delay, {1e6 * truth.sensor_noise:g} um noise, its stiffness "
             f"k0 + k1 P + k2 P^2 with k2 = {K2:g} N/(m bar^2) (k0 {truth.k0:g} N/m, k1 {truth.k1:g} N/(m bar)): "
             f"the best straight line in P misses it by up to {miss:.0f} N/m over 0..{truth.p_max:g} bar, "
             f"{100 * rel:.1f} % of its mean, and at {truth.p_max:g} bar the P^2 term is "
             f"{100 * abs(K2) * truth.p_max ** 2 / (truth.k0 + truth.k1 * truth.p_max):.0f} % of the linear part. "
             f"Logged open loop on `esostc experiment`'s {NONLINEAR_LOG} program ({FIT_SECONDS:g} s to fit, "
             f"{CHECK_SECONDS:g} s to validate), identified by `esostc identify` from examples/paper.toml, tuned by "
             f"`esostc tune --budget {TUNE_BUDGET} --samples {TUNE_SAMPLES}`, judged by the robust study of the "
             f"tuned config ([robust] samples {cfg.robust.samples}) and by its generated C stepped against the "
             "true muscle (benchmarks/nonlinear_muscle.py).", ""]
    if n["identify_rc"] == 0:
        ident = n["identified"].plant
        found = ", ".join(f"{k} {getattr(ident, k):.4g} (true {getattr(truth, k):.4g})"
                          for k in cfg.identify.free)
        lines += [f"Identified: {found}.", ""]
        if n["tune_rc"] == 0:
            s, t = n["true_start"], n["true_tuned"]
            lines += [f"On the true muscle, worst settled Error_b over the loads: {s['error_b']:.3e} m with ID.toml's "
                      f"gains (the paper's), {t['error_b']:.3e} m with the tuned ones (tune took "
                      f"{n['tune_seconds']:.0f} s).", ""]
    lines += ["| goal (non-linear stiffness) | measured | verdict |", "|---|---|---|"]
    lines += [f"| {g} | {measured} | {'met' if ok else 'not met'} |" for g, measured, ok in nonlinear_goals(n)]
    return lines


def describe(m: Muscle) -> str:
    changed = ", ".join(f"{k} x{f:g}" for k, f in m.factors.items())
    kind = "closed loop, simulate --log" if m.log == "simulate" else f"open loop, experiment {m.log}"
    return (f"{kind}; {changed}, mass {m.mass:g} kg, valve_tau {1e3 * m.valve_tau:g} ms, delay {1e3 * m.delay:g} ms, "
            f"noise {1e6 * m.noise:g} um")


def tau_ok(r: dict) -> bool:
    return abs(r["tau_ms"]) <= GOAL_TAU_MS or abs(r["tau_rel"]) <= GOAL_TAU_REL


def goal_rows(rows: list[dict]) -> list[tuple[str, str, bool]]:
    """(goal, worst measured, met) for each goal of the issue over ``rows``."""
    def worst(key: str) -> float:
        return max(abs(r[key]) for r in rows)
    inside = sum(not r["outside"] for r in rows)
    return [
        (f"validation fit >= {GOAL_FIT:g} %", f"lowest {min(r['fit'] for r in rows):.2f} %",
         all(r["fit"] >= GOAL_FIT for r in rows)),
        (f"g0 within {100 * GOAL_G0:g} %", f"worst {100 * worst('g0'):.2f} %", worst("g0") <= GOAL_G0),
        (f"valve_tau within {GOAL_TAU_MS:g} ms or {100 * GOAL_TAU_REL:g} %",
         f"worst {worst('tau_ms'):.3f} ms ({100 * worst('tau_rel'):.1f} %)", all(tau_ok(r) for r in rows)),
        (f"delay within {GOAL_DELAY_MS:g} ms", f"worst {worst('delay_ms'):.3f} ms", worst("delay_ms") <= GOAL_DELAY_MS),
        ("every true value inside the written [uncertainty]", f"{inside} of {len(rows)} muscles", inside == len(rows)),
        (f"identify of a 20 s log at 1 kHz in <= {GOAL_SECONDS:g} s",
         f"slowest {max(r['seconds'] for r in rows):.1f} s", all(r["seconds"] <= GOAL_SECONDS for r in rows)),
    ]


def results_section(rows: list[dict], nonlinear: dict, cfg: Config, cores: int) -> str:
    """The RESULTS.md section; ``cfg``'s [identify] min_fit is the fit above which identify writes ID.toml."""
    min_fit = cfg.identify.min_fit
    lines = ["## Identification (issue 22)", "",
             f"`python3 benchmarks/identify_goal.py --results` ({platform.processor() or platform.machine()}, "
             f"{cores} cores, shared with other jobs): muscles other than the paper's, each identified from "
             f"examples/paper.toml (mass 2.9 kg: the true values are scaled to it) with the default free keys, "
             f"from a {FIT_SECONDS:g} s log at 1 kHz, validated on a {CHECK_SECONDS:g} s log.", "",
             "| muscle | log | validation fit % | g0 error % | valve_tau error ms (%) | delay error ms "
             f"| true values inside [uncertainty] | whiteness: lags outside, fit / validation (of {WHITENESS_LAGS}) "
             "| identify s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        m = r["muscle"]
        inside = "yes" if not r["outside"] else "no: " + ", ".join(r["outside"])
        lines.append(f"| {m.name} | {describe(m)} | {r['fit']:.2f} | {100 * r['g0']:+.2f} | {r['tau_ms']:+.3f} "
                     f"({100 * r['tau_rel']:+.1f}) | {r['delay_ms']:+.3f} | {inside} | "
                     f"{' / '.join(str(n) for n in r['lags_outside'])}{' (refused)' if r['coloured'] else ''} "
                     f"| {r['seconds']:.1f} |")
    lines += ["", "| goal | measured | verdict |", "|---|---|---|"]
    lines += [f"| {g} | {measured} | {'met' if ok else 'not met'} |" for g, measured, ok in goal_rows(rows)]
    for r in rows:
        if r["outside"] and r["fit"] >= min_fit and not r["coloured"]:
            lines += ["", f"Muscle {r['muscle'].name}: a wrong plant (g0 {100 * r['g0']:+.1f} %, valve_tau "
                          f"{r['tau_ms']:+.1f} ms) explains the validation log to {r['fit']:.2f} %, above [identify] "
                          f"min_fit {min_fit:g} %, with a white residual: identify writes it, its intervals "
                          "missing the truth."]
        elif r["outside"] and r["coloured"]:
            lines += ["", f"Muscle {r['muscle'].name}: a wrong plant (g0 {100 * r['g0']:+.1f} %, valve_tau "
                          f"{r['tau_ms']:+.1f} ms) leaves a residual that is not white: identify exits 1 and "
                          "writes nothing."]
    lines += nonlinear_section(nonlinear, cfg)
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", action="store_true", help="write the figures into benchmarks/RESULTS.md")
    args = ap.parse_args()
    cores = len(os.sched_getaffinity(0))
    cfg = load_config(ROOT / "examples" / "paper.toml")
    began = time.monotonic()
    rows = []
    with tempfile.TemporaryDirectory(prefix="esostc-identify-goal-") as tmp:
        for muscle in MUSCLES:
            print(f"muscle {muscle.name}: {describe(muscle)}", file=sys.stderr, flush=True)
            rows.append(measure(cfg, muscle, Path(tmp)))
        print(f"muscle of stiffness k0 + k1 P + k2 P^2, k2 = {K2:g} N/(m bar^2): identify, tune, robust",
              file=sys.stderr, flush=True)
        nonlinear = measure_nonlinear(cfg, Path(tmp))
    text = results_section(rows, nonlinear, cfg, cores)
    print(text)
    print(f"total {time.monotonic() - began:.0f} s")
    missed = [g for g, _, ok in (*goal_rows(rows), *nonlinear_goals(nonlinear)) if not ok]
    if args.results:                         # its section only; the other benchmarks' stay
        path = ROOT / "benchmarks" / "RESULTS.md"
        results_md.write_section(path, MARKER, text, after="tune-goal")
        print(f"wrote {path}")
    for goal in missed:
        print(f"goal not met: {goal}", file=sys.stderr)
    return 1 if missed else 0


if __name__ == "__main__":
    raise SystemExit(main())
