"""A robust study streamed into its output folder, and ``--resume`` of one that was killed.

The folder is still written by one staged swap (``codegen.output.staged_dir``): the study runs inside
the stage, whose ``runs.csv`` grows a complete row at a time (flushed as written, in sample order) and
whose ``study.json`` says which study it is (config, controllers, seed, samples, the engine's C). At the
end the figures and ``summary.md`` are added, ``study.json`` removed and the folder swapped in. A
study killed meanwhile (SIGKILL, power) leaves the stage beside the target: ``find_leftover`` finds it
(our marked container, its process gone), ``read_prefix`` takes its complete rows, and a resumed study
copies them into its own stage, runs only the rest and writes the ``runs.csv`` an uninterrupted study
writes. Any later write of the target without ``--resume`` removes the leftover (``output.recover``).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import socket
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np

from codegen import GENERATOR, output
from codegen.config import Config
from codegen.errors import UsageError
from host_sim.loop.plant import CSRC_DIR
from host_sim.toolchain.cache import process_alive

from .robust import METRICS, RobustResult, sample_values
from .robust_text import runs_head, runs_row

STUDY = "study.json"           # in the stage only: which study the growing runs.csv belongs to
RUNS = "runs.csv"
PURPOSE = "robust"             # the stage marker's purpose (``output.staged_dir``)
COPY_BLOCK = 1 << 20
ENGINE_SOURCES = ("pma_plant.h", "pma_plant.c", "closed_loop.h", "closed_loop.c")   # what computes a row
_DIVERGED = re.compile(r"\Adiverged at t = (\S+) s\Z")


def study_identity(cfg: Config, kinds: Sequence[str], samples: int, seed: int) -> dict:
    """What must match for a partial runs.csv to be continued: the whole config (but where it was
    read from), the controllers in order, the seed, the sample count, the generator and the C of the
    plant and loop that produced the rows."""
    plain = dataclasses.replace(cfg, source="", identification=None)
    engine = hashlib.sha256()
    for name in ENGINE_SOURCES:
        engine.update(name.encode() + b"\0" + (CSRC_DIR / name).read_bytes() + b"\0")
    return {"config": hashlib.sha256(repr(plain).encode()).hexdigest(), "controllers": list(kinds),
            "seed": int(seed), "samples": int(samples), "generator": GENERATOR, "engine": engine.hexdigest()}


def find_leftover(out: Path) -> Path | None:
    """The stage folder (``<container>/<name>``) a killed study of ``out`` left, the newest if several;
    None when there is none. Only our marked containers, of this host, whose process is gone."""
    out = Path(os.path.abspath(out))
    pattern = re.compile(rf"\A\.{re.escape(out.name[:200])}\.esostc-stage-[0-9a-f]{{8}}\Z")
    found: list[tuple[float, Path]] = []
    try:
        names = os.listdir(out.parent)
    except OSError:
        return None
    for name in names:
        c = out.parent / name
        if not pattern.match(name) or not (c / out.name / STUDY).is_file():
            continue
        try:
            info = json.loads((c / output.MARKER).read_text(encoding="utf-8"))
        except (OSError, ValueError, UnicodeDecodeError):
            continue
        if not isinstance(info, dict) or info.get("purpose") != PURPOSE or info.get("target") != out.name:
            continue
        if info.get("host") != socket.gethostname() or _running(info.get("pid")):
            continue
        found.append((float(info.get("created") or 0.0), c / out.name))
    return max(found)[1] if found else None


def _running(pid) -> bool:
    return isinstance(pid, int) and pid > 0 and process_alive(pid)


@dataclass
class Prefix:
    """The complete rows of a partial runs.csv: ``resumed`` for ``run_robust``, ``size`` their bytes."""

    resumed: dict[str, tuple[np.ndarray, np.ndarray]]
    size: int
    rows: int


def read_prefix(stage: Path, cfg: Config, kinds: Sequence[str], samples: int, seed: int) -> Prefix:
    """The rows a killed study wrote into ``stage``, checked against the study to resume (UsageError,
    one line, otherwise); a last line without its newline is dropped (killed while writing it)."""
    try:
        got = json.loads((stage / STUDY).read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise UsageError(f"--resume: the interrupted study's {STUDY} is unreadable ({exc})") from None
    want = study_identity(cfg, kinds, samples, seed)
    for key, what in (("config", "config"), ("controllers", "controllers"), ("seed", "seed"),
                      ("samples", "sample count"), ("generator", "esostc version"), ("engine", "simulation C")):
        if not isinstance(got, dict) or got.get(key) != want[key]:
            theirs = got.get(key) if isinstance(got, dict) else None
            shown = "" if key in ("config", "engine") else f" ({theirs!r}, now {want[key]!r})"
            raise UsageError(f"--resume: the interrupted study in {stage.parent.parent / stage.name} has another "
                             f"{what}{shown}; run without --resume to start it afresh")
    order = [(kind, i) for kind in kinds for i in range(samples)]
    metrics = {kind: np.empty((samples, len(METRICS))) for kind in kinds}
    diverged = {kind: np.full(samples, np.nan) for kind in kinds}
    count = {kind: 0 for kind in kinds}
    head = (runs_head(cfg.uncertainty.keys) + "\n").encode()
    nkeys = len(cfg.uncertainty.keys)
    size = rows = 0
    with open(stage / RUNS, "rb") as fh:
        if fh.readline() != head:
            raise UsageError(f"--resume: the interrupted study's {RUNS} has another header")
        size = len(head)
        for line in fh:
            if not line.endswith(b"\n"):
                break
            cells = line.decode("utf-8").rstrip("\n").split(",")
            kind, i = order[rows] if rows < len(order) else ("", -1)
            if len(cells) != 4 + nkeys + len(METRICS) or cells[0] != kind or cells[1] != str(i) \
                    or [float(v) for v in cells[2:2 + nkeys]] != sample_values(cfg, i, seed)[0].tolist():
                raise UsageError(f"--resume: row {rows + 1} of the interrupted study's {RUNS} is not run {i} "
                                 f"of {kind or 'the study'}")
            metrics[kind][i] = [float(v) for v in cells[2 + nkeys:2 + nkeys + len(METRICS)]]
            m = _DIVERGED.match(cells[-1])
            if m:
                diverged[kind][i] = float(m.group(1))
            count[kind] = i + 1
            size += len(line)
            rows += 1
    resumed = {kind: (metrics[kind][:count[kind]], diverged[kind][:count[kind]]) for kind in kinds}
    return Prefix(resumed, size, rows)


def _write_all(fh: IO[bytes], data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[fh.write(view) or 0:]


COPY_ROWS = 4096            # rows per write when the finished runs after a gap are flushed


class StreamedRuns:
    """The growing ``runs.csv`` of a study in its stage (unbuffered: a chunk's rows go to the file in one
    write, so a killed study leaves complete rows); ``sink`` is ``run_robust``'s."""

    def __init__(self, stage: Path, fh: IO[bytes]):
        self.stage, self.fh = stage, fh
        self.streamed: dict[str, int] = {}     # per controller: the runs before this index are in the file

    def sink(self, result: RobustResult, kind: str, start: int, stop: int) -> None:
        _write_all(self.fh, "".join(runs_row(result, kind, i) + "\n" for i in range(start, stop)).encode("utf-8"))
        self.streamed[kind] = max(self.streamed.get(kind, 0), stop)

    def flush_finished(self, result: RobustResult) -> None:
        """A study that stopped early (Ctrl-C, every worker lost): the runs that finished after a gap
        (not streamed: an earlier one was missing), in sample order after the streamed ones, so the
        PARTIAL folder's runs.csv holds every finished run, as its summary counts them."""
        for kind in result.kinds:
            done = result.done(kind)
            rest = [i for i in range(self.streamed.get(kind, 0), result.samples) if done[i]]
            for at in range(0, len(rest), COPY_ROWS):
                chunk = rest[at:at + COPY_ROWS]
                _write_all(self.fh, "".join(runs_row(result, kind, i) + "\n" for i in chunk).encode("utf-8"))


