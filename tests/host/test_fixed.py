"""Fixed-point code generation: ranges, no overflow, accuracy bound, integer-only output, profiles."""
from __future__ import annotations

import itertools
import math
import re
import subprocess

import pytest

from codegen.config import load_config
from codegen.emit import write_output
from codegen.formats import fixed
from codegen.formats.fixed import Interval
from codegen.pipeline import with_target
from host_sim.checks.verify import verify, verify_config
from host_sim.loop.closed_loop_module import build_closed_loop
from host_sim.loop.simulate import rendered_for

from helpers import PAPER, STRICT, compile_c, paper_text, run_cli, write_config

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.riscv, pytest.mark.unicorn]


@pytest.fixture(scope="module")
def m0(tmp_path_factory, cache_env):
    cfg = with_target(load_config(PAPER), "cortex-m0plus")
    r = rendered_for(cfg)
    out = tmp_path_factory.mktemp("q") / "c"
    write_output(list(r.files), out)
    return cfg, r, out, build_closed_loop(out, r.law.prefix, fixed=True)


def test_interval_arithmetic_by_hand():
    x, y = Interval(1.0, 2.0), Interval(-1.0, 4.0)
    # 2x - 3y: [2, 4] + [-12, 3] = [-10, 7]
    iv = x.scale(2.0) + y.scale(-3.0)
    assert (iv.lo, iv.hi) == (-10.0, 7.0)
    # x * y: corners 1*-1, 1*4, 2*-1, 2*4 -> [-2, 8]
    p = x * y
    assert (p.lo, p.hi) == (-2.0, 8.0)
    assert Interval(-3.0, 9.0).clip(0.0, 6.0) == Interval(0.0, 6.0)


def test_plan_ranges_match_hand_derivation(m0):
    cfg, r, _, _ = m0
    plan, c = r.plan, cfg.controller
    R = plan.ranges
    ylo, yhi = cfg.ranges.y
    rlo, rhi = cfg.ranges.r
    # e = y - x1_hat, ey = y - r, e2 = x2_hat - r_dot, s = c1 ey + e2
    assert R["e"] == Interval(ylo - R["x1_hat"].hi, yhi - R["x1_hat"].lo)
    assert R["ey"] == Interval(ylo - rhi, yhi - rlo)
    assert R["e2"].lo == pytest.approx(R["x2_hat"].lo - cfg.ranges.r_dot[1])
    assert R["e2"].hi == pytest.approx(R["x2_hat"].hi - cfg.ranges.r_dot[0])
    assert R["s"].hi == pytest.approx(c.c1 * R["ey"].hi + R["e2"].hi)
    assert R["s"].lo == pytest.approx(c.c1 * R["ey"].lo + R["e2"].lo)
    sq = next(op.target for op in plan.ops if op.kind == "sqrt_abs")
    assert R[sq].lo == 0.0 and R[sq].hi == pytest.approx(math.sqrt(R["s"].mag))
    assert R["u"] == Interval(c.u_min, c.u_max)
    # every proved range fits its format with the headroom bit to spare
    for name, iv in R.items():
        assert iv.mag * 2.0 ** plan.frac[name] <= 2 ** 30, name


def test_state_ranges_cover_the_simulation(m0):
    """States: simulated ranges widened by the documented margin, positions cover the sensor range."""
    cfg, r, _, _ = m0
    R = r.plan.ranges
    assert R["x1_hat"].lo <= cfg.ranges.y[0] and R["x1_hat"].hi >= cfg.ranges.y[1]
    # the paper's nominal run needs d_hat down to about -230 m/s^2 (d* of the muscle), stored in bar
    # as d_bar = d_hat / g0 (the merged observer input, codegen.transform)
    assert R["d_bar"].lo * cfg.controller.g0 < -300.0


def test_corners_never_saturate_inside(m0):
    """Inputs and states at every corner of their ranges: no internal saturation, C == model."""
    cfg, r, out, mod = m0
    plan = r.plan
    lib, ffi = mod.lib, mod.ffi
    st = ffi.new("esostc_state_t *")
    names_in, names_st = list(plan.inputs), list(plan.states)
    count = 0
    for ins in itertools.product(*[(plan.ranges[k].lo, plan.ranges[k].hi) for k in names_in]):
        for sts in itertools.product(*[(plan.ranges[k].lo, plan.ranges[k].hi) for k in names_st]):
            raw_in = {k: plan.raw(k, v) for k, v in zip(names_in, ins)}
            raw_st = {k: plan.raw(k, v) for k, v in zip(names_st, sts)}
            u, nxt, env, sats = fixed.emulate(plan, raw_st, raw_in)
            assert sats == 0
            for k in names_st:
                setattr(st, k, raw_st[k])
            assert lib.esostc_step(st, raw_in["y"], raw_in["r"], raw_in["r_dot"], raw_in["r_ddot"]) == u
            assert {k: getattr(st, k) for k in names_st} == nxt
            count += 1
    assert count == 256


