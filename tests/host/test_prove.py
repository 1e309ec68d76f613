"""esostc prove (issue 25 item 1): Frama-C Eva over one step of every controller in both formats, for every
input the contract allows; an alarm in C that has one is found and named by file and line; the command's
proved range is the header's limits; bad input and a missing Frama-C are one line, exit 2.
"""
from __future__ import annotations

import dataclasses
import re
import tempfile
from pathlib import Path

import pytest

from codegen import resources
from codegen.config import load_config
from codegen.emit import GeneratedFile, write_output
from host_sim.checks import prove as prove_module
from host_sim.checks.prove import frama_c, justifications, parse_value, prove, prove_firmware, run_harness
from host_sim.loop.simulate import rendered_for
from host_sim.report.compose import proof_rows
from host_sim.toolchain.host_module import build_controller

from helpers import PAPER, paper_text, run_cli, write_config

pytestmark = [pytest.mark.cc, pytest.mark.frama_c, pytest.mark.arm, pytest.mark.unicorn]   # prove's step bounds


def header_limits(r) -> tuple[int, int]:
    h = next(f.text for f in r.files if f.name.endswith(".h"))
    lo = int(re.search(r"#define \w+_U_MIN_RAW \((-?\d+)\)", h).group(1))
    hi = int(re.search(r"#define \w+_U_MAX_RAW \((-?\d+)\)", h).group(1))
    return lo, hi


def test_every_controller_is_proved_in_both_formats():
    cfg = load_config(PAPER)
    results = prove(cfg, ("eso-stc", "stc", "pid"), firmware=False)
    assert [(r.kind, r.number_format, r.harness) for r in results] == [
        (k, "float32", h) for k in ("eso-stc", "stc", "pid") for h in ("declared", "any-float")] + [
        (k, "fixed", "any-int32") for k in ("eso-stc", "stc", "pid")]
    for r in results:
        assert r.proved and r.alarms == [] and r.problems == [], r.line()
        assert set(r.states) == set(r.state_limits)
    fixed = load_config(PAPER).with_changes(controller={"number_format": "fixed"})
    for r in results:
        if r.number_format == "fixed":
            lo, hi = header_limits(rendered_for(fixed, r.kind))
            assert (r.command.lo, r.command.hi) == (lo, hi) and not r.command.nan     # the saturation's ends
            assert r.wider() == [] and r.witnesses == {}     # one step keeps the stored ranges: proved
        else:   # the command guard: the limits for every float, NaN included
            assert (r.command.lo, r.command.hi, r.command.nan) == (cfg.controller.u_min, cfg.controller.u_max, False)


@pytest.mark.parametrize("changes", [
    {"controller": {"sample_time": 0.0005}},
    {"controller": {"sample_time": 0.002, "k1": 15.0, "k2": 400.0, "c1": 90.0}},
    {"controller": {"beta1": 60.0, "beta2": 1.2e3, "beta3": 8e3, "u_max": 4.0},
     "ranges": {"y": [-0.02, 0.15], "r": [0.0, 0.15], "r_dot": [-0.2, 0.2]}},
    {"plant": {"p_min": -1.0}, "controller": {"u_min": -1.0, "u_max": 5.0}},     # limits straddling zero
])
def test_configs_written_for_no_test_are_proved(changes):
    cfg = load_config(PAPER).with_changes(**changes)
    for r in prove(cfg, ("eso-stc", "stc", "pid"), firmware=False):
        assert r.proved, r.line()
        if r.harness != "declared":
            assert r.command.within(cfg.controller.u_min if r.harness == "any-float" else r.command_limits[0],
                                    cfg.controller.u_max if r.harness == "any-float" else r.command_limits[1])
        if r.harness == "any-int32":
            assert r.wider() == [], r.line()


def test_a_declared_range_left_is_shown_by_a_start_the_compiled_step_takes_out():
    """The float32 declared harness: where Eva's intervals widen a state, a witness is a start inside every
    entry range (states and inputs) whose successor, computed again here by the compiled step, lies outside
    the state's range: x2_hat of the ESO-STC gains 129.8 m/s per metre of output error."""
    cfg = load_config(PAPER)
    r = rendered_for(cfg, "eso-stc")
    got = run_harness(r, cfg, "eso-stc", "declared", frama_c())
    assert got.proved and "x2_hat" in got.witnesses
    assert set(got.witnesses) <= set(got.wider())
    with tempfile.TemporaryDirectory() as tmp:
        write_output(list(r.files), Path(tmp) / "c")
        m = build_controller(Path(tmp) / "c", "esostc")
        for name, w in got.witnesses.items():
            st = m.ffi.new("esostc_state_t *")
            for k, (lo, hi) in got.state_limits.items():
                assert lo <= w.start[k] <= hi
                setattr(st, k, w.start[k])
            ranges = {i.name: i.range for i in r.law.inputs}
            assert all(ranges[k][0] <= w.start[k] <= ranges[k][1] for k in ranges)
            m.lib.esostc_step(st, *(w.start[i.name] for i in r.law.inputs))
            lo, hi = got.state_limits[name]
            assert getattr(st, name) == pytest.approx(w.value) and not lo <= getattr(st, name) <= hi
    assert "leave the entry ranges" in got.line() and "the law's, not the analysis's" in got.line()


