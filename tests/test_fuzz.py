"""Sanitizer fuzzing of the generated step (tests/fuzz/fuzz_step.c), CI-sized."""
from __future__ import annotations

import re
import subprocess

import pytest

from conftest import PAPER, ROOT, have

pytestmark = pytest.mark.skipif(not have("gcc"), reason="needs gcc")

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
    from codegen.config import load_config
    from codegen.discretize import KINDS
    from codegen.emit import write_output
    from codegen.pipeline import render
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
                              "void fake_init(fake_state_t *st, float y0);\n"
                              "float fake_step(fake_state_t *st, float y, float r, float r_dot, float r_ddot);\n#endif\n")
    (d / "fake.c").write_text('#include "fake.h"\nvoid fake_init(fake_state_t *st, float y0) { st->a = y0; }\n'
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
