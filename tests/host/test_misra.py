"""`esostc misra`: cppcheck's MISRA C:2012 addon over the generated C (and firmware/ when present), and
the cache of its findings (a hit gives what a fresh run gives, wherever the temporary folders are)."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from codegen import resources
from codegen.config import KINDS, load_config
from codegen.emit import write_output
from host_sim.checks import misra
from host_sim.loop.simulate import rendered_for
from host_sim.toolchain import cache

from helpers import PAPER, ROOT, run_cli

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.cppcheck, pytest.mark.slow]


GEN_DIRS = ("generated", "generated-fixed")      # float32 and fixed point (host_sim.misra.GENERATED_DIRS)


class FreshRuns:
    """Counts the cppcheck runs the cache did not answer (misra._run_cppcheck wrapped)."""

    def __init__(self, mp: pytest.MonkeyPatch):
        self.count = 0
        run = misra._run_cppcheck

        def counted(*args):
            self.count += 1
            return run(*args)
        mp.setattr(misra, "_run_cppcheck", counted)


def _comparable(rep: misra.Report) -> tuple:
    """Everything of a report but the temporary folders its analyses ran in."""
    return ([(a.name, a.files, [i for i in a.includes if not Path(i).is_absolute()]) for a in rep.analyses],
            rep.findings, rep.justified, rep.unjustified, rep.unused, rep.notes, rep.headers, misra.summary(rep))


@pytest.fixture(scope="module")
def cold_and_warm(tmp_path_factory, cache_env):
    """The check twice on the session's cache with its MISRA part emptied first (a fresh one for this
    check; the later checks of the session then hit): (cold report, fresh runs; warm report, fresh runs)."""
    shutil.rmtree(cache_env / misra.CACHE_PART, ignore_errors=True)
    cfg = load_config(PAPER)
    out = []
    for _ in range(2):
        with pytest.MonkeyPatch.context() as mp:
            runs = FreshRuns(mp)
            out += [misra.check(cfg), runs.count]
    return tuple(out)


@pytest.fixture(scope="module")
def report_and_sources(tmp_path_factory, cold_and_warm):
    cfg = load_config(PAPER)
    rep = cold_and_warm[0]
    base = tmp_path_factory.mktemp("misra")                   # the same (deterministic) C, to read lines
    for fmt, c in misra.generation_configs(cfg).items():
        write_output([f for k in KINDS for f in rendered_for(c, k).files], base / misra.GENERATED_DIRS[fmt])
    return rep, base


def test_a_cached_check_is_the_fresh_check(cold_and_warm, cache_env):
    """The second check runs no cppcheck and reports byte for byte what the first did (findings, text, status)."""
    cold, cold_runs, warm, warm_runs = cold_and_warm
    assert cold_runs == len(cold.analyses) * len(misra.PLATFORMS) and warm_runs == 0
    assert _comparable(warm) == _comparable(cold) and warm.ok == cold.ok
    assert "\n".join(misra.summary(warm)) == "\n".join(misra.summary(cold))
    assert cache.usage_by_part()["misra"][0] >= cold_runs
    assert cache.cache_root() == cache_env and len(list((cache_env / "misra").glob("*.json"))) >= cold_runs


def test_one_changed_byte_of_the_firmware_misses(cold_and_warm, cache_env, tmp_path, monkeypatch):
    """A copy of the firmware elsewhere hits for every port; one byte changed in the host port's source
    (a comment opened in a comment: rule 3.1) misses for that port only, and its finding is reported."""
    cold = cold_and_warm[0]
    firmware = tmp_path / "copy" / "firmware"
    shutil.copytree(resources.firmware_dir(), firmware)
    source = firmware / "ports" / "host" / "hal_host.c"
    lines = source.read_bytes().split(b"\n")
    assert lines[2].startswith(b" * @brief"), lines[:3]
    lines[2] = b"/" + lines[2][1:]                          # " * @brief ..." -> "/* @brief ..."
    source.write_bytes(b"\n".join(lines))
    runs = FreshRuns(monkeypatch)
    rep = misra.check(load_config(PAPER), firmware=firmware)
    assert runs.count == len(misra.PLATFORMS)              # firmware (host) on each platform model
    new = [f for f in rep.findings if f not in cold.findings]
    assert [(f.file, f.rule) for f in new] == [("firmware/ports/host/hal_host.c", "3.1")], new
    assert new == rep.unjustified and not rep.ok and cold.ok


def test_a_header_in_a_temporary_include_folder_comes_back_with_its_new_path(tmp_path, monkeypatch):
    """A finding in a header of an include folder outside the analysis' folder (the generated C included by
    the firmware) is stored relative to that folder and restored with the folder of the run that hits."""
    monkeypatch.setenv("ESOSTC_CACHE", str(tmp_path / "cache"))

    def analysis(where: Path) -> misra.Analysis:
        (where / "work").mkdir(parents=True)
        (where / "inc").mkdir()
        (where / "inc" / "unused.h").write_text("#ifndef UNUSED_H\n#define UNUSED_H\n#define UNUSED_ONE 1U\n#endif\n")
        (where / "work" / "main.c").write_text('#include "unused.h"\nint answer(void);\n'
                                               "int answer(void) { return 42; }\n")
        return misra.Analysis("header test", where / "work", ["main.c"], [str(where / "inc")])

    first, second = analysis(tmp_path / "a"), analysis(tmp_path / "b")
    runs = FreshRuns(monkeypatch)
    stored = misra._run_one(first, "native")
    assert f"{tmp_path / 'a' / 'inc' / 'unused.h'}:2.5" in {f"{f.file}:{f.rule}" for f in stored}, stored
    hit = misra._run_one(second, "native")
    assert runs.count == 1
    fresh, _ = misra._run_cppcheck(second, "native")
    assert hit == fresh and f"{tmp_path / 'b' / 'inc' / 'unused.h'}:2.5" in {f"{f.file}:{f.rule}" for f in hit}
    [entry] = (tmp_path / "cache" / "misra").glob("*.json")
    assert str(tmp_path) not in entry.read_text()                # no temporary path in the value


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
    """Both number formats: only the advisory 2.5 (published macros), 8.7 (the API) and, in float32, 19.2 (the
    command guard's union) are justified in the generated C; the fixed point's rounding shifts an offset
    unsigned value (no 10.1)."""
    rep, base = report_and_sources
    generated = [f for f, _ in rep.justified if f.file.startswith(("generated/", "generated-fixed/"))]
    assert generated and {f.rule for f in generated} <= {"2.5", "8.7", "19.2"}
    assert all(f.file.startswith("generated/") for f in generated if f.rule == "19.2")
    fixed_c = list((base / "generated-fixed").glob("*.c"))
    assert fixed_c and all("int64_t" not in p.read_text() for p in fixed_c)


def test_justified_findings_are_the_documented_deviations(report_and_sources):
    rep, _ = report_and_sources
    rules = {(f.rule, s.file) for f, s in rep.justified}
    assert ("2.5", "generated/*.h") in rules and ("8.7", "generated/*.c") in rules
    assert {("2.5", "generated-fixed/*.h"), ("8.7", "generated-fixed/*.c")} <= rules
    for f, _ in rep.justified:
        if f.file.startswith("generated/"):
            assert (f.rule in ("8.7", "19.2") and f.file.endswith(".c")) or (f.rule == "2.5" and f.file.endswith(".h"))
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


def test_cli_summary_and_exit_status(capsys, cache_env):
    rc, out, err = run_cli(capsys, "misra", "--config", PAPER, "--no-firmware")
    assert rc == 0, out + err           # every finding of the paper's generated C is justified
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