def test_an_overflow_is_an_alarm_naming_its_line():
    """The fixed-point step with y doubled instead of limited on entry: 2 y_raw overflows for some int32 y."""
    cfg = load_config(PAPER).with_changes(controller={"number_format": "fixed"})
    r = rendered_for(cfg, "eso-stc")
    src = next(f for f in r.files if f.name == "esostc.c")
    text, n = re.subn(r"esostc_q_clamp\(y_raw, -?\d+, -?\d+\)", "(y_raw * 2)", src.text)
    assert n == 1
    broken = dataclasses.replace(r, files=tuple(GeneratedFile(f.name, text) if f is src else f for f in r.files))
    got = run_harness(broken, cfg, "eso-stc", "any-int32", frama_c())
    assert not got.proved and got.alarms
    line = next(i for i, ln in enumerate(text.splitlines(), start=1) if "(y_raw * 2)" in ln)
    # the doubling overflows both ways, and the sums y feeds unlimited downstream
    assert [(a.line, a.kind) for a in got.alarms[:2]] == [(line, "signed overflow")] * 2
    # the rest downstream of it: in the step after it, or in the offset helper the step calls
    lines = text.splitlines()
    helper = next(i for i, ln in enumerate(lines, start=1) if ln.startswith("static uint32_t esostc_q_offset("))
    assert all(a.file.endswith("/esostc.c") and a.kind == "signed overflow" and (a.line >= line or helper < a.line
                                                                                 < helper + 5) for a in got.alarms)
    assert "NOT PROVED" in got.line() and f"esostc.c:{got.alarms[0].line}: {got.alarms[0].kind}" in got.line()


@pytest.mark.parametrize("text, want", [
    ("[0..201326592]", (0, 201326592, False)),
    ("[-414969881..658772006]", (-414969881, 658772006, False)),
    ("{-1; 0; 1}", (-1, 1, False)),
    ("[0. .. 6.] ∪ {NaN}", (0.0, 6.0, True)),
    ("[--..--]", (float("-inf"), float("inf"), False)),
    ("[-805306368..805306368],0%2", (-805306368, 805306368, False)),
    ("{6.}", (6.0, 6.0, False)),
    ("[1.40129846432e-45 .. inf] ∪ {NaN}", (1.40129846432e-45, float("inf"), True)),
])
def test_evas_values_are_read(text, want):
    v = parse_value(text)
    assert (v.lo, v.hi, v.nan) == want


def test_the_command_prints_a_line_per_harness_and_exits_0(capsys):
    rc, out, err = run_cli(capsys, "prove", "--config", PAPER, "--controller", "pid", "--quiet")
    assert rc == 0, err
    lines = out.splitlines()
    assert [ln.split(":")[0] for ln in lines[:3]] == ["pid float32 declared", "pid float32 any-float",
                                                      "pid fixed any-int32"]
    assert lines[-1].startswith("prove: 3 of 3 harnesses proved, 0 alarms")
    assert lines[-1].endswith("2 of 2 step bounds within the cycle budget")
    assert [ln.split(":")[0] for ln in lines[3:5]] == ["wcet cortex-m0plus pid (fixed)",
                                                       "wcet cortex-m4f pid (float32)"]


def test_bad_input_and_a_missing_frama_c_are_one_line_exit_2(tmp_path, capsys, monkeypatch):
    bad = write_config(tmp_path, paper_text().replace("k1 = 7.97", "k1 = -7.97", 1))
    rc, out, err = run_cli(capsys, "prove", "--config", bad)
    assert rc == 2 and out == "" and "controller.k1" in err and len(err.strip().splitlines()) == 1
    monkeypatch.setenv("PATH", str(tmp_path))          # no frama-c there
    rc, out, err = run_cli(capsys, "prove", "--config", PAPER)
    assert rc == 2 and "frama-c not found: install it with apt-get install --no-install-recommends frama-c-base" \
        in err and len(err.strip().splitlines()) == 1


