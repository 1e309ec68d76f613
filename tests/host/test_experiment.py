"""``esostc experiment`` (host_sim.identify.experiment): the program is safe (command range, slew,
stroke) and exciting (both directions), deterministic from its seed, and its Fisher std behaves as
the theory says (1/sqrt(duration)); an experiment that cannot identify a key is refused by name."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from codegen.config import load_config
from codegen.firmware import stroke_limit
from esostc import cli
from host_sim.identify import estimate, response
from host_sim.identify import experiment as ex
from host_sim.identify.log import BenchLog
from host_sim.loop.plant import static_equilibrium

from helpers import paper_text, run_cli, tree_digest, write_config

pytestmark = [pytest.mark.cc]

OPEN_LOOP = ("steps", "chirp", "prbs")
VALVE_RATE = 40.0      # bar/s: slow enough that the slew limit shapes every program


def _config_text(**plant: float) -> str:
    """The paper's config with ``plant``'s keys changed in its [plant] section."""
    text = paper_text()
    start = text.index("\n[plant]\n")
    end = text.index("\n[", start + 1)
    section = text[start:end]
    for key, value in plant.items():
        section, n = re.subn(rf"(?m)^{key} = \S+", f"{key} = {value!r}", section)
        assert n == 1, key
    return text[:start] + section + text[end:]


@pytest.fixture(scope="module")
def valve_config(tmp_path_factory, cache_env):
    """The paper's muscle behind a real valve: 15 ms lag, 1.5 ms delay, a slew limit, 4 um noise."""
    path = tmp_path_factory.mktemp("cfg") / "valve.toml"
    path.write_text(_config_text(valve_tau=0.015, delay=0.0015, valve_rate=VALVE_RATE, sensor_noise=4e-6))
    return path


@pytest.fixture(scope="module")
def cfg(valve_config):
    return load_config(valve_config)


@pytest.fixture(scope="module")
def programs(cfg):
    return {kind: ex.design(cfg, kind, 6.0, 3) for kind in OPEN_LOOP}


@pytest.mark.parametrize("kind", OPEN_LOOP)
def test_program_within_the_command_range_and_the_slew(cfg, programs, kind):
    prog = programs[kind]
    dt = cfg.controller.sample_time
    assert cfg.controller.u_min <= prog.u.min() and prog.u.max() <= cfg.controller.u_max
    assert cfg.plant.p_min <= prog.u.min() and prog.u.max() <= cfg.plant.p_max
    rate = np.abs(np.diff(prog.u)) / dt
    assert rate.max() <= VALVE_RATE * (1 + 1e-9)
    assert np.allclose(prog.t, np.arange(prog.t.size) * dt, rtol=0, atol=0)
    assert prog.t.size == round(6.0 / dt)


@pytest.mark.parametrize("kind", OPEN_LOOP)
def test_program_keeps_the_stroke_and_covers_both_directions(cfg, programs, kind):
    prog = programs[kind]
    # an independent simulation of the nominal plant on the program
    x = ex.simulate_position(cfg.plant, cfg.controller.sample_time, prog.u, float(prog.u[0]))
    assert np.array_equal(x, prog.x)
    assert x.max() < stroke_limit(cfg) and x.min() > cfg.ranges.y[0]
    v = np.diff(x)
    rising, falling = np.mean(v > 1e-7), np.mean(v < -1e-7)   # inflating and deflating, 0.1 mm/s and more
    assert rising > 0.1 and falling > 0.1, (rising, falling)
    du = np.diff(prog.u)
    assert (du > 0).any() and (du < 0).any()
    lo, hi = ex.command_range(cfg)
    assert prog.u.max() - prog.u.min() >= 0.2 * (hi - lo)   # a real excursion, not a nudge


def test_paper_stroke_limit_narrows_the_span(cfg, programs):
    """The paper's muscle at 6 bar rests at 48 mm, above the 35 mm stroke limit: the span is cut."""
    lo, hi = ex.command_range(cfg)
    rest_top = static_equilibrium(cfg.plant, hi)
    assert rest_top > stroke_limit(cfg)
    assert programs["chirp"].span[1] < hi


