"""C emission: DiscreteLaw + number format -> rendered files, written atomically.

Every emitted file starts with a provenance block (generator, config hash, and a hash of
the whole file, the provenance comment included, only the hash line itself left out).  The
content hash is how a later run knows that a folder holds esostc's untouched output and may be
replaced; any other file, or an edited one, makes the write refuse and name that file.  The
folder is written by ``codegen.output`` (the one output writer).
"""
from __future__ import annotations

import hashlib
import re
from collections.abc import Iterable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import jinja2

from . import output
from .discretize import DiscreteLaw

if TYPE_CHECKING:
    # the interface only: emit renders the format object it is given and imports no format
    from .formats.base import NumberFormat


def environment() -> jinja2.Environment:
    loader = jinja2.FunctionLoader(
        lambda name: resources.files("codegen.templates").joinpath(name).read_text(encoding="utf-8"))
    return jinja2.Environment(loader=loader, trim_blocks=True, lstrip_blocks=True,
                              keep_trailing_newline=True, undefined=jinja2.StrictUndefined,
                              autoescape=False)


HASH_PLACEHOLDER = "0" * 64      # rendered into the provenance block, then replaced by ``seal``
# the content-hash line of a C comment (" * ...") or of a "#" comment (CMakeLists.txt)
_HASH_LINE_RE = re.compile(r"^(?: \*|#) content hash:  sha256:([0-9a-f]{64})\n", re.M)


def _content_hash(text: str) -> str:
    """sha256 of a whole generated file (provenance comment included) without its content-hash line."""
    m = _HASH_LINE_RE.search(text)
    if m:
        text = text[:m.start()] + text[m.end():]
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def seal(text: str) -> str:
    """``text`` (provenance block first) with its content-hash line set to ``_content_hash(text)``."""
    m = _HASH_LINE_RE.search(text)
    if not m:
        raise ValueError("seal: the text has no content-hash line")
    return text[:m.start(1)] + _content_hash(text) + text[m.end(1):]


@dataclass(frozen=True)
class GeneratedFile:
    name: str
    text: str


def render_controller(fmt: NumberFormat, law: DiscreteLaw, plan=None) -> tuple[GeneratedFile, GeneratedFile]:
    """The header and source of one controller in number format ``fmt``, as text (``plan``: what
    ``fmt.lower`` returned with ``law``)."""
    env = environment()
    # what the headers state as macros (the provenance block states it in prose)
    ctx = {**fmt.context(law, plan), "number_format": fmt.name, "config_hash": law.config_hash,
           "generator_version": law.generator.rsplit(" ", 1)[-1]}
    return _with_provenance(env, law, ctx, law.method_note + fmt.method_note, fmt.name,
                            ((fmt.templates.header, f"{law.title}: interface"),
                             (fmt.templates.source, f"{law.title}: step")))


def hash_comment(c_comment: str) -> str:
    """A provenance block (``provenance.j2``, a C comment) as ``#`` comment lines, for files such
    as CMakeLists.txt: the same lines, so ``seal`` and ``is_pristine_generated`` read both."""
    lines = c_comment.rstrip("\n").split("\n")
    assert lines[0] == "/*" and lines[-1] == " */", "a provenance block is one C comment"
    return "".join("#" + line[2:] + "\n" if line.startswith(" * ") else "#\n" for line in lines[1:-1])


CMAKE_LISTS = "CMakeLists.txt"


def render_cmake(laws, number_format: str, tests: frozenset[str] | set[str] = frozenset(),
                 generator: str | None = None) -> GeneratedFile:
    """``CMakeLists.txt`` of a generated folder: one static library per controller of ``laws``
    (``DiscreteLaw``s, in that order), named after its prefix, this folder its PUBLIC include
    directory; a ``<prefix>_test`` executable for each prefix in ``tests`` (its cmocka file
    ``<prefix>_test.c``, built when cmocka is found on a host build). Provenance as a ``#``
    comment; the config hash is that of the one controller, or the sha256 of every controller's
    ``kind:hash`` lines."""
    laws = list(laws)
    env = environment()
    controllers = [{"prefix": law.prefix, "title": law.title, "test": law.prefix in tests,
                    "libm": number_format == "float32"} for law in laws]
    body = env.get_template("CMakeLists.txt.j2").render(controllers=controllers, tests=bool(tests),
                                                         project=f"{laws[0].prefix}_generated")
    digest = laws[0].config_hash if len(laws) == 1 else hashlib.sha256(
        "".join(f"{law.kind}:{law.config_hash}\n" for law in laws).encode()).hexdigest()
    prov = env.get_template("provenance.j2").render(
        filename=CMAKE_LISTS, title="CMake library target" + ("s" if len(laws) > 1 else "") + " of "
        + ", ".join(law.prefix for law in laws), generator=generator or laws[0].generator, config_hash=digest,
        content_hash=HASH_PLACEHOLDER, number_format=number_format,
        method_note="one static library per controller, named after its prefix")
    return GeneratedFile(CMAKE_LISTS, seal(hash_comment(prov) + body))


