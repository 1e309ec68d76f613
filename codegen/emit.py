"""C emission: DiscreteLaw + number format -> rendered files, written atomically.

Every emitted file starts with a provenance block (generator, config hash, and a hash of
the file's own content below the block).  The content hash is how a later run knows that
a folder holds esostc's untouched output and may be replaced; any other file, or an edited
one, makes the write refuse and name that file.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import jinja2

from . import printer
from .discretize import DiscreteLaw
from .formats import float32


class OutputError(Exception):
    """The output location cannot be (over)written safely."""

    def __init__(self, field_name: str, reason: str):
        super().__init__(f"{field_name}: {reason}")
        self.field = field_name
        self.reason = reason


def _environment() -> jinja2.Environment:
    loader = jinja2.FunctionLoader(
        lambda name: resources.files("codegen.templates").joinpath(name).read_text(encoding="utf-8"))
    return jinja2.Environment(loader=loader, trim_blocks=True, lstrip_blocks=True,
                              keep_trailing_newline=True, undefined=jinja2.StrictUndefined,
                              autoescape=False)


def _content_hash(body: str) -> str:
    return hashlib.sha256(body.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class GeneratedFile:
    name: str
    text: str


def render_controller(law: DiscreteLaw) -> tuple[GeneratedFile, GeneratedFile]:
    """The header and source of one controller, as text."""
    env = _environment()
    lit = float32.literal
    header = f"{law.prefix}.h"
    used = {sym.name for st in law.steps + law.updates for sym in st.expr.free_symbols}
    ctx = {
        "prefix": law.prefix,
        "PREFIX": law.prefix.upper(),
        "guard": f"{law.prefix.upper()}_H",
        "header": header,
        "c_type": float32.C_TYPE,
        "sample_time": lit(law.sample_time),
        "sample_time_text": f"{law.sample_time:g}",
        "u_min": lit(law.u_min),
        "u_max": lit(law.u_max),
        "states": [{"name": s.name, "unit": s.unit, "description": s.description,
                    "init": "y0" if s.init == "y0" else lit(0.0)} for s in law.states],
        "constants": [{"name": c.name, "exact": f"{c.value:.17g}", "literal": lit(c.value),
                       "meaning": c.meaning} for c in law.constants],
        "steps": [_block(st) for st in law.steps],
        "updates": [_block(st) for st in law.updates],
        "output": str(law.output),
        "summary": law.summary,
        "unused_inputs": [i.name for i in law.inputs if i.name not in used],
    }
    method_note = law.method_note
    files = []
    for name, template, title in ((header, "controller.h.j2", f"{law.title}: interface"),
                                  (f"{law.prefix}.c", "controller.c.j2", f"{law.title}: step")):
        body = env.get_template(template).render(ctx)
        prov = env.get_template("provenance.j2").render(
            filename=name, title=title, generator=law.generator, config_hash=law.config_hash,
            content_hash=_content_hash(body), number_format=float32.NAME, method_note=method_note)
        files.append(GeneratedFile(name, prov + "\n" + body))
    return files[0], files[1]


def _block(step) -> dict:
    return {"target": str(step.target), "rhs": printer.print_step(step), "equation": step.equation,
            "comment": step.comment}


_PROV_RE = re.compile(r"\A/\*\n \* (?P<name>\S+) -- .*?\n \* generator: .*?"
                      r"\n \* content hash:  sha256:(?P<hash>[0-9a-f]{64})\n.*?\*/\n\n", re.S)


def is_pristine_generated(path: Path) -> bool:
    """True when ``path`` is a file esostc wrote and nobody has edited since."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    m = _PROV_RE.match(text)
    return bool(m) and m.group("name") == path.name and _content_hash(text[m.end():]) == m.group("hash")


def _why_not_generated(path: Path) -> str:
    if not path.is_file():
        return "is not an esostc-generated file"
    head = path.read_bytes()[:4096].decode("utf-8", errors="replace")
    if _PROV_RE.match(head) or "Generated code: do not edit" in head:
        return "was edited since esostc generated it"
    return "is not an esostc-generated file"


def check_output_dir(out: Path) -> None:
    """Refuse an output location that is a file, or a folder holding anything but esostc's output."""
    if out.exists() and not out.is_dir():
        raise OutputError("--out", f"{out} exists and is not a directory")
    if out.is_dir():
        for entry in sorted(out.iterdir()):
            if not is_pristine_generated(entry):
                raise OutputError("--out", f"{entry} {_why_not_generated(entry)}; refusing to replace {out}")
    parent = out.parent if out.parent != Path("") else Path(".")
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise OutputError("--out", f"{probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError("--out", f"{probe} is not writable")


def write_output(files: list[GeneratedFile], out: Path) -> None:
    """Write ``files`` into ``out`` atomically: all of them appear, or nothing changes."""
    out = Path(out)
    check_output_dir(out)
    try:
        _swap_in(files, out)
    except OSError as exc:
        raise OutputError("--out", f"cannot write {out}: {exc.strerror or exc}") from None


def _swap_in(files: list[GeneratedFile], out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.esostc-", dir=out.parent))
    try:
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o777 & ~mask)   # mkdtemp makes 0700; the result should look like mkdir's
        for f in files:
            (tmp / f.name).write_text(f.text, encoding="utf-8", newline="\n")
        if out.exists():
            old = out.with_name(f".{out.name}.esostc-old")
            if old.exists():
                shutil.rmtree(old)
            os.replace(out, old)
            os.replace(tmp, out)
            shutil.rmtree(old)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
