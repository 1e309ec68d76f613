"""Regenerate (or check) the outputs, tables and figures quoted in README.md and docs/*.md.

A quoted passage is tied to the script or command that produces it by a marker line before it:

    <!-- output: verify-paper -->          a fenced block: what a source prints (the lines it keeps)
    ```
    ...
    ```
    <!-- table: reproduce-report 3 -->     a Markdown table: the source's 3rd table, row for row
    <!-- figures: results:run -->          a paragraph: every number in it occurs in the source

A source is a command run in-process through ``esostc.cli.main`` or a benchmark script run in a
subprocess (``SOURCES``; its output is stdout, or a file it writes), or ``results:NAME``, the
section NAME of benchmarks/RESULTS.md (benchmarks/results_md.py). ``volatile`` lines (timings)
are compared with their numbers masked, so their shape is checked and not their value.

    python3 scripts/readme_outputs.py            # rewrite every output block and table
    python3 scripts/readme_outputs.py --check    # exit 1 and show what disagrees

``tests/commands/test_readme.py`` runs the check (the slow sources in its slow test).
"""
from __future__ import annotations

import argparse
import contextlib
import difflib
import io
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "RESULTS.md"
PAPER = "examples/paper.toml"
OUTPUT = re.compile(r"^<!-- output: (?P<name>[\w-]+) -->\n```(?P<lang>\w*)\n(?P<body>.*?)```\n", re.M | re.S)
TABLE = re.compile(r"^<!-- table: (?P<name>[\w:-]+) (?P<index>\d+) -->\n(?P<body>(?:\|.*\n)+)", re.M)
FIGURES = re.compile(r"^<!-- figures: (?P<name>[\w:-]+) -->\n(?P<body>(?:.+\n)+)", re.M)
NUMBER = re.compile(r"(?<![A-Za-z_\d.])\d+(?:,\d{3})*(?:\.\d+)?(?:e[+-]?\d+)?")


@dataclass(frozen=True)
class Source:
    argv: tuple[str, ...]            # esostc arguments, or a benchmarks/*.py script and its arguments
    keep: str = r""                 # regex of the output lines an output block quotes ("" = all)
    volatile: str = r"$^"           # regex of lines that vary between runs (timings): numbers masked
    slow: bool = False              # qemu / cross builds / studies: only the full check runs it
    file: str = ""                  # the output is this file ({tmp}/...) instead of stdout
    check_argv: tuple[str, ...] = ()  # what --check runs instead, when every line is volatile (shape only)
    prepare: Callable[[Path], None] | None = None   # writes the inputs into {tmp}, the command's current folder


SOURCES = {
    "verify-paper": Source(("verify", "--config", PAPER), keep=r"^(?!verify )"),
    "verify-fixed": Source(("verify", "--config", PAPER, "--target", "cortex-m0plus", "--emulate-vectors", "200"),
                           keep=r"^  (per-step error bound of u|Error_a  fixed|instructions per step|object size)"),
    "firmware-m4f": Source(("firmware", "--config", PAPER, "--target", "cortex-m4f", "--out", "{tmp}/fw", "--quiet"),
                           keep=r"^(flash|RAM|worst-case stack)", slow=True),
    "firmware-m0": Source(("firmware", "--config", PAPER, "--target", "cortex-m0plus", "--out", "{tmp}/fw",
                           "--quiet"), keep=r"^(flash|RAM|worst-case stack)", slow=True),
    "pil-m4f": Source(("pil", "--config", PAPER, "--quiet"), keep=r"^(pil:|host sim|PIL  |commands:)",
                      volatile=r"^pil:", slow=True),
    "pil-m0": Source(("pil", "--config", PAPER, "--target", "cortex-m0plus", "--quiet"), keep=r"^(pil:|commands:)",
                     volatile=r"^pil:", slow=True),
    "reproduce-report": Source(("reproduce", "--config", PAPER, "--out", "{tmp}/r", "--quiet"), slow=True,
                               file="{tmp}/r/report.md"),
    "robust-paper": Source(("robust", "--config", PAPER, "--controller", "eso-stc", "--samples", "64", "--seed", "0",
                            "--out", "{tmp}/rb", "--quiet"), slow=True, file="{tmp}/rb/summary.md"),
    "design-w200": Source(("design", "--w-o", "200", "--out", "{tmp}/d.toml", "--quiet"),
                          keep=r"^(  Error_a|warning)", slow=True),
    "header-float32": Source(("generate", "--config", PAPER, "--out", "{tmp}/g"), file="{tmp}/g/esostc.h",
                             keep=r"^( \* (generator|number format|method):"
                                  r"|#define ESOSTC_\w+ |(void|float|bool) esostc_)"),
    "header-fixed": Source(("generate", "--config", PAPER, "--target", "cortex-m0plus", "--out", "{tmp}/g"),
                           file="{tmp}/g/esostc.h",   # the step's parameters: one a line
                           keep=r"^(#define ESOSTC_\w+ |(void|int32_t|bool) esostc_| +int32_t \w+(,|\);))"),
    "step-cost": Source(("benchmarks/step_cost.py",), slow=True),
    "startup": Source(("benchmarks/startup.py", "--runs", "10"), volatile=r".", slow=True,
                      check_argv=("benchmarks/startup.py", "--runs", "1")),
    "identify-valve": Source(("identify", "--config", str(ROOT / PAPER), "--log", "cl.csv", "--out", "id.toml",
                              "--quiet"), volatile=r"^identify:", prepare=lambda tmp: _valve_log(tmp)),
    "experiment-valve": Source(("experiment", "--config", "valve.toml", "--out", "exp", "--kind", "prbs", "--quiet"),
                               prepare=lambda tmp: _valve_config(tmp)),
    # README's bench loop: identify on the log of the experiment the firmware played in qemu
    "loop-identify": Source(("identify", "--config", "valve.toml", "--log", "bench.csv", "--out", "id.toml",
                             "--quiet"), keep=r"^(delay|fit )", slow=True,
                            prepare=lambda tmp: _loop_log(tmp)),
}