def test_the_headers_contracts_are_checked():
    """The step's ACSL postcondition is evaluated (Eva counts it valid); a contract the code does not meet (the
    command at most u_min) is reported with its header line and fails the proof."""
    cfg = load_config(PAPER).with_changes(controller={"number_format": "fixed"})
    r = rendered_for(cfg, "eso-stc")
    head = next(f for f in r.files if f.name == "esostc.h")
    assert "@ ensures ESOSTC_U_MIN_RAW <= \\result <= ESOSTC_U_MAX_RAW;" in head.text
    assert run_harness(r, cfg, "eso-stc", "any-int32", frama_c()).proved
    wrong = head.text.replace("\\result <= ESOSTC_U_MAX_RAW;", "\\result <= ESOSTC_U_MIN_RAW;")
    broken = dataclasses.replace(r, files=tuple(GeneratedFile(f.name, wrong) if f is head else f for f in r.files))
    got = run_harness(broken, cfg, "eso-stc", "any-int32", frama_c())
    line = next(i for i, ln in enumerate(wrong.splitlines(), start=1) if "<= ESOSTC_U_MIN_RAW;" in ln)
    assert not got.proved and got.alarms == []
    assert got.properties in ([f"post-condition unknown (esostc.h:{line})"],
                              [f"post-condition invalid (esostc.h:{line})"]), got.properties
    # the states' stored ranges, stated for init and step, are proved; one narrowed below Eva's bound is not
    lo, hi = r.plan.stored_limits()["x2_hat"]
    stated = f"@ ensures {lo} <= st->x2_hat <= {hi};"
    assert head.text.count(stated) == 2
    bound = run_harness(r, cfg, "eso-stc", "any-int32", frama_c()).states["x2_hat"].hi
    assert 0 < bound <= hi
    tight = head.text.replace(stated, f"@ ensures {lo} <= st->x2_hat <= {int(bound) - 1};")
    narrowed = dataclasses.replace(r, files=tuple(GeneratedFile(f.name, tight) if f is head else f for f in r.files))
    got = run_harness(narrowed, cfg, "eso-stc", "any-int32", frama_c())
    assert not got.proved and len(got.properties) >= 1 and all("post-condition" in p for p in got.properties)


def test_report_and_verify_show_the_proof(capsys):
    rows, note = proof_rows(load_config(PAPER))
    assert [(r.number_format, r.harness, r.proved, r.alarms) for r in rows] == [
        ("float32", "declared", True, "0"), ("float32", "any-float", True, "0"), ("fixed", "any-int32", True, "0"),
        ("fixed", "firmware cortex-m0plus", True, "0"), ("float32", "firmware cortex-m4f", True, "0")]
    assert rows[0].command == "u in [0, 6] (limits [0, 6])" and "Frama-C Eva" in note
    assert rows[1].command == "u in [0, 6] (limits [0, 6])"                 # any float, NaN included
    assert "leave the entry ranges" in rows[0].states and "inductive invariant" in rows[2].states
    assert rows[3].states == rows[4].states == "-"
    rc, out, err = run_cli(capsys, "verify", "--config", PAPER, "--vectors", "200", "--quiet")
    assert rc == 0, err
    assert "esostc prove --config F proves the step free of run-time errors" in out


@pytest.mark.parametrize("board", ["cortex-m4f", "cortex-m0plus"])
def test_the_firmwares_control_path_is_proved_but_its_justified_alarms(board, monkeypatch):
    """Every alarm Eva raises on the control path (init, then three periods on any ADC reading and status)
    is one firmware/proof/alarms.md justifies; without the table that one alarm fails the proof, named by
    file, line and kind."""
    cfg = load_config(PAPER)
    got = prove_firmware(cfg, board, frama_c())
    assert got.proved and got.alarms == [] and got.problems == [], got.line()
    assert [(Path(a.file).name, a.kind) for a in got.justified] == [
        ("control_task.c", "trap representation of a _Bool lvalue")]
    assert got.number_format == ("fixed" if board == "cortex-m0plus" else "float32")
    monkeypatch.setattr(prove_module, "justifications", lambda path: [])
    bare = prove_firmware(cfg, board, frama_c())
    assert not bare.proved and "control_task.c:" in bare.line() and "trap representation" in bare.line()


def test_the_justifications_are_the_tables_rows():
    rows = justifications(resources.firmware_dir() / "proof" / "alarms.md")
    assert rows == [("firmware/src/control_task.c", "trap representation of a _Bool lvalue")]
