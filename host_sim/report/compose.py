"""``esostc report``: a static HTML code-generation report of one config's ESO-STC.

In the spirit of Embedded Coder's code-generation report, for viewing offline from ``file://``
(no network at view time: everything is inline in ``index.html`` or a file beside it):

* the continuous law (eq. 6-8, 19, 23, saturation, anti-windup) as MathML, the discretisation
  method, the discrete matrices, the spectral radius and its margin;
* the pole map (continuous and discrete: observer, and the sliding surface s = c1 e + e_dot with
  its pole at -c1) and the frequency responses of the observer (y -> x2_hat, d* -> d_hat; the
  continuous and the discrete law) as SVG figures;
* per variable: number format, range (proved for fixed point; declared or sampled over the
  verify vectors for float32), per-step error bound over the verify vectors, and the folded
  constants;
* the verify result (``verify_config``), the MISRA summary with its deviations
  (``host_sim.checks.misra.check``), object sizes per target and the firmware's worst-case stack;
* traceability: every line of the generated C links to the step (or, for fixed point, the
  integer operation) it implements, and every equation lists its steps and C lines;
* for a config written by ``esostc identify``, the identification (``identification``): the
  estimates with their intervals, the fits, the residual's verdict, measured against model response.

Traceability is computed from the generator's own data, not from the templates: each step of the
DiscreteLaw (float32: ``codegen.formats.float32.print_expr``; fixed point: each operation of the plan,
``FixedPrinter.rhs``) is printed as the generator prints it, and the generated C is parsed for the
statement that assigns exactly that expression to the step's variable. A comment block directly
above a statement belongs to that statement; every other line is attributed to the region it
sits in (provenance, interface, constants, number format helpers, states, the step function).
The equation a step implements is read from the step itself (``Step.equation``).

``gather`` (here) returns a plain ``CodegenReport`` (``records``), from the model text
(``equations``, ``mathml``), the C tracing (``tracing``), the figures (``figures``), the number
tables of the controller's format (``variables``) and the tools' tables (``tables``);
``page.render_html`` lays it out with ``templates/report.html.j2``; ``page.write_report`` writes the
folder through ``codegen.output`` (atomically, replacing only a previous report: its manifest lists
every file with its hash).
"""
from __future__ import annotations

import time
from typing import Callable

from codegen.boards import BOARDS
from codegen.config import Config, robust_duration
from codegen.constants import KIND_LABELS, KINDS
from codegen.errors import EsostcError, MissingPackageError
from codegen.pipeline import number_format
from host_sim.checks.prove import prove
from host_sim.emulation.timing import step_timing
from host_sim.formats import host_format
from host_sim.loop.margins import METHOD as MARGIN_METHOD
from host_sim.loop.margins import controller_margins
from host_sim.loop.simulate import LoopModule, rendered_for

from .equations import METHOD_TEXT, equation_blocks, matrix_blocks
from .figures import pole_data, report_figures
from .identification import identification_info
from .records import REPORT_KIND, ApiEntry, CodegenReport, MarginRow, MisraInfo, ProofRow, Stage, WcetRow
from .tables import SIZE_TARGETS, firmware_row, misra_info, size_rows, verify_info
from .tracing import back_links, trace_file
from .variables import constant_rows, format_rows


# ----------------------------------------------------------------------------- gather
class _Clock:
    """Announces each stage (one line through ``progress``) and records how long it took."""

    def __init__(self, progress: Callable[[str], None] | None):
        self.say = progress or (lambda _msg: None)
        self.stages: list[Stage] = []
        self._name = ""
        self._t0 = 0.0

    def stage(self, name: str, note: str = "") -> None:
        self.stop()
        self._name, self._t0 = name, time.perf_counter()
        self.say(name + (f" ({note})" if note else ""))

    def stop(self) -> None:
        if self._name:
            self.stages.append(Stage(self._name, time.perf_counter() - self._t0))
        self._name = ""


