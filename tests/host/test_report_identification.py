"""``esostc report`` of a config written by ``esostc identify``: its Identification section.

Two short simulated logs of a muscle other than the paper's (the C plant run open loop on a
staircase, as tests/host/test_identify.py makes them) are identified; the report of the ID.toml is
loaded in headless chromium (as tests/host/test_report.py does) and its table, fits and verdict are
compared with what identify printed, both parsed. A log moved away or changed gives its sentence
instead of the figure; a config without the record has no section; a malformed record is refused
by every command in one line (exit 2).
"""
from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import tomlkit
from test_report import _browser, _console, _Dom

from codegen.config import load_config, parse_config
from codegen.config.identification import identification_table, parse_identification
from codegen.config.schema import IdentificationRecord, IdentifiedKey, IdentifiedLog
from codegen.errors import ConfigError
from host_sim import report
from host_sim.identify.log import BenchLog, write_log
from host_sim.identify.response import simulate_measured
from host_sim.loop.plant import static_equilibrium
from host_sim.report.identification import FIGURE_NAME, identification_info

from helpers import PAPER, ROOT

# the report builds the controller for its targets (as tests/host/test_report.py); identify runs the C plant
pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.riscv, pytest.mark.unicorn, pytest.mark.cmake,
              pytest.mark.qemu, pytest.mark.cppcheck, pytest.mark.frama_c]

NOMINAL = load_config(PAPER)
T = NOMINAL.controller.sample_time
TRUE = dataclasses.replace(NOMINAL.plant, f1=1.3 * NOMINAL.plant.f1, k0=0.75 * NOMINAL.plant.k0,
                           b0i=1.35 * NOMINAL.plant.b0i, valve_tau=0.010, delay=0.002, sensor_noise=3e-6)
FREE = "f1,k0,b0i,valve_tau,delay"
ESTIMATE_LINE = re.compile(r"^(\w+ \(.*?\))\s+(\S+)\s+(\[\S+, \S+\])$", re.M)
FIT_LINE = re.compile(r"^(fit|validation) (\S+): NRMSE fit (\S+) %; residual whiteness: (.*)$", re.M)


def _log(path: Path, duration: float, seed: int) -> Path:
    """A staircase of valve commands in 0.5..5.5 bar after a 0.5 s hold, the true muscle's measured response."""
    t = np.arange(int(round(duration / T))) * T
    u = np.random.default_rng(seed).uniform(0.5, 5.5, size=int(duration / 0.4) + 2)[(t / 0.4).astype(int)]
    u[: int(0.5 / T)] = 2.0
    _, y = simulate_measured(dataclasses.replace(TRUE, seed=seed), T, u, static_equilibrium(TRUE, float(u[0])))
    write_log(path, BenchLog(t, u, y, None, None, ""), [f"simulated open loop, seed {seed}"])
    return path


def _esostc(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "esostc", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, timeout=900)


def _report(config: Path, out: Path) -> subprocess.CompletedProcess:
    return _esostc("report", "--config", config, "--out", out, "--no-misra", "--no-firmware", "--quiet")