# docs/identification.md's example: the paper's muscle behind a 15 ms, 1.5 ms valve with 4 um noise
VALVE_LINES = (("valve_tau = 0.0 ", "valve_tau = 0.015 "), ("delay = 0.0 ", "delay = 0.0015 "),
               ("sensor_noise = 0.0 ", "sensor_noise = 4e-06 "))


def _main(argv: list[str]) -> tuple[int, str, str]:
    """``esostc ARGV`` in-process: its exit status, stdout and stderr."""
    from esostc.cli import main  # noqa: PLC0415  (the tool is imported only when a source is run)
    buf, errbuf = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(errbuf):
        rc = main(argv)
    return rc, buf.getvalue(), errbuf.getvalue()


def _valve_config(tmp: Path) -> None:
    """valve.toml: examples/paper.toml with VALVE_LINES."""
    text = (ROOT / PAPER).read_text(encoding="utf-8")
    for old, new in VALVE_LINES:
        assert old in text, old
        text = text.replace(old, new, 1)
    (tmp / "valve.toml").write_text(text, encoding="utf-8")


def _valve_log(tmp: Path) -> None:
    """valve.toml and cl.csv, its 20 s closed-loop simulate --log."""
    _valve_config(tmp)
    rc, _, err = _main(["simulate", "--config", "valve.toml", "--duration", "20", "--log", "cl.csv", "--quiet"])
    if rc != 0:
        raise SystemExit(f"readme_outputs: simulate --log of valve.toml exited with {rc}: {err}")


def _loop_experiment(tmp: Path) -> None:
    """valve.toml and exp/, its prbs experiment."""
    _valve_config(tmp)
    rc, _, err = _main(["experiment", "--config", "valve.toml", "--out", "exp", "--kind", "prbs", "--quiet"])
    if rc != 0:
        raise SystemExit(f"readme_outputs: experiment of valve.toml exited with {rc}: {err}")


def _loop_log(tmp: Path) -> None:
    """valve.toml, exp/ and bench.csv, the PIL firmware's log of the experiment."""
    _loop_experiment(tmp)
    rc, _, err = _main(["pil", "--config", "valve.toml", "--experiment", "exp/experiment.csv", "--log", "bench.csv",
                        "--quiet"])
    if rc != 0:
        raise SystemExit(f"readme_outputs: pil --experiment of valve.toml exited with {rc}: {err}")


