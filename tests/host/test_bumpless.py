"""Bumpless start (issue 11, item 1): ``<prefix>_init(st, y0, u0)`` starts every controller at rest
at the measured position y0 with the muscle held by the pressure u0, so that its first command at
rest on the reference is u0; every simulator starts the muscle at rest, held by its equilibrium
pressure, and passes that pressure as u0."""
from __future__ import annotations

import dataclasses
import re
import subprocess

import numpy as np
import pytest
import sympy as sp

from codegen import discretize as disc
from codegen import firmware, model
from codegen.boards import BOARDS
from codegen.config import KINDS, load_config
from codegen.constants import PAPER_LOADS
from codegen.ctests import render_tests
from codegen.emit import write_output
from codegen.formats import fixed
from codegen.operating_point import initial_command
from codegen.pipeline import with_target
from codegen.reference import Float64Reference
from host_sim.loop.closed_loop_module import build_closed_loop
from host_sim.loop.simulate import LoopModule, _start, rendered_for, run_reference, tracking_errors
from host_sim.studies import comparison as experiments

from helpers import PAPER, STRICT

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.unicorn, pytest.mark.slow]   # every controller's loop

FORMATS = {"float32": None, "fixed": "cortex-m0plus"}
U0S = (0.0, 0.3, 1.1769013, 2.5, 4.75, 6.0)          # bar, across [u_min, u_max]
Y0S = (0.0, 0.015, 0.11, 0.19)                        # m, inside the declared y and r ranges


@pytest.fixture(scope="module")
def cfg():
    return load_config(PAPER)


@pytest.fixture(scope="module")
def builds(cfg, cache_env, tmp_path_factory):
    """(rendered, cffi module) of each kind in each number format."""
    out = {}
    for fmt, target in FORMATS.items():
        c = with_target(cfg, target)
        for kind in KINDS:
            r = rendered_for(c, kind)
            d = tmp_path_factory.mktemp(f"bumpless-{fmt}-{kind}")
            write_output(list(r.files), d / "c")
            out[fmt, kind] = (r, build_closed_loop(d / "c", r.law.prefix, fixed=r.fmt.integer))
    return out


# ------------------------------------------------------------------------------ the law
@pytest.mark.parametrize("kind", KINDS)
def test_model_first_command_is_u0(kind):
    """Symbolically: the law's steps from its init at rest on the reference give u_eq = sat(u0)."""
    steps, inits = {"eso-stc": (model.control_steps(), model.eso_stc_init()),
                    "stc": (model.stc_steps()[0], model.stc_init()),
                    "pid": (model.pid_steps()[0], model.pid_init())}[kind]
    model.check_bumpless(steps, inits)
    cold = tuple(dataclasses.replace(i, expr=sp.Integer(0)) if i.state in (model.d_hat, model.v, model.i_pid) else i
                 for i in inits)
    with pytest.raises(AssertionError, match="first command"):
        model.check_bumpless(steps, cold)


@pytest.mark.parametrize("method", ["zoh", "tustin"])
def test_discrete_law_checks_its_first_command(cfg, method):
    c = dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, discretization=method))
    law = disc.discretize(c)                              # check_first_command runs inside
    assert {s.name: s.tracks_position for s in law.states} == {"x1_hat": True, "x2_hat": False, "d_hat": False,
                                                               "v": False}
    cold = dataclasses.replace(law, states=tuple(dataclasses.replace(s, init=sp.Integer(0)) if s.name == "d_hat"
                                                 else s for s in law.states))
    with pytest.raises(AssertionError, match="first command"):
        disc.check_first_command(cold)


@pytest.mark.parametrize("kind", KINDS)
def test_reference_init(cfg, kind):
    law = disc.discretize(cfg, kind)
    st = Float64Reference(law).initial_state(np.array([0.01, 0.02]), np.array([1.5, 9.0]))
    g0 = cfg.stc.g0 if kind == "stc" else cfg.controller.g0
    held = {"eso-stc": "d_hat", "stc": "v", "pid": "i_pid"}[kind]
    want = np.array([1.5, 6.0]) * (1.0 if kind == "pid" else -g0)     # u0 limited to [u_min, u_max]
    np.testing.assert_allclose(st[held], want, rtol=1e-15)
    pos = "x1_hat" if kind == "eso-stc" else "y_prev"
    np.testing.assert_array_equal(st[pos], [0.01, 0.02])


