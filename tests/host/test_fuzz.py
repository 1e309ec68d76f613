"""Sanitizer fuzzing of the generated step (tests/fuzz/fuzz_step.c), CI-sized."""
from __future__ import annotations

import itertools
import re
import subprocess

import pytest

from codegen.config import KINDS, load_config
from codegen.emit import write_output
from codegen.firmware import render_controller_api
from codegen.formats import fixed
from codegen.pipeline import render, render_full, with_target
from esostc.cli import main
from host_sim.loop.simulate import rendered_for

from helpers import PAPER, ROOT

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.slow]   # fuzzing harnesses

N_CI = 50_000
SUMMARY_RE = re.compile(r"^FUZZ-SUMMARY controller=(\S+) inputs=(\d+) seed=(\d+) .*failures=(\d+)$", re.M)
SANITIZER_RE = re.compile(r"runtime error|AddressSanitizer|UndefinedBehaviorSanitizer|LeakSanitizer")


def _build(gen, prefix, tmp_path):
    exe = tmp_path / f"build-{prefix}" / "fuzz_step"
    proc = subprocess.run(["bash", str(ROOT / "tests" / "fuzz" / "build.sh"), str(PAPER), str(gen), prefix, str(exe)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return exe


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    gen = tmp_path_factory.mktemp("fuzz") / "gen"
    cfg = load_config(PAPER)
    write_output([f for k in KINDS for f in render(cfg, k)[1]], gen)
    return gen


@pytest.mark.parametrize("prefix,n", [("esostc", N_CI), ("esostc_stc", N_CI // 5), ("esostc_pid", N_CI // 5)])
def test_fuzz_generated_step(generated, tmp_path, prefix, n):
    exe = _build(generated, prefix, tmp_path)
    run = subprocess.run([str(exe), str(n), "7"], capture_output=True, text=True, timeout=120)
    assert not SANITIZER_RE.search(run.stderr + run.stdout), run.stderr[-3000:]
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    m = SUMMARY_RE.search(run.stdout)
    assert m, run.stdout
    assert m.group(1) == f"{prefix}.h" and int(m.group(2)) == n and int(m.group(3)) == 7 and int(m.group(4)) == 0
    # the run really went outside the declared ranges and through non-finite states, and recovered
    assert int(re.search(r"nonfinite_inputs=(\d+)", run.stdout).group(1)) > n // 50
    ev = re.search(r"non-finite (\d+) times .* needed re-init (\d+) \(recovered after re-init (\d+)\)", run.stdout)
    assert ev and int(ev.group(1)) > 0 and ev.group(2) == ev.group(3)


def test_deterministic(generated, tmp_path):
    exe = _build(generated, "esostc", tmp_path)
    a, b = (subprocess.run([str(exe), "3000", "11"], capture_output=True, text=True).stdout for _ in range(2))
    assert a == b and "inputs=3000" in a


def _fake_controller(d, body: str):
    d.mkdir()
    (d / "fake.h").write_text("#ifndef FAKE_H\n#define FAKE_H\n#define FAKE_U_MIN (0.0f)\n#define FAKE_U_MAX (6.0f)\n"
                              "typedef struct { float a; } fake_state_t;\n"
                              "void fake_init(fake_state_t *st, float y0, float u0);\n"
                              "float fake_step(fake_state_t *st, float y, float r, float r_dot, float r_ddot);\n"
                              "#endif\n")
    (d / "fake.c").write_text('#include "fake.h"\nvoid fake_init(fake_state_t *st, float y0, float u0) '
                              '{ st->a = y0; (void)u0; }\n'
                              "float fake_step(fake_state_t *st, float y, float r, float r_dot, float r_ddot)\n"
                              "{\n    (void)r; (void)r_dot; (void)r_ddot;\n" + body + "\n}\n")


def test_harness_catches_undefined_behaviour(tmp_path):
    """A float -> int conversion of an out-of-range value (what a careless fixed-point step would do) aborts."""
    _fake_controller(tmp_path / "ub", "    const int q = (int)(y * 1.0e6f);\n    st->a = y;\n"
                                      "    return (q > 0) ? 6.0f : 0.0f;")
    exe = _build(tmp_path / "ub", "fake", tmp_path)
    run = subprocess.run([str(exe), "2000"], capture_output=True, text=True)
    assert run.returncode != 0 and "runtime error" in run.stderr


def test_harness_catches_command_outside_limits(tmp_path):
    _fake_controller(tmp_path / "lim", "    st->a = y;\n    return y;")
    exe = _build(tmp_path / "lim", "fake", tmp_path)
    run = subprocess.run([str(exe), "2000"], capture_output=True, text=True)
    assert run.returncode == 1 and "FAIL C1" in run.stdout
    assert not re.search(r"failures=0\b", run.stdout)


# ----------------------------------------------------------------------------- fixed point
N_CI_FIXED = 200_000
FIXED_RE = re.compile(r"^FUZZ-SUMMARY controller=(\S+) format=fixed inputs=(\d+) seed=(\d+) .*failures=(\d+)$", re.M)


@pytest.fixture(scope="module")
def generated_fixed(tmp_path_factory):
    gen = tmp_path_factory.mktemp("fuzz_fixed") / "gen"
    assert main(["generate", "--config", str(PAPER), "--out", str(gen), "--controller", "all",
                 "--target", "cortex-m0plus"]) == 0
    return gen


def _build_fixed(gen, prefix, tmp_path):
    exe = tmp_path / f"build-fixed-{prefix}" / "fuzz_fixed_step"
    proc = subprocess.run(["bash", str(ROOT / "tests" / "fuzz" / "build_fixed.sh"), str(PAPER), str(gen), prefix,
                           str(exe), "cortex-m0plus"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return exe


@pytest.mark.parametrize("prefix", ["esostc", "esostc_stc", "esostc_pid"])
def test_fuzz_fixed_step(generated_fixed, tmp_path, prefix):
    exe = _build_fixed(generated_fixed, prefix, tmp_path)
    cfg_h = (exe.parent / "fuzz_fixed_config.h").read_text()
    # the ranges the harness checks are the ones the generated source states
    src = (generated_fixed / f"{prefix}.c").read_text()
    checked = re.findall(r"X\((\w+), (-?\d+|INT32_MIN), (-?\d+)\)", cfg_h)
    assert checked, cfg_h[:2000]          # the loop below must not pass empty
    for name, lo, hi in checked:
        assert f"st->{name} = " in src
    run = subprocess.run([str(exe), str(N_CI_FIXED), "7"], capture_output=True, text=True, timeout=120)
    assert not SANITIZER_RE.search(run.stderr + run.stdout), run.stderr[-3000:]
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    m = FIXED_RE.search(run.stdout)
    assert m, run.stdout
    assert m.group(1) == f"{prefix}.h" and int(m.group(2)) == N_CI_FIXED and m.group(3) == "7" and m.group(4) == "0"
    draws = re.search(r"bit patterns (\d+), int32 corners (\d+), declared-range corners (\d+), in range (\d+); "
                      r"command at U_MIN_RAW (\d+), at U_MAX_RAW (\d+)", run.stdout)
    assert draws and all(int(g) > N_CI_FIXED // 20 for g in draws.groups()), run.stdout
    # corrupted states (every bit pattern, INT32_MIN/INT32_MAX fields): limited on entry, no UB, u in limits
    episodes = int(re.search(r"episodes=(\d+)", run.stdout).group(1))
    assert int(re.search(r"arbitrary_state_episodes=(\d+)", run.stdout).group(1)) > episodes // 4, run.stdout


def test_fixed_step_limits_a_corrupted_state(generated_fixed, tmp_path):
    """Issue 12 item 3: x1_hat = INT32_MIN, d_hat = INT32_MAX (and every other extreme) with in-range
    inputs: under UBSan (signed-integer-overflow, no recovery) the step is defined and its command within
    [U_MIN_RAW, U_MAX_RAW], for every kind; the bit-exact model agrees."""

    cfg = with_target(load_config(PAPER), "cortex-m0plus")
    for kind in KINDS:
        plan = rendered_for(cfg, kind).plan
        p = plan.law.prefix
        extremes = (-2 ** 31, 2 ** 31 - 1, -(2 ** 31) + 1, 0)
        mid = {k: (lo + hi) // 2 for k, (lo, hi) in plan.entry.items()}
        rows = []
        for vals in itertools.product(extremes, repeat=len(plan.states)):
            st = dict(zip(plan.states, vals))
            u, nxt, _, outside = fixed.emulate(plan, st, mid)
            assert outside == 0
            rows.append((vals, u, [nxt[k] for k in plan.states]))
        lit = fixed.int32_literal
        body = "\n".join(
            f"    {{ {p}_state_t st = {{ {', '.join(lit(v) for v in vals)} }};\n"
            f"      const int32_t u = {p}_step(&st, {', '.join(lit(mid[k]) for k in ('y', 'r', 'r_dot', 'r_ddot'))});\n"
            f"      if ((u < {p.upper()}_U_MIN_RAW) || (u > {p.upper()}_U_MAX_RAW) || (u != {u})"
            + "".join(f" || (st.{k} != {lit(n)})" for k, n in zip(plan.states, nxt)) + ") { bad++; } }"
            for vals, u, nxt in rows)
        src = tmp_path / f"corrupt_{p}.c"
        src.write_text(f'#include <stdint.h>\n#include <stdio.h>\n#include "{p}.h"\nint main(void)\n{{\n'
                       f"    int bad = 0;\n{body}\n    printf(\"bad=%d\\n\", bad);\n    return bad;\n}}\n")
        exe = tmp_path / f"corrupt_{p}"
        proc = subprocess.run(["gcc", "-std=c99", "-O1", "-fsanitize=undefined,signed-integer-overflow",
                               "-fno-sanitize-recover", f"-I{generated_fixed}", str(src),
                               str(generated_fixed / f"{p}.c"), "-o", str(exe)], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        run = subprocess.run([str(exe)], capture_output=True, text=True)
        assert run.returncode == 0 and "bad=0" in run.stdout and not SANITIZER_RE.search(run.stderr), \
            (kind, run.stdout, run.stderr[-2000:])


def _fake_fixed_controller(d, body: str):
    d.mkdir()
    (d / "fakefx.h").write_text(
        "#ifndef FAKEFX_H\n#define FAKEFX_H\n#include <stdint.h>\n#define FAKEFX_U_MIN_RAW (0)\n"
        "#define FAKEFX_U_MAX_RAW (6291456)\ntypedef struct { int32_t a; } fakefx_state_t;\n"
        "void fakefx_init(fakefx_state_t *st, int32_t y0_raw, int32_t u0_raw);\n"
        "int32_t fakefx_step(fakefx_state_t *st, int32_t y_raw, int32_t r_raw, int32_t r_dot_raw, "
        "int32_t r_ddot_raw);\n"
        "#endif\n")
    (d / "fakefx.c").write_text(
        '#include "fakefx.h"\nvoid fakefx_init(fakefx_state_t *st, int32_t y0_raw, int32_t u0_raw) '
        '{ (void)y0_raw; (void)u0_raw; st->a = 0; }\n'
        "int32_t fakefx_step(fakefx_state_t *st, int32_t y_raw, int32_t r_raw, int32_t r_dot_raw, int32_t r_ddot_raw)\n"
        "{\n    (void)r_raw; (void)r_dot_raw; (void)r_ddot_raw;\n" + body + "\n}\n")
    (d / "fuzz_fixed_config.h").write_text(
        '#define CTRL_HEADER "fakefx.h"\n#define CTRL_PREFIX fakefx\n#define CTRL_UPREFIX FAKEFX\n'
        "#define STATE_FIELDS X(a, -1000, 1000)\n#define INPUT_LO_RAW { 0, 0, 0, 0 }\n"
        "#define INPUT_HI_RAW { 1, 1, 1, 1 }\n")


def _build_fake_fixed(d, tmp_path):
    exe = tmp_path / "fakefx_fuzz"
    proc = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-fsanitize=address,undefined",
                           "-fno-sanitize-recover=all", "-O1", "-g", f"-I{d}",
                           str(ROOT / "tests" / "fuzz" / "fuzz_fixed_step.c"), str(d / "fakefx.c"), "-o", str(exe)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def test_fixed_harness_catches_signed_overflow(tmp_path):
    """An int32 product without an int64 intermediate (the classic fixed-point bug) aborts the run."""
    _fake_fixed_controller(tmp_path / "ovf", "    const int32_t q = y_raw * 4;\n    st->a = 0;\n"
                                            "    return (q > 0) ? 6291456 : 0;")
    run = subprocess.run([str(_build_fake_fixed(tmp_path / "ovf", tmp_path)), "5000"], capture_output=True, text=True)
    assert run.returncode != 0 and "runtime error" in run.stderr and "overflow" in run.stderr


def test_fixed_harness_catches_command_and_state_outside_their_ranges(tmp_path):
    _fake_fixed_controller(tmp_path / "rng", "    st->a = y_raw;\n    return y_raw;")
    run = subprocess.run([str(_build_fake_fixed(tmp_path / "rng", tmp_path)), "5000"], capture_output=True, text=True)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "FAIL F1" in run.stdout and "FAIL F2 state outside its proved range a" in run.stdout


# ----------------------------------------------------------------------------- firmware modules
N_CI_FIRMWARE = 200_000


def test_fuzz_firmware_modules(tmp_path):
    gen = tmp_path / "gen"
    r = render_full(load_config(PAPER), "eso-stc")
    write_output([*r.files, render_controller_api(r)], gen)
    exe = tmp_path / "build-fw" / "fuzz_firmware"
    proc = subprocess.run(["bash", str(ROOT / "tests" / "fuzz" / "build_firmware.sh"), str(gen), str(exe)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    run = subprocess.run([str(exe), str(N_CI_FIRMWARE), "7"], capture_output=True, text=True, timeout=120)
    assert not SANITIZER_RE.search(run.stderr + run.stdout), run.stderr[-3000:]
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    for target in ("sensor", "valve", "trajectory", "control_task"):
        assert re.search(rf"^FUZZ-SUMMARY target={target} inputs={N_CI_FIRMWARE}\b", run.stdout, re.M), run.stdout
    assert re.search(rf"^FUZZ-SUMMARY firmware inputs_per_target={N_CI_FIRMWARE} seed=7 failures=0$",
                     run.stdout, re.M), run.stdout
    # the faults were really provoked: valve latches, refused trajectories, faulted and cleared control steps
    assert int(re.search(r"latches=(\d+)", run.stdout).group(1)) > 100
    assert int(re.search(r"refused=(\d+)", run.stdout).group(1)) > 10
    ct = re.search(r"target=control_task inputs=\d+ faulted_steps=(\d+) clears=(\d+)", run.stdout)
    assert int(ct.group(1)) > 1000 and int(ct.group(2)) > 100


def test_fuzz_script_runs_every_part():
    """scripts/fuzz.sh (default 1,000,000 inputs per target) with a CI-sized N: float32 and fixed point of the
    three kinds and the firmware modules, all through the sanitizers, all passing."""
    script = (ROOT / "scripts" / "fuzz.sh").read_text()
    assert "N=${1:-1000000}" in script and "default 1000000" in script
    run = subprocess.run(["bash", str(ROOT / "scripts" / "fuzz.sh"), "2000", "3"], capture_output=True, text=True,
                         cwd=ROOT, timeout=300)
    out = run.stdout + run.stderr
    assert run.returncode == 0 and "fuzz: PASS" in run.stdout, out[-3000:]
    assert not SANITIZER_RE.search(out), out[-3000:]
    sections = re.findall(r"^== (float32|fixed|firmware)\b", run.stdout, re.M)
    assert sections.count("float32") == 3 and sections.count("fixed") == 3 and sections.count("firmware") == 1
    assert len(re.findall(r"^FUZZ-SUMMARY .*failures=0$", run.stdout, re.M)) == 7
