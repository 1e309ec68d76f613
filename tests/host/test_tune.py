"""``esostc tune`` (host_sim/studies/tune.py): CMA-ES over the ESO-STC gains against the robust study.

Real runs throughout: the generated C of every candidate in the C closed loop, on a real Dask local
cluster of one or two workers.  Tuning runs are tiny (a budget of a few candidates, 3-4 plants of
4.5 s: one period of the paper's 0.25 Hz reference and half a second to settle on), so the file
runs in a couple of minutes.
"""
from __future__ import annotations

import contextlib
import io
import math
import os
import re
import signal
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest

from codegen.config import parse_config, without_header_block
from codegen.design import eq33_margin, eq33_max_L
from codegen.errors import ConfigError, UsageError
from esostc.cli import main
from host_sim.studies.cluster import dask_client
from host_sim.studies.robust import METRICS
from host_sim.studies.tune import INFEASIBLE, PENALTY, Evaluation, score, tune_config
from host_sim.studies.tune_space import (
    DEFAULT_FREE,
    bandwidth_bounds,
    candidate_gains,
    parse_free,
    popsize,
    search_space,
)
from host_sim.studies.tune_text import HEADER_TITLE

from helpers import PAPER, ROOT, paper_text, paper_text_without_envelope, run_cli, write_config

pytestmark = [pytest.mark.cc, pytest.mark.dask, pytest.mark.slow]

TUNED_KEYS = ("beta1", "beta2", "beta3", "c1", "k1", "k2")


def small_text(tune: str = "budget = 10\nsamples = 4\nseed = 1\n") -> str:
    """examples/paper.toml with 4.5 s robust runs and the given [tune] section."""
    text = paper_text().replace("duration = 8.0             # s per run", "duration = 4.5             # s per run")
    assert "duration = 4.5" in text
    head, _, _ = text.partition("\n[tune]\n")
    return head + "\n[tune]\n" + tune


@pytest.fixture(autouse=True)
def _cache(cache_env):
    """Every build of this file goes to the session's cffi cache (workers inherit it)."""
    yield


@pytest.fixture(scope="module")
def tuned(tmp_path_factory, cache_env):
    """One small tune, run twice (two workers, then one): the config, both outputs, the printout."""
    d = tmp_path_factory.mktemp("tune")
    cfg = write_config(d, small_text(), "small.toml")
    outs = []
    for i, workers in enumerate(("2", "1")):
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(["tune", "--config", str(cfg), "--out", str(d / f"t{i}.toml"), "--workers", workers, "--quiet"])
        assert rc == 0, err.getvalue()
        assert err.getvalue() == ""            # --quiet: nothing on stderr
        outs.append((d / f"t{i}.toml", out.getvalue()))
    return cfg, outs


# --------------------------------------------------------------------------------------------
# the search space, the objective, eq. (33)

def test_free_names():
    assert parse_free(None) == DEFAULT_FREE == ("beta", "c1", "k1", "k2")
    assert parse_free("k2,c1") == ("c1", "k2")
    assert parse_free(["k1", "beta1,beta3"]) == ("beta1", "beta3", "k1")
    for bad, words in (("beta,beta1", "not both"), ("k3", "not one of"), ("k1,k1", "twice"), ("k1,", "commas")):
        with pytest.raises(ConfigError) as exc:
            parse_free(bad)
        assert exc.value.field == "--free" and words in exc.value.reason


