"""The text of a tuning run (``esostc tune``): the summary it prints and the tuned config it writes (the
starting config's text with the new gains and a header that says how they were found)."""
from __future__ import annotations

import math
import tomllib

from codegen.config import (
    config_to_toml,
    moved_config,
    parse_config,
    without_header_block,
)
from codegen.constants import OBSERVER_ARGS

from .robust import (
    SETTLED_B,
)
from .robust_text import params_text
from .tune import CASE_QUANTILES, ERROR_PREFIX, KIND, OPTIMISER, RATE_FACTOR, SIGMA0, Evaluation, TuneResult
from .tune_space import GAIN_KEYS, UNITS

HEADER_TITLE = "esostc tune:"


def _ratio(a: float, b: float) -> str:
    return f"{a / b:.3g}x" if b > 0 and math.isfinite(a) and math.isfinite(b) else "-"


def _values_text(ev: Evaluation) -> str:
    parts = []
    for k, v in ev.values.items():
        unit = f" {UNITS[k]}" if UNITS[k] else ""
        note = (" (the starting observer's poles scaled by w_o / cbrt(beta3): beta_i times that ratio to the i, "
                "each to 6 digits)") if k == "w_o" else ""
        parts.append(f"{k} = {v:.6g}{unit}{note}")
    return ", ".join(parts)


def _figures(ev: Evaluation, samples: int) -> str:
    return (f"p95 {ev.p95:.3e} m, p50 {ev.p50:.3e} m, max {ev.max:.3e} m, command rate {ev.rate:.4g} bar/s, "
            f"{ev.failures} of {samples} outside the [robust] spec")


def _rate_rule(result: TuneResult) -> str:
    if result.rate_given:
        return f"{result.max_command_rate:.4g} bar/s ([tune] max_command_rate)"
    return f"{result.max_command_rate:.4g} bar/s ({RATE_FACTOR:g}x the starting gains')"


def _envelope_rule(result: TuneResult) -> str:
    cases = result.start_cfg.envelope.cases
    if not cases:
        return ""
    reg = result.start_cfg.tune.max_regression
    qs = ", ".join(f"p{q}" for q in CASE_QUANTILES)
    return (f"; on each of the {len(cases)} [envelope] cases ({', '.join(c.name for c in cases)}) the {qs} "
            f"settled Error_b at most {1.0 + reg:g}x the starting gains' and the command rate within its limit")


def _rho_text(ev: Evaluation) -> str:
    name, rho = ev.rho.largest
    k2 = ev.cfg.controller.k2
    return f"k2 {k2:.4g} against |rho'| {rho:.4g} m/s^3 ({name}): {_ratio(k2, rho)}"


def twisting_line(result: TuneResult) -> str:
    """The super-twisting condition of the starting and the tuned gains (``super_twisting``), or ""."""
    start, best = result.start, result.best
    if start is None or best is None or start.rho is None or best.rho is None:
        return ""
    margin = result.start_cfg.tune.rho_margin
    held = result.rho_held_names
    free = [n for n in start.rho.columns if n not in held]
    if margin <= 0.0:
        rule = "reported, not imposed: [tune] rho_margin 0"
    else:
        rule = (f"k2 >= {margin:g} x |rho'| imposed on {', '.join(held) or 'no column'}, where the starting gains "
                "meet it" + (f"; not on {', '.join(free)}, where they do not" if free else ""))
    return (f"super-twisting condition ({rule}); the largest |rho'| on the nominal plant over the [reference] and "
            f"each case: tuned {_rho_text(best)}; the starting gains {_rho_text(start)}")


