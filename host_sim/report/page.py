"""The report as a folder: ``index.html`` rendered with ``templates/report.html.j2``, the figures and the
downloads of the generated files, written through ``codegen.output`` (atomically, replacing only a
previous report: its manifest lists every file with its hash)."""
from __future__ import annotations

import html
from importlib import resources
from pathlib import Path

import jinja2
from markupsafe import Markup

from codegen import output
from codegen.config import Config
from codegen.pipeline import controller_prefix

from .figures import FIGURE_NAMES
from .identification import FIGURE_NAME as IDENTIFICATION_FIGURE
from .records import REPORT_KIND, CodegenReport
from .tracing import REGIONS

MANIFEST_KIND = "codegen-report"    # codegen.output: the kind in the folder's .esostc-manifest.json


report_owner = output.manifest_owner(MANIFEST_KIND)


INDEX = "index.html"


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
    if rep.identification is not None and rep.identification.figure is not None:
        out[rep.identification.figure.file] = rep.identification.figure.data
    for f in rep.files:
        out[f.download] = ("\n".join(ln.text for ln in f.lines) + "\n").encode("utf-8")
    return out


def report_names(cfg: Config) -> tuple[str, ...]:
    """Every file of the report folder of ``cfg``, known before any work: index.html, the figures
    (the identification's too, for a config with an [identification] record, though it is not drawn
    when its logs are gone) and the downloads of the controller's files (``<prefix>.h``, ``<prefix>.c``)."""
    prefix = controller_prefix(cfg, REPORT_KIND)
    identified = (IDENTIFICATION_FIGURE,) if cfg.identification is not None else ()
    return (INDEX, *FIGURE_NAMES, *identified, f"{prefix}.h", f"{prefix}.c")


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