def sealed_file(env: jinja2.Environment, name: str, title: str, law: DiscreteLaw, number_format: str,
                method_note: str, body: str) -> GeneratedFile:
    """The C file ``name``: ``body`` under the provenance block of ``law`` (``provenance.j2``),
    sealed with its content hash."""
    prov = env.get_template("provenance.j2").render(
        filename=name, title=title, generator=law.generator, config_hash=law.config_hash,
        content_hash=HASH_PLACEHOLDER, number_format=number_format, method_note=method_note)
    return GeneratedFile(name, seal(prov + "\n" + body))


def _with_provenance(env, law, ctx, method_note, number_format, templates):
    header, source = (sealed_file(env, name, title, law, number_format, method_note,
                                  env.get_template(template).render(ctx))
                      for (template, title), name in zip(templates, (f"{law.prefix}.h", f"{law.prefix}.c")))
    return header, source


_PROV_RE = re.compile(r"\A/\*\n \* (?P<name>\S+) -- .*?\n \* generator: .*?"
                      r"\n \* content hash:  sha256:(?P<hash>[0-9a-f]{64})\n.*?\*/\n\n"
                      r"|\A# (?P<hname>\S+) -- [^\n]*\n(?:#[^\n]*\n)*?# generator: [^\n]*"
                      r"\n(?:#[^\n]*\n)*?# content hash:  sha256:(?P<hhash>[0-9a-f]{64})\n(?:#[^\n]*\n)*\n", re.S)


def is_pristine_generated(path: Path) -> bool:
    """True when ``path`` is a file esostc wrote and nobody has edited since (not one byte of it,
    the provenance comment included)."""
    try:
        if path.is_symlink():
            return False
        text = path.read_bytes().decode("utf-8")     # bytes: no newline translation
    except (OSError, UnicodeDecodeError):
        return False
    m = _PROV_RE.match(text)
    if m is None:
        return False
    name, digest = (m.group("name"), m.group("hash")) if m.group("name") else (m.group("hname"), m.group("hhash"))
    return name == path.name and _content_hash(text) == digest


def _why_not_generated(path: Path) -> str:
    if path.is_symlink():
        return "is a symbolic link, not an esostc-generated file"
    if not path.is_file():
        return "is not an esostc-generated file"
    head = path.read_bytes()[:4096].decode("utf-8", errors="replace")
    if _PROV_RE.match(head) or "Generated code: do not edit" in head:
        return "was edited since esostc generated it"
    return "is not an esostc-generated file"


def _generated_check(folder: Path) -> str | None:
    for entry in sorted(folder.iterdir()):
        if not is_pristine_generated(entry):
            return f"{entry} {_why_not_generated(entry)}"
    return None


def _generated_claims(folder: Path) -> set[str]:
    """The files of ``folder`` esostc generated, edited or not: a regular file whose provenance
    comment names it (what ``--force`` may replace; every other entry is the user's)."""
    claimed = set()
    for entry in sorted(folder.iterdir()):
        try:
            if entry.is_symlink() or not entry.is_file():
                continue
            with open(entry, "rb") as fh:
                head = fh.read(4096).decode("utf-8", errors="replace")
        except OSError:
            continue
        m = _PROV_RE.match(head)
        if m is not None and (m.group("name") or m.group("hname")) == entry.name:
            claimed.add(entry.name)
    return claimed


# The ownership check of a generated C folder (``codegen.output.Owner``): None when every entry is
# a pristine esostc-generated file, else the reason naming the first that is not; it claims the
# generated files, edited or not.
generated_owner = output.Owner(_generated_check, _generated_claims)


def check_output_dir(out: Path, force: bool = False, force_flag: str | None = None,
                     names: Iterable[str] = ()) -> None:
    """Refuse an output location that is a file or a symlink, or a folder holding anything but
    esostc's unedited output (unless ``force``), before any work; ``names`` (the files the folder
    will hold, ``pipeline.output_names``): with ``force``, one in the place of a file of the user's
    is refused now, not at the swap after the rendering."""
    output.check_dir(out, generated_owner, force=force, option="--out", force_flag=force_flag, names=names)


def write_output(files: list[GeneratedFile], out: Path, force: bool = False,
                 force_flag: str | None = None) -> None:
    """Write ``files`` as the folder ``out`` atomically (``codegen.output``): all of them appear,
    or nothing changes; an existing ``out`` is replaced only if it holds esostc's unedited output."""
    output.write_dir(out, [(f.name, f.text) for f in files], generated_owner, force=force, option="--out",
                     purpose="generate", force_flag=force_flag)
