"""The robust study (host_sim/studies/robust.py): [uncertainty]/[robust] parsing, sampling, determinism on Dask.

Real runs throughout: the generated C in the C closed loop, a real local cluster, and a real
``dask scheduler`` with two ``dask worker`` processes.  Studies are short (8 samples of 1 s on a
2 Hz reference) so the file runs in well under a minute.
"""
from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest
from distributed import Client

from codegen.config import parse_config, robust_duration
from codegen.errors import ConfigError, UsageError
from codegen.pipeline import render
from host_sim.loop.simulate import tracking_errors
from host_sim.studies.robust import (
    METRICS,
    SEED_SPAN,
    SETTLED_B,
    exit_status,
    loop_module,
    run_chunk,
    run_robust,
    sample_config,
    sample_values,
)
from host_sim.studies.robust_output import write_robust
from host_sim.studies.robust_text import runs_csv, summary_lines

from helpers import PAPER, ROOT, paper_text_without_envelope, run_cli, write_config

pytestmark = [pytest.mark.cc, pytest.mark.dask, pytest.mark.slow]

SMALL = {"samples": 8, "seed": 7, "duration": 1.0}


def paper_data() -> dict:
    return tomllib.loads(paper_text_without_envelope())


def small_data(**robust) -> dict:
    """The paper's config with a 2 Hz reference, so a 1 s run has a settled half."""
    data = paper_data()
    data["reference"]["frequency"] = 2.0
    data["robust"].update(SMALL, **robust)
    return data


def small_cfg(**robust):
    return parse_config(small_data(**robust), source="small.toml")


def toml_text(data: dict) -> str:
    """TOML of a parsed document (sections of scalars and 2-lists only)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)
    return "\n".join(f"[{s}]\n" + "\n".join(f"{k} = {value(v)}" for k, v in t.items()) + "\n"
                     for s, t in data.items())


@pytest.fixture(autouse=True)
def _cache(cache_env):
    """Every build of this file goes to the session's cffi cache (workers inherit it)."""
    yield


# ------------------------------------------------------------------------------------------
# configuration

def test_paper_example_has_the_study_sections():
    cfg = parse_config(paper_data())
    assert cfg.uncertainty.keys == ("load", "valve_tau", "delay", "sensor_noise", "f0", "f1", "k0", "k1",
                                    "b0i", "b0d")
    ranges = {k: (lo, hi) for k, lo, hi in cfg.uncertainty.ranges}
    assert ranges["load"] == (0.0, 2.5) and ranges["valve_tau"] == (0.0, 0.02)
    assert ranges["delay"] == (0.0, 0.002) and ranges["sensor_noise"] == (0.0, 5e-6)
    for key in ("f0", "f1", "k0", "k1", "b0i", "b0d"):   # +-10 % of the nominal value
        nominal = getattr(cfg.plant, key)
        assert sorted(ranges[key]) == pytest.approx(sorted((0.9 * nominal, 1.1 * nominal)))
    assert (cfg.robust.samples, cfg.robust.seed, cfg.robust.duration) == (256, 0, 8.0)
    assert (cfg.robust.error_a_max, cfg.robust.error_b_max) == (1e-3, 3e-3)


def test_defaults_without_the_sections():
    data = paper_data()
    del data["robust"], data["uncertainty"]
    cfg = parse_config(data)
    assert cfg.uncertainty.ranges == () and cfg.robust.samples == 256 and cfg.robust.duration is None
    assert robust_duration(cfg) == cfg.verify.duration


def test_uncertainty_keeps_the_file_order():
    data = paper_data()
    data["uncertainty"] = {"k1": [4000.0, 5000.0], "load": [0.0, 1.0], "x0": [0.01, 0.02], "gravity": [9.7, 9.9]}
    assert parse_config(data).uncertainty.keys == ("k1", "load", "x0", "gravity")


def test_study_sections_do_not_change_the_generated_code():
    data = paper_data()
    with_study = parse_config(data)
    data["robust"] = {"samples": 3, "seed": 99, "duration": 20.0, "error_a_max": 1.0, "error_b_max": 2.0}
    data["uncertainty"] = {"load": [1.0, 2.0]}
    other = parse_config(data)
    del data["robust"], data["uncertainty"]
    without = parse_config(data)
    for kind in ("eso-stc", "stc", "pid"):
        assert with_study.codegen_hash(kind) == other.codegen_hash(kind) == without.codegen_hash(kind)
    texts = [[f.text for f in render(c)[1]] for c in (with_study, other, without)]
    assert texts[0] == texts[1] == texts[2]