def test_fixed_verify_within_printed_bound(m0, cache_env):
    cfg, r, out, mod = m0
    res = verify(r, cfg, mod)
    assert res.passed, "\n".join(res.lines)
    text = "\n".join(res.lines)
    assert "0 mismatches; internal saturations: 0" in text
    bound = float(re.search(r"per-step error bound of u against float64: ([0-9.e+-]+) bar", text).group(1))
    assert 0.0 < bound < cfg.ranges.max_command_error
    ea_q, ea_f = (float(x) for x in re.search(r"Error_a  fixed ([0-9.e+-]+) m   float32 ([0-9.e+-]+) m", text).groups())
    assert abs(ea_q - ea_f) <= 0.01 * ea_f      # the accuracy class: within 1 % of float32 (verify gates at 5 %)


def test_perturbed_multiplier_is_caught(m0, tmp_path, cache_env):
    cfg, r, out, _ = m0
    src = (out / "esostc.c").read_text()
    m = re.search(r"st->d_bar = d_bar \+ .*? \* (\d+)U", src, re.S)   # a multiplier of the update (one term a line)
    bad = src[:m.start(1)] + str(int(m.group(1)) + 1) + src[m.end(1):]
    d = tmp_path / "bad"
    d.mkdir()
    (d / "esostc.h").write_text((out / "esostc.h").read_text())
    (d / "esostc.c").write_text(bad)
    res = verify(r, cfg, build_closed_loop(d, "esostc", fixed=True))
    failed = {c.name for c in res.checks if not c.ok}
    assert "open-loop bit-exact model" in failed


def test_m0plus_output_is_integer_only(tmp_path, capsys, cache_env):
    out = tmp_path / "m0"
    rc, stdout, err = run_cli(capsys, "generate", "--config", PAPER, "--target", "cortex-m0plus", "--out", out)
    assert rc == 0, err
    for f in out.iterdir():
        code = re.sub(r"/\*.*?\*/", "", f.read_text(), flags=re.S)
        assert not re.search(r"\b(float|double)\b", code), f.name
        assert "math.h" not in code
    assert re.search(r"esostc\.c\s+\.text\s+\d+\s+\.data\s+0\s+\.bss\s+0", stdout), stdout
    proc = compile_c("gcc", STRICT + ["-O2"], out / "esostc.c", tmp_path / "h.o")
    assert proc.returncode == 0 and not proc.stderr, proc.stderr
    obj = tmp_path / "m0.o"
    proc = compile_c("arm-none-eabi-gcc", STRICT + ["-O2", "-mcpu=cortex-m0plus", "-mthumb", "-mfloat-abi=soft"],
                     out / "esostc.c", obj)
    assert proc.returncode == 0 and not proc.stderr, proc.stderr
    nm = subprocess.run(["arm-none-eabi-nm", str(obj)], capture_output=True, text=True).stdout
    assert not re.search(r"__aeabi_[fd]|__(add|sub|mul|div)[sd]f3", nm), nm   # no soft-float helpers


@pytest.mark.parametrize("target,fmt", [("cortex-m4f", "float32"), ("cortex-m7", "float32"),
                                        ("cortex-m3", "fixed"), ("cortex-m0plus", "fixed"), ("rv32imac", "fixed")])
@pytest.mark.slow
def test_every_profile_compiles_strict_and_reports_size(tmp_path, capsys, cache_env, target, fmt):
    rc, stdout, err = run_cli(capsys, "generate", "--config", PAPER, "--target", target, "--out", tmp_path / "o",
                              "--controller", "all")
    assert rc == 0, err
    assert f"target {target}" in stdout and f"), {fmt}:" in stdout
    assert "-ffp-contract=off" in stdout and "-Werror" in stdout
    sizes = re.findall(r"(\S+\.c)\s+\.text\s+(\d+)", stdout)
    assert {s for s, _ in sizes} == {"esostc.c", "esostc_stc.c", "esostc_pid.c"}
    assert all(int(t) > 100 for _, t in sizes)


def test_infeasible_ranges_are_refused(tmp_path, capsys, cache_env):
    cfg = write_config(tmp_path, paper_text().replace("r_ddot = [-10.0, 10.0]", "r_ddot = [-1.0e9, 1.0e9]"))
    rc, out, err = run_cli(capsys, "generate", "--config", cfg, "--target", "cortex-m0plus", "--out", tmp_path / "o")
    assert rc == 2 and "ranges.max_command_error" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()
    # the same ranges are fine in float32
    rc, out, err = run_cli(capsys, "generate", "--config", cfg, "--target", "cortex-m4f", "--out", tmp_path / "f")
    assert rc == 0, err


