"""`esostc generate --tests`: the cmocka golden-vector test compiles strictly, passes, and bites."""
from __future__ import annotations

import re
import subprocess

import pytest

from conftest import PAPER, STRICT, have, run_cli

pytestmark = pytest.mark.skipif(not have("gcc"), reason="needs gcc")

PASSED_RE = re.compile(r"\[  PASSED  \] (\d+) test\(s\)\.")


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    from codegen.cli import main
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
    from codegen.emit import is_pristine_generated
    names = sorted(p.name for p in generated.iterdir())
    assert names == sorted(f"{p}{s}" for p in ("esostc", "esostc_stc", "esostc_pid") for s in (".c", ".h", "_test.c"))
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


@pytest.mark.skipif(not __import__("os").path.exists("/usr/include/cmocka.h"), reason="needs libcmocka-dev")
@pytest.mark.parametrize("prefix", ["esostc", "esostc_stc", "esostc_pid"])
def test_cmocka_passes(generated, tmp_path, prefix):
    run = _build_and_run(generated, prefix, tmp_path)
    out = run.stdout + run.stderr
    assert run.returncode == 0, out
    m = PASSED_RE.search(out)
    assert m and int(m.group(1)) == 4, out
    assert "FAILED" not in out


@pytest.mark.skipif(not __import__("os").path.exists("/usr/include/cmocka.h"), reason="needs libcmocka-dev")
def test_perturbed_constant_fails(generated, tmp_path):
    """A 1e-4 relative change of the sliding slope c1 in the C makes the golden-vector test fail."""
    from codegen.formats.float32 import literal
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