@pytest.mark.parametrize("table, field, words", [
    ({"foo": [0.0, 1.0]}, "uncertainty.foo", "not a [plant] key"),
    ({"load": ["a", 1.0]}, "uncertainty.load", "expected a number"),
    ({"load": 1.0}, "uncertainty.load", "expected [low, high]"),
    ({"load": [0.0, 1.0, 2.0]}, "uncertainty.load", "expected [low, high]"),
    ({"load": [True, 1.0]}, "uncertainty.load", "expected a number"),
    ({"load": [0.0, math.inf]}, "uncertainty.load", "finite"),
    ({"f1": [math.nan, 300.0]}, "uncertainty.f1", "finite"),
    ({"load": [2.0, 1.0]}, "uncertainty.load", "low must not exceed high"),
    ({"valve_tau": [-0.01, 0.02]}, "uncertainty.valve_tau", "must not be negative"),
    ({"f1": [0.0, 300.0]}, "uncertainty.f1", "must be positive"),
    ({"delay": [0.0, 5.0]}, "uncertainty.delay", "maximum transport delay"),
    ({"p_min": [0.0, 1.0]}, "uncertainty.p_min", "controller.u_min"),
    ({"sensor_bits": [12, 16]}, "uncertainty.sensor_bits", "integer setting and cannot be sampled"),
    ({"substeps": [10, 20]}, "uncertainty.substeps", "integer setting"),
    ({"seed": [0, 10]}, "uncertainty.seed", "integer setting"),
    # each bound valid with the other key nominal (range 0.3 m), the corner (-0.1, 0.25) is not
    ({"sensor_min": [-0.1, -0.05], "sensor_range": [0.25, 0.3]}, "uncertainty.sensor_range",
     "with uncertainty.sensor_min at -0.1"),
])
def test_uncertainty_errors(table, field, words):
    data = paper_data()
    data["plant"]["sensor_range"] = 0.3
    data["uncertainty"] = table
    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    assert exc.value.field == field
    assert words in exc.value.reason
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("robust, field", [
    ({"samples": 0}, "robust.samples"),
    ({"samples": 10 ** 8}, "robust.samples"),
    ({"samples": 1.5}, "robust.samples"),
    ({"seed": -1}, "robust.seed"),
    ({"seed": "x"}, "robust.seed"),
    ({"duration": 4.0}, "robust.duration"),        # one period of the 0.25 Hz reference: nothing settles
    ({"duration": 1e5}, "robust.duration"),
    ({"error_a_max": 0.0}, "robust.error_a_max"),
    ({"error_b_max": -1e-3}, "robust.error_b_max"),
    ({"error_b_max": math.inf}, "robust.error_b_max"),
    ({"spec": 1.0}, "robust.spec"),
])
def test_robust_errors(robust, field):
    data = paper_data()
    data["robust"].update(robust)
    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    assert exc.value.field == field
    assert "\n" not in str(exc.value)


def test_uncertainty_must_be_a_table():
    data = paper_data()
    data["uncertainty"] = 3
    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    assert exc.value.field == "uncertainty"


def test_default_duration_is_checked_when_the_study_starts():
    data = paper_data()
    del data["robust"]["duration"]
    data["verify"]["duration"] = 3.0               # fine for verify, shorter than a reference period
    cfg = parse_config(data)
    with pytest.raises(ConfigError) as exc:
        run_robust(cfg, "eso-stc", samples=2, workers=1)
    assert exc.value.field == "robust.duration" and "verify.duration" in exc.value.reason


@pytest.mark.parametrize("kwargs, field", [
    ({"samples": 0}, "--samples"), ({"seed": -2}, "--seed"), ({"workers": 0}, "--workers"),
    ({"workers": 2, "scheduler": "tcp://127.0.0.1:1"}, "--scheduler"), ({"scheduler": "localhost"}, "--scheduler"),
])
def test_bad_arguments(kwargs, field):
    with pytest.raises(UsageError) as exc:
        run_robust(small_cfg(), "eso-stc", progress=False, **kwargs)
    assert str(exc.value).startswith(f"{field}: ") and "\n" not in str(exc.value)


def test_bad_controller(capsys):
    rc, out, err = run_cli(capsys, "robust", "--config", PAPER, "--controller", "lqr")
    assert rc == 2 and out == "" and err.startswith("esostc: error: ") and "--controller" in err