# ------------------------------------------------------------------------------ the C, via cffi
@pytest.mark.parametrize("fmt", list(FORMATS))
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.slow
def test_first_command_equals_u0_at_rest_on_the_reference(builds, fmt, kind):
    """init(y0, u0), then one step at y = r = y0, r_dot = r_ddot = 0: u = u0 (float32: to 1e-6 relative;
    fixed point: within 2 LSB of u's format, and bit-exact with the plan's integer model)."""
    r, mod = builds[fmt, kind]
    lib, ffi, law, plan = mod.lib, mod.ffi, r.law, r.plan
    init, step = getattr(lib, f"{law.prefix}_init"), getattr(lib, f"{law.prefix}_step")
    st = ffi.new(f"{law.prefix}_state_t *")
    names = [s.name for s in law.states]
    for y0 in Y0S:
        for u0 in U0S:
            if plan is None:
                init(st, y0, u0)
                u = step(st, y0, y0, 0.0, 0.0)
                assert abs(u - u0) <= 1e-6 * max(1.0, u0), (y0, u0, u)
                continue
            y_raw, u_raw = plan.raw("y", y0), plan.raw(plan.output, u0)
            init(st, y_raw, u_raw)
            state = {k: getattr(st, k) for k in names}
            assert state == fixed.emulate_init(plan, y_raw, u_raw)
            ins = {"y": y_raw, "r": plan.raw("r", y_raw * plan.lsb("y")), "r_dot": 0, "r_ddot": 0}
            u = step(st, ins["y"], ins["r"], ins["r_dot"], ins["r_ddot"])
            assert u == fixed.emulate(plan, state, ins)[0]
            assert abs(u - u_raw) <= 2, (y0, u0, u, u_raw)


@pytest.mark.parametrize("kind", KINDS)
def test_fixed_init_matches_the_reference(builds, kind):
    r, _ = builds["fixed", kind]
    plan = r.plan
    ref = Float64Reference(plan.law)
    for y0 in Y0S:
        for u0 in U0S:
            y_raw, u_raw = plan.raw("y", y0), plan.raw(plan.output, u0)
            got = fixed.emulate_init(plan, y_raw, u_raw)
            want = ref.initial_state(y_raw * plan.lsb("y"), u_raw * plan.lsb(plan.output))
            for k in plan.states:
                assert abs(got[k] * plan.lsb(k) - float(want[k])) <= 1.5 * plan.lsb(k), (k, y0, u0)


INIT_HARNESS = r"""
#include <stdint.h>
#include <stdio.h>
#include "{prefix}.h"
int main(void)
{{
    static const int32_t k[] = {{ INT32_MIN, INT32_MIN + 1, -1073741824, -1, 0, 1, 12345, 1073741824,
                                 INT32_MAX - 1, INT32_MAX }};
    size_t i, j;
    for (i = 0U; i < sizeof k / sizeof k[0]; i++) {{
        for (j = 0U; j < sizeof k / sizeof k[0]; j++) {{
            {prefix}_state_t st;
            {prefix}_init(&st, k[i], k[j]);
            printf("%ld %ld{fmt}\n", (long)k[i], (long)k[j]{args});
            (void){prefix}_step(&st, k[i], k[j], k[i], k[j]);
        }}
    }}
    return 0;
}}
"""


