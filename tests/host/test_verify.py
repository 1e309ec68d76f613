"""The verifier: the generated C equals the reference, and a wrong emission is caught."""
from __future__ import annotations

import math
import re

import pytest

from codegen.config import load_config
from codegen.emit import write_output
from codegen.errors import MissingPackageError
from codegen.pipeline import render_full
from host_sim.checks.verify import CController, verify
from host_sim.loop.closed_loop_module import build_closed_loop as build_controller
from host_sim.toolchain.host_module import build_module, header_macros

from helpers import PAPER, paper_text, run_cli, write_config

pytestmark = [pytest.mark.cc]


@pytest.fixture(scope="module")
def paper_build(tmp_path_factory, cache_env):
    cfg = load_config(PAPER)
    r = render_full(cfg)                 # the rendered controller: what verify checks
    out = tmp_path_factory.mktemp("c") / "c"
    write_output(list(r.files), out)
    return cfg, r, out, build_controller(out, r.law.prefix)


def test_cli_verify_passes_and_prints_figures(capsys, cache_env):
    rc, out, err = run_cli(capsys, "verify", "--config", PAPER)
    assert rc == 0, out + err
    assert "PASS" in out.splitlines()[-1]
    for word in ("open loop: 10000 random", "max abs err", "max rel err", "Error_a", "Error_b"):
        assert word in out


def test_a_host_compiler_that_cannot_run_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    """CC naming no program gave a FileNotFoundError traceback from the build."""
    monkeypatch.setenv("CC", str(tmp_path / "no-such-gcc"))
    monkeypatch.setenv("ESOSTC_CACHE", str(tmp_path / "cache"))    # an empty cache: the module is built
    with pytest.raises(MissingPackageError, match="the host C compiler .*no-such-gcc cannot be run"):
        build_module("cc_probe", "int cc_probe(void);", [], [], "int cc_probe(void) { return 1; }\n")


def test_open_and_closed_loop_equivalence(paper_build):
    cfg, r, out, mod = paper_build
    res = verify(r, cfg, mod)
    assert res.passed, "\n".join(res.lines)
    names = [c.name for c in res.checks]
    for k in ("u", "x1_hat", "x2_hat", "d_bar", "v_bar"):     # d_hat, v stored over g0 (codegen.transform)
        assert f"open-loop {k}" in names and f"closed-loop {k}" in names
    # the closed loop actually tracks (the paper's controller on the nominal plant)
    ea = float(re.search(r"Error_a  C ([0-9.e+-]+)", "\n".join(res.lines)).group(1))
    assert ea < 5e-4


def _verify_source(paper_build, tmp_path, source: str):
    """verify's result for the paper build with its ``esostc.c`` replaced by ``source``."""
    cfg, r, out, _ = paper_build
    d = tmp_path / "bad"
    d.mkdir()
    (d / "esostc.h").write_text((out / "esostc.h").read_text())
    (d / "esostc.c").write_text(source)
    return verify(r, cfg, build_controller(d, r.law.prefix))


def test_perturbed_constant_is_caught(paper_build, tmp_path):
    """Change one literal of the emitted C by 1e-4 relative: verify must fail."""
    src = (paper_build[2] / "esostc.c").read_text()
    bad = src.replace("0.93318987f*x2_hat", "0.93328320f*x2_hat")
    assert bad != src
    res = _verify_source(paper_build, tmp_path, bad)
    assert not res.passed
    failed = {c.name for c in res.checks if not c.ok}
    assert "open-loop x2_hat" in failed


def test_wrong_sign_of_sgn_is_caught(paper_build, tmp_path):
    src = (paper_build[2] / "esostc.c").read_text()
    bad = src.replace("if (s > 0.0f) {", "if (s >= 0.0f) {")   # sgn(0) = 1: the integral moves at s = 0
    assert bad != src
    res = _verify_source(paper_build, tmp_path, bad)
    assert not res.passed


