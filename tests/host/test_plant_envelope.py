"""The plant's external force, Coulomb friction and valve gain (issue 24), and the [envelope] cases that
drive them: C == Python bit for bit, closed forms where there are (a constant force shifts the rest position
by F / k, a valve gain scales the target), the smoothed friction against DOP853, the cases' inputs, and the
config's refusals.
"""
from __future__ import annotations

import csv
import dataclasses
import math
import re
import tomllib

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from codegen.config import ConfigError, load_config, parse_config, robust_duration
from codegen.config.write import config_table, config_to_toml
from host_sim.loop.excitation import excitation
from host_sim.loop.plant import PmaPlant, auto_steps, c_x0, params_to_c, static_equilibrium
from host_sim.studies.robust import column_parts, loop_module, run_robust, sample_config
from host_sim.studies.robust_text import summary_lines

from helpers import PAPER, paper_text_without_envelope, run_cli

pytestmark = [pytest.mark.cc]

CFG = load_config(PAPER)
T = CFG.controller.sample_time


def both(clib, plant_cfg, cmds, forces, p0=1.6):
    """(Python x, v; C x, v) after each period of ``cmds`` with ``forces`` (N) held over each."""
    py = PmaPlant(plant_cfg, T)
    x0 = static_equilibrium(plant_cfg, p0)
    py.reset(x0, p0)
    ffi, lib = clib.ffi, clib.lib
    prm = ffi.new("pma_plant_params_t *", params_to_c(plant_cfg))
    st = ffi.new("pma_plant_t *")
    lib.pma_plant_init(st, prm, T, c_x0(x0), p0)
    out = np.empty((len(cmds), 4))
    for k, (u, f) in enumerate(zip(cmds, forces)):
        py.set_force(f)
        lib.pma_plant_set_force(st, f)
        py.step(u)
        lib.pma_plant_step(st, u)
        out[k] = (py.x, py.xdot, lib.pma_plant_x(st), lib.pma_plant_xdot(st))
    return out


def chirp(n):
    return [1.6 + 1.0 * math.sin(2 * math.pi * (0.5 + 6.0 * k * T) * k * T) for k in range(n)]


@pytest.mark.parametrize("changes", [
    {"friction": 30.0},
    {"friction": 12.0, "friction_velocity": 0.004, "valve_tau": 0.01, "delay": 0.0013},
    {"valve_gain": 0.85, "valve_tau": 0.005},
    {"valve_gain": 1.2, "friction": 5.0, "valve_rate": 40.0, "valve_tau": 0.004, "load": 2.5},
])
def test_c_equals_python_bit_for_bit_with_force_friction_and_gain(clib, changes):
    cfg = dataclasses.replace(CFG.plant, **changes)
    n = 600
    forces = [0.0 if k < 200 else (-40.0 if k < 400 else 15.0 * math.sin(0.05 * k)) for k in range(n)]
    got = both(clib, cfg, chirp(n), forces)
    assert np.array_equal(got[:, :2], got[:, 2:])
    assert np.all(np.isfinite(got))


def test_defaults_leave_the_plain_model_bit_for_bit(clib):
    """No force, no friction, gain 1: the same numbers as a plant that never heard of them (the
    operations are skipped, and 1.0 * u is u)."""
    plain = both(clib, CFG.plant, chirp(300), [0.0] * 300)
    py = PmaPlant(CFG.plant, T)
    py.reset(static_equilibrium(CFG.plant, 1.6), 1.6)
    xs = []
    for u in chirp(300):
        py.step(u)
        xs.append(py.x)
    assert np.array_equal(plain[:, 0], np.array(xs))


def test_a_constant_force_moves_the_rest_position_by_f_over_k(clib):
    """Ideal valve, constant pressure, a force F from period 0: the muscle settles F / (k0 + k1 P) away
    (the exact constant-pressure path; no friction)."""
    p, f = 2.0, -60.0
    got = both(clib, CFG.plant, [p] * 4000, [f] * 4000, p0=p)
    k = CFG.plant.k0 + CFG.plant.k1 * p
    expected = static_equilibrium(CFG.plant, p) + f / k
    assert abs(got[-1, 2] - expected) < 1e-12 and abs(got[-1, 0] - expected) < 1e-12


