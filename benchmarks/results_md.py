"""The sections of benchmarks/RESULTS.md: each benchmark script owns one, between its markers.

A section is the text from ``<!-- NAME:begin -->`` to ``<!-- NAME:end -->``. A script rewrites
only its own (``write_section``) and keeps everything else of the file as it was: the other
scripts' sections and any text outside the markers. Sections: ``run`` (benchmarks/run.py: the
step cost against the alternatives, the goals, the host figures; the file's head), ``cycle-model``
(host_sim.cycles' documentation, written by run.py and fixed_cost.py), ``fixed-cost``
(fixed_cost.py), ``robust-speed`` (robust_speed.py), ``tune-goal`` (tune_goal.py), ``identify-goal``
(identify_goal.py).
"""
from __future__ import annotations

import re
from pathlib import Path

from host_sim.emulation import cycles

_ANY_BEGIN = re.compile(r"<!-- [a-z0-9-]+:begin -->")

# each section and the scripts of benchmarks/ that write it (in the file's order); README.md and
# docs/*.md quote them as results:NAME (scripts/readme_outputs.py)
WRITERS: dict[str, tuple[str, ...]] = {
    "run": ("run.py",),
    "cycle-model": ("run.py", "fixed_cost.py"),
    "fixed-cost": ("fixed_cost.py",),
    "robust-speed": ("robust_speed.py",),
    "tune-goal": ("tune_goal.py",),
    "identify-goal": ("identify_goal.py",),
    "worst-case": ("worst_case_goal.py",),
    "envelope-goal": ("envelope_goal.py",),
}


def markers(name: str) -> tuple[str, str]:
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def section(name: str, body: str) -> str:
    """``body`` between the markers of ``name`` (the markers on their own lines)."""
    begin, end = markers(name)
    return f"{begin}\n{body.strip(chr(10))}\n{end}"


def replace_section(text: str, name: str, body: str, first: bool = False, after: str | None = None) -> str:
    """``text`` with the section ``name`` replaced by ``body``; everything else unchanged.

    Without the section, it goes right after the section ``after`` (when there is one), else at
    the end; or with ``first`` at the head of the file in place of what precedes the first marked
    section (the layout before the markers existed: run.py's unmarked text came first, the other
    sections after it).
    """
    begin, end = markers(name)
    new = section(name, body)
    if begin in text and end in text[text.index(begin):]:
        i = text.index(begin)
        j = text.index(end, i) + len(end)
        return text[:i] + new + text[j:]
    if after is not None and read_section(text, after) is not None:
        a_begin, a_end = markers(after)
        j = text.index(a_end, text.index(a_begin)) + len(a_end)
        return text[:j] + "\n\n" + new + text[j:]
    if first:
        m = _ANY_BEGIN.search(text)
        rest = text[m.start():] if m else ""
        return new + "\n\n" + rest if rest else new + "\n"
    return (text.rstrip("\n") + "\n\n" if text.strip() else "") + new + "\n"


def write_section(path: Path, name: str, body: str, first: bool = False, after: str | None = None) -> None:
    """Replace the section ``name`` of the file ``path`` (created when missing) by ``body``
    (``first``, ``after``: where a missing section goes, as ``replace_section``)."""
    path = Path(path)
    old = path.read_text(encoding="utf-8") if path.is_file() else ""
    path.write_text(replace_section(old, name, body, first, after), encoding="utf-8")


def read_section(text: str, name: str) -> str | None:
    """The body of the section ``name`` of ``text`` (None when absent)."""
    begin, end = markers(name)
    if begin not in text or end not in text[text.index(begin):]:
        return None
    i = text.index(begin) + len(begin)
    return text[i:text.index(end, i)].strip("\n")


def cycle_model_section() -> str:
    """The "Cycle model" section: host_sim.cycles' module docstring as Markdown."""
    return "\n".join(["## Cycle model", "", "Estimated cycles (host_sim/emulation/cycles.py, its module docstring):",
                      "", *cycles.documentation()])
