"""The tuning build of the ESO-STC: its numbers as run-time coefficients, one compile per study.

``esostc tune`` evaluates hundreds of gain sets.  The C that ships folds each set's discretised
numbers into literals, so each would be a compile.  The tuning build is the same generated C
with every number of the step (each float32 literal the folded build prints, in the order it
prints them) read from ``st->coefficients[i]`` instead: the float32 templates with their
coefficient block, printed by ``CoefficientPrinter``.  Its text does not depend on the values
(no provenance block, no constants table), so every candidate whose law prints the same shape
shares one build (``TuningSource.key``), compiled once and then imported from the build cache;
Python passes each candidate's coefficients, the binary32 values the folded build would print
as literals, from codegen's own discretisation of that candidate (``tuning_source``).

The initialisation keeps its literals (``<prefix>_init`` runs before the coefficients are set):
they are part of the text, so a candidate whose init prints otherwise gets a build of its own.
The same holds for anything else that would print differently (a coefficient's sign, a term
sympy drops): a different shape is a different build, never a wrong one.

Same values, same operations in the same order, compiled with the same flags (no contraction):
the metrics are bit-identical to the folded build's, which ``esostc tune`` checks on a sample of
candidates (``TuningMismatch`` otherwise).  Host-only: never written, shipped or verified.
Float32 only: a fixed-point law's Q formats depend on the gains (``tunable``).
"""
from __future__ import annotations

import hashlib
import tempfile
import threading
import time
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import jinja2
import numpy as np

from codegen.config import Config
from codegen.discretize import DiscreteLaw, discretize
from codegen.emit import environment
from codegen.errors import BuildError
from codegen.formats import Lowered, number_format_for
from codegen.formats.float32 import Float32Format
from codegen.formats.float32.binary32 import literal, to_float32
from codegen.formats.float32.printer import Float32Printer
from host_sim.loop.closed_loop_module import build_closed_loop
from host_sim.loop.simulate import LoopModule

from .robust import METRICS, _cache_env, _with_plant, column_parts, sample_values, study_columns
from .super_twisting import PerturbationRates, perturbation_rates

KIND = "eso-stc"                  # the law tune searches (a tuning build exists of it only)

COEFFICIENTS = "coefficients"     # the state struct's member (templates/controller.h.j2)
SUMMARY = ("Host tuning build (esostc tune): the law's numbers are run-time coefficients, set by",
           "<prefix>_set_coefficients() after init. Never shipped: the folded build is the product.")


class TuningMismatch(BuildError):
    """The tuning build's metrics differ from the folded build's for the same gains (a generator
    bug: exit 1, nothing written)."""


_MODULES: dict[str, "TuningModule"] = {}
_MODULES_LOCK = threading.Lock()
_ENVIRONMENT_LOCK = threading.Lock()


class CoefficientPrinter(Float32Printer):
    """The float32 printer with every number printed as the next run-time coefficient; ``values``
    collects the binary32 value each one stands for (what the folded build's literal reads as)."""

    def __init__(self) -> None:
        super().__init__()
        self.values: list[float] = []

    def number(self, value: float) -> str:
        literal(value)                  # the folded build's refusal of a non-finite number
        self.values.append(to_float32(value))
        return f"st->{COEFFICIENTS}[{len(self.values) - 1}]"


class _TuningFormat(Float32Format):
    """Float32Format whose printer is one CoefficientPrinter per render (kept to read its values)."""

    def __init__(self) -> None:
        self.coefficient_printer = CoefficientPrinter()

    def printer(self, law, plan):
        return self.coefficient_printer


@dataclass(frozen=True, eq=False)
class TuningSource:
    """The C of a tuning build of ``prefix``: the templates' context, rendered only when it is built
    (a candidate of a known shape needs its key alone)."""

    prefix: str
    templates: tuple[str, str]          # header, source
    context: dict

    @cached_property
    def key(self) -> str:
        """What identifies the build: the sha256 of the templates' names and context (plain strings,
        numbers and lists: what the files are rendered from)."""
        return hashlib.sha256(repr((self.prefix, self.templates, self.context)).encode("utf-8")).hexdigest()

    @cached_property
    def header(self) -> str:
        return _environment().get_template(self.templates[0]).render(self.context)

    @cached_property
    def source(self) -> str:
        return _environment().get_template(self.templates[1]).render(self.context)


def tunable(cfg: Config) -> bool:
    """Whether ``cfg``'s law has a tuning build: float32 only (a fixed-point law's Q formats and
    shifts are chosen for the gains' closed-loop ranges, so its shape changes with the gains)."""
    return number_format_for(cfg).name == "float32"


_ENVIRONMENTS: list[jinja2.Environment] = []


def _environment() -> jinja2.Environment:
    """One jinja2 environment per process (it keeps the compiled templates: compiling them again for
    every candidate would cost more than the printing)."""
    with _ENVIRONMENT_LOCK:
        if not _ENVIRONMENTS:
            _ENVIRONMENTS.append(environment())
        return _ENVIRONMENTS[0]


def tuning_source(law: DiscreteLaw, cfg: Config) -> tuple[TuningSource, np.ndarray]:
    """The tuning build of ``law`` (``codegen.discretize.discretize(cfg, kind)`` of a float32
    config) and its coefficients (float32, in the order ``st->coefficients`` holds them)."""
    fmt = _TuningFormat()
    lowered, plan = fmt.lower(law, cfg, None)
    ctx = fmt.context(lowered, plan)
    values = np.array(fmt.coefficient_printer.values, dtype=np.float32)
    plain = Float32Printer()            # the init runs before the coefficients are set: literals
    for state, st in zip(ctx["states"], lowered.states):
        state["init"] = plain.doprint(st.init)
    ctx.update({"constants": [], "summary": list(SUMMARY), COEFFICIENTS: len(values), "number_format": fmt.name,
                "config_hash": "tuning build", "generator_version": lowered.generator.rsplit(" ", 1)[-1]})
    return TuningSource(lowered.prefix, (fmt.templates.header, fmt.templates.source), ctx), values