class _Tables(HTMLParser):
    """The cells of each row of the tables with an id, and the text of the paragraphs with an id or a class."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tables: dict[str, list[list[str]]] = {}
        self.paragraphs: list[tuple[str, str]] = []    # (id or class, text)
        self._table: str | None = None
        self._cell: list[str] | None = None
        self._p: tuple[str, list[str]] | None = None

    def handle_starttag(self, tag, attrs):
        a = {k: v or "" for k, v in attrs}
        if tag == "table" and a.get("id"):
            self._table = a["id"]
            self.tables[self._table] = []
        elif tag == "tr" and self._table is not None:
            self.tables[self._table].append([])
        elif tag == "td" and self._table is not None:
            self._cell = []
        elif tag == "p" and (a.get("id") or a.get("class")):
            self._p = (a.get("id") or a.get("class", ""), [])

    def handle_endtag(self, tag):
        if tag == "table":
            self._table = None
        elif tag == "td" and self._cell is not None and self._table is not None:
            self.tables[self._table][-1].append(" ".join("".join(self._cell).split()))
            self._cell = None
        elif tag == "p" and self._p is not None:
            self.paragraphs.append((self._p[0], " ".join("".join(self._p[1]).split())))
            self._p = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        if self._p is not None:
            self._p[1].append(data)


@pytest.fixture(scope="module")
def identified(tmp_path_factory, cache_env):
    """(folder, ID.toml, identify's stdout): the logs fit.csv and check.csv beside the ID.toml."""
    d = tmp_path_factory.mktemp("identified")
    fit, check = _log(d / "fit.csv", 4.0, 11), _log(d / "check.csv", 3.0, 12)
    out = d / "id.toml"
    r = _esostc("identify", "--config", PAPER, "--log", fit, "--validate", check, "--out", out, "--free", FREE,
                "--quiet")
    assert r.returncode == 0, r.stdout + r.stderr
    return d, out, r.stdout


def _dom(out: Path, tmp: Path) -> tuple[_Dom, _Tables]:
    """index.html of ``out`` after chromium ran it (its self-check included), the console silent."""
    r = _browser((out / report.INDEX).resolve().as_uri(), tmp / "profile", "--dump-dom")
    assert r.returncode == 0, r.stderr[-2000:]
    assert not _console(r.stderr), _console(r.stderr)
    dom, tables = _Dom(), _Tables()
    dom.feed(r.stdout)
    tables.feed(r.stdout)
    assert dom.checks is not None and dom.checks["errors"] == [] and dom.checks["brokenLinks"] == 0, dom.checks
    return dom, tables


@pytest.mark.slow
def test_the_report_shows_what_identify_printed(identified, tmp_path):
    folder, config, printed = identified
    out = tmp_path / "rep"
    r = _report(config, out)
    assert r.returncode == 0, r.stdout + r.stderr
    dom, tables = _dom(out, tmp_path)
    # the table: each row as identify printed it (parameter with unit, estimate, 95 % interval)
    want = [list(row) for row in ESTIMATE_LINE.findall(printed)]
    assert len(want) == len(FREE.split(",")) + 1                      # and g0 = f1 / m
    assert tables.tables["identification-estimates"][1:] == want
    # the fits and the residual check of each log (the report names the log as ID.toml does: beside it)
    fits = [[Path(path).name, role, fit, whiteness] for role, path, fit, whiteness in FIT_LINE.findall(printed)]
    assert [row[0] for row in fits] == ["fit.csv", "check.csv"]
    assert tables.tables["identification-fits"][1:] == fits
    verdict = dict(tables.paragraphs)["identification-verdict"]
    assert f"validation check.csv: {fits[1][2]} % against [identify] min_fit 90 %" in verdict
    assert "residual white" in verdict
    # the figure: drawn, decoded by the browser, a PNG of the report folder
    assert dom.checks["images"] == 3 and dom.checks["imagesLoaded"] == 3, dom.checks
    assert FIGURE_NAME in dom.imgs and (out / FIGURE_NAME).read_bytes().startswith(b"\x89PNG")
    assert not [text for cls, text in tables.paragraphs if "identification-note" in cls]
    # the same config gives the same report files (no date in the record or the figure)
    again = tmp_path / "again"
    assert _report(config, again).returncode == 0
    assert (again / FIGURE_NAME).read_bytes() == (out / FIGURE_NAME).read_bytes()


@pytest.mark.slow
def test_a_moved_or_changed_log_is_said_instead_of_drawn(identified, tmp_path):
    folder, config, _ = identified
    moved = tmp_path / "moved"
    moved.mkdir()
    shutil.copy(config, moved / "id.toml")                           # check.csv is not beside it
    (moved / "fit.csv").write_text((folder / "fit.csv").read_text() + "# edited\n")   # a changed log
    out = tmp_path / "rep"
    r = _report(moved / "id.toml", out)
    assert r.returncode == 0, r.stdout + r.stderr
    dom, tables = _dom(out, tmp_path)
    notes = [text for cls, text in tables.paragraphs if "identification-note" in cls]
    assert notes == ["The log fit.csv has changed since identify (its sha256 differs), so its response is not drawn.",
                     f"The validation log check.csv is no longer at {moved / 'check.csv'}, so its measured and "
                     "model response are not drawn."]
    assert dom.checks["images"] == 2 and FIGURE_NAME not in dom.imgs and not (out / FIGURE_NAME).exists()
    assert len(tables.tables["identification-estimates"]) == len(FREE.split(",")) + 2   # the numbers stay


@pytest.mark.slow
def test_a_config_without_the_record_has_no_section(identified, tmp_path):
    _, config, _ = identified
    doc = tomlkit.parse(config.read_text())
    doc.remove("identification")
    plain = tmp_path / "plain.toml"
    plain.write_text(tomlkit.dumps(doc))
    out = tmp_path / "rep"
    r = _report(plain, out)
    assert r.returncode == 0, r.stdout + r.stderr
    text = (out / report.INDEX).read_text()
    assert "identification" not in text.lower()
    assert {p.name for p in out.iterdir()} == {*report.report_names(load_config(plain)), ".esostc-manifest.json"}


def test_a_plant_edited_by_hand_still_loads_and_is_noted(identified, tmp_path):
    folder, config, _ = identified
    doc = tomlkit.parse(config.read_text())
    doc["plant"]["k0"] = 3000.0
    edited = folder / "edited.toml"                                  # beside the logs: they are drawn
    edited.write_text(tomlkit.dumps(doc))
    cfg = load_config(edited)
    assert cfg.identification == load_config(config).identification
    info = identification_info(cfg)
    assert info is not None and info.figure is not None
    assert [n for n in info.notes if n.startswith("[plant] k0 is 3000 in this config, not the identified ")]
    assert identification_info(NOMINAL) is None                      # the paper's config: no section


@pytest.mark.parametrize("edit, field", [
    (lambda t: t["logs"][0].__setitem__("sha256", "xyz"), "identification.logs[0].sha256"),
    (lambda t: t["logs"][1].__delitem__("fit"), "identification.logs[1].fit"),
    (lambda t: t["estimates"]["k0"].__setitem__("low", 1e9), "identification.estimates.k0"),
    (lambda t: t.__setitem__("residual", "grey"), "identification.residual"),
    (lambda t: t.__setitem__("logs", []), "identification.logs"),
])
def test_a_malformed_record_is_one_line_exit_2(identified, tmp_path, edit, field):
    _, config, _ = identified
    doc = tomlkit.parse(config.read_text())
    edit(doc["identification"])
    bad = tmp_path / "bad.toml"
    bad.write_text(tomlkit.dumps(doc))
    for command in (("report", "--out", tmp_path / "rep"), ("generate", "--out", tmp_path / "gen")):
        r = _esostc(command[0], "--config", bad, *command[1:])
        assert r.returncode == 2 and r.stderr.startswith(f"esostc: error: {field}: ") and \
            r.stderr.count("\n") == 1, (command, r.stderr)
        assert not (tmp_path / "rep").exists() and not (tmp_path / "gen").exists()


def test_the_record_reads_back_as_written():
    record = IdentificationRecord(("f1", "delay"), 95.0, 3.1, 3.2e-6, 3.0e-6, "coloured",
                                  (IdentifiedKey("f1", 380.0, 379.0, 381.0), IdentifiedKey("delay", 0.002, 0.0019,
                                                                                            0.0021, True),
                                   IdentifiedKey("g0", 122.6, 122.3, 122.9)),
                                  (IdentifiedLog("fit", "logs/a.csv", "0" * 64, 99.1, 0.02, 3, 20, 0.02),
                                   IdentifiedLog("validation", "/abs/b.csv", "f" * 64, 97.5, 0.021, 1, 20, 0.03)))
    assert parse_identification(identification_table(record)) == record
    # a Config holding it round-trips through with_changes (config_table) unchanged, and the codegen hash ignores it
    cfg = dataclasses.replace(NOMINAL, identification=record)
    assert cfg.with_changes(plant={"load": 0.2}).identification == record
    assert cfg.codegen_hash() == NOMINAL.codegen_hash()
    with pytest.raises(ConfigError, match="identification.estimates.delay: missing"):
        table = identification_table(record)
        del table["estimates"]["delay"]
        parse_config({**tomlkit.parse(PAPER.read_text()).unwrap(), "identification": table})