def test_bounds_follow_the_sample_time():
    cfg = parse_config(tomllib.loads(paper_text()))
    space = {v.name: v for v in search_space(cfg, ("beta", "c1", "k1", "k2", "g0"))}
    # the paper's poles scaled together: the slowest (-7.18 rad/s at w_o = cbrt(beta3) = 100) must
    # discretise (zoh) inside 1 - stability_margin: exp(-p w_o / 100 T) <= 1 - margin
    slowest = min(abs(np.roots([1.0, cfg.controller.beta1, cfg.controller.beta2, cfg.controller.beta3]).real))
    w_lo = -math.log(1.0 - cfg.controller.stability_margin) / (cfg.controller.sample_time * slowest / 100.0)
    assert (space["w_o"].low, space["w_o"].high) == pytest.approx((w_lo, 500.0), rel=1e-4)   # 0.5 / T
    assert space["w_o"].start == pytest.approx(100.0)                                        # cbrt(beta3)
    _, gains = candidate_gains((space["w_o"],), [space["w_o"].position(100.0)])
    assert gains["beta1"] == pytest.approx(113.4) and gains["beta2"] == pytest.approx(1.4e5)   # the start itself
    assert (space["c1"].low, space["c1"].high) == (10.0, 200.0)                              # 0.2 / T
    assert (space["k1"].low, space["k1"].high) == pytest.approx((0.797, 79.7))
    assert (space["k2"].low, space["k2"].high) == pytest.approx((1.936, 19360.0))
    assert (space["g0"].low, space["g0"].high) == pytest.approx((25.1, 401.6))
    # every candidate in the box keeps a stable discrete observer; values round to 6 digits
    for v in space.values():
        assert v.value(0.0) == v.low and v.value(1.0) == v.high and v.value(v.position(v.start)) == v.start
    data = tomllib.loads(paper_text())
    data["controller"].update(sample_time=0.01, beta1=300.0, beta2=3e4, beta3=1e6)   # a triple pole at -100
    slow = parse_config(data)
    lo, hi = bandwidth_bounds(slow)
    assert (lo, hi) == pytest.approx((10.0, 50.0), rel=1e-4)
    c1 = next(v for v in search_space(slow, ("c1",)))
    assert (c1.low, c1.high) == (10.0, 173.9)        # 0.2 / T = 20, widened to the starting 173.9
    # the margin sets the slowest observer: euler's triple pole 1 - w T <= 1 - margin,
    # zoh's exp(-w T) <= 1 - margin
    data["controller"].update(sample_time=0.001, discretization="euler", stability_margin=0.1)
    lo, hi = bandwidth_bounds(parse_config(data))
    assert lo == pytest.approx(100.0, rel=1e-3) and hi == pytest.approx(500.0, rel=1e-4)
    data["controller"].update(discretization="zoh", stability_margin=0.3)
    lo, hi = bandwidth_bounds(parse_config(data))
    assert lo == pytest.approx(-math.log(0.7) / 0.001, rel=1e-4) and hi == pytest.approx(500.0, rel=1e-4)
    data["controller"].update(stability_margin=0.9)
    with pytest.raises(ConfigError) as exc:
        bandwidth_bounds(parse_config(data))
    assert exc.value.field == "controller.stability_margin"


def test_population_is_even():
    assert [popsize(n) for n in (1, 2, 4, 6, 7)] == [4, 6, 8, 10, 10]


def _evaluation(eb, rate, fail=()):
    m = np.zeros((len(eb), len(METRICS)))
    m[:, METRICS.index("error_b_settled")] = eb
    m[:, METRICS.index("error_a_settled")] = 1e-5
    m[:, METRICS.index("command_rate_rms")] = rate
    for i in fail:
        m[i, METRICS.index("error_b_settled")] = math.nan
    return Evaluation(1, {}, {}, metrics=m)