# ------------------------------------------------------------------------------------------
# sampling

def test_samples_are_within_bounds_and_from_their_own_stream():
    cfg = small_cfg()
    ranges = cfg.uncertainty.ranges
    seen = set()
    children = np.random.SeedSequence(cfg.robust.seed).spawn(200)
    for i in range(200):
        values, noise_seed = sample_values(cfg, i)
        for v, (_, lo, hi) in zip(values, ranges):
            assert lo <= v <= hi
        assert 0 <= noise_seed < SEED_SPAN
        seen.add(noise_seed)
        rng = np.random.default_rng(children[i])      # the i-th spawned child gives the same draws
        expect = [lo + (hi - lo) * rng.random() for _, lo, hi in ranges]
        assert values.tolist() == expect
        c = sample_config(cfg, i)
        assert c.plant.seed == noise_seed
        assert [getattr(c.plant, k) for k in cfg.uncertainty.keys] == values.tolist()
    assert len(seen) == 200                            # noise differs per sample
    # the whole box is visited: each key spans most of its interval over 200 samples
    allv = np.array([sample_values(cfg, i)[0] for i in range(200)])
    for j, (_, lo, hi) in enumerate(ranges):
        assert allv[:, j].min() < lo + 0.05 * (hi - lo) and allv[:, j].max() > hi - 0.05 * (hi - lo)
    # another study seed, other plants
    assert not np.array_equal(sample_values(cfg, 0, seed=1)[0], sample_values(cfg, 0)[0])


def test_a_sample_does_not_depend_on_its_chunk():
    cfg = small_cfg()
    start, values, whole, diverged = run_chunk(cfg, "eso-stc", 0, 6, 7, 1.0)
    assert start == 0 and whole.shape == (6, 5) and np.isnan(diverged).all()    # no run diverged
    for a, b in ((3, 6), (1, 2), (4, 5)):
        s, v, part, _ = run_chunk(cfg, "eso-stc", a, b, 7, 1.0)
        assert s == a
        assert np.array_equal(v, values[a:b]) and np.array_equal(part, whole[a:b])
        assert np.array_equal(v[0], sample_values(cfg, a, 7)[0])
    assert np.isfinite(whole).all()


# ------------------------------------------------------------------------------------------
# the study on Dask

@pytest.fixture(scope="module")
def local_study(cache_env):
    """8 samples of ESO-STC and PID on one local worker."""
    return run_robust(small_cfg(), ("eso-stc", "pid"), workers=1, progress=False)


def test_one_and_two_workers_write_the_same_runs_csv(local_study, tmp_path, capsys):
    two = run_robust(small_cfg(), ("eso-stc", "pid"), workers=2, chunk=3, progress=True)
    assert two.workers == 2 and "16/16 runs" in capsys.readouterr().err    # progress on stderr
    names = write_robust(local_study, tmp_path / "one")
    write_robust(two, tmp_path / "two")
    one_csv = (tmp_path / "one" / "runs.csv").read_bytes()
    assert one_csv == (tmp_path / "two" / "runs.csv").read_bytes()
    assert (tmp_path / "one" / "summary.md").read_bytes() == (tmp_path / "two" / "summary.md").read_bytes()
    for name in names:
        assert (tmp_path / "one" / name).stat().st_size > 0

    lines = one_csv.decode().splitlines()
    cfg = local_study.cfg
    assert lines[0].split(",") == ["controller", "sample", *cfg.uncertainty.keys, *METRICS, "ok", "reason"]
    assert len(lines) == 1 + 2 * 8
    rows = [ln.split(",") for ln in lines[1:]]
    assert [r[0] for r in rows] == ["eso-stc"] * 8 + ["pid"] * 8
    assert [int(r[1]) for r in rows] == list(range(8)) * 2
    for r in rows:                          # exact floats: the CSV reads back to the result's doubles
        kind, i = r[0], int(r[1])
        k = len(cfg.uncertainty.keys)
        assert [float(x) for x in r[2:2 + k]] == local_study.values[i].tolist()
        assert [float(x) for x in r[2 + k:-2]] == local_study.metrics[kind][i].tolist()
        assert r[-2] == ("true" if local_study.ok[kind][i] else "false")
        assert r[-1] == local_study.reason(kind, i) and (r[-1] == "") == local_study.ok[kind][i]
    summary = (tmp_path / "one" / "summary.md").read_text()
    assert summary.startswith("# esostc robust") and "p95" in summary and "Failures: " in summary
    assert "worst_eso-stc.png" in names and "hist_error_b_settled.png" in names


