"""Issue 24's goal for tuned gains: better where the paper measured, never worse where a user runs them.

Run: python3 benchmarks/envelope_goal.py [--paper examples/paper.toml] [--tuned examples/tuned.toml] [--results]

The ESO-STC of the two configs side by side (the generated C in the C closed loop; nothing here is
one of the configs' own [[envelope.case]] tables, so the check uses motions and loads the tuner never
saw):
  (1) the paper's load / valve grid: loads 0, 1.5 and 2.5 kg on the ideal valve and on every lag and
      delay of a Festo VPPM-class regulator (10-20 ms, 1-2 ms; reproduce's REGULATOR_CLASS), the
      settled Error_b after the first reference period: the second-worst of the 30 points, tuned over
      paper (goal <= 0.5);
  (2) the command rate (RMS of du/dt) on the nominal muscle with 5 um of sensor noise, tuned over paper
      (goal <= 1.5);
  (3) an envelope on the nominal muscle with an ideal valve, started at rest, the settled Error_b over
      4-8 s: reference sines of 0.25 to 1 Hz, force steps of -60 to +30 N at 5 s, force sines of 10 N at
      1 to 5 Hz and 20 N at 3 Hz, Coulomb friction of 10 to 30 N; tuned over paper at every point
      (goal <= 1.0).
Beside the goals, the super-twisting condition k2 > |rho'| of each (host_sim.studies.super_twisting) on
the points of (3): k2 over the largest |rho'| measured there (informational: no goal; a force step's
|rho'| is about c1 F / m, beyond any usable k2).
``--results`` writes the table into benchmarks/RESULTS.md (its "envelope-goal" section).
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))          # the checkout's packages first (also when run from a worktree)

import results_md  # noqa: E402

from codegen.config import load_config  # noqa: E402
from codegen.config.schema import EnvelopeCase  # noqa: E402
from codegen.constants import PAPER_LOADS  # noqa: E402
from host_sim.studies.reproduce import REGULATOR_CLASS  # noqa: E402
from host_sim.studies.robust import SETTLED_B, loop_module  # noqa: E402
from host_sim.studies.super_twisting import perturbation_rate  # noqa: E402

MARKER = "envelope-goal"
RATE = 4
DURATION = 8.0


def _plant(cfg, **changes):
    return dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, **changes))


def envelope_points() -> list[tuple[str, EnvelopeCase]]:
    pts = [(f"sine {f:g} Hz", EnvelopeCase(name="x", frequency=f, settled_after=4.0))
           for f in (0.25, 0.4, 0.6, 0.8, 1.0)]
    pts += [(f"force step {a:+g} N", EnvelopeCase(name="x", force="step", force_amplitude=a, force_at=5.0,
                                                  settled_after=4.0)) for a in (-10.0, -30.0, -50.0, -60.0, 30.0)]
    pts += [(f"force sine {a:g} N {f:g} Hz", EnvelopeCase(name="x", force="sine", force_amplitude=a,
                                                         force_frequency=f, force_at=0.0, settled_after=4.0))
            for a, f in ((10.0, 1.0), (10.0, 2.5), (10.0, 5.0), (20.0, 3.0))]
    pts += [(f"friction {c:g} N", EnvelopeCase(name="x", friction=c, settled_after=4.0)) for c in (10.0, 20.0, 30.0)]
    return pts


def figures(cfg) -> dict:
    nominal = _plant(cfg, valve_tau=0.0, delay=0.0, sensor_noise=0.0, load=0.0)
    lm = loop_module(nominal, "eso-stc")
    grid = []
    for load in PAPER_LOADS:
        for tau, delay in ((0.0, 0.0), *REGULATOR_CLASS):
            m, _ = lm.run_metrics(_plant(nominal, load=load, valve_tau=tau, delay=delay), DURATION)
            grid.append(float(m[SETTLED_B]))
    noisy, _ = lm.run_metrics(_plant(nominal, sensor_noise=5e-6), DURATION)
    env = {name: float(lm.run_metrics(nominal, DURATION, case=case)[0][SETTLED_B]) for name, case in envelope_points()}
    rho = {name: perturbation_rate(lm, nominal, DURATION, case=case) for name, case in envelope_points()}
    return {"second_worst": sorted(grid)[-2], "worst": max(grid), "rate": float(noisy[RATE]), "envelope": env,
            "rho": rho, "k2": cfg.controller.k2}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paper", default=str(ROOT / "examples" / "paper.toml"))
    ap.add_argument("--tuned", default=str(ROOT / "examples" / "tuned.toml"))
    ap.add_argument("--results", action="store_true")
    args = ap.parse_args()
    p, t = figures(load_config(args.paper)), figures(load_config(args.tuned))
    rows = [("(1) paper grid, 2nd-worst settled Error_b (m)", p["second_worst"], t["second_worst"], 0.5),
            ("(2) command rate, 5 um noise (bar/s)", p["rate"], t["rate"], 1.5),
            *((f"(3) {name}, settled Error_b 4-8 s (m)", p["envelope"][name], t["envelope"][name], 1.0)
              for name in p["envelope"])]
    missed = 0
    out = []
    for what, a, b, goal in rows:
        ratio = b / a if a > 0 else np.inf
        ok = ratio <= goal
        missed += not ok
        out.append((what, f"{a:.3e}", f"{b:.3e}", f"{ratio:.3f}", f"<= {goal:g}", "met" if ok else "MISSED"))
        print(f"{what:52s} paper {a:.3e}  tuned {b:.3e}  {ratio:7.3f}  (goal <= {goal:g}) {'met' if ok else 'MISSED'}")
    print("goals: " + ("all met" if not missed else f"{missed} missed"))
    twist = []
    for name in p["rho"]:
        a, b = p["rho"][name], t["rho"][name]
        twist.append((name, f"{a:.4g}", f"{p['k2'] / a:.3g}", f"{b:.4g}", f"{t['k2'] / b:.3g}"))
        print(f"super-twisting {name:28s} |rho'| paper {a:9.4g} (k2/|rho'| {p['k2'] / a:6.3g})  tuned {b:9.4g} "
              f"(k2/|rho'| {t['k2'] / b:6.3g})")
    if args.results:
        lines = ["## Tuned gains over the envelope (issue 24)", "",
                 f"`python3 benchmarks/envelope_goal.py --results`: the ESO-STC of {Path(args.paper).name} and of "
                 f"{Path(args.tuned).name}, {DURATION:g} s runs; (3) on the nominal muscle, ideal valve, from rest, "
                 "settled over 4-8 s, none of them a case of the configs.", "",
                 "| figure | paper | tuned | tuned / paper | goal | verdict |", "|---|---|---|---|---|---|",
                 *(f"| {' | '.join(r)} |" for r in out), "",
                 f"The super-twisting condition k2 > |rho'| on the points of (3) (k2: paper {p['k2']:.4g}, tuned "
                 f"{t['k2']:.4g} m/s^3; |rho'| the largest of c1 (x2 - x2_hat)' over 4-8 s; no goal):", "",
                 "| point | paper \\|rho'\\| (m/s^3) | paper k2 / \\|rho'\\| | tuned \\|rho'\\| (m/s^3) | "
                 "tuned k2 / \\|rho'\\| |", "|---|---|---|---|---|",
                 *(f"| {' | '.join(r)} |" for r in twist)]
        results_md.write_section(ROOT / "benchmarks" / "RESULTS.md", MARKER, "\n".join(lines))
        print("wrote benchmarks/RESULTS.md")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