def test_the_valve_gain_scales_the_delivered_pressure(clib):
    cfg = dataclasses.replace(CFG.plant, valve_gain=0.8)
    got = both(clib, cfg, [2.5] * 4000, [0.0] * 4000, p0=2.0)
    assert abs(got[-1, 2] - static_equilibrium(cfg, 0.8 * 2.5)) < 1e-12
    ideal = dataclasses.replace(CFG.plant, valve_gain=2.0)    # clamped at p_max
    got = both(clib, ideal, [4.0] * 4000, [0.0] * 4000, p0=2.0)
    assert abs(got[-1, 2] - static_equilibrium(ideal, ideal.p_max)) < 1e-12


def test_friction_follows_dop853_within_1e9_m(clib):
    """The ideal valve (piecewise constant pressure) with 30 N of smoothed friction: every period against
    DOP853 (rtol 1e-12) of m x'' = F(P) - b(dir) v - k(P) x - F_c tanh(v / v_c), restarted at each
    velocity zero on the other damping branch."""
    cfg = dataclasses.replace(CFG.plant, friction=30.0, friction_velocity=0.002)
    n = 500
    cmds = chirp(n)
    got = both(clib, cfg, cmds, [0.0] * n)
    m = cfg.mass + cfg.load
    mg = m * cfg.gravity
    x, v = static_equilibrium(cfg, 1.6), 0.0
    ref = []
    for u in cmds:
        p = min(max(u, cfg.p_min), cfg.p_max)
        t, t_end = 0.0, T
        while t < t_end:
            up = v > 0 or (v == 0 and cfg.f0 + cfg.f1 * p - mg - (cfg.k0 + cfg.k1 * p) * x >= 0)
            b = cfg.b0i if up else cfg.b0d

            def rhs(_, z, b=b):
                return [z[1], (cfg.f0 + cfg.f1 * p - mg - b * z[1] - (cfg.k0 + cfg.k1 * p) * z[0]
                               - cfg.friction * math.tanh(z[1] / cfg.friction_velocity)) / m]

            def zero(_, z, s=1.0 if up else -1.0):
                return z[1] + s * 1e-18
            zero.terminal = True
            sol = solve_ivp(rhs, (t, t_end), [x, v], method="DOP853", rtol=1e-12, atol=1e-16, events=zero)
            if sol.status == 1:
                t, x, v = float(sol.t_events[0][0]), float(sol.y_events[0][0][0]), 0.0
            else:
                t, x, v = t_end, float(sol.y[0, -1]), float(sol.y[1, -1])
        ref.append(x)
    err = float(np.max(np.abs(got[:, 2] - np.array(ref))))
    print(f"friction 30 N over 2 mm/s: {auto_steps(cfg, T)} RK4 steps a period, max |x - x_DOP853| = {err:.2e} m")
    assert auto_steps(cfg, T) > 4          # the friction's slope made the steps finer
    assert err <= 1e-9


# ------------------------------------------------------------------------------------- [envelope]

ENVELOPE = """
[[envelope.case]]
name = "sine-1hz"
frequency = 1.0

[[envelope.case]]
name = "force-step"
force = "step"
force_amplitude = -60.0
force_at = 5.0

[[envelope.case]]
name = "step-up"
reference = "step"
offset = 0.01
amplitude = 0.01
step_at = 2.0
step_rise = 0.5
friction = 30.0
sensor_noise = 5e-6
"""


def envelope_cfg(extra: str = ENVELOPE):
    return parse_config(tomllib.loads(paper_text_without_envelope() + extra))