def header_lines(result: TuneResult, source: str) -> tuple[str, ...]:
    """The comment block on top of TUNED.toml (deterministic: no times, no worker count)."""
    best, start, c = result.best, result.start, result.start_cfg.controller
    free = {v.name for v in result.variables}
    kept = [k for k in GAIN_KEYS if k not in free and not (k in OBSERVER_ARGS and "w_o" in free)]
    done = len(result.evaluations)
    run = (f"{result.stop}: the best so far" if result.interrupted
           else f"{done} of a budget of {result.budget} evaluations"
           + ("" if done == result.budget else f" ({result.stop})"))
    found = f"tuned: {_values_text(best)}" if best.index else "tuned: no candidate beat the starting gains, kept"
    lines = [
        f"{HEADER_TITLE} ESO-STC gains tuned from {source or '(in memory)'} by `esostc tune`",
        f"optimiser: {OPTIMISER}, population {result.popsize}, sigma0 {SIGMA0:g} in the unit box, seed "
        f"{result.seed}; {run}",
        "free (log scale): " + ", ".join(v.text() for v in result.variables)
        + (f"; kept: {', '.join(kept)}" if kept else ""),
        found,
        f"objective: p95 of the settled Error_b over {result.samples} plants of [uncertainty] (seed {result.seed}, "
        f"the same plants for every candidate), {result.duration:g} s runs",
        f"constraints: discrete observer spectral radius <= {1.0 - c.stability_margin:g} (1 - stability_margin); "
        f"command rate <= {_rate_rule(result)}; every sample within the [robust] spec{_envelope_rule(result)}",
        f"before (the starting gains): {_figures(start, result.samples)}",
        f"after: {_figures(best, result.samples)}; p95 {_ratio(best.p95, start.p95)}, command rate "
        f"{_ratio(best.rate, start.rate)} of before",
    ]
    if result.best_L is not None:
        lines.append(f"eq. (33), reported, not imposed: these k1, k2 are an eq. (30)-(31) design meeting (33) for L "
                     f"up to {result.best_L:.4g} (the starting gains: up to {result.start_L:.4g})")
    if twisting_line(result):
        lines.append(twisting_line(result))
    return tuple(lines)


def tuned_text(result: TuneResult, base_text: str, source: str = "", out: str | None = None) -> str:
    """TUNED.toml: ``base_text`` (the input config) with only the tuned gains changed, comments and
    layout kept, and the comment block of ``header_lines`` on top; checked by parsing it back (from
    ``out``, where it is written: trajectory files are relative to its folder)."""
    if not result.feasible:
        raise ValueError("tuned_text: no feasible candidate to write")
    best = result.best
    text = config_to_toml(best.cfg, header_lines(result, source), without_header_block(base_text, HEADER_TITLE),
                          out=out)
    back = parse_config(tomllib.loads(text), source=best.cfg.source if out is None else out)
    if back != (best.cfg if out is None else moved_config(best.cfg, out)):
        raise RuntimeError("tuned_text: the written config does not read back as the tuned gains")
    return text


def _builds_line(result: TuneResult) -> str:
    """How the candidates were built: the tuning build (compiles, the folded check) or one each."""
    if not result.tuning:
        return "builds: each candidate's C compiled (fixed point: its Q formats follow the gains)"
    n = len(result.builds)
    ran = sum(1 for e in result.evaluations if e.build)
    checked = (f"the folded build bit-identical on candidates {', '.join(map(str, result.checked))}" if result.checked
               else "not checked against the folded build (interrupted)" if result.interrupted
               else "not checked against the folded build (no candidate ran)")
    return (f"builds: the tuning build (run-time coefficients), {n} build{'s' if n != 1 else ''} for {ran} "
            f"candidate{'s' if ran != 1 else ''}; {checked}")