@contextmanager
def streamed_study(out: Path, owner: output.Owner, identity: dict, keys: Sequence[str], *, force: bool = False,
                   adopt: tuple[Path, Prefix] | None = None) -> Iterator[StreamedRuns]:
    """The stage of ``out`` with ``study.json`` and the head of ``runs.csv`` (or, adopting a killed
    study's stage, its complete rows); on a clean exit ``study.json`` goes and the folder is swapped in
    (``output.staged_dir``), on an exception nothing changes."""
    old = None
    if adopt is not None:      # opened before the new stage removes the leftover: its rows stay readable
        old = open(adopt[0] / RUNS, "rb")
    try:
        with output.staged_dir(out, owner, force=force, option="--out", manifest="robust",
                               purpose=PURPOSE) as stage:
            (stage / STUDY).write_text(json.dumps(identity, sort_keys=True) + "\n", encoding="utf-8")
            with open(stage / RUNS, "wb", buffering=0) as fh:
                if old is not None and adopt is not None:
                    left = adopt[1].size
                    while left > 0:          # in blocks: the client's memory stays the same for any study
                        block = old.read(min(left, COPY_BLOCK))
                        if not block:
                            raise UsageError(f"--resume: the interrupted study's {RUNS} changed while read")
                        _write_all(fh, block)
                        left -= len(block)
                else:
                    _write_all(fh, (runs_head(keys) + "\n").encode("utf-8"))
                yield StreamedRuns(stage, fh)
            os.remove(stage / STUDY)
    finally:
        if old is not None:
            old.close()
