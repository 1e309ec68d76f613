"""A user's trajectory file as an [[envelope.case]] reference (issue 24): the natural cubic spline through
its points (against scipy's and against the curve it samples), the runs that follow it, its refusals, and
its path kept valid when tune, design, identify or the worst-case search write a config into another folder.
"""
from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from codegen.config import ConfigError, config_to_toml, load_config, moved_config, robust_duration
from codegen.config.trajectory import read_trajectory
from host_sim.loop.excitation import excitation
from host_sim.studies.robust import column_parts, loop_module, sample_config

from helpers import paper_text_without_envelope, run_cli, tree_digest

W1, W2 = 2 * math.pi * 0.4, 2 * math.pi * 0.9


def curve(t):
    """The motion the test files sample: two sines, 15 mm about 15 mm (position, velocity, acceleration)."""
    return (0.015 + 0.01 * np.sin(W1 * t) + 0.004 * np.sin(W2 * t),
            0.01 * W1 * np.cos(W1 * t) + 0.004 * W2 * np.cos(W2 * t),
            -0.01 * W1 ** 2 * np.sin(W1 * t) - 0.004 * W2 ** 2 * np.sin(W2 * t))


def write_points(path, t, x, header="time,position"):
    rows = "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, x))
    path.write_text("# bench moves, logged\n" + header + "\n" + rows)
    return path


CASE = '\n[[envelope.case]]\nname = "bench"\nreference = "trajectory"\ntrajectory = "{path}"\nsettled_after = 1.0\n'


def config_with(folder, case=CASE, path="moves.csv", t_end=10.0, step=0.05):
    """``folder``/cfg.toml: the paper's config with the case, its file ``folder``/moves.csv."""
    folder.mkdir(parents=True, exist_ok=True)
    t = np.round(np.arange(0.0, t_end + step / 2, step), 10)
    write_points(folder / "moves.csv", t, curve(t)[0])
    p = folder / "cfg.toml"
    p.write_text(paper_text_without_envelope() + case.format(path=path))
    return p


def test_the_spline_is_scipys_natural_spline_and_follows_the_sampled_curve(tmp_path):
    t = np.round(np.arange(0.0, 10.0 + 0.025, 0.05), 10)
    tr = read_trajectory("case", str(write_points(tmp_path / "m.csv", t, curve(t)[0])), "")
    ref = CubicSpline(t, curve(t)[0], bc_type="natural")
    fine = np.linspace(0.0, 10.0, 20001)
    r, rd, rdd = tr.evaluate(fine)
    for k, got in enumerate((r, rd, rdd)):
        assert np.max(np.abs(got - ref(fine, k))) < 1e-12 * max(1.0, np.max(np.abs(ref(fine, k))))
    assert np.array_equal(tr.evaluate(t)[0], curve(t)[0])            # through every point, exactly
    # away from the natural ends, the interpolation errors of orders h^4, h^3, h^2 (h = 50 ms against the
    # 1.1 s period of the faster sine)
    inner = (fine > 1.0) & (fine < 9.0)
    for got, want, rel in zip((r, rd, rdd), curve(fine), (1e-5, 5e-4, 2e-2)):
        assert np.max(np.abs(got - want)[inner]) < rel * np.max(np.abs(want))


def test_a_straight_line_is_followed_exactly_and_two_points_make_one(tmp_path):
    tr = read_trajectory("case", str(write_points(tmp_path / "l.csv", [0.0, 0.7, 2.0, 4.0],
                                                  [0.01, 0.017, 0.03, 0.05])), "")
    two = read_trajectory("case", str(write_points(tmp_path / "2.csv", [0.0, 4.0], [0.01, 0.05])), "")
    times = np.linspace(0.0, 4.0, 401)
    for line in (tr, two):
        r, rd, rdd = line.evaluate(times)
        assert np.max(np.abs(r - (0.01 + 0.01 * times))) < 1e-15 and np.max(np.abs(rd - 0.01)) < 1e-14
        assert np.max(np.abs(rdd)) < 1e-12