def test_objective_ranks_feasible_before_missed_constraints():
    cfg = parse_config(tomllib.loads(paper_text_without_envelope()))   # no case
    good = _evaluation(np.linspace(1e-4, 2e-4, 20), 8.0)
    score(good, cfg, 10.0)
    assert good.status == "feasible" and good.objective == good.p95 == pytest.approx(2e-4 - 1e-4 / 19)
    fast = _evaluation(np.linspace(1e-5, 2e-5, 20), 12.0)      # better errors, too much command activity
    score(fast, cfg, 10.0)
    assert fast.status == "constraint" and fast.objective == pytest.approx(PENALTY + 0.2)
    assert "command rate 12 bar/s > 10" in fast.reason
    broken = _evaluation(np.linspace(1e-5, 2e-5, 20), 8.0, fail=(3,))
    score(broken, cfg, 10.0)
    assert broken.status == "constraint" and broken.objective == pytest.approx(PENALTY + 1 / 20)
    assert "1 of 20 samples outside the [robust] spec" in broken.reason
    assert good.objective < broken.objective < fast.objective < INFEASIBLE


def test_eq33_reports_the_largest_L():
    L = eq33_max_L(7.97, 193.6)                       # the paper's gains
    assert 7.0 < L < 7.2
    assert eq33_margin(7.97, 193.6, 0.99 * L) > 0.0 > eq33_margin(7.97, 193.6, 1.01 * L)
    assert eq33_max_L(2 * 7.97, 193.6) > L            # a larger k1 certifies a larger L
    assert eq33_margin(7.97, 193.6, 200.0) == -math.inf


def test_an_earlier_tune_header_is_replaced():
    base = f"# {HEADER_TITLE} old\n# more\n\n# mine\n[controller]\n"
    assert without_header_block(base, HEADER_TITLE) == "# mine\n[controller]\n"
    assert without_header_block("# mine\n[controller]\n", HEADER_TITLE) == "# mine\n[controller]\n"


# --------------------------------------------------------------------------------------------
# the command

def test_same_seed_same_bytes_whatever_the_workers(tuned):
    cfg, ((a, out), (b, _)) = tuned
    assert a.read_bytes() == b.read_bytes()
    assert "CMA-ES" in out and "p95 settled Error_b (m)" in out and "command rate RMS (bar/s)" in out
    assert f"wrote {a}" in out


def test_output_changes_only_the_tuned_gains_and_keeps_comments(tuned):
    cfg, ((a, _), _) = tuned
    src, text = cfg.read_text(), a.read_text()
    head, _, body = text.partition("\n\n")
    assert head.startswith(f"# {HEADER_TITLE}") and all(ln.startswith("# ") for ln in head.splitlines())
    for words in ("optimiser: CMA-ES (pycma", "10 of a budget of 10 evaluations", "over 4 plants of [uncertainty] "
                  "(seed 1", "before (the starting gains): p95", "after: p95", "eq. (33)", "1.5x the starting gains'"):
        assert words in head, words
    changed = [(x, y) for x, y in zip(src.splitlines(), body.splitlines()) if x != y]
    assert len(src.splitlines()) == len(body.splitlines())
    assert changed and {x.split("=")[0].strip() for x, _ in changed} <= set(TUNED_KEYS)
    for x, y in changed:          # the inline comment stays, in its column
        assert x.index("#") == y.index("#") and x[x.index("#"):] == y[y.index("#"):]
    old, new = parse_config(tomllib.loads(src)), parse_config(tomllib.loads(text))
    for section in ("stc", "pid", "ranges", "reference", "plant", "verify", "target", "robust", "uncertainty",
                    "tune"):
        assert getattr(old, section) == getattr(new, section), section
    assert old.controller.g0 == new.controller.g0 and old.controller.sample_time == new.controller.sample_time
    b = [getattr(new.controller, k) for k in ("beta1", "beta2", "beta3")]
    s = b[2] ** (1 / 3) / old.controller.beta3 ** (1 / 3)   # the bandwidth: the paper's poles scaled by s
    assert b[0] == pytest.approx(old.controller.beta1 * s, rel=1e-5)
    assert b[1] == pytest.approx(old.controller.beta2 * s * s, rel=1e-5)


