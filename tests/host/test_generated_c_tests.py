"""`esostc generate --tests`: the cmocka golden-vector test compiles strictly, passes, and bites."""
from __future__ import annotations

import re
import subprocess

import pytest

from codegen.config import load_config
from codegen.ctests import fixed_golden_vectors
from codegen.emit import is_pristine_generated
from codegen.formats.float32 import literal
from codegen.pipeline import with_target
from esostc.cli import main
from host_sim.loop.simulate import rendered_for

from helpers import PAPER, STRICT, run_cli

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.cmake]   # cmocka tests; the M0+ generate cross-compiles

PASSED_RE = re.compile(r"\[  PASSED  \] (\d+) test\(s\)\.")


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    out = tmp_path_factory.mktemp("gentests") / "paper"
    assert main(["generate", "--config", str(PAPER), "--out", str(out), "--controller", "all", "--tests"]) == 0
    return out


def _build_and_run(src_dir, prefix, tmp_path, controller_c=None):
    exe = tmp_path / f"{prefix}_test"
    ctrl = controller_c or (src_dir / f"{prefix}.c")
    proc = subprocess.run(["gcc", *STRICT, "-ffp-contract=off", "-O2", "-I", str(src_dir),
                           str(src_dir / f"{prefix}_test.c"), str(ctrl), "-lcmocka", "-lm", "-o", str(exe)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    return subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)


def test_files_written_with_provenance(generated):
    names = sorted(p.name for p in generated.iterdir())
    assert names == sorted(["CMakeLists.txt"] + [f"{p}{s}" for p in ("esostc", "esostc_stc", "esostc_pid")
                                                  for s in (".c", ".h", "_test.c")])
    for p in ("esostc", "esostc_stc", "esostc_pid"):
        f = generated / f"{p}_test.c"
        assert is_pristine_generated(f)
        text = f.read_text()
        assert "config hash:   sha256:" in text
        n = int(re.search(r"^ \* (\d+) vectors", text, re.M).group(1))
        assert 100 <= n <= 320
        assert text.count("\n    { ") == n            # one struct initialiser per vector
        assert "static const golden_vector_t k_vectors[]" in text
        assert " double" not in text.split("k_vectors")[1].split("static int within")[0]


def test_regenerate_over_own_output(generated, capsys):
    rc, out, err = run_cli(capsys, "generate", "--config", PAPER, "--out", generated, "--controller", "all",
                          "--tests")
    assert rc == 0, err
    assert "esostc_test.c" in out


@pytest.mark.parametrize("prefix", ["esostc", "esostc_stc", "esostc_pid"])
def test_cmocka_passes(generated, tmp_path, prefix):
    run = _build_and_run(generated, prefix, tmp_path)
    out = run.stdout + run.stderr
    assert run.returncode == 0, out
    m = PASSED_RE.search(out)
    assert m and int(m.group(1)) == 5, out
    assert "FAILED" not in out
    for name in ("test_init", "test_first_command_is_u0"):      # the bumpless start
        assert f"[       OK ] {name}" in out


def test_perturbed_constant_fails(generated, tmp_path):
    """A 1e-4 relative change of the sliding slope c1 in the C makes the golden-vector test fail."""
    src = (generated / "esostc.c").read_text()
    c1 = literal(173.9)
    assert f"{c1}*ey" in src
    bad = tmp_path / "esostc.c"
    bad.write_text(src.replace(f"{c1}*ey", f"{literal(173.9 * (1 + 1e-4))}*ey"))
    run = _build_and_run(generated, "esostc", tmp_path, controller_c=bad)
    out = run.stdout + run.stderr
    assert run.returncode != 0, out
    assert re.search(r"\[  FAILED  \] test_golden_vectors", out), out
    assert "expected" in out                          # the failing vector is named


# ----------------------------------------------------------------------------- fixed point
FIXED_PREFIXES = ["esostc", "esostc_stc", "esostc_pid"]


@pytest.fixture(scope="module")
def generated_fixed(tmp_path_factory):
    out = tmp_path_factory.mktemp("gentests_fixed") / "m0plus"
    assert main(["generate", "--config", str(PAPER), "--out", str(out), "--controller", "all",
                 "--target", "cortex-m0plus", "--tests"]) == 0
    return out


def _build_and_run_fixed(src_dir, prefix, tmp_path, controller_c=None):
    exe = tmp_path / f"{prefix}_fixed_test"
    ctrl = controller_c or (src_dir / f"{prefix}.c")
    proc = subprocess.run(["gcc", *STRICT, "-O2", "-I", str(src_dir), str(src_dir / f"{prefix}_test.c"), str(ctrl),
                           "-lcmocka", "-o", str(exe)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    return subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)


@pytest.mark.slow
def test_fixed_files_raw_vectors_with_both_expectations(generated_fixed):
    names = sorted(p.name for p in generated_fixed.iterdir())
    assert names == sorted(["CMakeLists.txt"] + [f"{p}{s}" for p in FIXED_PREFIXES for s in (".c", ".h", "_test.c")])
    for p in FIXED_PREFIXES:
        f = generated_fixed / f"{p}_test.c"
        assert is_pristine_generated(f)
        text = f.read_text()
        assert "number format: fixed" in text and "bit-exact model" in text
        n = int(re.search(r"^ \* (\d+) vectors", text, re.M).group(1))
        assert 200 <= n <= 320
        assert text.count("\n    { ") == n
        cols = re.split(r",\s+(?:\*\s+)?", re.search(r"/\* \{ (.*?) \} \*/", text, re.S).group(1))
        assert {"u", "u_tol", "u_exact"} <= set(cols)
        body = text.split("k_vectors[] = {")[1].split("};")[0]
        assert "." not in body and "f," not in body            # integers only
        assert "INT32_MIN" in body and "2147483647" in body      # the int32 extremes as inputs
        for s in re.findall(r"^    int32_t exact_(\w+);$", text, re.M):
            assert f"next_{s}" in cols and f"tol_{s}" in cols
        code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
        assert not re.search(r"\b(float|double)\b", code)          # integer-only test, like the controller


def test_fixed_vectors_match_the_model_and_the_reference():
    """In Python: the exact column is fixed.emulate, the reference column lies within its tolerance of it."""
    cfg = with_target(load_config(PAPER), "cortex-m0plus")
    r = rendered_for(cfg, "eso-stc")
    cols, rows, n, m = fixed_golden_vectors(cfg, r.plan)
    assert n == 192 and m > 20 and len(rows) == n + m
    ix = {c: i for i, c in enumerate(cols)}
    for row in rows:
        assert abs(row[ix["u"]] - row[ix["u_exact"]]) <= row[ix["u_tol"]]
        for s in r.plan.states:
            assert abs(row[ix[f"next_{s}"]] - row[ix[f"exact_{s}"]]) <= row[ix[f"tol_{s}"]]
    tol = sorted(row[ix["u_tol"]] for row in rows)
    assert tol[len(tol) // 2] * r.plan.lsb("u") <= 16 * 2.0 ** -20    # about 1e-5 bar, not a blanket tolerance


@pytest.mark.parametrize("prefix", FIXED_PREFIXES)
def test_fixed_cmocka_passes(generated_fixed, tmp_path, prefix):
    run = _build_and_run_fixed(generated_fixed, prefix, tmp_path)
    out = run.stdout + run.stderr
    assert run.returncode == 0, out
    m = PASSED_RE.search(out)
    assert m and int(m.group(1)) == 6, out
    for name in ("test_golden_vectors_reference", "test_golden_vectors_exact", "test_command_within_limits",
                 "test_init", "test_first_command_is_u0", "test_init_extreme_inputs"):
        assert f"[       OK ] {name}" in out


def test_fixed_perturbed_multiplier_fails(generated_fixed, tmp_path):
    """A 1e-4 relative change of the beta2/g0 multiplier of u_eq (of the limited e) fails both the reference and
    the exact check."""
    src = (generated_fixed / "esostc.c").read_text()
    # the product of the offset, limited e in u_eq (its helper), by its first, high partial multiplier:
    # `(x >> 16U) * K`
    m = re.search(r"_u_eq_u_eq_t\d+_product\(uint32_t x\)\n\{\n.*?\(\(x >> 16U\) \* (\d+)U\)", src, re.S)
    assert m, "u_eq = ... e * <multiplier> not found"
    k = int(m.group(1))
    bad = tmp_path / "esostc.c"
    bad.write_text(src[:m.start(1)] + str(round(k * (1 + 1e-4))) + src[m.end(1):])
    run = _build_and_run_fixed(generated_fixed, "esostc", tmp_path, controller_c=bad)
    out = run.stdout + run.stderr
    assert run.returncode != 0, out
    assert re.search(r"\[  FAILED  \] test_golden_vectors_exact", out), out
    assert re.search(r"\[  FAILED  \] test_golden_vectors_reference", out), out
    assert "(bit-exact model)" in out and "(reference)" in out


def test_fixed_one_lsb_off_fails_only_the_exact_check(generated_fixed, tmp_path):
    """Rounding changed by one LSB (halves down instead of up) stays within the reference tolerance but is not
    the bit-exact model: the exact check is what catches it."""
    src = (generated_fixed / "esostc.c").read_text()
    old = "const uint32_t q = s >> n;"
    assert old in src
    bad = tmp_path / "esostc.c"
    bad.write_text(src.replace(old, "const uint32_t q = ((n == 0U) || (s == 0U)) ? (s >> n) : ((s - 1U) >> n);"))
    run = _build_and_run_fixed(generated_fixed, "esostc", tmp_path, controller_c=bad)
    out = run.stdout + run.stderr
    assert run.returncode != 0, out
    assert re.search(r"\[  FAILED  \] test_golden_vectors_exact", out), out
    assert "[       OK ] test_golden_vectors_reference" in out, out