def docs() -> list[Path]:
    """The pages whose quotes are checked: README.md and docs/*.md."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _run(source: Source, checking: bool = False) -> str:
    """Everything the source produces (stdout, or the file it writes); ``checking``: its check_argv."""
    with tempfile.TemporaryDirectory(prefix="esostc-readme-") as tmp:
        argv = [a.replace("{tmp}", tmp) for a in (source.check_argv if checking and source.check_argv
                                                   else source.argv)]
        if argv[0].endswith(".py"):
            r = subprocess.run([sys.executable, *argv], cwd=ROOT, capture_output=True, text=True, check=False)
            rc, out, err = r.returncode, r.stdout, r.stderr
        elif source.prepare is not None:
            with contextlib.chdir(tmp):    # the inputs and the outputs by the relative names the page shows
                source.prepare(Path(tmp))
                rc, out, err = _main(argv)
        else:
            rc, out, err = _main(argv)
        if rc != 0:
            tail = "\n".join(err.splitlines()[-5:])
            raise SystemExit(f"readme_outputs: {' '.join(source.argv)} exited with {rc}:\n{tail}")
        if source.file:
            out = Path(source.file.replace("{tmp}", tmp)).read_text(encoding="utf-8")
    return out


class Outputs:
    """Each source's text, produced once per check or rewrite."""

    def __init__(self, checking: bool = False) -> None:
        self._text: dict[str, str] = {}
        self._checking = checking

    def text(self, name: str) -> str:
        if name not in self._text:
            if name.startswith("results:"):
                import results_md  # noqa: PLC0415  (benchmarks/ is put on the path by main or the test)
                section = results_md.read_section(RESULTS.read_text(encoding="utf-8"), name.split(":", 1)[1])
                if section is None:
                    raise SystemExit(f"readme_outputs: benchmarks/RESULTS.md has no section {name}")
                self._text[name] = section + "\n"
            else:
                self._text[name] = _run(SOURCES[name], self._checking)
        return self._text[name]

    def block(self, name: str) -> str:
        keep = re.compile(SOURCES[name].keep)
        return "".join(line + "\n" for line in self.text(name).splitlines() if keep.search(line))

    def table(self, name: str, index: int) -> str:
        tables = re.findall(r"^(?:\|.*\n)+", self.text(name), re.M)
        if not 1 <= index <= len(tables):
            raise SystemExit(f"readme_outputs: {name} has {len(tables)} tables, not {index}")
        return tables[index - 1]


def is_slow(name: str) -> bool:
    return name in SOURCES and SOURCES[name].slow


def _stable(text: str, name: str) -> list[str]:
    vol = re.compile(SOURCES[name].volatile if name in SOURCES else r"$^")
    # a timing's sign is as volatile as its digits (a difference of two timings)
    return [re.sub(r"[+-]#", "#", NUMBER.sub("#", line)) if vol.search(line) else line for line in text.splitlines()]


def _wanted(names: list[str] | None, include_slow: bool, name: str) -> bool:
    return (not names or name in names) and (include_slow or not is_slow(name))


def check(names: list[str] | None = None, include_slow: bool = True) -> list[str]:
    """What in the pages disagrees with its source (empty: all agree)."""
    outputs, problems = Outputs(checking=True), []
    for page in docs():
        text, where = page.read_text(encoding="utf-8"), page.relative_to(ROOT)
        for m in OUTPUT.finditer(text):
            name = m["name"]
            if name not in SOURCES:
                problems.append(f"{where}: no source {name} (scripts/readme_outputs.py SOURCES)")
            elif _wanted(names, include_slow, name):
                have, want = _stable(m["body"], name), _stable(outputs.block(name), name)
                if have != want:
                    problems.append(f"{where}: block {name} differs from {' '.join(SOURCES[name].argv)}:\n"
                                    + "\n".join(difflib.unified_diff(have, want, str(where), name, lineterm="")))
        for m in TABLE.finditer(text):
            if _wanted(names, include_slow, m["name"]):
                want = outputs.table(m["name"], int(m["index"]))
                if m["body"] != want:
                    problems.append(f"{where}: table {m['name']} {m['index']} differs:\n" + "\n".join(
                        difflib.unified_diff(m["body"].splitlines(), want.splitlines(), str(where), m["name"],
                                             lineterm="")))
        for m in FIGURES.finditer(text):
            if _wanted(names, include_slow, m["name"]):
                known = set(NUMBER.findall(outputs.text(m["name"])))
                missing = [n for n in NUMBER.findall(m["body"]) if n not in known]
                if missing:
                    problems.append(f"{where}: figures not in {m['name']}: {', '.join(missing)}\n{m['body']}")
    return problems


def regenerate(names: list[str] | None = None) -> None:
    """Rewrite every output block and table from its source (figures paragraphs are only checked)."""
    outputs = Outputs()

    def block(m: re.Match) -> str:
        name = m["name"]
        if name not in SOURCES or not _wanted(names, True, name):
            return m.group(0)
        return f"<!-- output: {name} -->\n```{m['lang']}\n{outputs.block(name)}```\n"

    def table(m: re.Match) -> str:
        if not _wanted(names, True, m["name"]):
            return m.group(0)
        return f"<!-- table: {m['name']} {m['index']} -->\n{outputs.table(m['name'], int(m['index']))}"

    for page in docs():
        text = page.read_text(encoding="utf-8")
        new = TABLE.sub(table, OUTPUT.sub(block, text))
        if new != text:
            page.write_text(new, encoding="utf-8")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare instead of rewriting")
    ap.add_argument("names", nargs="*", help=f"sources (default: all of {', '.join(SOURCES)}, results:NAME)")
    args = ap.parse_args()
    if args.check:
        problems = check(args.names or None)
        for p in problems:
            print(p)
        return 1 if problems else 0
    regenerate(args.names or None)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "benchmarks"))
    sys.exit(main())
