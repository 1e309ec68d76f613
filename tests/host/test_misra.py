"""`esostc misra`: cppcheck's MISRA C:2012 addon over the generated C (and firmware/ when present)."""
from __future__ import annotations

import re
import subprocess

import pytest

from codegen.config import KINDS, load_config
from codegen.emit import write_output
from host_sim.checks import misra
from host_sim.loop.simulate import rendered_for

from helpers import PAPER, ROOT, run_cli

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.cppcheck, pytest.mark.slow]


GEN_DIRS = ("generated", "generated-fixed")      # float32 and fixed point (host_sim.misra.GENERATED_DIRS)


@pytest.fixture(scope="module")
def report_and_sources(tmp_path_factory):
    cfg = load_config(PAPER)
    rep = misra.check(cfg)
    base = tmp_path_factory.mktemp("misra")                   # the same (deterministic) C, to read lines
    for fmt, c in misra.generation_configs(cfg).items():
        write_output([f for k in KINDS for f in rendered_for(c, k).files], base / misra.GENERATED_DIRS[fmt])
    return rep, base


def test_both_number_formats_and_every_port_are_analysed(report_and_sources):
    rep, base = report_and_sources
    names = {a.name.split(" ")[0]: a for a in rep.analyses}
    for d in GEN_DIRS:
        assert d in names and len(names[d].files) == 3, rep.analyses
    assert "number format: fixed" in (base / "generated-fixed" / "esostc.c").read_text()
    assert "number format: float32" in (base / "generated" / "esostc.c").read_text()
    if any((ROOT / "firmware" / "src").glob("*.c")):
        ports = {p.name for p in (ROOT / "firmware" / "ports").iterdir() if any(p.glob("*.c"))}
        assert {f"firmware ({p})" for p in ports} <= {a.name for a in rep.analyses}


def test_no_unjustified_finding_anywhere(report_and_sources):
    """Zero unjustified over generated float32 (3 kinds), generated fixed (3 kinds) and firmware (all ports)."""
    rep, _ = report_and_sources
    assert rep.unjustified == [], "\n".join(f"{f.where()} {f.id}" for f in rep.unjustified)
    assert rep.ok and len(rep.findings) == len(rep.justified)


def test_generated_c_deviates_from_no_required_rule(report_and_sources):
    """Both number formats: only the advisory 2.5 (published macros) and 8.7 (the API) are justified in the
    generated C; the fixed point's rounding shifts an offset unsigned value (no 10.1)."""
    rep, base = report_and_sources
    generated = [f for f, _ in rep.justified if f.file.startswith(("generated/", "generated-fixed/"))]
    assert generated and {f.rule for f in generated} <= {"2.5", "8.7"}
    fixed_c = list((base / "generated-fixed").glob("*.c"))
    assert fixed_c and all("int64_t" not in p.read_text() for p in fixed_c)


def test_justified_findings_are_the_documented_deviations(report_and_sources):
    rep, _ = report_and_sources
    rules = {(f.rule, s.file) for f, s in rep.justified}
    assert ("2.5", "generated/*.h") in rules and ("8.7", "generated/*.c") in rules
    assert {("2.5", "generated-fixed/*.h"), ("8.7", "generated-fixed/*.c")} <= rules
    for f, _ in rep.justified:
        if f.file.startswith("generated/"):
            assert (f.rule == "8.7" and f.file.endswith(".c")) or (f.rule == "2.5" and f.file.endswith(".h"))
        if f.file.startswith("generated-fixed/"):
            assert (f.rule == "8.7" and f.file.endswith(".c")) or (f.rule == "2.5" and f.file.endswith(".h"))
    assert not rep.unused, rep.unused                   # every deviation is still needed


def test_firmware_included_when_present(report_and_sources):
    rep, _ = report_and_sources
    fw = [a for a in rep.analyses if a.name.startswith("firmware")]
    if any((ROOT / "firmware" / "src").glob("*.c")):
        assert fw and all(any(p.startswith("firmware/src/") for p in a.files) for a in fw)
    else:
        assert not fw and rep.notes


def test_absent_firmware_is_skipped(tmp_path):
    analyses, notes = misra.firmware_analyses(tmp_path / "firmware", tmp_path)
    assert analyses == [] and "not checked" in notes[0]


def test_suppressions_file_is_the_deviation_table():
    """Each line of misra/suppressions.txt has its row in misra/deviations.md, and the other way round."""
    sups = misra.load_suppressions()
    text = (ROOT / "misra" / "deviations.md").read_text()
    table = text.split("## Not deviations")[0]
    rows = [r for r in table.splitlines() if re.match(r"\| (\d+\.\d+|unusedStructMember) \|", r)]
    assert len(rows) == len(sups)
    for s, row in zip(sups, rows):
        rule = row.split("|")[1].strip()
        assert s.id == (f"misra-c2012-{rule}" if rule[0].isdigit() else rule)
        assert f"`{s.file.rstrip('*').rstrip('/')}" in row or f"`{s.file}" in row, (s, row)


@pytest.mark.parametrize("gen_dir", GEN_DIRS)
def test_cppcheck_itself_honours_the_suppressions_file(report_and_sources, gen_dir):
    """The same file given to cppcheck leaves exactly the unjustified findings (none), per number format."""
    rep, base = report_and_sources
    gen = base / gen_dir
    proc = subprocess.run(["cppcheck", "--addon=misra", "--std=c99", "--enable=style", "--inline-suppr", "-q",
                           f"--suppressions-list={ROOT / 'misra' / 'suppressions.txt'}",
                           "--template={file}:{line}:{column}:{id}", f"-I{gen_dir}",
                           *sorted(f"{gen_dir}/{p.name}" for p in gen.glob("*.c"))],
                          cwd=base, capture_output=True, text=True)
    left = {tuple(line.split(":")) for line in proc.stderr.splitlines() if line.startswith(f"{gen_dir}/")}
    want = {(f.file, str(f.line), str(f.column), f.id) for f in rep.unjustified if f.file.startswith(f"{gen_dir}/")}
    assert left == want == set()


def test_cli_summary_and_exit_status(capsys):
    rc, out, err = run_cli(capsys, "misra", "--config", PAPER, "--no-firmware")
    assert rc in (0, 1), err
    assert re.search(r"^checked 6 C files", out, re.M), out
    # float32: _init, _step and _state_is_finite of each of the 3 controllers; fixed: _init and _step:
    # public API, justified
    assert re.search(r"MISRA C:2012 8\.7\s+15\s+0", out), out
    assert not re.search(r"MISRA C:2012 10\.1\s", out), out            # no signed shift in the fixed point
    m = re.search(r"^(PASS|FAIL): (\d+) findings, (\d+) justified .*, (\d+) unjustified$", out, re.M)
    assert m, out
    assert int(m.group(2)) == int(m.group(3)) + int(m.group(4))
    assert (rc == 0) == (m.group(1) == "PASS") == (int(m.group(4)) == 0)


def test_bad_config_is_exit_2(capsys, tmp_path):
    rc, out, err = run_cli(capsys, "misra", "--config", tmp_path / "missing.toml")
    assert rc == 2 and "error" in err


def test_cppcheck_leaves_no_dump_files_in_the_sources(report_and_sources):
    """The addon's .dump files go to a temporary build folder, not beside firmware/ sources."""
    assert not list((ROOT / "firmware").rglob("*.dump")) and not list((ROOT / "firmware").rglob("*.ctu-info"))