def test_cases_give_their_reference_force_and_settled_window():
    cfg = envelope_cfg()
    fast, step_force, step_up = cfg.envelope.cases
    ex = excitation(cfg, 8.0, fast)
    w = 2 * math.pi * 1.0
    assert np.allclose(ex.r, 0.015 * np.sin(w * ex.t) + 0.015, atol=1e-15)
    assert np.allclose(ex.r_ddot, -0.015 * w * w * np.sin(w * ex.t), atol=1e-12)
    assert ex.force is None and ex.t[ex.settled_from] == pytest.approx(1.0)
    ex = excitation(cfg, 8.0, step_force)
    assert ex.force[ex.t < 5.0 - 1e-9].max() == 0.0 and np.all(ex.force[ex.t >= 5.0 - 1e-9] == -60.0)
    ex = excitation(cfg, 8.0, step_up)
    assert ex.r[0] == 0.01 and ex.r[-1] == pytest.approx(0.02)
    # the quintic's velocity integrates to the height, its acceleration to zero
    assert np.sum(ex.r_dot) * T == pytest.approx(0.01, rel=1e-6)
    assert abs(np.sum(ex.r_ddot) * T) < 1e-9
    assert ex.t[ex.settled_from] == pytest.approx(2.0)
    base = excitation(cfg, 8.0, None)
    assert base.force is None and base.t[base.settled_from] == pytest.approx(4.0)


def test_a_force_step_and_friction_reach_the_closed_loop(cache_env):
    """The C loop takes a case's force and plant changes: the traced run equals the metrics-only one bit
    for bit, and a -60 N step makes the settled error larger than without it."""
    cfg = envelope_cfg()
    lm = loop_module(cfg, "eso-stc")
    plain, _ = lm.run_metrics(cfg, 8.0)
    for case in cfg.envelope.cases:
        m, diverged = lm.run_metrics(cfg, 8.0, case=case)
        run = lm.run_c(cfg, 8.0, case=case)
        assert diverged is None
        err = np.abs(run.r - run.x)
        ex = excitation(cfg, 8.0, case)
        assert m[3] == float(np.max(err[ex.settled_from:]))     # settled Error_b
        assert m[1] == float(np.max(err))
    forced, _ = lm.run_metrics(cfg, 8.0, case=cfg.envelope.cases[1])
    assert forced[3] > 1.5 * plain[3]


def test_the_envelope_round_trips_through_the_writers():
    cfg = envelope_cfg()
    again = parse_config(config_table(cfg))
    assert again.envelope == cfg.envelope
    assert parse_config(tomllib.loads(config_to_toml(cfg))).envelope == cfg.envelope
    assert cfg.codegen_hash() == load_config(PAPER).codegen_hash()      # the envelope emits nothing


@pytest.mark.parametrize("extra, field, words", [
    ('[[envelope.case]]\nfrequency = 1.0\n', "envelope.case[0].name", "missing"),
    ('[[envelope.case]]\nname = "Fast"\n', "envelope.case[0].name", "not a case name"),
    ('[[envelope.case]]\nname = "a"\n[[envelope.case]]\nname = "a"\n', "envelope.case[1].name", "two cases"),
    ('[[envelope.case]]\nname = "a"\nfrequncy = 1.0\n', "envelope.case[0].frequncy", "did you mean 'frequency'"),
    ('[[envelope.case]]\nname = "a"\nreference = "trapezoid"\n', "envelope.case[0].reference", "ramp"),
    ('[[envelope.case]]\nname = "a"\namplitude = 0.5\n', "envelope.case[0].amplitude", "ranges.r"),
    ('[[envelope.case]]\nname = "a"\nfrequency = 20.0\n', "envelope.case[0].frequency", "ranges.r_dot"),
    ('[[envelope.case]]\nname = "a"\nreference = "step"\nstep_at = 7.9\n', "envelope.case[0].step_at", "after"),
    ('[[envelope.case]]\nname = "a"\nforce = "sine"\nforce_at = 9.0\n', "envelope.case[0].force_at", "inside"),
    ('[[envelope.case]]\nname = "a"\nforce_amplitude = 5.0\n', "envelope.case[0].force_amplitude", "none"),
    ('[[envelope.case]]\nname = "a"\nsensor_noise = 0.5\n', "envelope.case[0].sensor_noise", "sensor span"),
    ('[[envelope.case]]\nname = "a"\nfriction = -1.0\n', "envelope.case[0].friction", "negative"),
    ('[envelope]\ncases = 3\n', "envelope.cases", "unknown key"),
    # a case over ranges (the grid of its points)
    ('[[envelope.case]]\nname = "a"\nfrequency = [0.25, 1.0]\n', "envelope.case[0].points", "points = 2 or more"),
    ('[[envelope.case]]\nname = "a"\npoints = 3\n', "envelope.case[0].points", "no key is a range"),
    ('[[envelope.case]]\nname = "a"\nfrequency = [0.25]\npoints = 2\n', "envelope.case[0].frequency", "two"),
    ('[[envelope.case]]\nname = "a"\nfrequency = [1.0, 0.25]\npoints = 2\n', "envelope.case[0].frequency", "empty"),
    ('[[envelope.case]]\nname = "a"\nforce_at = [1.0, 2.0]\npoints = 2\n', "envelope.case[0].force_at",
     "cannot be a range"),
    ('[[envelope.case]]\nname = "a"\nfrequency = [0.25, 1.0]\namplitude = [0.001, 0.01]\npoints = 9\n',
     "envelope.case[0].points", "at most 64"),
    # the point that breaks a rule is named: sweep-2 (20.1 Hz) leaves [ranges] r_dot
    ('[[envelope.case]]\nname = "sweep"\nfrequency = [0.25, 40.0]\npoints = 3\n', "envelope.case[0][2].frequency",
     "ranges.r_dot"),
    ('[[envelope.case]]\nname = "' + "a" * 31 + '"\nfrequency = [0.25, 1.0]\npoints = 2\n', "envelope.case[0].name",
     "too long"),
])
def test_a_bad_case_is_one_line_naming_the_field(extra, field, words):
    with pytest.raises(ConfigError) as exc:
        envelope_cfg(extra)
    assert exc.value.field == field, str(exc.value)
    assert words in exc.value.reason and "\n" not in str(exc.value)


