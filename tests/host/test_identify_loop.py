"""The identification loop on the host (issue 22): experiment -> log -> identify -> robust and tune.

`esostc experiment` designs a short prbs program from the config, the program is played open loop
on a muscle other than the config's (host_sim.identify.response: the C plant with its sensor),
`esostc identify` writes ID.toml, and `esostc robust` and `esostc tune` run on it unchanged, each
at its smallest settings: robust over the shortest run the config allows (one reference period and
ten settled periods), one or two plants, a tune of two candidates on one plant. robust's runs.csv
shows it draws around the identified values, inside the written [uncertainty]. About 30 s here.
"""
from __future__ import annotations

import csv
import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pytest

from codegen.config import load_config
from codegen.config.schema import ROBUST_SETTLED_STEPS_MIN
from host_sim.identify.log import BenchLog, write_log
from host_sim.identify.response import simulate_measured
from host_sim.loop.plant import static_equilibrium
from host_sim.studies.tune import revalidated

from helpers import paper_text_without_envelope, run_cli, write_config

pytestmark = [pytest.mark.cc, pytest.mark.dask, pytest.mark.slow]

EXPERIMENT_SECONDS = 6.0     # the prbs program: short, still identifying every default free key


def short_config(tmp_path: Path) -> Path:
    """examples/paper.toml with the shortest robust run it allows (tune runs its candidates as robust does)."""
    text = paper_text_without_envelope()
    cfg = load_config(write_config(tmp_path, text, "paper.toml"))
    shortest = 1.0 / cfg.reference.frequency + ROBUST_SETTLED_STEPS_MIN * cfg.controller.sample_time
    old = "duration = 8.0             # s per run"
    assert old in text
    return write_config(tmp_path, text.replace(old, f"duration = {shortest!r}  # s per run"), "cfg.toml")


def other_muscle(cfg_path: Path):
    """Not the config's muscle: f1 +20 %, k0 -15 %, b0i +25 %, a 12 ms valve lag, 1 ms delay, 4 um noise."""
    plant = load_config(cfg_path).plant
    return dataclasses.replace(plant, f1=1.2 * plant.f1, k0=0.85 * plant.k0, b0i=1.25 * plant.b0i,
                               valve_tau=0.012, delay=0.001, sensor_noise=4e-6, seed=5)


def played_log(program: Path, plant, dt: float, out: Path) -> Path:
    """The experiment's `t,u` program played open loop on ``plant`` from rest, as the bench would log it."""
    lines = [line for line in program.read_text(encoding="utf-8").splitlines() if not line.startswith("#")]
    assert lines[0] == "t,u"
    t, u = np.loadtxt(lines[1:], delimiter=",", unpack=True)
    _, y = simulate_measured(plant, dt, u, static_equilibrium(plant, float(u[0])))
    write_log(out, BenchLog(t, u, y, None, None, ""), ["the experiment's program on a simulated muscle"])
    return out


def test_the_identified_plant_flows_into_robust_and_tune(tmp_path, capsys, cache_env):
    cfg_path = short_config(tmp_path)
    dt = load_config(cfg_path).controller.sample_time
    rc, out, err = run_cli(capsys, "experiment", "--config", cfg_path, "--out", tmp_path / "exp", "--kind", "prbs",
                           "--duration", str(EXPERIMENT_SECONDS), "--quiet")
    assert rc == 0, err
    truth = other_muscle(cfg_path)
    log = played_log(tmp_path / "exp" / "experiment.csv", truth, dt, tmp_path / "bench.csv")

    id_path = tmp_path / "id.toml"
    rc, out, err = run_cli(capsys, "identify", "--config", cfg_path, "--log", log, "--out", id_path, "--quiet")
    assert rc == 0, out + err
    identified = load_config(id_path)
    # tune revalidates each candidate's config: the [identification] record must survive it (a tuned
    # config whose gains beat the start is written back through it and checked by parsing it back)
    assert identified.identification is not None and revalidated(identified) == identified
    written = tomllib.loads(id_path.read_text(encoding="utf-8"))["uncertainty"]
    for key in ("f1", "k0", "b0i", "valve_tau", "delay"):
        low, high = written[key]
        assert low <= getattr(identified.plant, key) <= high, key
        assert low <= getattr(truth, key) <= high, (key, getattr(truth, key), written[key])

    rc, out, err = run_cli(capsys, "robust", "--config", id_path, "--samples", "2", "--workers", "1",
                           "--out", tmp_path / "robust", "--quiet")
    assert rc == 0, out + err
    with open(tmp_path / "robust" / "runs.csv", encoding="utf-8", newline="") as f:
        runs = list(csv.DictReader(f))
    assert len(runs) == 2 and all(r["ok"] == "true" for r in runs)
    for key, (low, high) in written.items():
        if key in runs[0]:
            assert all(low <= float(r[key]) <= high for r in runs), key

    rc, out, err = run_cli(capsys, "tune", "--config", id_path, "--out", tmp_path / "tuned.toml", "--budget", "2",
                           "--samples", "1", "--workers", "1", "--quiet")
    assert rc == 0, out + err
    tuned = load_config(tmp_path / "tuned.toml")
    assert tuned.plant == identified.plant