def test_closed_loop_reference_within_ranges(cfg):
    prog = ex.design(cfg, "closed-loop", 4.0, 2)
    assert prog.r is not None
    lo, hi = ex.reference_range(cfg)
    assert lo - 1e-12 <= prog.r.min() and prog.r.max() <= hi + 1e-12
    assert prog.r.max() - prog.r.min() > 0.5 * (hi - lo)
    assert prog.x.max() < stroke_limit(cfg)
    ident = ex.identifiability(cfg, prog)
    assert all(math.isfinite(s) and s > 0 for s in ident.std)


def test_fisher_std_shrinks_as_one_over_root_duration(cfg):
    """Doubling a stationary excitation doubles the information: each std shrinks by about 1/sqrt(2)."""
    short = ex.identifiability(cfg, ex.design(cfg, "prbs", 5.0, 11))
    long = ex.identifiability(cfg, ex.design(cfg, "prbs", 10.0, 11))
    ratio = np.array(long.std) / np.array(short.std)
    assert np.all((ratio > 0.55) & (ratio < 0.85)), dict(zip(short.keys, ratio))


def test_fisher_std_matches_what_identify_finds_on_a_simulated_log(cfg):
    """An independent estimate of the same spread: identify (least squares on the log, its covariance from
    the Jacobian and the residual) on a noisy simulated log of the experiment. The residual also holds
    the quantisation (q / sqrt(12) beside the 4 um noise) and identify fits the start position too: its
    std is a few % above the Fisher std, and its estimates lie within a few std of the truth."""
    prog = ex.design(cfg, "prbs", 6.0, 3)
    fisher = ex.identifiability(cfg, prog)
    _, y = response.simulate_measured(cfg.plant, cfg.controller.sample_time, prog.u, float(prog.x[0]))
    found = estimate.identify(cfg, [BenchLog(prog.t, prog.u, y, None, None, "")], fisher.keys)
    for key, std in zip(fisher.keys, fisher.std):
        e = found.estimate(key)
        assert 0.9 < e.std / std < 1.3, (key, e.std, std)
        assert abs(e.value - getattr(cfg.plant, key)) < 4.0 * std, (key, e.value)


def test_fisher_std_is_linear_in_the_noise(cfg):
    prog = ex.design(cfg, "chirp", 3.0, 1)
    a = ex.identifiability(cfg, prog)
    b = ex.identifiability(cfg.with_changes(plant={"sensor_noise": 8e-6}), prog)
    assert np.allclose(np.array(b.std) / np.array(a.std), 2.0, rtol=1e-9)
    assert a.sigma == 4e-6


def test_same_seed_same_bytes_other_seed_other_prbs(capsys, valve_config, tmp_path):
    outs = []
    for name, seed in (("a", 5), ("b", 5), ("c", 6)):
        rc, out, err = run_cli(capsys, "experiment", "--config", valve_config, "--out", tmp_path / name,
                               "--kind", "prbs", "--duration", "3", "--seed", seed, "--quiet")
        assert rc == 0, err
        outs.append(tree_digest(tmp_path / name))
        assert "relative std" in out and "valve_tau" in out
    assert outs[0] == outs[1]
    assert outs[0]["experiment.csv"] != outs[2]["experiment.csv"]
    text = (tmp_path / "a" / "experiment.csv").read_text()
    lines = text.splitlines()
    assert lines[0].startswith("# ") and "kind prbs" in lines[0] and "seed 5" in lines[0]
    assert "sha256 " in lines[1]
    header = lines.index("t,u")
    rows = [tuple(map(float, line.split(","))) for line in lines[header + 1:]]
    assert len(rows) == 3000
    prog = ex.design(load_config(valve_config), "prbs", 3.0, 5)
    assert [r[1] for r in rows] == prog.u.tolist()          # repr-exact
    assert [r[0] for r in rows] == prog.t.tolist()
    ident = (tmp_path / "a" / "identifiability.md").read_text()
    assert "| valve_tau |" in ident and "| delay |" in ident
    assert "t,u,y" in (tmp_path / "a" / "README.md").read_text()