def test_c_semantics(paper_build):
    cfg, r, out, mod = paper_build
    ctrl = CController(mod, r.law)
    c = cfg.controller
    # init: observer at y0, at rest, the held pressure u0 balanced by d_hat = -g0 u0 (bumpless start),
    # stored over g0: d_bar = -u0 exactly
    ctrl.init(0.0123, 1.25)
    assert ctrl.get_state() == {"x1_hat": pytest.approx(0.0123), "x2_hat": 0.0, "d_bar": -1.25, "v_bar": 0.0}
    assert ctrl.step(0.0123, 0.0123, 0.0, 0.0) == pytest.approx(1.25, rel=1e-6)   # the first command is u0
    ctrl.init(0.0123, 9.0)                               # u0 limited to the command range
    assert ctrl.get_state()["d_bar"] == -c.u_max
    ctrl.init(0.0123, float("nan"))                      # a NaN u0 counts as u_min
    assert ctrl.get_state()["d_bar"] == -c.u_min and math.isfinite(ctrl.get_state()["d_bar"])
    # u0 = 0 from here on: estimates and integral zero
    # sgn(0) = 0: at the reference with zero estimates the integral does not move
    ctrl.init(0.02, 0.0)
    ctrl.step(0.02, 0.02, 0.0, 0.0)
    assert ctrl.get_state()["v_bar"] == 0.0
    # below the reference (s < 0) with a large demanded acceleration: saturates at u_max, and
    # the integral, which would lower v and so raise u further, is held (anti-windup)
    ctrl.init(0.0, 0.0)
    u = ctrl.step(0.0, 0.1, 0.0, 700.0)
    assert u == pytest.approx(c.u_max) and ctrl.get_state()["v_bar"] == 0.0
    # the same error without saturation: v moves by -T k2
    ctrl.init(0.0, 0.0)
    u = ctrl.step(0.0, 0.1, 0.0, 0.0)
    assert c.u_min < u < c.u_max
    assert ctrl.get_state()["v_bar"] == pytest.approx(-c.sample_time * c.k2 / c.g0, rel=1e-6)
    # above the reference: u_eq < u_min, so u = u_min and v is held again
    ctrl.init(0.1, 0.0)
    assert ctrl.step(0.1, 0.0, 0.0, 0.0) == c.u_min
    assert ctrl.get_state()["v_bar"] == 0.0
    # NaN input: the command goes to the safe lower limit, never NaN
    ctrl.init(0.01, 0.0)
    u = ctrl.step(float("nan"), 0.01, 0.0, 0.0)
    assert u == c.u_min and not math.isnan(u)
    # macros in the header
    macros = header_macros(out, "esostc")
    assert macros == {"ESOSTC_SAMPLE_TIME_S": 0.001, "ESOSTC_U_MIN": 0.0, "ESOSTC_U_MAX": 6.0}


def test_changed_gain_still_verifies(tmp_path, capsys, cache_env):
    cfg = write_config(tmp_path, paper_text().replace("k1 = 7.97", "k1 = 9.5")
                       .replace("vectors = 10000", "vectors = 2000")
                       .replace("duration = 8.0", "duration = 2.0", 1))
    rc, out, err = run_cli(capsys, "verify", "--config", cfg)
    assert rc == 0, out + err


@pytest.mark.parametrize("method", ["tustin"])
def test_other_discretisation_verifies(tmp_path, capsys, cache_env, method):
    cfg = write_config(tmp_path, paper_text().replace('discretization = "zoh"', f'discretization = "{method}"')
                       .replace("vectors = 10000", "vectors = 2000").replace("duration = 8.0", "duration = 2.0", 1))
    rc, out, err = run_cli(capsys, "verify", "--config", cfg)
    assert rc == 0, out + err


def test_rebuild_only_when_sources_change(paper_build, cache_env):
    cfg, r, out, mod = paper_build
    before = sorted(p.name for p in (cache_env / "cffi").iterdir())
    again = build_controller(out, r.law.prefix)
    assert again is mod
    assert sorted(p.name for p in (cache_env / "cffi").iterdir()) == before


def test_keep_writes_verified_code(tmp_path, capsys, cache_env):
    cfg = write_config(tmp_path, paper_text().replace("vectors = 10000", "vectors = 500")
                       .replace("duration = 8.0", "duration = 0.5", 1))
    rc, out, err = run_cli(capsys, "verify", "--config", cfg, "--keep", tmp_path / "kept")
    assert rc == 0, out + err
    assert sorted(p.name for p in (tmp_path / "kept").iterdir()) == ["CMakeLists.txt", "esostc.c", "esostc.h"]