def test_plant_keys_of_the_richer_muscle_are_validated_and_sampleable():
    text = paper_text_without_envelope()
    with pytest.raises(ConfigError) as exc:
        parse_config(tomllib.loads(re.sub(r"^valve_gain = 1\.0", "valve_gain = 0.0", text, count=1, flags=re.M)))
    assert exc.value.field == "plant.valve_gain"
    text = re.sub(r"^\[uncertainty\]$", "[uncertainty]\nfriction = [0.0, 30.0]\nvalve_gain = [0.9, 1.1]", text,
                  count=1, flags=re.M)
    cfg = parse_config(tomllib.loads(text))
    assert "friction" in cfg.uncertainty.keys and "valve_gain" in cfg.uncertainty.keys


# ------------------------------------------------------------------------------------- robust over the envelope

@pytest.mark.dask
def test_robust_runs_every_sample_on_the_reference_and_each_case(capsys, tmp_path, cache_env):
    """``esostc robust`` on a config with three cases: runs.csv has a column (controller@case) per case with
    every sample, each row's metrics those of the plant of that sample run on that case directly, and the
    summary a line per case naming its worst sample."""
    cfg_path = tmp_path / "env.toml"
    cfg_path.write_text(paper_text_without_envelope() + ENVELOPE)
    out = tmp_path / "study"
    rc, stdout, err = run_cli(capsys, "robust", "--config", cfg_path, "--samples", "3", "--workers", "1",
                              "--out", out, "--quiet")
    cfg = load_config(cfg_path)
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert rc == (0 if all(r["ok"] == "true" for r in rows) else 1), err   # exit 1 iff a run misses its spec
    columns = ["eso-stc", *(f"eso-stc@{c.name}" for c in cfg.envelope.cases)]
    assert [r["controller"] for r in rows] == [c for c in columns for _ in range(3)]
    lm = loop_module(cfg, "eso-stc")
    dur = robust_duration(cfg)
    for row in rows:
        _, case = column_parts(cfg, row["controller"])
        i = int(row["sample"])
        m, _ = lm.run_metrics(sample_config(cfg, i), dur, case=case)
        assert float(row["error_b_settled"]) == m[3] and float(row["command_rate_rms"]) == m[4]
    summary = (out / "summary.md").read_text()
    for c in cfg.envelope.cases:
        assert f"ESO-STC @ {c.name}" in summary
    assert (out / "worst_eso-stc@force-step.png").is_file()