def test_generate_verify_and_robust_accept_the_output(tuned, tmp_path, capsys):
    _, ((a, _), _) = tuned
    rc, out, err = run_cli(capsys, "generate", "--config", a, "--out", tmp_path / "gen")
    assert rc == 0, err
    assert (tmp_path / "gen" / "esostc.c").is_file()
    rc, out, err = run_cli(capsys, "verify", "--config", a, "--vectors", "200")
    assert rc == 0, out + err
    rc, out, err = run_cli(capsys, "robust", "--config", a, "--samples", "4", "--workers", "1", "--quiet")
    assert rc == 0, out + err
    assert "ESO-STC: 0 of 4 samples fail the spec" in out


def test_only_the_freed_gains_change(tmp_path, capsys):
    # rho_margin 0: in 4 candidates this seed's search finds better k1, k2 only without the k2 > |rho'| rule
    cfg = write_config(tmp_path, small_text("budget = 5\nsamples = 3\nrho_margin = 0.0\n"), "small.toml")
    rc, out, err = run_cli(capsys, "tune", "--config", cfg, "--out", tmp_path / "k.toml", "--free", "k1",
                           "--free", "k2", "--workers", "2")
    assert rc == 0, err
    assert "tune [" in err and "evaluations" in err          # the progress bar
    old, new = (parse_config(tomllib.loads(p.read_text())) for p in (cfg, tmp_path / "k.toml"))
    for k in ("beta1", "beta2", "beta3", "c1", "g0"):
        assert getattr(old.controller, k) == getattr(new.controller, k)
    written = (tmp_path / "k.toml").read_text()
    assert "free (log scale): k1 [0.797, 79.7], k2 [1.936, 1.936e+04]; kept: beta1, beta2, beta3, c1, g0" in written
    # the freed gains moved (this seed's search finds better gains than the start), inside their
    # spans (k1 within 10x, k2 within 100x of the paper's 7.97 and 193.6), and the header names them
    for k, start, span in (("k1", 7.97, 10.0), ("k2", 193.6, 100.0)):
        assert getattr(old.controller, k) == start
        moved = getattr(new.controller, k)
        assert moved != start and start / span <= moved <= start * span, (k, moved)
    assert f"# tuned: k1 = {new.controller.k1:g}, k2 = {new.controller.k2:g}" in written


def test_an_impossible_command_rate_writes_nothing(tmp_path, capsys):
    cfg = write_config(tmp_path, small_text("budget = 3\nsamples = 3\nmax_command_rate = 0.001\n"), "small.toml")
    out_path = tmp_path / "never.toml"
    rc, out, err = run_cli(capsys, "tune", "--config", cfg, "--out", out_path, "--workers", "2", "--quiet")
    assert rc == 1, out + err
    assert "no feasible candidate: the best misses command rate" in out
    assert "nothing written: no candidate meets the constraints (command rate <= 0.001 bar/s" in out
    assert not out_path.exists()


