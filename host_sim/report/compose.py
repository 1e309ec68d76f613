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
  (``host_sim.misra.check``), object sizes per target and the firmware's worst-case stack;
* traceability: every line of the generated C links to the step (or, for fixed point, the
  integer operation) it implements, and every equation lists its steps and C lines.

Traceability is computed from the generator's own data, not from the templates: each step of the
DiscreteLaw (float32: ``codegen.formats.float32.print_expr``; fixed point: each operation of the plan,
``FixedPrinter.rhs``) is printed as the generator prints it, and the generated C is parsed for the
statement that assigns exactly that expression to the step's variable. A comment block directly
above a statement belongs to that statement; every other line is attributed to the region it
sits in (provenance, interface, constants, number format helpers, states, the step function).
The equation a step implements is read from the step itself (``Step.equation``).

``gather`` returns a plain ``CodegenReport``; ``render_html`` lays it out with
``templates/report.html.j2``; ``write_report`` writes the folder through ``codegen.output``
(atomically, replacing only a previous report: its manifest lists every file with its hash).
"""
from __future__ import annotations

import html
import io
import re
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Callable

import jinja2
import numpy as np
import sympy as sp
from markupsafe import Markup
from matplotlib import rc_context
from matplotlib.figure import Figure as MplFigure
from sympy.printing.mathml import MathMLPresentationPrinter

from codegen import model, output
from codegen.boards import BOARDS
from codegen.config import Config
from codegen.discretize import DiscreteLaw, observer_numeric
from codegen.emit import GeneratedFile
from codegen.errors import EsostcError
from codegen.formats import fixed, float32
from codegen.pipeline import controller_prefix, number_format
from codegen.vectors import BOUND_FACTOR, fixed_vectors, float32_bounds, open_loop_vectors, state_sampling_ranges
from host_sim.build.cross import build_sizes
from host_sim.checks import misra
from host_sim.checks.verify import verify_config
from host_sim.firmware import image as firmware_build
from host_sim.loop.simulate import rendered_for

REPORT_KIND = "eso-stc"
MANIFEST_KIND = "codegen-report"    # codegen.output: the kind in the folder's .esostc-manifest.json
report_owner = output.manifest_owner(MANIFEST_KIND)
INDEX = "index.html"
SIZE_TARGETS = {"float32": ("cortex-m4f",), "fixed": ("cortex-m4f", "cortex-m0plus")}
BODE_POINTS = 400

# Equation groups of the ESO-STC, by the numbers the paper gives them (Step.equation names them).
KNOWN_GROUPS = {"6-8": (6, 7, 8), "19": (19,), "23": (23,)}
GROUP_TITLES = {"6-8": "Extended state observer, eq. (6)-(8)", "19": "Sliding variable, eq. (19)",
                "23": "Super-twisting control law, eq. (23)", "saturation": "Command saturation",
                "anti-windup": "Anti-windup: conditional integration"}
METHOD_TEXT = {
    "zoh": "exact zero-order hold: [Ad Bd; 0 I] = expm([A B; 0 0] T); the states are the estimates "
           "(Cd = I, Dd = 0)",
    "euler": "forward Euler: Ad = I + A T, Bd = B T; the states are the estimates (Cd = I, Dd = 0)",
    "tustin": "bilinear transform (trapezoidal rule) of the whole observer with its output equation: the "
              "estimates are Cd xi + Dd w with the measured y fed through (Dd != 0), the command u held "
              "over the period (codegen.discretize.tustin_realisation)",
}
# Regions of the generated C that are not steps: anchor -> (section title, link text).
REGIONS = {"provenance": "provenance", "interface": "interface", "constants": "constants",
           "number-format": "number format", "states": "states"}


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

    @property
    def passed(self) -> bool:
        """Verify passed, MISRA had no unjustified finding, and every tool ran."""
        return (self.verify is not None and self.verify.passed and not self.verify.error
                and self.misra.ok and not self.size_errors and not self.firmware_errors and not self.untraced)


# ----------------------------------------------------------------------------- MathML
ACCENTS = {"hat": "^", "dot": "\u02d9", "ddot": "\u00a8"}
GREEK = {"alpha": "\u03b1", "beta": "\u03b2", "gamma": "\u03b3", "tau": "\u03c4", "chi": "\u03c7",
         "xi": "\u03be", "omega": "\u03c9"}


class _MathML(MathMLPresentationPrinter):
    """sympy's presentation MathML with the project's names: x1_hat -> x&#770;1, r_dot -> r&#775;,
    beta2 -> &#946;2, u_eq -> u_eq, and sat / gate / sgn for the model's functions."""

    def _el(self, tag: str, text: str | None = None, **attrs):
        el = self.dom.createElement(tag)
        if text is not None:
            el.appendChild(self.dom.createTextNode(text))
        for k, v in attrs.items():
            el.setAttribute(k, v)
        return el

    def _print_Symbol(self, sym, style="plain"):
        base, *rest = sym.name.split("_")
        accents = [p for p in rest if p in ACCENTS]
        parts = [base] + [p for p in rest if p not in ACCENTS]
        m = re.fullmatch(r"([A-Za-z]+?)(\d*)", parts[0])
        letters, digits = (m.group(1), m.group(2)) if m else (parts[0], "")
        core = self._el("mi", GREEK.get(letters, letters))
        for a in accents:
            over = self._el("mover", accent="true")
            over.appendChild(core)
            over.appendChild(self._el("mo", ACCENTS[a]))
            core = over
        subs = ([self._el("mn", digits)] if digits else []) + [self._el("mi", p) for p in parts[1:]]
        if not subs:
            return core
        msub = self._el("msub")
        msub.appendChild(core)
        if len(subs) == 1:
            msub.appendChild(subs[0])
        else:
            row = self._el("mrow")
            for i, s in enumerate(subs):
                if i:
                    row.appendChild(self._el("mo", ","))
                row.appendChild(s)
            msub.appendChild(row)
        return msub

    def _named(self, name, args):
        row = self._el("mrow")
        row.appendChild(self._el("mi", name))
        row.appendChild(self._arguments(args))
        return row

    def _arguments(self, args):
        """(a, b, c) as <mo> fences and commas (sympy's own helper for it is not in sympy 1.12)."""
        row = self._el("mrow")
        row.appendChild(self._el("mo", "("))
        for i, a in enumerate(args):
            if i:
                row.appendChild(self._el("mo", ","))
            row.appendChild(self._print(a))
        row.appendChild(self._el("mo", ")"))
        return row

    def _print_sign(self, e):
        return self._named("sgn", e.args)

    def _print_Saturate(self, e):
        return self._named("sat", e.args)

    def _print_IntegralGate(self, e):
        return self._named("gate", e.args[:3])