class TuningModule(LoopModule):
    """The cffi build of a TuningSource with the C plant and loop; runs take coefficients."""

    def coefficients(self, values: np.ndarray):
        """The C array of ``values`` to pass as a run's ``coefficients`` (kept alive by the caller)."""
        return self.ffi.new("float[]", [float(v) for v in values])


def tuning_module(src: TuningSource, law: DiscreteLaw, cfg: Config) -> TuningModule:
    """This process's build of ``src`` (compiled, or imported from the build cache, once); ``law``:
    ``tuning_source``'s law of ``cfg`` (it says how values cross the C interface).  Thread-safe."""
    with _MODULES_LOCK:
        got = _MODULES.get(src.key)
        if got is None:
            with tempfile.TemporaryDirectory(prefix="esostc-tune-") as tmp:
                folder = Path(tmp)
                (folder / f"{src.prefix}.h").write_text(src.header, encoding="utf-8")
                (folder / f"{src.prefix}.c").write_text(src.source, encoding="utf-8")
                module = build_closed_loop(folder, src.prefix, tunable=True)
            fmt = _TuningFormat()
            lowered, plan = fmt.lower(law, cfg, None)
            got = _MODULES[src.key] = TuningModule(module, Lowered(lowered, fmt, plan))
        return got


def row_columns(cfg: Config, start: int, stop: int, per_case: int) -> list[tuple[str, int, int]]:
    """Rows ``start .. stop - 1`` of a tune's stacked runs as (robust column, first sample, end sample):
    row r is sample ``r % per_case`` on the [reference] (r < per_case) or on envelope case
    ``r // per_case - 1`` (``robust.study_columns``' order)."""
    columns = study_columns(cfg, (KIND,))
    out = []
    r = start
    while r < stop:
        c, i = divmod(r, per_case)
        end = min(stop - c * per_case, per_case)
        out.append((columns[c], i, end))
        r += end - i
    return out


def run_samples(lm: LoopModule, cfg: Config, start: int, stop: int, seed: int, duration: float,
                coefficients=None, per_case: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``start .. stop - 1`` (``row_columns``; ``per_case`` None: samples of the [reference]) of the
    robust study of ``cfg`` (``robust.sample_values``) through ``lm``: (values, metrics), the metrics of
    ``LoopModule.run_metrics`` (``coefficients`` for a tuning build, None for the folded one: the same
    loop for both, so they compare bit for bit)."""
    n = stop - start
    values = np.empty((n, len(cfg.uncertainty.ranges)))
    metrics = np.empty((n, len(METRICS)))
    j = 0
    for column, i0, i1 in row_columns(cfg, start, stop, per_case or stop):
        case = column_parts(cfg, column)[1]
        for i in range(i0, i1):     # as robust.run_chunk draws and runs them
            values[j], noise_seed = sample_values(cfg, i, seed)
            metrics[j] = lm.run_metrics(_with_plant(cfg, values[j], noise_seed), duration, coefficients, case=case)[0]
            j += 1
    return values, metrics


def run_tuning_chunk(cfg: Config, kind: str, start: int, stop: int, seed: int, duration: float,
                     cache_root: str | None = None, per_case: int | None = None, rho_columns: tuple[int, ...] = ()
                     ) -> tuple[np.ndarray, np.ndarray, str, float, PerturbationRates | None]:
    """``run_samples`` of ``cfg`` in its tuning build (this process's, built or imported once), the
    candidate discretised here (ConfigError: an observer refused): (values, metrics, build key,
    seconds of the runs, the perturbation rates of ``rho_columns`` (``super_twisting``; None: none asked))."""
    law = discretize(cfg, kind)
    src, coefficients = tuning_source(law, cfg)
    with _cache_env(cache_root):
        lm = tuning_module(src, law, cfg)
    t0 = time.perf_counter()
    c = lm.coefficients(coefficients)
    values, metrics = run_samples(lm, cfg, start, stop, seed, duration, c, per_case)
    rho = perturbation_rates(lm, cfg, duration, c, rho_columns) if rho_columns else None
    return values, metrics, src.key, time.perf_counter() - t0, rho


def same_metrics(index: int, gains: dict, tuned: np.ndarray, folded: np.ndarray | None, reason: str = "") -> None:
    """Raise TuningMismatch unless candidate ``index``'s metrics in the folded build (None: it did
    not run, ``reason``) are the tuning build's, bit for bit (NaN where NaN)."""
    what = f"candidate {index} ({', '.join(f'{k} = {v:g}' for k, v in gains.items())})"
    if folded is None:
        raise TuningMismatch(f"the folded build of {what} did not run ({reason}) while its tuning build did: a "
                             "generator bug; nothing written")
    same = (tuned == folded) | (np.isnan(tuned) & np.isnan(folded))
    if not same.all():
        row, col = (int(i[0]) for i in np.nonzero(~same))
        raise TuningMismatch(f"the tuning build's metrics differ from the folded build's for {what}: sample {row} "
                             f"{METRICS[col]} {tuned[row, col]!r} != {folded[row, col]!r}, a generator bug "
                             "(host_sim/studies/tuning_build.py); nothing written")