BAD_ARGS = [
    (["--budget", "0"], "--budget"),
    (["--samples", "0"], "--samples"),
    (["--seed", "-1"], "--seed"),
    (["--workers", "0"], "--workers"),
    (["--free", "beta,beta2"], "--free"),
    (["--free", "kp"], "--free"),
    (["--workers", "1", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
    (["--scheduler", "nowhere"], "--scheduler"),
]


@pytest.mark.parametrize("args, words", BAD_ARGS)
def test_bad_arguments_exit_2_writing_nothing(tmp_path, capsys, args, words):
    cfg = write_config(tmp_path, small_text(), "small.toml")
    rc, out, err = run_cli(capsys, "tune", "--config", cfg, "--out", tmp_path / "o.toml", *args)
    assert rc == 2 and words in err and len(err.strip().splitlines()) == 1, err
    assert err.startswith("esostc: error:") and not (tmp_path / "o.toml").exists()


@pytest.mark.parametrize("tune, field", [
    ("budget = 0\n", "tune.budget"),
    ("samples = 0\n", "tune.samples"),
    ("seed = -1\n", "tune.seed"),
    ("max_command_rate = -1.0\n", "tune.max_command_rate"),
    ("max_command_rate = true\n", "tune.max_command_rate"),
    ("budgets = 3\n", "tune.budgets"),
])
def test_bad_tune_section_exit_2(tmp_path, capsys, tune, field):
    cfg = write_config(tmp_path, small_text(tune), "small.toml")
    rc, out, err = run_cli(capsys, "tune", "--config", cfg, "--out", tmp_path / "o.toml")
    assert rc == 2 and f"esostc: error: {field}:" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o.toml").exists()


def test_the_output_is_never_the_config(tmp_path, capsys):
    cfg = write_config(tmp_path, small_text(), "small.toml")
    before = cfg.read_bytes()
    rc, out, err = run_cli(capsys, "tune", "--config", cfg, "--out", cfg, "--force")
    assert rc == 2 and "refusing to overwrite it" in err
    other = write_config(tmp_path, "x = 1\n", "other.toml")
    rc, out, err = run_cli(capsys, "tune", "--config", cfg, "--out", other)
    assert rc == 2 and "exists (use --force to overwrite)" in err
    assert cfg.read_bytes() == before and other.read_text() == "x = 1\n"


def test_api_with_a_client_of_the_callers(tmp_path):
    """``tune_config`` for other code (reproduce's tuned controller): one cluster, the tuned Config back."""
    cfg = parse_config(tomllib.loads(small_text("budget = 3\nsamples = 2\n")), source="small.toml")
    with dask_client(1) as (client, _):
        with pytest.raises(UsageError):
            tune_config(cfg, client=client, workers=2)
        result = tune_config(cfg, client=client)
        assert result.workers == 1 and not result.interrupted and len(result.evaluations) == 3
        assert result.feasible and result.config is not None
        assert result.config.plant == cfg.plant and result.start_study.samples == 2
        assert result.best.p95 <= result.start.p95


def test_interrupt_writes_the_best_so_far(tmp_path, cache_env):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) once progress is shown: the
    best so far is written, marked INTERRUPTED, and the exit status is 130."""
    cfg = write_config(tmp_path, small_text("budget = 400\nsamples = 3\n"), "small.toml")
    out_path = tmp_path / "best.toml"
    env = dict(os.environ, PYTHONPATH=str(ROOT), ESOSTC_CACHE=str(cache_env))
    p = subprocess.Popen([sys.executable, "-m", "esostc", "tune", "--config", str(cfg), "--out", str(out_path),
                          "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=tmp_path,
                         start_new_session=True)
    os.set_blocking(p.stderr.fileno(), False)
    err, t0 = b"", time.monotonic()
    try:
        while b"best p95" not in err or max(map(int, re.findall(rb"(\d+)/400 evaluations", err))) < 3:
            err += p.stderr.read() or b""
            assert p.poll() is None, err.decode()
            assert time.monotonic() - t0 < 240, "no progress within 240 s"
            time.sleep(0.1)
        os.killpg(p.pid, signal.SIGINT)
        out, rest = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    err = (err + rest).decode()
    assert p.returncode == 130, out.decode() + err
    assert "Traceback" not in err                # nor from the workers: they ignore SIGINT
    text = out_path.read_text()
    head = text.partition("\n\n")[0]
    k = int(head.split("INTERRUPTED after ", 1)[1].split(" ", 1)[0])
    assert 3 <= k < 400 and f"INTERRUPTED after {k} of 400 evaluations: the best so far" in head
    assert f"the best so far (INTERRUPTED after {k} of 400 evaluations)" in out.decode()
    parse_config(tomllib.loads(text))            # a valid config


def test_paper_example_has_a_tune_section():
    cfg = parse_config(tomllib.loads(PAPER.read_text()))
    assert (cfg.tune.budget, cfg.tune.samples, cfg.tune.seed, cfg.tune.max_command_rate) == (240, 48, 1, None)
