"""The plain data of the code-generation report (no sympy objects): what ``compose.gather`` fills in and
``templates/report.html.j2`` lays out."""
from __future__ import annotations

from dataclasses import dataclass, field

REPORT_KIND = "eso-stc"


# ----------------------------------------------------------------------------- the report's data
@dataclass
class CodeLine:
    number: int
    text: str
    anchor: str          # id of this line
    target: str          # id it links to ("" for a blank line)
    label: str           # link text
    how: str             # expression | name | comment | state | region | ""


@dataclass
class CodeFile:
    name: str
    slug: str
    lines: list[CodeLine]
    download: str        # file name of the copy beside index.html


@dataclass
class LineRef:
    file: str
    number: int
    anchor: str


@dataclass
class OpRow:
    """One integer operation of a fixed-point step (a step may take several)."""

    anchor: str
    target: str
    kind: str
    describe: str
    lines: list[LineRef] = field(default_factory=list)


@dataclass
class StepRow:
    anchor: str
    target: str
    role: str            # step | update
    equation: str        # the step's own label, e.g. "eq. (6)-(8), zoh"
    equation_anchors: list[str]
    equation_links: list[tuple[str, str]]   # (anchor, short label) per equation group
    comment: str
    mathml: str
    printed: str         # the C right-hand side the generator prints (float32) or "" (fixed: see ops)
    ops: list[OpRow] = field(default_factory=list)
    lines: list[LineRef] = field(default_factory=list)
    traced: str = ""     # how its C lines were found: expression | name | "" (not found)


@dataclass
class EquationBlock:
    anchor: str
    label: str
    title: str
    mathml: list[str]
    notes: list[str]
    symbolic: list[str]          # the model's step chain for this equation (MathML)
    steps: list[str]             # step anchors
    step_labels: list[str]
    lines: list[LineRef] = field(default_factory=list)


@dataclass
class MatrixBlock:
    name: str
    meaning: str
    rows: list[list[float]]
    mathml: str


@dataclass
class Variable:
    name: str
    anchor: str
    role: str            # input | state | local | next state | temporary
    unit: str
    number_format: str   # "binary32" or a Q format
    lsb: float | None
    lo: float
    hi: float
    range_source: str    # declared | proved | sampled
    bound: float         # largest per-step error bound over the verify vectors
    bound_smooth: float  # the same away from a sgn switch (where a jump is allowed)
    init: str = ""
    init_equation: str = ""
    description: str = ""


@dataclass
class ConstantRow:
    anchor: str
    name: str
    value: str
    representation: str
    rel_error: float
    meaning: str


@dataclass
class PoleRow:
    what: str
    s: complex
    z: complex
    z_mapped: complex
    wn: float
    zeta: float


@dataclass
class Figure:
    file: str
    title: str
    caption: str
    data: bytes = field(repr=False, default=b"")


@dataclass
class EstimateRow:
    """One row of the identification's table: as ``esostc identify`` prints it."""

    key: str
    unit: str
    estimate: float
    low: float
    high: float
    at_bound: bool


@dataclass
class IdentifiedLogRow:
    """One log of the identification: its fit and the whiteness of its residual."""

    role: str            # fit | validation
    path: str            # as the record names it
    fit: float
    lags_outside: int
    lags: int
    band: float
    expected_outside: float


@dataclass
class IdentificationInfo:
    """The config's [identification] record (``esostc identify``), with the figure redrawn from its logs."""

    estimates: list[EstimateRow]
    logs: list[IdentifiedLogRow]
    judged: IdentifiedLogRow      # the validation log, else the worst fit: what min_fit is held against
    min_fit: float
    mass: float
    residual_std: float
    sensor_noise: float
    residual: str                 # white | coloured
    g0_note: str                  # "" when g0 is a row of the table (f1 estimated)
    notes: list[str]              # a log missing or changed, a [plant] key edited since
    figure: Figure | None


@dataclass
class CheckRow:
    name: str
    value: float
    limit: float
    ok: bool
    note: str