def test_closed_loop_writes_a_reference(capsys, valve_config, tmp_path):
    rc, out, err = run_cli(capsys, "experiment", "--config", valve_config, "--out", tmp_path / "cl",
                           "--kind", "closed-loop", "--duration", "3")
    assert rc == 0, err
    assert "t,r" in (tmp_path / "cl" / "experiment.csv").read_text().splitlines()
    assert "esostc: designing the closed-loop experiment" in err


@pytest.mark.parametrize("duration, noise", [(2.0, 2.5e-3)])
def test_experiment_too_weak_is_refused_naming_the_key(capsys, tmp_path, cache_env, duration, noise):
    """2 s of a chirp under the largest sensor noise a config takes (1 % of the span): refused, nothing written."""
    weak = write_config(tmp_path, _config_text(valve_tau=0.015, delay=0.0015, sensor_noise=noise))
    out = tmp_path / "exp"
    rc, _, err = run_cli(capsys, "experiment", "--config", weak, "--out", out, "--duration", duration, "--quiet")
    assert rc == 2
    line = err.strip()
    assert "\n" not in line
    m = re.search(r"the experiment cannot identify (\w+) \(relative std ([0-9.e+]+) %", line)
    assert m, line
    key, rel = m.group(1), float(m.group(2))
    assert key in ex.DEFAULT_FREE and rel > 100 * ex.MAX_RELATIVE_STD
    assert not out.exists()
    # independently: that key's std from the module is the one reported
    cfg = load_config(weak)
    ident = ex.identifiability(cfg, ex.design(cfg, "chirp", duration, 1))
    j = ident.keys.index(key)
    assert ident.relative[j] == max(ident.relative)
    assert f"{100 * ident.relative[j]:.3g}" == m.group(2)


def test_ideal_valve_lag_and_delay_from_zero(capsys, tmp_path, cache_env):
    """The paper's ideal valve (valve_tau = delay = 0): the std is relative to one control period."""
    cfg = load_config(write_config(tmp_path, paper_text()))
    ident = ex.identifiability(cfg, ex.design(cfg, "prbs", 4.0, 1))
    for key in ("valve_tau", "delay"):
        j = ident.keys.index(key)
        assert ident.nominal[j] == 0.0 and ident.scale[j] == cfg.controller.sample_time
        assert 0.0 < ident.relative[j] < ex.MAX_RELATIVE_STD


def test_existing_dir_refused_without_force(capsys, valve_config, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes\n")
    before = tree_digest(out)
    args = ("experiment", "--config", valve_config, "--out", out, "--duration", "2", "--quiet")
    rc, _, err = run_cli(capsys, *args)
    assert rc == 2 and "--out" in err and "--force" in err
    assert tree_digest(out) == before
    rc, _, err = run_cli(capsys, *args, "--force")
    assert rc == 0, err
    assert (out / "notes.txt").read_text() == "my notes\n" and (out / "experiment.csv").exists()


@pytest.mark.parametrize("argv, field", [
    (("--duration", "1"), "--duration"),
    (("--duration", "nan"), "--duration"),
    (("--seed", "-1"), "--seed"),
    (("--kind", "sine"), "--kind"),
])
def test_bad_arguments_refused(capsys, valve_config, tmp_path, argv, field):
    rc, _, err = run_cli(capsys, "experiment", "--config", valve_config, "--out", tmp_path / "o", *argv)
    assert rc == 2 and field in err
    assert not (tmp_path / "o").exists()


def test_parser_matches_the_module():
    sub = next(a for a in cli.build_parser()._actions if a.dest == "command")
    parser = sub.choices["experiment"]
    opts = {a.dest: a for a in parser._actions}
    assert tuple(opts["kind"].choices) == ex.KINDS and opts["kind"].default == ex.DEFAULT_KIND
    assert opts["duration"].default == ex.DEFAULT_DURATION and opts["seed"].default == ex.DEFAULT_SEED