def summary_lines(result: TuneResult) -> list[str]:
    """What ``esostc tune`` prints: the run, then a before/after table."""
    start, best = result.start, result.best
    where = f" {result.start_cfg.source}" if result.start_cfg.source else ""
    w = result.workers
    lines = [f"tune{where}: {OPTIMISER}, {len(result.evaluations)} of {result.budget} evaluations "
             f"(population {result.popsize}), {result.samples} plants of [uncertainty] (seed {result.seed}), "
             f"{result.duration:g} s runs, on {w} worker{'s' if w != 1 else ''}, "
             f"{result.timing.get('total', 0.0):.1f} s; {result.stop}",
             "free (log scale): " + ", ".join(v.text() for v in result.variables),
             f"constraints: observer stable with margin; command rate <= {_rate_rule(result)}; [robust] spec on "
             f"every sample{_envelope_rule(result)}", _builds_line(result)]
    if start is None or best is None:
        return lines
    rows = [("", "start", "tuned" if result.feasible else "best (infeasible)", "tuned/start")]
    for k in GAIN_KEYS:
        a, b = getattr(result.start_cfg.controller, k), (best.cfg or result.start_cfg).controller
        b = best.gains.get(k, getattr(b, k))
        unit = f" ({UNITS[k]})" if UNITS[k] else ""
        rows.append((f"{k}{unit}", f"{a:.6g}", f"{b:.6g}", _ratio(b, a)))
    for name, attr in (("p50 settled Error_b (m)", "p50"), ("p95 settled Error_b (m)", "p95"),
                       ("max settled Error_b (m)", "max")):
        a, b = getattr(start, attr), getattr(best, attr)
        rows.append((name, f"{a:.3e}", f"{b:.3e}", _ratio(b, a)))
    rows.append(("command rate RMS (bar/s)", f"{start.rate:.4g}", f"{best.rate:.4g}", _ratio(best.rate, start.rate)))
    rows.append(("outside the [robust] spec", f"{start.failures} of {result.samples}",
                 f"{best.failures} of {result.samples}", ""))
    qs = "/".join(f"p{q}" for q in CASE_QUANTILES)
    for case, a, b in zip(result.start_cfg.envelope.cases, start.case_stats, best.case_stats):
        rows.append((f"{qs} settled Error_b @ {case.name} (m)", " / ".join(f"{v:.3e}" for v in a[:-1]),
                     " / ".join(f"{v:.3e}" for v in b[:-1]), " / ".join(_ratio(y, x) for x, y in zip(a[:-1], b[:-1]))))
        rows.append((f"command rate @ {case.name} (bar/s)", f"{a[-1]:.4g}", f"{b[-1]:.4g}", _ratio(b[-1], a[-1])))
    studies = [result.start_study, result.best_study]
    worst = [s.worst(KIND, 1)[0] if s is not None and s.worst(KIND, 1) else None for s in studies]
    rows.append(("worst sample", *(str(i) if i is not None else "-" for i in worst), ""))
    if start.rho is not None and best.rho is not None:
        for name, a, b in zip(start.rho.columns, start.rho.rates, best.rho.rates):
            rows.append((f"|rho'| @ {name} (m/s^3)", f"{a:.4g}", f"{b:.4g}", _ratio(b, a)))
    if result.start_L is not None:
        rows.append(("eq. (33) holds for L up to", f"{result.start_L:.4g}",
                     f"{result.best_L:.4g}" if result.best_L is not None else "-", ""))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines += ["  ".join(cell.ljust(widths[i]) if i == 0 else cell.rjust(widths[i]) for i, cell in enumerate(r))
              .rstrip() for r in rows]
    for label, s, i in (("start", studies[0], worst[0]), ("tuned", studies[1], worst[1])):
        if s is not None and i is not None:
            lines.append(f"worst sample, {label}: {i}, settled Error_b {s.metrics[KIND][i, SETTLED_B]:.3e} m "
                         f"({params_text(s, i)})")
    if twisting_line(result):
        lines.append(twisting_line(result))
    errors = [e for e in result.evaluations if e.reason.startswith(ERROR_PREFIX)]
    if errors:
        lines.append(f"warning: {len(errors)} candidate{'s' if len(errors) != 1 else ''} could not be evaluated "
                     f"(penalised; first, evaluation {errors[0].index}: {errors[0].reason})")
    if not result.feasible:
        lines.append(f"no feasible candidate: the best misses {best.reason or 'a constraint'}")
    return lines