@pytest.mark.parametrize("kind", KINDS)
def test_fixed_init_of_extreme_raw_inputs_is_defined(builds, kind, tmp_path):
    """Every raw y0, u0 (int32 corners included) under -fsanitize=undefined,address without
    recovery: no report, the state equals the integer model's and lies in its proved range."""
    r, _ = builds["fixed", kind]
    plan, prefix = r.plan, r.law.prefix
    write_output(list(r.files), tmp_path / "c")
    src = tmp_path / "harness.c"
    src.write_text(INIT_HARNESS.format(prefix=prefix, fmt=" %ld" * len(plan.states),
                                       args="".join(f", (long)st.{s}" for s in plan.states)))
    exe = tmp_path / "harness"
    proc = subprocess.run(["gcc", *STRICT, "-O1", "-g", "-fsanitize=undefined,address", "-fno-sanitize-recover=all",
                           f"-I{tmp_path / 'c'}", str(src), str(tmp_path / "c" / f"{prefix}.c"), "-o", str(exe)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and "runtime error" not in run.stderr, run.stderr
    lines = run.stdout.splitlines()
    assert len(lines) == 100
    for line in lines:
        y0, u0, *vals = (int(v) for v in line.split())
        assert dict(zip(plan.states, vals)) == fixed.emulate_init(plan, y0, u0), line
        for s, v in zip(plan.states, vals):
            iv = plan.ranges[s]
            assert iv.lo - plan.lsb(s) <= v * plan.lsb(s) <= iv.hi + plan.lsb(s), (s, line)


# ------------------------------------------------------------------------------ the simulators
def test_every_loop_starts_held_and_passes_that_pressure(cfg, builds):
    """C loop, Python loop over the same build, float64 reference loop: the muscle starts at rest
    at x0 held by its equilibrium pressure p0, and the controller's state is init(y0, p0)."""
    r, mod = builds["float32", "eso-stc"]
    lm = LoopModule(mod, r)
    x0, p0 = _start(cfg, cfg.plant, cfg.reference.offset)
    assert p0 == pytest.approx(1.1769, abs=1e-4)
    for run in (lm.run_c(cfg, 0.05), lm.run_python(cfg, 0.05), run_reference(cfg, r.law, 0.05)):
        assert run.x[0] == x0 and run.pressure[0] == p0 and run.xdot[0] == 0.0
        assert run.model_state("d_hat")[0] == pytest.approx(-cfg.controller.g0 * p0, rel=1e-6)
        assert run.states["x1_hat"][0] == pytest.approx(run.y[0], abs=1e-9)
    # the firmware's configured initial pressure is the same p0 (board_config.h)
    board = firmware.board_values(cfg, BOARDS["cortex-m4f"])
    assert np.float32(board["initial_bar"]) == np.float32(p0) == np.float32(initial_command(cfg))


@pytest.mark.parametrize("load", PAPER_LOADS)
def test_whole_run_error_b_with_the_paper_gains(cfg, load, cache_env):
    """The paper's ESO-STC on the nominal plant: whole-run Error_b <= 4e-4 m at 0, 1.5 and 2.5 kg
    (2.3e-3 .. 2.5e-3 m with the cold start d_hat(0) = 0), and settled within the quality target."""
    c, run = experiments.Simulator(cfg).run("eso-stc", load, 8.0)
    ea, eb = tracking_errors(run)
    assert eb <= 4e-4, eb
    eas, ebs = tracking_errors(run, start=1.0 / cfg.reference.frequency)
    assert eas <= 1e-4 and ebs <= 2e-4, (eas, ebs)
    assert abs(run.u[0] - run.pressure[0]) < 0.1          # no drop at the start (cold start: 0.05 bar)


def test_baselines_start_bumpless_too(cfg, cache_env):
    """STC (v = -g0 u0) and PID (i = u0): whole-run Error_b 2.1e-2 -> 1.8e-3 m and 3.7e-3 -> 8.4e-4 m."""
    sim = experiments.Simulator(cfg)
    limits = {"stc": 2.5e-3, "pid": 1.0e-3}
    for kind, lim in limits.items():
        _, run = sim.run(kind, 0.0, 8.0)
        assert tracking_errors(run)[1] <= lim, kind
        assert abs(run.u[0] - run.pressure[0]) < 0.1, kind


def test_fixed_point_loop_starts_bumpless(cfg, builds):
    r, mod = builds["fixed", "eso-stc"]
    run = LoopModule(mod, r).run_c(cfg, 8.0)
    assert tracking_errors(run)[1] <= 4e-4
    x0, p0 = _start(cfg, cfg.plant, cfg.reference.offset)
    d = r.law.states[2].name                            # d_hat, or d_bar = d_hat / g0 (codegen.transform)
    lsb = r.plan.lsb(d) * (cfg.controller.g0 if d != "d_hat" else 1.0)
    assert run.model_state("d_hat")[0] == pytest.approx(-cfg.controller.g0 * p0, abs=2 * lsb + 1e-4)


@pytest.mark.parametrize("fmt", list(FORMATS))
@pytest.mark.slow
def test_cmocka_test_catches_a_cold_start(cfg, fmt, tmp_path):
    """The generated cmocka test (--tests) fails when the init leaves d_hat at 0 (the cold start)."""
    r = rendered_for(with_target(cfg, FORMATS[fmt]), "eso-stc")
    held = r.law.states[2].name          # d_hat, or d_bar = d_hat / g0 (codegen.transform)
    assert held in ("d_hat", "d_bar")
    files = list(r.files) + [render_tests(cfg, r)]
    d = tmp_path / "c"
    write_output(files, d)
    src = (d / "esostc.c").read_text()
    # the cold start: d_hat overwritten with 0 at the end of esostc_init()
    cold, n = re.subn(r"(void esostc_init\(.*?\n)\}", rf"\1    st->{held} = 0;\n}}", src, count=1, flags=re.S)
    assert n == 1 and cold != src
    for text, ok in ((src, True), (cold, False)):
        (tmp_path / "esostc.c").write_text(text)
        exe = tmp_path / "t"
        proc = subprocess.run(["gcc", *STRICT, "-ffp-contract=off", "-O1", f"-I{d}", str(d / "esostc_test.c"),
                               str(tmp_path / "esostc.c"), "-lcmocka", "-lm", "-o", str(exe)],
                              capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
        out = run.stdout + run.stderr
        assert (run.returncode == 0) == ok, out
        if not ok:
            assert "[  FAILED  ] test_first_command_is_u0" in out and "[  FAILED  ] test_init" in out, out
