"""esostc robust --worst-case (issue 24): the search over the [uncertainty] box finds a plant at least as
bad as Monte Carlo's worst with a fraction of the runs, reports the settled Error_b a direct run of that
corner gives, and writes the corner as a config that loads.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from codegen.config import load_config, robust_duration
from host_sim.studies.robust import SETTLED_B, loop_module, run_robust
from host_sim.studies.worst_case import search_column

from helpers import paper_text_without_envelope, run_cli, write_config

pytestmark = [pytest.mark.cc, pytest.mark.dask, pytest.mark.slow]


@pytest.fixture(autouse=True)
def _cache(cache_env):
    yield


def small_cfg_text() -> str:
    """The paper's config with 4.5 s runs and a box of four keys."""
    text = paper_text_without_envelope().replace("duration = 8.0             # s per run",
                                                 "duration = 4.5             # s per run")
    head, _, rest = text.partition("\n[uncertainty]\n")
    _, _, tail = rest.partition("\n[")
    return (head + "\n[uncertainty]\nload = [0.0, 2.5]\nvalve_tau = [0.0, 0.02]\ndelay = [0.0, 0.002]\n"
            "b0d = [1200.0, 1900.0]\n\n[" + tail)


def test_the_search_beats_monte_carlo_with_a_tenth_of_its_runs(tmp_path):
    cfg = load_config(write_config(tmp_path, small_cfg_text()))
    mc = run_robust(cfg, ("eso-stc",), samples=200, workers=2, progress=False)
    mc_worst = float(np.nanmax(mc.metrics["eso-stc"][:, SETTLED_B]))
    found = search_column(cfg, "eso-stc", 20)
    assert found.runs <= 20
    assert found.error_b >= mc_worst
    # the reported figure is that of a direct run of the corner (with the search's noise seed)
    lm = loop_module(cfg, "eso-stc")
    again = dict(zip(found.keys, found.values))
    for key, lo, hi in cfg.uncertainty.ranges:
        assert lo <= again[key] <= hi
    m, _ = lm.run_metrics(found.config, robust_duration(cfg))
    noise_free = cfg.plant.sensor_noise == 0.0 and "sensor_noise" not in again
    if noise_free:
        assert m[SETTLED_B] == found.error_b


def test_cli_prints_a_line_per_column_and_writes_each_corner(tmp_path, capsys):
    path = write_config(tmp_path, small_cfg_text() + '\n[[envelope.case]]\nname = "load-step"\nforce = "step"\n'
                                                      'force_amplitude = -40.0\nforce_at = 3.0\n')
    out = tmp_path / "worst"
    rc, stdout, err = run_cli(capsys, "robust", "--config", path, "--worst-case", "12", "--out", out, "--quiet")
    assert rc in (0, 1), err
    lines = [ln for ln in stdout.splitlines() if ln.startswith("worst case ")]
    assert [ln.split(":")[0] for ln in lines] == ["worst case eso-stc", "worst case eso-stc@load-step"]
    for ln in lines:
        assert re.search(r"settled Error_b [0-9.e+-]+ m after 1[0-2] runs at load=", ln), ln
    corner = load_config(out / "worst_case_eso-stc_at_load-step.toml")
    e = float(re.search(r"Error_b ([0-9.e+-]+) m", lines[1]).group(1))
    assert math.isfinite(e) and corner.envelope.names == ("load-step",)
    cfg = load_config(path)
    for key, lo, hi in cfg.uncertainty.ranges:
        assert lo <= getattr(corner.plant, key) <= hi
    assert rc == (1 if any(float(re.search(r"Error_b ([0-9.e+-]+) m", ln).group(1)) > cfg.robust.error_b_max
                           for ln in lines) else 0)


@pytest.mark.parametrize("n", ["0", "-3", "x"])
def test_a_bad_budget_is_one_line_exit_2(tmp_path, capsys, n):
    path = write_config(tmp_path, small_cfg_text())
    rc, stdout, err = run_cli(capsys, "robust", "--config", path, "--worst-case", n)
    assert rc == 2 and "--worst-case" in err and len(err.strip().splitlines()) == 1