def test_metrics_are_the_closed_loop_errors(local_study):
    """Sample 5 re-run by hand: the study's metrics are those of that run."""
    cfg = local_study.cfg
    c = local_study.sample_config(5)
    run = loop_module(cfg, "pid").run_c(c, 1.0)
    ea, eb = tracking_errors(run)
    eas, ebs = tracking_errors(run, start=0.5)
    rate = math.sqrt(np.mean((np.diff(run.u) / cfg.controller.sample_time) ** 2))
    assert local_study.metrics["pid"][5].tolist() == pytest.approx([ea, eb, eas, ebs, rate], rel=1e-15)
    ok = eas <= cfg.robust.error_a_max and ebs <= cfg.robust.error_b_max
    assert bool(local_study.ok["pid"][5]) == ok


def test_worst_and_summary_lines(local_study):
    for kind in local_study.kinds:
        eb = local_study.metrics[kind][:, SETTLED_B]
        worst = local_study.worst(kind)
        assert worst[0] == int(np.argmax(eb)) and len(worst) == 5
        assert list(eb[worst]) == sorted(eb[worst], reverse=True)
    lines = summary_lines(local_study)
    assert len(lines) == 3 and "ESO-STC: " in lines[1] and "worst sample" in lines[1]
    assert exit_status(local_study) == (0 if all(local_study.ok[k].all() for k in local_study.kinds) else 1)


def test_command_exit_status_and_output_folder(tmp_path, capsys):
    """0 when every sample meets the spec, 1 when one fails; an unrelated folder is refused."""
    # the 2 Hz reference is beyond the muscle (errors of ~1 cm): a loose spec passes, a tight one fails
    good = write_config(tmp_path, toml_text(small_data(samples=3, error_a_max=0.1, error_b_max=0.1)), "good.toml")
    bad = write_config(tmp_path, toml_text(small_data(samples=3, error_b_max=1e-9)), "bad.toml")
    out = tmp_path / "study"
    rc, lines, err = run_cli(capsys, "robust", "--config", good, "--workers", "1", "--out", out, "--quiet")
    assert rc == 0 and err == ""
    assert (out / "runs.csv").is_file() and "0 of 3 samples fail" in lines
    rc, lines, err = run_cli(capsys, "robust", "--config", bad, "--workers", "1", "--out", out, "--quiet")
    assert rc == 1                                                                       # replaces the study
    assert "false" in (out / "runs.csv").read_text()
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    rc, lines, err = run_cli(capsys, "robust", "--config", good, "--workers", "1", "--out", other, "--quiet")
    assert rc == 2 and len(err.splitlines()) == 1 and "--out" in err
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_external_scheduler_gives_the_same_runs_csv(local_study, cache_env, tmp_path):
    """A real `dask scheduler` and two `dask worker` processes on 127.0.0.1."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, ESOSTC_CACHE=str(cache_env),
               PYTHONPATH=os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    dask = [sys.executable, "-m", "dask"]     # the `dask` command of this interpreter
    procs = []
    try:
        procs.append(subprocess.Popen(
            [*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
             "--dashboard-address", "127.0.0.1:0"],      # its HTTP endpoint too: loopback, free port
            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        for i in range(2):
            procs.append(subprocess.Popen(
                [*dask, "worker", address, "--nthreads", "1", "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                 "--host", "127.0.0.1", "--name", f"robust-test-{i}", "--no-nanny"],
                cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(address, timeout="5s") as c:
                    c.wait_for_workers(2, timeout=max(1.0, deadline - time.monotonic()))
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.3)
        remote = run_robust(small_cfg(), ("eso-stc", "pid"), scheduler=address, progress=False)
        assert remote.workers == 2 and remote.scheduler == address
        assert runs_csv(remote) == runs_csv(local_study)
        # and the command itself, `esostc robust --scheduler`, against the same cluster
        cfg_file = write_config(tmp_path, toml_text(small_data()), "small.toml")
        out = tmp_path / "remote"
        r = subprocess.run(["esostc", "robust", "--config", str(cfg_file), "--controller", "all", "--scheduler",
                            address, "--out", str(out), "--quiet"], cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=300)
        assert r.returncode in (0, 1), r.stderr
        local_all = run_robust(small_cfg(), ("eso-stc", "stc", "pid"), workers=1, progress=False)
        assert (out / "runs.csv").read_text(encoding="utf-8") == runs_csv(local_all)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
