"""The report's tables of the tools' results: the verify result; the MISRA summary with its deviations;
object sizes per target; the firmware's flash, RAM and worst-case stack (the number tables:
``variables``)."""
from __future__ import annotations

import tempfile
from collections import Counter
from pathlib import Path

from codegen.boards import BOARDS
from codegen.config import Config
from codegen.emit import GeneratedFile
from codegen.errors import EsostcError
from host_sim.checks import misra
from host_sim.checks.verify import verify_config
from host_sim.firmware import image as firmware_image
from host_sim.toolchain.cross import build_sizes

from .records import REPORT_KIND, CheckRow, DeviationRow, FirmwareRow, MisraInfo, SizeRow, VerifyInfo

SIZE_TARGETS = {"float32": ("cortex-m4f",), "fixed": ("cortex-m4f", "cortex-m0plus")}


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
        res = firmware_image.build(cfg, target, Path(tmp) / "fw")
    st, sz = res.stack, res.size
    return FirmwareRow(target, BOARDS[target].board, int(sz["flash"]), int(sz["flash_size"]), int(sz["ram"]),
                       int(sz["ram_size"]), int(st["total"]), int(st["call_chain"]), int(st["exception_frame"]),
                       str(st.get("frame_note", "")), [tuple(p) for p in st["path"]])