def test_fixed_generation_is_deterministic(tmp_path, capsys, cache_env):
    for name in ("a", "b"):
        assert run_cli(capsys, "generate", "--config", PAPER, "--target", "cortex-m3", "--out", tmp_path / name)[0] == 0
    for f in ("esostc.c", "esostc.h"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()


@pytest.mark.parametrize("kind", ["eso-stc", "pid"])
@pytest.mark.slow
def test_bound_covers_input_limits_off_the_lsb_grid(tmp_path, kind):
    # y in [-0.1, 0.3] is no multiple of its LSB: the C limits at the nearest raw value, the
    # reference at the real limit, and the open-loop vectors go 10 % beyond: the bound must hold
    text = paper_text().replace("y = [-0.05, 0.2]", "y = [-0.1, 0.3]")
    text = re.sub(r"^sensor_min = -0\.05 ", "sensor_min = -0.1 ", text, flags=re.M)
    text = re.sub(r"^sensor_range = 0\.25 ", "sensor_range = 0.4 ", text, flags=re.M)
    cfg = with_target(load_config(write_config(tmp_path, text)), "cortex-m0plus")
    assert cfg.ranges.y == (-0.1, 0.3)
    res, _ = verify_config(cfg, kind)
    assert res.passed, "\n".join(res.lines)


@pytest.mark.parametrize("variant", ["T=0.0005", "T=0.002", "tuned"])
@pytest.mark.slow
def test_other_sample_times_and_gains_verify_within_the_accuracy_class(tmp_path, variant):
    # the fixed-point lowering holds beyond the paper's config: 0.5 and 2 ms, the tuned gains
    if variant == "tuned":
        path = PAPER.parent / "tuned.toml"
    else:
        t = variant.split("=")[1]
        text = re.sub(r"^sample_time = 0\.001 ", f"sample_time = {t} ", paper_text(), flags=re.M)
        path = write_config(tmp_path, text)
    cfg = with_target(load_config(path), "cortex-m0plus")
    if variant != "tuned":
        assert cfg.controller.sample_time == float(variant.split("=")[1])
    res, _ = verify_config(cfg, "eso-stc")
    text = "\n".join(res.lines)
    assert res.passed, text
    ea_q, ea_f = (float(x) for x in re.search(r"Error_a  fixed ([0-9.e+-]+) m   float32 ([0-9.e+-]+) m", text).groups())
    assert abs(ea_q - ea_f) <= 0.01 * ea_f
    bound = float(re.search(r"per-step error bound of u against float64: ([0-9.e+-]+) bar", text).group(1))
    assert bound <= 1e-5


@pytest.mark.parametrize("gain", ["ki", "kd"])
@pytest.mark.slow
def test_pid_with_a_zero_gain_verifies(tmp_path, gain):
    # a zero gain removes the term that read a local (the anti-windup gate, the derivative): the
    # local goes too, so the C (float32 for the range simulation, and fixed point) has no unused variable
    text = re.sub(rf"^{gain} = [0-9.]+ ", f"{gain} = 0.0 ", paper_text(), flags=re.M)
    cfg = with_target(load_config(write_config(tmp_path, text)), "cortex-m0plus")
    assert getattr(cfg.pid, gain) == 0.0
    res, _ = verify_config(cfg, "pid")
    assert res.passed, "\n".join(res.lines)


@pytest.mark.slow
def test_a_float_noise_coefficient_needs_no_product(tmp_path):
    # tustin at 1.2 ms with wide ranges leaves d_bar_next a 1e-18 x2_hat term: below any 32-bit
    # product's resolution, it is folded into the sum's constant (form "zero") instead of failing
    text = re.sub(r"^sample_time = 0\.001 ", "sample_time = 0.0012 ", paper_text(), flags=re.M)
    text = re.sub(r'^discretization = "zoh"', 'discretization = "tustin"', text, flags=re.M)
    for old, new in (("y = [-0.05, 0.2]", "y = [-0.2, 0.6]"), ("r = [0.0, 0.2]", "r = [-0.1, 0.5]"),
                     ("r_dot = [-0.5, 0.5]", "r_dot = [-1.5, 0.8]"),
                     ("r_ddot = [-10.0, 10.0]", "r_ddot = [-25.0, 7.0]")):
        text = text.replace(old, new)
    text = re.sub(r"^sensor_min = -0\.05 ", "sensor_min = -0.2 ", text, flags=re.M)
    text = re.sub(r"^sensor_range = 0\.25 ", "sensor_range = 0.8 ", text, flags=re.M)
    cfg = with_target(load_config(write_config(tmp_path, text)), "cortex-m0plus")
    r = rendered_for(cfg, "eso-stc")
    assert any(t.form == "zero" for op in r.plan.ops for t in op.terms)
    res, _ = verify_config(cfg, "eso-stc")
    assert res.passed, "\n".join(res.lines)