@pytest.mark.dask
def test_a_case_has_its_own_spec(cache_env):
    """A case's error_b_max judges its column only: a spec no run meets fails every run of that case and none
    of the [reference]'s, and the summary names the case's spec."""
    cfg = envelope_cfg(ENVELOPE.replace('name = "force-step"\n', 'name = "force-step"\nerror_b_max = 1e-9\n'))
    result = run_robust(cfg, ("eso-stc",), samples=3, workers=1, progress=False)
    assert result.failures("eso-stc") == 0 and result.failures("eso-stc@force-step") == 3
    assert "error_b_settled" in result.reason("eso-stc@force-step", 0) and "> 1e-09" in result.reason(
        "eso-stc@force-step", 0)
    text = "\n".join(summary_lines(result))
    assert "ESO-STC @ force-step: 3 of 3 samples fail the spec (this case's: Error_a <= 0.001 m, Error_b <= 1e-09 m)" \
        in text


@pytest.mark.parametrize("changes", [
    {"valve_backlash": 0.3, "valve_tau": 0.006, "delay": 0.0012},
    {"valve_rate": 60.0, "valve_rate_exhaust": 15.0, "valve_tau": 0.004},
    {"valve_rate": 40.0, "valve_rate_exhaust": 0.0, "valve_backlash": 0.1, "friction": 8.0},
])
def test_c_equals_python_with_the_valve_hysteresis_and_exhaust_slew(clib, changes):
    cfg = dataclasses.replace(CFG.plant, **changes)
    got = both(clib, cfg, chirp(500), [0.0] * 500)
    assert np.array_equal(got[:, :2], got[:, 2:])


def test_the_hysteresis_band_holds_the_target_until_the_command_leaves_it(clib):
    """Ideal valve, band 0.5 bar from 2.0 bar: 2.2 keeps 2.0, 2.5 moves it to 2.25, 2.3 keeps that, 1.9
    moves it to 2.15: each held long enough, the muscle rests at that pressure's equilibrium."""
    cfg = dataclasses.replace(CFG.plant, valve_backlash=0.5)
    py = PmaPlant(cfg, T)
    py.reset(static_equilibrium(cfg, 2.0), 2.0)
    for u, target in ((2.2, 2.0), (2.5, 2.25), (2.3, 2.25), (1.9, 2.15)):
        for _ in range(3000):
            py.step(u)
        assert py.pressure == target
        assert abs(py.x - static_equilibrium(cfg, target)) < 1e-8      # settled to the slow pole's e^-20


def test_filling_and_exhausting_slew_at_their_own_rates(clib):
    """No lag, fill 100 bar/s, exhaust 20 bar/s: 1 -> 3 bar takes 20 ms, 3 -> 1 bar takes 100 ms."""
    cfg = dataclasses.replace(CFG.plant, valve_rate=100.0, valve_rate_exhaust=20.0)
    py = PmaPlant(cfg, T)
    py.reset(static_equilibrium(cfg, 1.0), 1.0)
    ps = []
    for k in range(150):
        py.step(3.0 if k < 40 else 1.0)
        ps.append(py.pressure)
    ps = np.array(ps)
    assert ps[9] == pytest.approx(2.0) and ps[19] == pytest.approx(3.0) and ps[39] == 3.0
    assert ps[40 + 49] == pytest.approx(2.0) and ps[40 + 99] == pytest.approx(1.0)
    assert np.all(np.diff(ps[40:140]) >= -20.0 * T - 1e-12)


def test_a_force_without_a_time_starts_in_the_middle_of_the_run():
    cfg = envelope_cfg('[[envelope.case]]\nname = "mid"\nforce = "step"\nforce_amplitude = -30.0\n')
    for duration in (6.0, 8.0):
        ex = excitation(cfg, duration, cfg.envelope.cases[0])
        first = ex.t[np.argmax(ex.force != 0.0)]
        assert first == pytest.approx(duration / 2) and np.all(ex.force[ex.t >= duration / 2 - 1e-9] == -30.0)