def _mrow(expr) -> str:
    return _MathML().doprint(expr)


def math(*parts, block: bool = True) -> str:
    """A ``<math>`` element from sympy objects and ``str`` MathML fragments (``"="`` etc. as <mo>)."""
    out = []
    for p in parts:
        if isinstance(p, str):
            out.append(p if p.startswith("<") else f"<mo>{html.escape(p)}</mo>")
        else:
            out.append(_mrow(p))
    disp = ' display="block"' if block else ""
    body = "".join(out).replace("<mo>-</mo>", "<mo>&#x2212;</mo>").replace("<mn>-", "<mn>&#x2212;")
    return f'<math{disp}><mrow>{body}</mrow></math>'


def _rounded(expr, digits: int = 6):
    return expr.xreplace({f: sp.Float(float(f), digits) for f in expr.atoms(sp.Float)})


def _strip_input_limits(expr, inputs: set[str]):
    """Display form of a fixed-point step: the inputs are limited once on entry, refer to them by name."""
    rep = {s: s.args[0] for s in expr.atoms(model.Saturate)
           if isinstance(s.args[0], sp.Symbol) and s.args[0].name in inputs}
    return expr.xreplace(rep)


def _sym(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def _matrix_block(name: str, meaning: str, m) -> MatrixBlock:
    a = np.atleast_2d(np.asarray(m, dtype=float))
    shown = sp.Matrix([[sp.Float(float(x), 7) for x in row] for row in a])
    return MatrixBlock(name, meaning, [[float(x) for x in row] for row in a],
                       math(_sym(name), "=", shown))


# ----------------------------------------------------------------------------- equations
def equation_keys(label: str) -> list[str]:
    """The equation groups a step's label names: "eq. (6)-(8), zoh" -> ["6-8"]; "saturation" -> ["saturation"]."""
    keys: list[str] = []
    for a, b in re.findall(r"\((\d+)\)(?:\s*-\s*\((\d+)\))?", label):
        nums = range(int(a), int(b or a) + 1)
        key = next((k for k, g in KNOWN_GROUPS.items() if set(nums) & set(g)), f"{a}-{b}" if b else a)
        if key not in keys:
            keys.append(key)
    if not keys:
        word = label.split(",")[0].strip().lower() or "other"
        keys.append(re.sub(r"[^a-z0-9]+", "-", word).strip("-") or "other")
    return keys


def short_label(key: str) -> str:
    """ "6-8" -> "(6)-(8)", "19" -> "(19)", "saturation" -> "saturation"."""
    if key[0].isdigit():
        return "-".join(f"({n})" for n in key.split("-"))
    return key


def eq_anchor(key: str) -> str:
    return f"eq-{key}"


def _continuous_forms(cfg: Config) -> dict[str, tuple[list[str], list[str]]]:
    """The paper's forms of each equation group: (MathML blocks, notes)."""
    e, y, x1, x2, u = model.e, model.y, model.x1_hat, model.x2_hat, model.u
    A, B = model.observer_matrices()
    X = sp.Matrix(model.OBSERVER_STATES)
    rhs = (A * X + B * sp.Matrix([u, y])).subs(y, e + x1).expand()
    dots = [_sym(f"{s.name}_dot") for s in model.OBSERVER_STATES]
    obs = [math(e, "=", y - x1)] + [math(dots[i], "=", rhs[i]) for i in range(3)]
    obs.append(math(_sym("x_hat_dot"), "=", _sym("A"), "<mo>&InvisibleTimes;</mo>", _sym("x_hat"), "+",
                    _sym("B"), '<mo>&InvisibleTimes;</mo><mrow><mo>(</mo><mtable><mtr><mtd><mi>u</mi></mtd></mtr>'
                    '<mtr><mtd><mi>y</mi></mtd></mtr></mtable><mo>)</mo></mrow>'))
    obs.append(math(_sym("A"), "=", A, "<mo>,</mo><mspace width='1em'/>", _sym("B"), "=", B))
    s_expr = [st for st in model.control_steps() if st.target == model.s][0].expr
    s_paper = s_expr.xreplace({model.ey: y - model.r, model.e2: x2 - model.r_dot})
    e1 = _sym("e1")
    sliding = [math(model.s, "=", s_paper),
               math(model.s, "=", model.c1 * e1 + _sym("e1_dot"), "<mo>,</mo><mspace width='1em'/>",
                    e1, "=", y - model.r)]
    gate, v_update = model.integral_steps()
    law = [math(u, "=", model.control_law_paper()),
           math(_sym("v_dot"), "=", model.k2 * sp.sign(model.s))]
    sat = [math(u, "=", model.Saturate(model.u_eq, model.u_min, model.u_max))]
    aw = [math(gate.target, "=", gate.expr), math(v_update.target, "=", v_update.expr)]
    c = cfg.controller
    return {
        "6-8": (obs, [f"Gains: beta1 = {c.beta1:g} 1/s, beta2 = {c.beta2:g} 1/s^2, beta3 = {c.beta3:g} 1/s^3, "
                      f"g0 = {c.g0:g} (m/s^2)/bar. Characteristic polynomial s^3 + beta1 s^2 + beta2 s + beta3 "
                      "(A is the error-dynamics matrix A1 of eq. (12)-(13))."]),
        "19": (sliding, [f"c1 = {c.c1:g} 1/s: on the surface s = 0 the tracking error decays as e1' = -c1 e1, "
                         f"a pole at -c1 (see the pole map)."]),
        "23": (law, [f"k1 = {c.k1:g}, k2 = {c.k2:g}; e2 = x2_hat - r_dot stands for e1' (the estimated "
                     "velocity error); the integral v is advanced by forward Euler."]),
        "saturation": (sat, [f"Limits [u_min, u_max] = [{c.u_min:g}, {c.u_max:g}] bar; a NaN maps to u_min "
                             "(the actuator's safe side)."]),
        "anti-windup": (aw, ["The STC integral's increment sgn(s) is dropped while it would push the command "
                             "further into the saturation it is in (sense -1: v enters u with a minus sign); "
                             "inside the limits the law is exact."]),
    }


def _symbolic_chain() -> list[model.Step]:
    gate, v_update = model.integral_steps()
    return list(model.control_steps()) + [gate, v_update]


# ----------------------------------------------------------------------------- traceability
# a declaration (const or not), a store into the state, or (in a statement block of the float32
# step, codegen.formats.float32.command_blocks) a plain assignment
_STMT_RE = re.compile(r"^\s*(?:(?:const\s+)?\w+\s+(?P<decl>\w+)|st->(?P<store>\w+)|(?P<assign>\w+))\s*=\s*"
                      r"(?P<rhs>.*?);(?:\s*/\*.*\*/)?\s*$", re.S)
_STMT_START_RE = re.compile(r"^\s*(?:const\s+\w+\s+\w+|st->\w+)\s*=")
_FUNC_RE = re.compile(r"^(?:static\s+)?[A-Za-z_][\w\s\*]*?\b(?P<name>\w+)\s*\([^;]*\)\s*$")
_RETURN_RE = re.compile(r"^\s*return\s+(?P<name>\w+)\s*;\s*$")


def _norm(text: str) -> str:
    return re.sub(r"\s+", "", text)


def slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", name).strip("-")


@dataclass
class _Unit:
    kind: str            # blank | comment | code
    first: int
    last: int
    func: str            # enclosing function ("" at file level, "<struct>" in a typedef struct)


def _units(lines: list[str]) -> list[_Unit]:
    out: list[_Unit] = []
    func = ""
    i, n = 0, len(lines)
    while i < n:
        s = lines[i].strip()
        if not s:
            out.append(_Unit("blank", i, i, func))
            i += 1
            continue
        if s.startswith("/*"):
            j = i
            while "*/" not in lines[j] and j + 1 < n:
                j += 1
            out.append(_Unit("comment", i, j, func))
            i = j + 1
            continue
        j = i
        if _STMT_START_RE.match(lines[i]) and not s.endswith(";"):
            while j + 1 < n and not lines[j].rstrip().endswith(";"):
                j += 1
        if not lines[i].startswith((" ", "\t")):
            m = _FUNC_RE.match(lines[i])
            if m and i + 1 < n and lines[i + 1].strip() == "{":
                func = m.group("name")
            elif s.startswith("typedef struct"):
                func = "<struct>"
        out.append(_Unit("code", i, j, func))
        if lines[i].startswith("}"):
            func = ""
        i = j + 1
    return out


_PROTO_RE = re.compile(r"^[A-Za-z_][\w\s\*]*?\b(?P<name>\w+)\s*\([^;]*\)\s*;\s*$")
_DEFINE_RE = re.compile(r"^#define\s+(?P<name>\w+)\s*(?P<value>.*)$")


@dataclass
class ApiEntry:
    """A function (defined or declared) or a macro of the generated files."""

    anchor: str
    name: str
    kind: str            # function | static function | macro
    doc: str
    text: str            # signature or macro value
    where: list[LineRef] = field(default_factory=list)


def _doc_of(comment: list[str]) -> str:
    text = " ".join(re.sub(r"^\s*(/\*+|\*/|\*)?\s?", "", ln).replace("*/", "").strip() for ln in comment)
    text = re.sub(r"\s+", " ", text).strip()
    return text.split("@param")[0].strip()


def trace_file(gf: GeneratedFile, prefix: str, statements: dict[tuple[str, str, str], tuple[str, str]],
               by_name: dict[tuple[str, str], tuple[str, str]], variables: dict[str, str], constants: dict[str, str],
               api: dict[str, ApiEntry]) -> CodeFile:
    """Link every non-blank line of one generated file.

    ``statements``: (function, assigned name, normalised printed rhs) -> (anchor, label) of the step,
    operation or initial value; ``by_name``: (function, assigned name) -> (anchor, label), the
    fallback when the expression is not found;
    ``variables``: variable name -> its anchor; ``constants``: folded constant name -> its anchor.
    Functions and macros found on the way are added to ``api`` (name -> entry).
    """
    lines = gf.text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    fslug = slug(gf.name)
    links: list[tuple[str, str, str]] = [("", "", "")] * len(lines)
    units = _units(lines)
    first_comment = next((k for k, u in enumerate(units) if u.kind == "comment"), None)

    def set_unit(u: _Unit, link: tuple[str, str, str]) -> None:
        for k in range(u.first, u.last + 1):
            links[k] = link

    def entry(name: str, kind: str, text: str, k: int, line: int) -> ApiEntry:
        e = api.setdefault(name, ApiEntry(f"api-{slug(name)}", name, kind, "", text))
        prev = units[k - 1] if k > 0 else None
        if not e.doc and prev is not None and prev.kind == "comment":
            e.doc = _doc_of(lines[prev.first:prev.last + 1])
        if kind == "static function":
            e.kind = kind
        e.where.append(LineRef(gf.name, line + 1, f"c-{fslug}-L{line + 1}"))
        return e

    for k, u in enumerate(units):
        if u.kind != "code":
            continue
        text = "\n".join(lines[u.first:u.last + 1])
        head = lines[u.first]
        m = _STMT_RE.match(text)
        r = _RETURN_RE.match(text)
        link = None
        if not head.startswith((" ", "\t", "{", "}")):
            fm = _FUNC_RE.match(head)
            pm = _PROTO_RE.match(head)
            dm = _DEFINE_RE.match(head)
            if fm and u.func == fm.group("name"):
                e = entry(fm.group("name"), "static function" if head.startswith("static") else "function",
                          head.strip(), k, u.first)
                link = (e.anchor, e.name, "function")
            elif pm and not head.startswith("#"):
                e = entry(pm.group("name"), "function", head.strip(), k, u.first)
                link = (e.anchor, e.name, "function")
            elif dm and not re.fullmatch(r"\w+_H", dm.group("name")):
                fb = re.fullmatch(rf"{prefix.upper()}_(\w+)_FRAC_BITS", dm.group("name"))
                if fb and fb.group(1).lower() in variables:
                    link = (variables[fb.group(1).lower()], fb.group(1).lower(), "variable")
                else:
                    e = entry(dm.group("name"), "macro", dm.group("value").strip(), k, u.first)
                    link = (e.anchor, e.name, "macro")
        if link is not None:
            pass
        elif m:
            name = m.group("decl") or m.group("store") or m.group("assign")
            hit = statements.get((u.func, name, _norm(m.group("rhs"))))
            loads_state = m.group("decl") and m.group("rhs").strip().startswith("st->")
            if hit:
                link = (hit[0], hit[1], "expression")
            elif (u.func, name) in by_name and not loads_state:
                link = (*by_name[(u.func, name)], "name")
            elif name in variables:
                link = (variables[name], name, "variable")
        elif r and (u.func, r.group("name")) in by_name:
            link = (by_name[(u.func, r.group("name"))][0], f"returns {r.group('name')}", "name")
        elif u.func == "<struct>":
            mm = re.match(r"^\s*\w+\s+(\w+)\s*;", head)
            if mm and mm.group(1) in variables:
                link = (variables[mm.group(1)], mm.group(1), "variable")
            else:
                link = ("states", REGIONS["states"], "region")
        if link is None and u.func and u.func in api:
            link = (api[u.func].anchor, u.func, "region")
        if link is None:
            link = ("interface", REGIONS["interface"], "region")
        set_unit(u, link)

    for k, u in enumerate(units):
        if u.kind != "comment":
            continue
        nxt = units[k + 1] if k + 1 < len(units) else None
        if nxt is not None and nxt.kind == "code" and links[nxt.first][0]:
            target, label, how = links[nxt.first]
            set_unit(u, (target, label, how if how == "region" else "comment"))
            continue
        body = " ".join(lines[u.first:u.last + 1])
        if k == first_comment and "generator:" in body:
            reg = "provenance"
        elif "Constants folded" in body:
            reg = "constants"
        elif "Number format" in body:
            reg = "number-format"
        elif u.func == "<struct>":
            reg = "states"
        elif u.func in api:
            set_unit(u, (api[u.func].anchor, u.func, "region"))
            continue
        else:
            reg = "interface"
        set_unit(u, (reg, REGIONS[reg], "region"))
        if reg == "constants":     # one line per folded constant: link it to its row
            for i in range(u.first, u.last + 1):
                cm = re.match(r"^\s*\*\s+(\S+)\s+=", lines[i])
                if cm and cm.group(1) in constants:
                    links[i] = (constants[cm.group(1)], cm.group(1), "constant")

    out = []
    for i, text in enumerate(lines):
        target, label, how = links[i] if text.strip() else ("", "", "")
        out.append(CodeLine(i + 1, text, f"c-{fslug}-L{i + 1}", target, label, how))
    return CodeFile(gf.name, fslug, out, gf.name)


def _fixed_op_groups(plan, steps: list[tuple[str, str]]) -> dict[str, str]:
    """op target -> the name of the step (or ``<state>_next`` update) it belongs to.

    The plan lowers the steps in order; each step's operations end with the one that writes the
    step's own name. Falls back to the temporaries' names (``<target>_t<k>``) if that fails."""
    names = [n for n, _ in steps]
    out: dict[str, str] = {}
    k = 0
    for op in plan.ops:
        if k >= len(names):
            break
        out[op.target] = names[k]
        if op.target == names[k]:
            k += 1
    if k == len(names) and len(out) == len(plan.ops):
        return out
    return {op.target: re.sub(r"_t\d+$", "", op.target) for op in plan.ops}


# ----------------------------------------------------------------------------- figures
def _svg(fig) -> bytes:
    buf = io.BytesIO()
    with rc_context({"svg.hashsalt": "esostc-report", "svg.fonttype": "path"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    return buf.getvalue()


def pole_data(cfg: Config, law: DiscreteLaw) -> list[PoleRow]:
    A, _ = observer_numeric(cfg)
    T = law.sample_time
    cont = sorted(np.linalg.eigvals(A), key=lambda p: (p.real, p.imag))
    disc = list(np.linalg.eigvals(np.array(law.Ad))) if law.Ad else []
    rows = []
    for i, p in enumerate(cont):
        zm = np.exp(p * T)
        z = min(disc, key=lambda q: abs(q - zm)) if disc else complex("nan")
        if disc:
            disc.remove(z)
        wn = abs(p)
        rows.append(PoleRow(f"observer pole {i + 1}", complex(p), complex(z), complex(zm), float(wn),
                            float(-p.real / wn) if wn else 1.0))
    c1 = cfg.controller.c1
    rows.append(PoleRow("sliding surface s = c1 e + e_dot", complex(-c1), complex(np.exp(-c1 * T)),
                        complex(np.exp(-c1 * T)), float(c1), 1.0))
    return rows


def pole_figure(cfg: Config, law: DiscreteLaw, poles: list[PoleRow]) -> bytes:
    fig = MplFigure(figsize=(10, 4.4), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    obs = [p for p in poles if p.what.startswith("observer")]
    sl = [p for p in poles if not p.what.startswith("observer")]
    a1.plot([p.s.real for p in obs], [p.s.imag for p in obs], "x", ms=10, mew=2, label="observer (eig A)")
    a1.plot([p.s.real for p in sl], [p.s.imag for p in sl], "o", ms=8, mfc="none", mew=2,
            label="sliding surface (-c1)")
    a1.axhline(0, color="0.6", lw=0.8)
    a1.axvline(0, color="0.6", lw=0.8)
    a1.set_xlabel("Re s (1/s)")
    a1.set_ylabel("Im s (1/s)")
    a1.set_title("continuous (s-plane)")
    a1.legend(loc="best", fontsize=8)
    a1.grid(True, alpha=0.3)
    th = np.linspace(0, 2 * np.pi, 400)
    a2.plot(np.cos(th), np.sin(th), color="0.4", lw=0.8, label="unit circle")
    lim = 1.0 - law.stability_margin
    a2.plot(lim * np.cos(th), lim * np.sin(th), "--", color="0.6", lw=0.8,
            label=f"1 - margin = {lim:g}")
    a2.plot([p.z.real for p in obs], [p.z.imag for p in obs], "x", ms=10, mew=2,
            label=f"observer (eig Ad, {law.method})")
    a2.plot([p.z_mapped.real for p in obs], [p.z_mapped.imag for p in obs], "+", ms=12, mew=1,
            label="exp(s T) of the continuous poles")
    a2.plot([p.z.real for p in sl], [p.z.imag for p in sl], "o", ms=8, mfc="none", mew=2,
            label="sliding surface exp(-c1 T)")
    a2.set_aspect("equal")
    a2.set_xlabel("Re z")
    a2.set_ylabel("Im z")
    rho = law.spectral_radius if law.spectral_radius is not None else float("nan")
    a2.set_title(f"discrete (z-plane), T = {law.sample_time:g} s, radius {rho:.6f}")
    a2.legend(loc="lower left", fontsize=7)
    a2.grid(True, alpha=0.3)
    # an inset of the cluster near z = 1, where the poles of a fast sample rate sit
    zs = [p.z for p in poles] + [p.z_mapped for p in obs]
    lo_x = min(z.real for z in zs)
    if lo_x > 0.5:
        ins = a2.inset_axes([0.56, 0.56, 0.42, 0.42])
        ins.plot(np.cos(th), np.sin(th), color="0.4", lw=0.8)
        ins.plot(lim * np.cos(th), lim * np.sin(th), "--", color="0.6", lw=0.8)
        ins.plot([p.z.real for p in obs], [p.z.imag for p in obs], "x", ms=8, mew=2)
        ins.plot([p.z_mapped.real for p in obs], [p.z_mapped.imag for p in obs], "+", ms=10, mew=1)
        ins.plot([p.z.real for p in sl], [p.z.imag for p in sl], "o", ms=7, mfc="none", mew=2)
        span = max(1.0 - lo_x, max(abs(z.imag) for z in zs), 1e-3) * 1.3
        ins.set_xlim(1.0 - span, 1.0 + 0.2 * span)
        ins.set_ylim(-span * 0.6, span * 0.6)
        ins.tick_params(labelsize=6)
        ins.grid(True, alpha=0.3)
    return _svg(fig)


def frequency_responses(cfg: Config, law: DiscreteLaw, w: np.ndarray) -> dict[str, np.ndarray]:
    """Observer responses at w (rad/s): y -> x2_hat and d* -> d_hat, continuous and discrete.

    d* -> d_hat: the plant x1'' = d* + g0 u with u = 0 gives y = d* / s^2 exactly (also at the
    sampling instants of a sinusoid), so the response is the observer's y -> d_hat times 1/(jw)^2;
    the u path cancels for the observer's exact model.
    """
    A, B = observer_numeric(cfg)
    T = law.sample_time
    n = A.shape[0]
    By = B[:, 1]
    Ad, Bd, Cd, Dd = (np.array(m, dtype=float) for m in (law.Ad, law.Bd, law.Cd, law.Dd))
    s = 1j * w
    z = np.exp(s * T)
    cont = np.array([np.linalg.solve(si * np.eye(n) - A, By) for si in s])            # (len(w), 3)
    disc = np.array([Cd @ np.linalg.solve(zi * np.eye(n) - Ad, Bd[:, 1]) + Dd[:, 1] for zi in z])
    return {"y_x2_c": cont[:, 1], "y_x2_d": disc[:, 1], "d_dhat_c": cont[:, 2] / s ** 2,
            "d_dhat_d": disc[:, 2] / s ** 2, "ideal": s}


def bode_figure(cfg: Config, law: DiscreteLaw) -> tuple[bytes, np.ndarray, dict]:
    T = law.sample_time
    nyq = np.pi / T
    w = np.logspace(0.0, np.log10(nyq), BODE_POINTS)
    H = frequency_responses(cfg, law, w)
    fig = MplFigure(figsize=(10, 6.4), layout="constrained")
    ax = fig.subplots(2, 2, sharex=True)

    def db(h):
        return 20.0 * np.log10(np.abs(h))

    def deg(h):
        return np.degrees(np.unwrap(np.angle(h)))

    for col, (key, title, ideal) in enumerate((("y_x2", "y -> x2_hat (velocity estimate)", True),
                                               ("d_dhat", "d* -> d_hat (disturbance estimate)", False))):
        hc, hd = H[f"{key}_c"], H[f"{key}_d"]
        ax[0, col].semilogx(w, db(hc), lw=1.5, label="continuous")
        ax[0, col].semilogx(w, db(hd), "--", lw=1.2, label=f"discrete ({law.method}, T = {T:g} s)")
        ax[1, col].semilogx(w, deg(hc), lw=1.5, label="continuous")
        ax[1, col].semilogx(w, deg(hd), "--", lw=1.2, label="discrete")
        if ideal:
            ax[0, col].semilogx(w, db(H["ideal"]), ":", color="0.4", lw=1.0, label="ideal derivative s")
            ax[1, col].semilogx(w, deg(H["ideal"]), ":", color="0.4", lw=1.0, label="ideal derivative s")
        ax[0, col].set_title(title)
        ax[0, col].set_ylabel("magnitude (dB)")
        ax[1, col].set_ylabel("phase (deg)")
        ax[1, col].set_xlabel("frequency (rad/s)")
        for a in ax[:, col]:
            a.axvline(nyq, color="0.5", lw=0.8, ls="-.")
            a.grid(True, which="both", alpha=0.3)
        ax[0, col].legend(loc="best", fontsize=8)
    ax[1, 0].annotate("Nyquist", (nyq, 0.02), xycoords=("data", "axes fraction"), fontsize=7, ha="right")
    return _svg(fig), w, H


# ----------------------------------------------------------------------------- numbers
def _flip_mask(names_kinds: list[tuple[str, str]], env: dict, n: int) -> np.ndarray:
    flips = np.zeros(n, dtype=bool)
    for name, kind in names_kinds:
        if kind in ("sign", "gate") and name in env:
            flips |= np.asarray(env[name][1]) * np.ones(n) >= 1.0
    return flips


def _maxes(err, flips: np.ndarray) -> tuple[float, float]:
    e = np.asarray(err, dtype=float) * np.ones(len(flips))
    smooth = e[~flips]
    return float(np.max(e)), float(np.max(smooth)) if smooth.size else float("nan")


def float32_variables(law: DiscreteLaw, cfg: Config) -> tuple[list[Variable], str]:
    n = cfg.verify.vectors
    state, inputs, m = open_loop_vectors(law, cfg, n, cfg.verify.seed)
    env, nxt = float32_bounds(law, state, inputs)
    total = n + m
    kinds = [(st.target.name, "sign" if isinstance(st.expr, sp.sign) else
              "gate" if isinstance(st.expr, model.IntegralGate) else "lin") for st in law.steps]
    flips = _flip_mask(kinds, env, total)
    sampling = state_sampling_ranges(law, cfg)
    out = []
    for i in law.inputs:
        out.append(Variable(i.name, f"var-{i.name}", "input", i.unit, "binary32", None, i.range[0], i.range[1],
                            "declared", 0.0, 0.0, description=i.description))
    for s in law.states:
        lo, hi = sampling[s.name]
        out.append(Variable(s.name, f"var-{s.name}", "state", s.unit, "binary32", None, lo, hi, "sampled",
                            0.0, 0.0, init=str(s.init), init_equation=getattr(s, "init_equation", ""),
                            description=s.description))
    for st in law.steps:
        v, e = env[st.target.name]
        v = np.asarray(v, dtype=float) * np.ones(total)
        b, bs = _maxes(e, flips)
        out.append(Variable(st.target.name, f"var-{st.target.name}", "local", "", "binary32", None,
                            float(np.nanmin(v)), float(np.nanmax(v)), "sampled", b, bs, description=st.comment))
    for st in law.updates:
        v, e = nxt[st.target.name]
        v = np.asarray(v, dtype=float) * np.ones(total)
        b, bs = _maxes(e, flips)
        out.append(Variable(f"{st.target.name}_next", f"var-{st.target.name}_next", "next state", "", "binary32",
                            None, float(np.nanmin(v)), float(np.nanmax(v)), "sampled", b, bs,
                            description=st.comment))
    note = (f"float32: first-order bound of |float32 C - float64 reference| per step (codegen.formats.float32), "
            f"largest over the {n} random + {m} edge-case verify vectors (verify allows {BOUND_FACTOR:g} times it). "
            "float32 has no proved ranges: inputs are the declared [ranges], states the sampling ranges of the "
            "verify vectors, locals the values the float64 reference takes on them.")
    return out, note


def fixed_variables(plan, cfg: Config) -> tuple[list[Variable], str]:
    law = plan.law
    n = cfg.verify.vectors
    raw_state, raw_in = fixed_vectors(plan, cfg, n, cfg.verify.seed)
    st_real = {k: np.asarray(v, dtype=float) * 2.0 ** -plan.frac[k] for k, v in raw_state.items()}
    in_real = {k: np.asarray(v, dtype=float) * 2.0 ** -plan.frac[k] for k, v in raw_in.items()}
    env = fixed.error_bound(plan, st_real, in_real)
    flips = _flip_mask([(op.target, op.kind) for op in plan.ops], env, n)
    units = {i.name: i.unit for i in law.inputs} | {s.name: s.unit for s in law.states}
    specs = {s.name: s for s in law.states}
    descr = {i.name: i.description for i in law.inputs} | {s.name: s.description for s in law.states}
    step_names = {st.target.name for st in law.steps}
    out = []
    for name in list(plan.inputs) + list(plan.states) + [op.target for op in plan.ops]:
        f = plan.frac[name]
        iv = plan.ranges[name]
        if name in plan.inputs:
            role, b, bs = "input", 0.0, 0.0
        elif name in plan.states:
            role, b, bs = "state", 0.0, 0.0
        else:
            role = ("next state" if name.endswith("_next") else "local" if name in step_names else "temporary")
            b, bs = _maxes(env[name][1], flips)
        op = next((o for o in plan.ops if o.target == name), None)
        s = specs.get(name)
        out.append(Variable(name, f"var-{name}", role, units.get(name, ""), fixed.q_name(f), 2.0 ** -f, iv.lo,
                            iv.hi, "declared" if role == "input" else "proved", b, bs,
                            init=str(s.init) if s else "", init_equation=getattr(s, "init_equation", "") if s else "",
                            description=descr.get(name, op.comment if op else "")))
    note = (f"fixed point: rigorous bound of |fixed C - float64 reference| per step from the plan "
            f"(codegen.formats.fixed.error_bound: constant rounding, half an LSB per rounding, the square root), "
            f"largest over {n} verify vectors inside the proved ranges. Ranges are proved by interval arithmetic "
            "through the lowered step (inputs: the declared [ranges], limited on entry; states: the closed-loop "
            "ranges widened, limited on entry to every step).")
    return out, note


def constant_rows(law: DiscreteLaw, plan) -> list[ConstantRow]:
    out = []
    for c in law.constants:
        f = float32.to_float32(c.value)
        out.append(ConstantRow(f"const-{slug(c.name)}", c.name, f"{c.value:.17g}", float32.literal(c.value),
                               abs(f - c.value) / abs(c.value) if c.value else 0.0, c.meaning))
    if plan is not None:
        for op in plan.ops:
            for i, t in enumerate(op.terms):
                if len(t.factors) != 1 or abs(t.coef) == 1.0:
                    continue
                shift = op.acc_frac - plan.frac[t.factors[0]]
                c_q = t.sign * t.scale() * 2.0 ** -shift       # the constant as the C's products apply it
                out.append(ConstantRow(f"const-{slug(op.target)}-{i}", f"{op.target}: {t.coef:.6g} * {t.factors[0]}",
                                       f"{t.coef:.17g}",
                                       f"{t.form} {', '.join(map(str, t.k))} (pre-shift {t.pre}; acc "
                                       f"{fixed.q_name(op.acc_frac)})",
                                       abs(c_q - t.coef) / abs(t.coef), "partial-product multipliers of the "
                                       "fixed-point sum"))
    return out


# ----------------------------------------------------------------------------- tools
def verify_info(cfg: Config) -> VerifyInfo:
    try:
        res, _ = verify_config(cfg, REPORT_KIND)
    except EsostcError as exc:
        return VerifyInfo(False, [], [], str(exc))
    return VerifyInfo(res.passed, [CheckRow(c.name, float(c.value), float(c.limit), bool(c.ok), c.note)
                                   for c in res.checks], list(res.lines))


def _deviation_table(path: Path | None = None) -> list[tuple[str, str, str, str]]:
    """The rows of misra/deviations.md (``path``: by default the shipped one)."""
    path = misra.deviations_file() if path is None else path
    rows = []
    try:
        text = path.read_text(encoding="utf-8")
    except OSError:
        return rows
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and len(cells) == 4 and cells[0] != "Rule" and not cells[0].startswith("-"):
            rows.append(tuple(cells))
    return rows


def misra_info(cfg: Config) -> MisraInfo:
    try:
        rep = misra.check(cfg)
        lines = misra.summary(rep)
    except EsostcError as exc:
        return MisraInfo(True, f"MISRA check failed: {exc}", ok=False)
    sups = misra.load_suppressions()
    table = _deviation_table()
    matched = Counter(str(s) for _, s in rep.justified)
    devs = []
    for i, s in enumerate(sups):
        rule, cat, where, why = table[i] if len(table) == len(sups) else (s.id, "", s.file, "")
        devs.append(DeviationRow(rule, cat, where, why, str(s), matched[str(s)]))
    return MisraInfo(True, "", rep.ok, lines, devs,
                     [f"{f.where()}: {f.id} {f.message}" for f in rep.unjustified], len(rep.findings),
                     len(rep.justified))


def size_rows(files: list[GeneratedFile], fmt: str) -> tuple[list[SizeRow], list[str]]:
    rows, errors = [], []
    with tempfile.TemporaryDirectory(prefix="esostc-report-sizes-") as tmp:
        for f in files:
            (Path(tmp) / f.name).write_text(f.text, encoding="utf-8", newline="\n")
        for target in SIZE_TARGETS[fmt]:
            try:
                rows += [SizeRow(target, o.source, o.text, o.data, o.bss) for o in build_sizes(Path(tmp), target)]
            except EsostcError as exc:
                errors.append(f"{target}: {exc}")
    return rows, errors


def firmware_row(cfg: Config, target: str) -> FirmwareRow:
    with tempfile.TemporaryDirectory(prefix="esostc-report-fw-") as tmp:
        res = firmware_build.build(cfg, target, Path(tmp) / "fw")
    st, sz = res.stack, res.size
    return FirmwareRow(target, BOARDS[target].board, int(sz["flash"]), int(sz["flash_size"]), int(sz["ram"]),
                       int(sz["ram_size"]), int(st["total"]), int(st["call_chain"]), int(st["exception_frame"]),
                       str(st.get("frame_note", "")), [tuple(p) for p in st["path"]])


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


def _step_rows(law: DiscreteLaw, plan) -> tuple[list[StepRow], dict, dict]:
    """One row per initial value, step and next state (fixed point: with the plan's operations), and
    what ``trace_file`` looks for: the statements as the generator prints them, and the names."""
    inputs = {i.name for i in law.inputs}
    rows: list[StepRow] = []
    statements: dict[tuple[str, str, str], tuple[str, str]] = {}
    by_name: dict[tuple[str, str], tuple[str, str]] = {}
    step_fn, init_fn = f"{law.prefix}_step", f"{law.prefix}_init"

    def row(anchor, target, role, label, comment, lhs, expr) -> StepRow:
        keys = equation_keys(label)
        return StepRow(anchor, target, role, label, [eq_anchor(k) for k in keys],
                       [(eq_anchor(k), short_label(k)) for k in keys], comment, math(lhs, "=", _rounded(expr)), "")

    for spec in law.states:      # the initial values <prefix>_init gives the states
        init = spec.init if isinstance(spec.init, sp.Basic) else sp.sympify(spec.init)
        label = getattr(spec, "init_equation", "") or "initial state"
        rw = row(f"init-{spec.name}", spec.name, "init", label, f"initial value of {spec.name}",
                 _sym(f"{spec.name}_0"), init)
        link = (rw.anchor, f"{label}: {spec.name} initial")
        if plan is None:
            rw.printed = float32.print_expr(init)
            statements[(init_fn, spec.name, _norm(rw.printed))] = link
        by_name[(init_fn, spec.name)] = link
        rows.append(rw)
    pairs = [(st, "step", st.target.name) for st in law.steps] + \
            [(st, "update", f"{st.target.name}_next") for st in law.updates]
    pr = fixed.FixedPrinter(plan, law.prefix) if plan is not None else None
    printed = float32.printed_statements(law) if plan is None else {}
    groups = _fixed_op_groups(plan, [(n, role) for _, role, n in pairs]) if plan is not None else {}
    for st, role, key in pairs:
        expr = _strip_input_limits(st.expr, inputs) if plan is not None else st.expr
        lhs = _sym(f"{st.target.name}_next") if role == "update" else st.target
        rw = row(f"step-{key}", st.target.name, role, st.equation, st.comment, lhs, expr)
        if pr is None:
            link = (rw.anchor, f"{st.equation}: {st.target.name}" + (" (next)" if role == "update" else ""))
            stmts = printed.get((role, st.target.name)) or [(st.target.name, float32.print_expr(st.expr))]
            rw.printed = "; ".join(rhs if name == st.target.name else f"{name} = {rhs}" for name, rhs in stmts)
            for name, rhs in stmts:
                statements[(step_fn, name, _norm(rhs))] = link
                by_name.setdefault((step_fn, name), link)
            by_name[(step_fn, st.target.name)] = link
        else:
            for op in plan.ops:
                if groups.get(op.target) != key:
                    continue
                rw.ops.append(OpRow(f"op-{op.target}", op.target, op.kind, pr.describe(op)))
                name = op.target[:-len("_next")] if op.is_update else op.target
                link = (f"op-{op.target}", f"{st.equation}: {op.target}")
                statements[(step_fn, name, _norm(pr.rhs(op)))] = link
                if not op.is_update or op.target == key:
                    by_name.setdefault((step_fn, name), link)
            if role == "update" and rw.ops:     # the store writes the state's name: the update's last op
                by_name[(step_fn, rw.target)] = (rw.ops[-1].anchor, f"{st.equation}: {rw.target}")
        rows.append(rw)
    return rows, statements, by_name


def _back_links(steps: list[StepRow], files: list[CodeFile], fixed_point: bool) -> list[str]:
    """Give every step (and operation) its C lines; returns the steps not traced by their expression."""
    owner: dict[str, tuple[StepRow, OpRow | None]] = {}
    for s in steps:
        owner[s.anchor] = (s, None)
        for o in s.ops:
            owner[o.anchor] = (s, o)
    hows: dict[str, set[str]] = {s.anchor: set() for s in steps}
    for f in files:
        for ln in f.lines:
            if ln.target in owner:
                s, o = owner[ln.target]
                ref = LineRef(f.name, ln.number, ln.anchor)
                s.lines.append(ref)
                if o is not None:
                    o.lines.append(ref)
                hows[s.anchor].add(ln.how)
    untraced = []
    for s in steps:
        s.traced = "expression" if "expression" in hows[s.anchor] else ("name" if "name" in hows[s.anchor] else "")
        # fixed point: the initial values are printed as raw conversions, found by the state's name
        if s.traced != "expression" and not (s.role == "init" and fixed_point and s.traced):
            untraced.append(f"{s.target} ({s.role}): " + ("found by its name only" if s.traced else "no C line"))
    return untraced


def _equation_blocks(cfg: Config, law: DiscreteLaw, steps: list[StepRow]) -> list[EquationBlock]:
    """The paper's equation groups (and any other label a step names), each with its steps and C lines."""
    forms = _continuous_forms(cfg)
    chain = _symbolic_chain() if law.kind == "eso-stc" else []
    keys: list[str] = []
    for key in list(forms) + [a[len("eq-"):] for s in steps for a in s.equation_anchors]:
        if key not in keys:
            keys.append(key)
    out = []
    for key in keys:
        mathml, notes = forms.get(key, ([], []))
        members = [s for s in steps if eq_anchor(key) in s.equation_anchors]
        block = EquationBlock(eq_anchor(key), key, GROUP_TITLES.get(key, f"eq. {short_label(key)}"
                                                                   if key[0].isdigit() else key),
                              mathml, notes,
                              [math(st.target, "=", st.expr) for st in chain if key in equation_keys(st.equation)],
                              [s.anchor for s in members],
                              [s.target + {"update": " (next)", "init": " (initial)"}.get(s.role, "")
                               for s in members])
        seen: set[str] = set()
        for ref in (ref for s in members for ref in s.lines):
            if ref.anchor not in seen:
                seen.add(ref.anchor)
                block.lines.append(ref)
        out.append(block)
    return out


def _figures(cfg: Config, law: DiscreteLaw, poles: list[PoleRow]) -> list[Figure]:
    bode, _, _ = bode_figure(cfg, law)
    poles_svg, bode_svg = FIGURE_NAMES
    return [Figure(poles_svg, "Pole map",
                   "Observer poles (eig A; eig Ad of the emitted discrete observer, with exp(s T) of the "
                   "continuous poles for comparison) and the sliding-surface pole -c1 (exp(-c1 T)).",
                   pole_figure(cfg, law, poles)),
            Figure(bode_svg, "Observer frequency responses",
                   "Bode magnitude and phase of the observer from the measured position y to the velocity "
                   "estimate x2_hat, and from the lumped disturbance d* (through the plant x1'' = d* + g0 u, "
                   "u = 0) to the disturbance estimate d_hat; continuous law and the emitted discrete law, up "
                   "to the Nyquist frequency pi/T.", bode)]


def _matrices(cfg: Config, law: DiscreteLaw) -> tuple[list[MatrixBlock], list[MatrixBlock]]:
    A, B = observer_numeric(cfg)
    cont = [_matrix_block("A", "continuous observer (eq. 6-8), x_hat' = A x_hat + B [u, y]", A),
            _matrix_block("B", "input matrix, columns u, y", B)]
    if not law.Ad:
        return cont, []
    return cont, [_matrix_block("A_d", "xi[k+1] = Ad xi[k] + Bd w[k]", law.Ad),
                  _matrix_block("B_d", "columns u, y", law.Bd),
                  _matrix_block("C_d", "estimates = Cd xi[k] + Dd w[k]", law.Cd),
                  _matrix_block("D_d", "columns u, y (the u column is always 0)", law.Dd)]


def gather(cfg: Config, *, run_misra: bool = True, run_firmware: bool = True,
           progress: Callable[[str], None] | None = None) -> CodegenReport:
    """Everything the report shows, for the ESO-STC of ``cfg``; ``progress`` gets one line per stage."""
    clock = _Clock(progress)
    fmt = number_format(cfg)
    clock.stage("discretise and render", f"{fmt}, {REPORT_KIND}")
    r = rendered_for(cfg, REPORT_KIND)
    law, plan = r.law, r.plan

    clock.stage("traceability and error bounds")
    steps, statements, by_name = _step_rows(law, plan)
    variables, bound_note = float32_variables(law, cfg) if plan is None else fixed_variables(plan, cfg)
    constants = constant_rows(law, plan)
    api: dict[str, ApiEntry] = {}
    files = [trace_file(gf, law.prefix, statements, by_name, {v.name: v.anchor for v in variables},
                        {c.name: c.anchor for c in constants}, api) for gf in r.files]
    untraced = _back_links(steps, files, plan is not None)
    equations = _equation_blocks(cfg, law, steps)

    clock.stage("figures", "pole map, frequency responses")
    poles = pole_data(cfg, law)
    figures = _figures(cfg, law, poles)
    cont, disc = _matrices(cfg, law)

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
        firmware_errors=fw_errors, bound_note=bound_note, untraced=untraced, stages=clock.stages)


# ----------------------------------------------------------------------------- HTML and output
def environment() -> jinja2.Environment:
    loader = jinja2.FunctionLoader(
        lambda name: resources.files("codegen.templates").joinpath(name).read_text(encoding="utf-8"))
    env = jinja2.Environment(loader=loader, autoescape=True, trim_blocks=True, lstrip_blocks=True,
                             undefined=jinja2.StrictUndefined)
    env.filters["g"] = lambda x, n=6: "" if x is None else f"{x:.{n}g}"
    env.filters["e"] = lambda x, n=3: "" if x is None else f"{x:.{n}e}"
    env.filters["cplx"] = _cplx
    env.filters["mathml"] = Markup
    env.filters["md"] = _inline_md
    return env


def _inline_md(text: str) -> Markup:
    """Escaped text with the markdown `code` spans of misra/deviations.md as <code>."""
    parts = html.escape(text).split("`")
    return Markup("".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts)))


def _cplx(z: complex, n: int = 6) -> str:
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return f"{z.real:.{n}g}"
    return f"{z.real:.{n}g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.{n}g}j"


def render_html(rep: CodegenReport) -> str:
    return environment().get_template("report.html.j2").render(r=rep, regions=REGIONS)


def report_files(rep: CodegenReport) -> dict[str, bytes]:
    """The files of the report folder (``codegen.output`` adds its manifest)."""
    out = {INDEX: render_html(rep).encode("utf-8")}
    for fig in rep.figures:
        out[fig.file] = fig.data
    for f in rep.files:
        out[f.download] = ("\n".join(ln.text for ln in f.lines) + "\n").encode("utf-8")
    return out


FIGURE_NAMES = ("poles.svg", "bode.svg")     # the figures of every report (``_figures``)


def report_names(cfg: Config) -> tuple[str, ...]:
    """Every file of the report folder of ``cfg``, known before any work: index.html, the figures
    and the downloads of the controller's files (``<prefix>.h``, ``<prefix>.c``)."""
    prefix = controller_prefix(cfg, REPORT_KIND)
    return (INDEX, *FIGURE_NAMES, f"{prefix}.h", f"{prefix}.c")


def check_report_dir(out: Path, force: bool = False, cfg: Config | None = None) -> None:
    """Refuse a file, a symlink, or a non-empty folder that is not an unedited previous report (its
    manifest lists every file with its sha256), unless ``force``; checked before any work. With
    ``cfg`` (and ``force``), a file of the user's where the report writes one of ``report_names``
    is refused now too, not at the swap after the report's stages."""
    output.check_dir(Path(out), report_owner, force=force, option="--out",
                     names=report_names(cfg) if cfg is not None else ())


def write_report(rep: CodegenReport, out: Path, force: bool = False) -> list[str]:
    """Write the report folder (``codegen.output``: staged beside it, swapped in atomically, the
    ownership check repeated at the swap); returns the file names."""
    files = report_files(rep)
    output.write_dir(Path(out), sorted(files.items()), report_owner, force=force, option="--out",
                     manifest=MANIFEST_KIND, purpose="codegen report")
    return sorted(files)