@pytest.mark.cc
@pytest.mark.dask
def test_robust_runs_the_trajectory_case(tmp_path, capsys, cache_env):
    """The case's inputs are the spline at the sample times; runs.csv's column of the case holds the metrics of
    a direct run of each sample on it; the muscle follows the file to within the [robust] spec."""
    path = config_with(tmp_path)
    cfg = load_config(path)
    case = cfg.envelope.cases[0]
    ex = excitation(cfg, 8.0, case)
    assert np.array_equal(ex.r, cfg.envelope.trajectory(case).evaluate(ex.t)[0])
    assert np.max(np.abs(ex.r_dot - curve(ex.t)[1])[ex.t > 1.0]) < 1e-3 * 0.05
    out = tmp_path / "study"
    rc, _, err = run_cli(capsys, "robust", "--config", path, "--samples", "2", "--workers", "1", "--out", out,
                         "--quiet")
    assert rc == 0, err
    rows = [r for r in csv.DictReader((out / "runs.csv").open()) if r["controller"] == "eso-stc@bench"]
    assert len(rows) == 2
    lm = loop_module(cfg, "eso-stc")
    for row in rows:
        m, _ = lm.run_metrics(sample_config(cfg, int(row["sample"])), robust_duration(cfg),
                              case=column_parts(cfg, row["controller"])[1])
        assert float(row["error_b_settled"]) == m[3] < cfg.robust.error_b_max


@pytest.mark.parametrize("content, words", [
    (None, "no such file"),
    ("t,x\n0,0.01\n1,0.02\n", "the header must be time,position"),
    ("time,position\n0,0.01\n", "at least 2 points"),
    ("time,position\n0.5,0.01\n1,0.02\n", "first time must be 0"),
    ("time,position\n0,0.01\n1,0.02\n1,0.03\n", ":4: times must increase"),
    ("time,position\n0,0.01\n1,abc\n", ":3: not a number"),
    ("time,position\n0,0.01\n1,nan\n", ":3: values must be finite"),
    ("time,position\n0,0.01\n1,0.02,3\n", ":3: expected 2 values"),
    ("time,position\n0,0.01\n4,0.02\n", "before the end of the study's 8 s run"),
    ("time,position\n0,0.01\n9,0.5\n", "outside ranges.r"),
    ("time,position\n" + "".join(f"{k / 100},{0.1 + 0.09 * math.sin(2 * math.pi * k / 100)}\n" for k in range(901)),
     "ranges.r_dot"),                        # 90 mm at 1 Hz: 0.57 m/s
])
def test_a_bad_trajectory_file_is_one_line_exit_2_naming_the_case(tmp_path, capsys, content, words):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(paper_text_without_envelope() + CASE.format(path="data/moves.csv"))
    if content is not None:
        (tmp_path / "data").mkdir()
        (tmp_path / "data" / "moves.csv").write_text(content)
    out = tmp_path / "gen"
    rc, stdout, err = run_cli(capsys, "generate", "--config", cfg, "--out", out)
    assert rc == 2 and stdout == "" and len(err.strip().splitlines()) == 1, err
    assert "envelope.case[0].trajectory" in err and words in err and not out.exists()


@pytest.mark.parametrize("case, field, words", [
    ('\n[[envelope.case]]\nname = "a"\nreference = "trajectory"\n', "envelope.case[0].trajectory", "missing"),
    ('\n[[envelope.case]]\nname = "a"\ntrajectory = "moves.csv"\n', "envelope.case[0].trajectory", "give both"),
    (CASE.replace("settled_after", "amplitude = 0.01\nsettled_after"), "envelope.case[0].amplitude",
     "not used by reference"),
])
def test_the_case_keys_of_a_trajectory_are_checked(tmp_path, case, field, words):
    with pytest.raises(ConfigError) as exc:
        load_config(config_with(tmp_path, case=case))
    assert exc.value.field == field and words in exc.value.reason


def test_a_config_written_elsewhere_reads_the_same_points(tmp_path):
    """config_to_toml with out=: the path rewritten relative to the new folder, from a base text or not; the
    written file loads to the same trajectory (moved_config: only the path string and the source differ)."""
    src = config_with(tmp_path / "a")
    cfg = load_config(src)
    for base in (src.read_text(), None):
        out = tmp_path / "b" / "c" / "x.toml"
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(config_to_toml(cfg, (), base, out=str(out)))
        back = load_config(out)
        assert back.envelope.cases[0].trajectory == "../../a/moves.csv"
        assert back == moved_config(cfg, str(out))
        assert back.envelope.trajectories[0].x == cfg.envelope.trajectories[0].x


@pytest.mark.cc
@pytest.mark.dask
@pytest.mark.slow
def test_the_worst_case_corner_written_into_another_folder_loads(tmp_path, capsys, cache_env):
    path = config_with(tmp_path / "a")
    out = tmp_path / "elsewhere" / "worst"
    before = tree_digest(tmp_path / "a")
    rc, stdout, err = run_cli(capsys, "robust", "--config", path, "--worst-case", "4", "--out", out, "--quiet")
    assert rc in (0, 1), err
    corner = load_config(out / "worst_case_eso-stc_at_bench.toml")
    assert corner.envelope.trajectories[0].x == load_config(path).envelope.trajectories[0].x
    assert tree_digest(tmp_path / "a") == before