def test_case_times_are_checked_against_the_run_when_a_study_starts():
    """With [robust] duration unset the run is [verify]'s: a case that cannot settle in it is refused when the
    study starts (one line naming the case), as the duration itself; set explicitly, already at load."""
    case = '[[envelope.case]]\nname = "slow"\nfrequency = 0.1\n'        # settles after 10 s
    data = tomllib.loads(paper_text_without_envelope() + case)
    del data["robust"]["duration"]
    cfg = parse_config(data)                                              # verify's 8 s: not judged at load
    with pytest.raises(ConfigError) as exc:
        run_robust(cfg, ("eso-stc",), samples=2, workers=1, progress=False)
    assert exc.value.field == "envelope.case[0].frequency" and "settles at 10 s" in exc.value.reason
    data["robust"]["duration"] = 8.0
    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    assert exc.value.field == "envelope.case[0].frequency"


GRID = ('[[envelope.case]]\nname = "sweep"\nfrequency = [0.25, 1.0]\npoints = 4\n'
        '[[envelope.case]]\nname = "load"\nforce = "step"\nforce_amplitude = [-60.0, 30.0]\nfriction = [0.0, 30.0]\n'
        'points = 2\nforce_at = 5.0\n')


def test_a_case_over_ranges_is_the_grid_of_its_points():
    cfg = envelope_cfg(GRID)
    cases = {c.name: c for c in cfg.envelope.cases}
    assert [c.name for c in cfg.envelope.cases] == ["sweep-1", "sweep-2", "sweep-3", "sweep-4",
                                                    "load-1", "load-2", "load-3", "load-4"]
    assert [cases[f"sweep-{j}"].frequency for j in range(1, 5)] == [0.25, 0.5, 0.75, 1.0]
    # two ranges: every combination, the first key the slower
    assert [(cases[f"load-{j}"].force_amplitude, cases[f"load-{j}"].friction) for j in range(1, 5)] == \
        [(-60.0, 0.0), (-60.0, 30.0), (30.0, 0.0), (30.0, 30.0)]
    assert all(c.points == 1 and c.force_at == 5.0 for c in cases.values() if c.name.startswith("load"))
    # each point a column of the study, like any case
    assert [column_parts(cfg, f"eso-stc@sweep-{j}")[1].frequency for j in (1, 4)] == [0.25, 1.0]
    # a grid is written as its cases, and reads back the same
    assert parse_config(tomllib.loads(config_to_toml(cfg))).envelope == cfg.envelope


def test_a_ramp_moves_at_constant_speed_between_two_smooth_blends():
    """reference = "ramp": 20 mm in 2 s from 1 s on, the blends a quarter of the time each: the cruise at
    20 mm / 1.5 s, the acceleration at most 1.875 x that speed over the 0.5 s blend, zero speed and
    acceleration at both ends; each derivative the slope of the one above it."""
    cfg = envelope_cfg('[[envelope.case]]\nname = "move"\nreference = "ramp"\namplitude = 0.02\noffset = 0.0\n'
                       'step_at = 1.0\nstep_rise = 2.0\n')
    case = cfg.envelope.cases[0]
    ex = excitation(cfg, 6.0, case)
    speed = 0.02 / 1.5
    assert ex.r[0] == 0.0 and ex.r[-1] == pytest.approx(0.02, abs=1e-15)
    cruise = (ex.t > 1.6) & (ex.t < 2.4)
    assert np.allclose(ex.r_dot[cruise], speed, rtol=0, atol=1e-15) and np.all(ex.r_ddot[cruise] == 0.0)
    assert ex.r_ddot.max() == pytest.approx(1.875 * speed / 0.5, rel=1e-6)
    assert np.all(ex.r_dot[ex.t <= 1.0] == 0.0) and np.all(ex.r_dot[ex.t >= 3.0] == 0.0)
    T = cfg.controller.sample_time
    assert np.max(np.abs(np.gradient(ex.r, T) - ex.r_dot)) < 1e-5 * speed
    assert np.max(np.abs(np.gradient(ex.r_dot, T) - ex.r_ddot)) < 2e-3 * ex.r_ddot.max()
    assert case.settles_at(cfg.reference) == 1.0          # the settled metrics from the ramp's start
    # a ramp too fast for [ranges] r_dot is refused naming its time
    with pytest.raises(ConfigError) as exc:
        envelope_cfg('[[envelope.case]]\nname = "move"\nreference = "ramp"\namplitude = 0.02\noffset = 0.0\n'
                     'step_rise = 0.001\n')
    assert exc.value.field == "envelope.case[0].step_rise" and "ranges.r_dot" in exc.value.reason