def gather(cfg: Config, *, run_misra: bool = True, run_firmware: bool = True,
           progress: Callable[[str], None] | None = None) -> CodegenReport:
    """Everything the report shows, for the ESO-STC of ``cfg``; ``progress`` gets one line per stage."""
    clock = _Clock(progress)
    fmt = number_format(cfg)
    clock.stage("discretise and render", f"{fmt}, {REPORT_KIND}")
    r = rendered_for(cfg, REPORT_KIND)
    law = r.law

    clock.stage("traceability and error bounds")
    rows = format_rows(host_format(r), r, cfg)
    steps, variables, bound_note = rows.steps, rows.variables, rows.bound_note
    constants = constant_rows(law) + rows.constants
    api: dict[str, ApiEntry] = {}
    files = [trace_file(gf, law.prefix, rows.statements, rows.by_name, {v.name: v.anchor for v in variables},
                        {c.name: c.anchor for c in constants}, api) for gf in r.files]
    untraced = back_links(steps, files, rows.init_by_name)
    equations = equation_blocks(cfg, law, steps)

    clock.stage("figures", "pole map, frequency responses")
    poles = pole_data(cfg, law)
    figures = report_figures(cfg, law, poles)
    cont, disc = matrix_blocks(cfg, law)

    clock.stage("loop margins", "each controller's linearised loop on [plant]")
    margins = margin_rows(cfg)

    clock.stage("prove", "Frama-C Eva over one step, both number formats")
    proof, proof_note = proof_rows(cfg)
    wcet = wcet_rows(cfg) if run_firmware else []

    clock.stage("verify", "host build of the generated C against the float64 reference")
    ver = verify_info(cfg)
    if run_misra:
        clock.stage("misra", "cppcheck MISRA C:2012 addon, about 30 s")
        mis = misra_info(cfg)
    else:
        mis = MisraInfo(False, "skipped (--no-misra): run `esostc misra --config F` or the report without "
                               "--no-misra")
    clock.stage("sizes", ", ".join(SIZE_TARGETS[fmt]))
    sizes, size_errors = size_rows(list(r.files), fmt)
    fw_rows, fw_errors, fw_note = [], [], ""
    if run_firmware:
        for t in BOARDS:
            clock.stage(f"firmware {t}", "CMake build, worst-case stack")
            try:
                fw_rows.append(firmware_row(cfg, t))
            except EsostcError as exc:
                fw_errors.append(f"{t}: {exc}")
    else:
        fw_note = "skipped (--no-firmware): run `esostc firmware --config F --target T --out DIR`"
    if cfg.identification is not None:
        clock.stage("identification", "the logs of [identification] against the identified plant")
    found = identification_info(cfg)
    clock.stop()
    return CodegenReport(
        title=f"{law.title}: code-generation report", generator=law.generator, config_path=cfg.source or "",
        config_hash=law.config_hash, kind=law.kind, prefix=law.prefix, number_format=fmt,
        target=cfg.target.name or "", method=law.method, method_note=law.method_note,
        method_text=METHOD_TEXT.get(law.method, law.method), sample_time=law.sample_time,
        spectral_radius=law.spectral_radius, stability_margin=law.stability_margin,
        continuous_matrices=cont, discrete_matrices=disc, equations=equations, steps=steps, files=files,
        variables=variables, constants=constants, api=list(api.values()), poles=poles, figures=figures,
        verify=ver, misra=mis, sizes=sizes, size_errors=size_errors, firmware=fw_rows, firmware_note=fw_note,
        firmware_errors=fw_errors, bound_note=bound_note, untraced=untraced, stages=clock.stages,
        identification=found, margins=margins, margins_note=MARGINS_NOTE, proof=proof, proof_note=proof_note, wcet=wcet)


def wcet_rows(cfg: Config) -> list[WcetRow]:
    """The static bound of the ESO-STC step's cycles on each board, beside the emulator's estimates."""
    rows = []
    for board in sorted(BOARDS):
        t = step_timing(cfg, REPORT_KIND, board)
        lo, med, hi = t.measured
        rows.append(WcetRow(board, t.number_format, t.bound.cycles, f"{med:g}", hi, f"{t.bound.cycles / hi:.3f}",
                            f"{t.budget:.0f}", t.within_budget))
    return rows


def proof_rows(cfg: Config) -> tuple[list[ProofRow], str]:
    """``esostc prove`` of the ESO-STC in both formats (none, and why, without Frama-C)."""
    try:
        results = prove(cfg, (REPORT_KIND,))
    except MissingPackageError as exc:
        return [], f"skipped: {exc}"
    rows = [ProofRow(r.number_format, f"firmware {r.board}" if r.board else r.harness, r.proved,
                     "; ".join(map(str, r.alarms)) or "0", r.command_text(),
                     "-" if r.board else r.invariant_text(),
                     "; ".join([*r.properties, *r.problems]) or "-") for r in results]
    return rows, ("Frama-C Eva over one step of the generated C (esostc prove, host_sim/checks/prove.py): fixed point "
                  "with every raw input and state any int32; float32 with the inputs in [ranges] and the state in "
                  "the verification ranges, and with every input and state any float, NaN and infinities included. "
                  "The states column says what one step does to the entry ranges: fixed point keeps every state "
                  "in the range the plan stores (an inductive invariant, the header's ensures); the declared "
                  "float32 ranges are left from a start the compiled step finds (not invariant; the any-float "
                  "harness covers every state).")


MARGINS_NOTE = f"Each controller: {MARGIN_METHOD} (host_sim.loop.margins)."


def margin_rows(cfg: Config) -> list[MarginRow]:
    """The margins of every controller's linearised loop on the config's plant."""
    rows = []
    for kind in KINDS:
        m = controller_margins(LoopModule.build(cfg, kind), cfg, kind, robust_duration(cfg))
        rows.append(MarginRow(KIND_LABELS[kind], m.stable, *m.cells()))
    return rows
