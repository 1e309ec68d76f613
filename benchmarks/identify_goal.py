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

The issue's muscle whose stiffness is not linear in pressure is left out: [plant] has no key for
it (the stiffness is k0 + k1 p, the damping b0 + b1 p), so the simulator cannot make that log.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import os
import platform
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))          # the checkout's packages first (also when run from a worktree)

import results_md  # noqa: E402

from codegen.config import Config, PlantConfig, load_config  # noqa: E402
from codegen.config.write import config_to_toml  # noqa: E402
from esostc import cli  # noqa: E402
from host_sim.identify import experiment  # noqa: E402
from host_sim.identify.estimate import Identification, identify  # noqa: E402
from host_sim.identify.fit import WHITENESS_LAGS  # noqa: E402
from host_sim.identify.id_config import uncertainty_ranges  # noqa: E402
from host_sim.identify.log import BenchLog, read_log, write_log  # noqa: E402
from host_sim.identify.response import simulate_measured  # noqa: E402
from host_sim.loop.plant import static_equilibrium  # noqa: E402

MARKER = "identify-goal"               # its section of RESULTS.md (benchmarks/results_md.py)
FIT_SECONDS, CHECK_SECONDS = 20.0, 5.0
GOAL_FIT, GOAL_G0, GOAL_TAU_MS, GOAL_TAU_REL, GOAL_DELAY_MS, GOAL_SECONDS = 95.0, 0.05, 2.0, 0.20, 1.0, 30.0
FORCE_KEYS = ("f1", "k0", "k1", "b0i", "b1i", "b0d", "b1d")   # scale with the mass (f0 too, with gravity)
CLOSED_LOOP_CHECK_FREQUENCY = 0.4      # Hz, the validation run's reference (the config's: 0.25 Hz)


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


def results_section(rows: list[dict], cores: int, min_fit: float) -> str:
    """The RESULTS.md section; ``min_fit``: the [identify] min_fit above which identify writes ID.toml."""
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
    lines += ["", "The muscle whose stiffness is not linear in pressure is not in the table: [plant] has no key "
                  "for it (stiffness k0 + k1 p), so the simulator cannot produce its log."]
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
    text = results_section(rows, cores, cfg.identify.min_fit)
    print(text)
    print(f"total {time.monotonic() - began:.0f} s")
    if args.results:                         # its section only; the other benchmarks' stay
        path = ROOT / "benchmarks" / "RESULTS.md"
        results_md.write_section(path, MARKER, text, after="tune-goal")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