@dataclass
class VerifyInfo:
    passed: bool
    checks: list[CheckRow]
    lines: list[str]
    error: str = ""


@dataclass
class DeviationRow:
    rule: str
    category: str
    where: str
    why: str
    suppression: str
    matched: int


@dataclass
class MisraInfo:
    ran: bool
    note: str
    ok: bool = True
    summary: list[str] = field(default_factory=list)
    deviations: list[DeviationRow] = field(default_factory=list)
    unjustified: list[str] = field(default_factory=list)
    findings: int = 0
    justified: int = 0


@dataclass
class ProofRow:
    """One harness of ``esostc prove`` (``host_sim.checks.prove``), as the page shows it."""

    number_format: str
    harness: str
    proved: bool
    alarms: str                  # "0", or the alarms by file:line and kind
    command: str                 # the proved range of the command, and its limits
    states: str                  # what one step does to the states' entry ranges (prove's line), or "-"
    notes: str                   # properties not found valid, problems


@dataclass
class WcetRow:
    """The static bound of the step's cycles on one board (``host_sim.emulation.wcet``), as the page shows it."""

    target: str
    number_format: str
    bound: int
    median: str
    maximum: int
    ratio: str
    budget: str
    within: bool


@dataclass
class MarginRow:
    """One controller's linearised-loop margins (``host_sim.loop.margins``), as the page shows them."""

    controller: str
    stable: bool
    gain_margin: str             # dB
    phase_margin: str            # deg
    crossover: str               # rad/s
    delay_margin: str            # ms
    amplitude: str               # the s amplitude of the describing functions, or "-"


@dataclass
class SizeRow:
    target: str
    source: str
    text: int
    data: int
    bss: int


@dataclass
class FirmwareRow:
    target: str
    board: str
    flash: int
    flash_size: int
    ram: int
    ram_size: int
    stack_total: int
    call_chain: int
    exception_frame: int
    frame_note: str
    path: list[tuple[str, int, str]]


@dataclass
class Stage:
    name: str
    seconds: float
    note: str = ""


@dataclass
class CodegenReport:
    """Everything the HTML shows, as plain data (no sympy objects)."""

    title: str
    generator: str
    config_path: str
    config_hash: str
    kind: str
    prefix: str
    number_format: str
    target: str
    method: str
    method_note: str
    method_text: str
    sample_time: float
    spectral_radius: float | None
    stability_margin: float
    continuous_matrices: list[MatrixBlock]
    discrete_matrices: list[MatrixBlock]
    equations: list[EquationBlock]
    steps: list[StepRow]
    files: list[CodeFile]
    variables: list[Variable]
    constants: list[ConstantRow]
    api: list[ApiEntry]
    poles: list[PoleRow]
    figures: list[Figure]
    verify: VerifyInfo | None
    misra: MisraInfo
    sizes: list[SizeRow]
    size_errors: list[str]
    firmware: list[FirmwareRow]
    firmware_note: str
    firmware_errors: list[str]
    bound_note: str
    untraced: list[str] = field(default_factory=list)
    stages: list[Stage] = field(default_factory=list)
    identification: IdentificationInfo | None = None   # a config written by esostc identify
    margins: list[MarginRow] = field(default_factory=list)   # each controller's linearised loop
    proof: list[ProofRow] = field(default_factory=list)      # esostc prove of the ESO-STC, both formats
    proof_note: str = ""                                     # why there is none (no frama-c)
    wcet: list[WcetRow] = field(default_factory=list)        # the step's static cycle bound per board
    margins_note: str = ""

    @property
    def passed(self) -> bool:
        """Verify passed, MISRA had no unjustified finding, and every tool ran."""
        return (self.verify is not None and self.verify.passed and not self.verify.error
                and self.misra.ok and not self.size_errors and not self.firmware_errors and not self.untraced)


@dataclass
class ApiEntry:
    """A function (defined or declared) or a macro of the generated files."""

    anchor: str
    name: str
    kind: str            # function | static function | macro
    doc: str
    text: str            # signature or macro value
    where: list[LineRef] = field(default_factory=list)
