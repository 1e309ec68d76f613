"""``esostc design``: eq. (30)-(33), observer bandwidth, config writer, closed-loop verdict."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from codegen.config import Config, ConfigError, config_to_toml, load_config
from codegen.constants import SETTLE_ERROR_B
from codegen.design import observer_gains_from_bandwidth, stc_gains

from helpers import PAPER, run_cli, tree_digest, write_config

pytestmark = [pytest.mark.cc, pytest.mark.dask]   # closed-loop checks of the designed gains

# One admissible parameter set, checked by hand:
#   (33) lhs = chi - (2/gamma) alpha = 1 - 0.2 * 0.5 = 0.9
#        rhs = alpha^2 - beta (1 + chi) alpha + (1 + chi)^2 / 4 = 0.25 - 0.5 + 1 = 0.75  -> 0.9 > 0.75
#   k1 = 1 * sqrt(2 * 10 / (0.5 * 0.5)) * sqrt(100) = sqrt(80) * 10 = 89.4427191
#   k2 = (1.5 / 0.5) * 100 = 300
GOOD = dict(L=100.0, chi=1.0, alpha=0.5, beta=0.5, gamma=10.0)
GOOD_ARGS = ["--L", "100", "--chi", "1", "--alpha", "0.5", "--beta", "0.5", "--gamma", "10"]


def _args(params: dict) -> list[str]:
    return [a for k, v in params.items() for a in (f"--{k}", repr(v))]


def _design(capsys, out: Path, *args) -> tuple[int, str, str]:
    return run_cli(capsys, "design", *args, "--out", out)


def _one_line_error(rc, out, err, *words):
    assert rc == 2, (rc, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("esostc: error: "), err
    for w in words:
        assert w in lines[0], (w, err)
    assert "Traceback" not in out + err


# --- the equations --------------------------------------------------------------------------

def test_eq_30_31_hand_values():
    chi, alpha, beta, gamma = GOOD["chi"], GOOD["alpha"], GOOD["beta"], GOOD["gamma"]
    assert chi - (2 / gamma) * alpha > alpha ** 2 - beta * (1 + chi) * alpha + (1 + chi) ** 2 / 4
    k1, k2 = stc_gains(**GOOD)
    assert k1 == pytest.approx(89.44271909999159, rel=1e-12)
    assert k1 == pytest.approx(math.sqrt(80.0) * 10.0, rel=1e-12)
    assert k2 == pytest.approx(300.0, rel=1e-12)


def test_bandwidth_gives_triple_pole():
    assert observer_gains_from_bandwidth(300.0) == (900.0, 270000.0, 27e6)
    with pytest.raises(ConfigError) as exc:
        observer_gains_from_bandwidth(0.0)
    assert exc.value.field == "--w-o"


REFUSALS = [
    ("chi-zero", dict(GOOD, chi=0.0), "--chi", "> 0"),
    ("chi-negative", dict(GOOD, chi=-1.0), "--chi", "> 0"),
    ("beta-zero", dict(GOOD, beta=0.0), "--beta", "(0, 1)"),
    ("beta-one", dict(GOOD, beta=1.0), "--beta", "(0, 1)"),
    ("beta-above", dict(GOOD, beta=1.5), "--beta", "(0, 1)"),
    ("alpha-zero", dict(GOOD, alpha=0.0), "--alpha", "> 0"),
    ("gamma-one", dict(GOOD, gamma=1.0), "--gamma", "> 1"),
    ("gamma-half", dict(GOOD, gamma=0.5), "--gamma", "must be > 1, got 0.5"),
    ("L-zero", dict(GOOD, L=0.0), "--L", "> 0"),
    ("L-negative", dict(GOOD, L=-5.0), "--L", "> 0"),
    # every single condition holds, (33) does not: lhs 1 - 0.5 = 0.5, rhs 0.75
    ("eq33", dict(GOOD, gamma=2.0), "condition (33)", "0.75"),
]


@pytest.mark.parametrize("name,params,field,word", REFUSALS, ids=[r[0] for r in REFUSALS])
def test_condition_refused(tmp_path, capsys, name, params, field, word):
    with pytest.raises(ConfigError):
        stc_gains(**params)
    out = tmp_path / "d.toml"
    rc, o, e = _design(capsys, out, *_args(params))
    _one_line_error(rc, o, e, field, word)
    assert list(tmp_path.iterdir()) == []


BAD_ARGS = [
    (["--L", "100", "--chi", "1"], "--alpha", "missing"),
    (["--beta1", "100"], "--beta2", "missing"),
    (["--w-o", "300", "--beta1", "1", "--beta2", "2", "--beta3", "1"], "--w-o", "not both"),
    (GOOD_ARGS + ["--k1", "1", "--k2", "2"], "--k1", "not both"),
    (["--w-o", "300", "--beta1", "1"], "--w-o", "not both"),
    (["--chi", "1", "--k2", "2"], "--k1", "not both"),
    (["--w-o", "fast"], "--w-o", "expected a number"),
    (["--w-o", "nan"], "--w-o", "finite"),
    (["--w-o", "-3"], "--w-o", "> 0"),
    (["--k1", "0", "--k2", "1"], "--k1", "> 0"),
    (["--c1", "-1"], "--c1", "> 0"),
    (["--sample-time", "2"], "--sample-time", "control period"),
    (["--beta1", "10", "--beta2", "10", "--beta3", "1000"], "--beta3", "Hurwitz"),
    (["--duration", "3"], "--duration", "two reference periods"),
    (["--base", "/nonexistent/x.toml"], "--base", "no such file"),
]


@pytest.mark.parametrize("args,field,word", BAD_ARGS, ids=[f"{a[0]}-{w}" for a, f, w in BAD_ARGS])
def test_bad_arguments_refused(tmp_path, capsys, args, field, word):
    rc, o, e = _design(capsys, tmp_path / "d.toml", *args)
    _one_line_error(rc, o, e, field, word)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_unstable_discrete_observer_refused(tmp_path, capsys):
    # forward Euler of the paper's observer is unstable above about 0.76 ms
    base = write_config(tmp_path, config_to_toml(dataclasses.replace(
        Config(), controller=dataclasses.replace(Config().controller, discretization="euler"))), "base.toml")
    before = tree_digest(tmp_path)
    rc, o, e = _design(capsys, tmp_path / "d.toml", "--base", base)
    _one_line_error(rc, o, e, "controller.discretization", "unstable")
    rc, o, e = _design(capsys, tmp_path / "d.toml", "--base", base, "--sample-time", "0.0005")
    assert rc == 0, e                                  # at 2 kHz it is stable
    assert load_config(tmp_path / "d.toml").controller.sample_time == 0.0005
    assert tree_digest(tmp_path)["base.toml"] == before["base.toml"]


# --- the written config ---------------------------------------------------------------------

def _with_gains(base: Config, **gains) -> Config:
    return dataclasses.replace(base, controller=dataclasses.replace(base.controller, **gains), source="")


def test_writer_round_trips_awkward_values(tmp_path):
    cfg = dataclasses.replace(
        Config(),
        controller=dataclasses.replace(Config().controller, beta1=0.1 + 0.2, c1=1.5e-17, k2=123456789.123456789,
                                       prefix="my_ctl"),
        ranges=dataclasses.replace(Config().ranges, y=(-0.0, 0.15)),
        plant=dataclasses.replace(Config().plant, x0=0.0125, sensor_bits=12, load=1.5))
    p = write_config(tmp_path, config_to_toml(cfg, ("a header", "")))
    assert dataclasses.replace(load_config(p), source="") == cfg
    # x0 unset is omitted and stays unset
    p2 = write_config(tmp_path, config_to_toml(Config()), "d.toml")
    assert dataclasses.replace(load_config(p2), source="") == Config()


@pytest.mark.slow
def test_bandwidth_design_loads_back_and_regenerates(tmp_path, capsys, cache_env):
    out = tmp_path / "w300.toml"
    rc, o, e = _design(capsys, out, "--w-o", "300")
    assert rc == 0, e
    assert f"wrote {out}" in o and "spectral radius" in o and "-300" in o
    loaded = load_config(out)
    assert loaded.controller.beta1 == 900.0 and loaded.controller.beta2 == 270000.0
    assert loaded.controller.beta3 == 27e6
    assert dataclasses.replace(loaded, source="") == _with_gains(Config(), beta1=900.0, beta2=270000.0,
                                                                   beta3=27e6)
    gen = tmp_path / "gen"
    rc, o, e = run_cli(capsys, "generate", "--config", out, "--out", gen)
    assert rc == 0, e
    assert (gen / "esostc.h").is_file() and (gen / "esostc.c").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gen", "w300.toml"]   # no temp files left


def test_stc_design_from_base_keeps_everything_else(tmp_path, capsys, cache_env):
    base_cfg = dataclasses.replace(
        Config(), plant=dataclasses.replace(Config().plant, load=1.5, x0=0.012),
        controller=dataclasses.replace(Config().controller, prefix="pma"))
    base = write_config(tmp_path, config_to_toml(base_cfg), "base.toml")
    out = tmp_path / "d.toml"
    rc, o, e = _design(capsys, out, "--base", base, *GOOD_ARGS, "--c1", "150", "--g0", "90")
    assert rc == 0, e
    k1, k2 = stc_gains(**GOOD)
    assert dataclasses.replace(load_config(out), source="") == _with_gains(base_cfg, k1=k1, k2=k2, c1=150.0,
                                                                            g0=90.0)
    assert "k1 = 89.4427" in o and "k2 = 300" in o


# --- the closed-loop verdict ----------------------------------------------------------------

def _metrics(o: str) -> tuple[float, float]:
    line = next(ln for ln in o.splitlines() if ln.strip().startswith("Error_a"))
    parts = line.split()
    return float(parts[1]), float(parts[4])


def test_paper_gains_settle(tmp_path, capsys, cache_env):
    out = tmp_path / "paper.toml"
    rc, o, e = _design(capsys, out)
    assert rc == 0, e
    assert "verdict: settles" in o and "warning:" not in o + e
    ea, eb = _metrics(o)
    assert eb < 1e-4 and ea < 1e-4                     # within 0.1 mm after the first period
    assert dataclasses.replace(load_config(out), source="") == Config()


def test_low_observer_bandwidth_is_flagged(tmp_path, capsys, cache_env):
    # w_o = 200 rad/s: a sustained oscillation of about 15 mm on the nominal plant
    out = tmp_path / "w200.toml"
    rc, o, e = _design(capsys, out, "--w-o", "200")
    assert rc == 0, e
    warn = [ln for ln in o.splitlines() if ln.startswith("warning:")]
    assert len(warn) == 1 and "does not settle" in warn[0], o
    ea, eb = _metrics(o)
    assert eb > 5 * SETTLE_ERROR_B
    assert out.is_file()                              # still written: valid, not recommended
    assert "DOES NOT SETTLE" in out.read_text()


# --- overwriting ----------------------------------------------------------------------------

def test_existing_out_needs_force(tmp_path, capsys, cache_env):
    out = tmp_path / "mine.toml"
    out.write_text("mine\n")
    before = tree_digest(tmp_path)
    rc, o, e = _design(capsys, out, "--w-o", "300")
    _one_line_error(rc, o, e, "--out", "exists", "--force")
    assert tree_digest(tmp_path) == before
    rc, o, e = _design(capsys, out, "--w-o", "300", "--force")
    assert rc == 0, e
    assert load_config(out).controller.beta1 == 900.0
    assert [p.name for p in tmp_path.iterdir()] == ["mine.toml"]


def test_out_is_a_directory_or_in_a_missing_folder(tmp_path, capsys):
    rc, o, e = _design(capsys, tmp_path)
    _one_line_error(rc, o, e, "--out", "directory")
    rc, o, e = _design(capsys, tmp_path / "no" / "d.toml")
    _one_line_error(rc, o, e, "--out", "not an existing directory")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_design_keeps_the_base_comments_and_changes_only_the_gains(tmp_path, capsys, cache_env):
    """With --base, the written config is the base text with only the designed values replaced (tomlkit)."""
    out = tmp_path / "designed.toml"
    rc, _, err = run_cli(capsys, "design", "--base", PAPER, "--k1", "9.5", "--k2", "200", "--out", out,
                         "--duration", "8")
    assert rc == 0, err
    base = PAPER.read_text().splitlines()
    text = out.read_text().splitlines()
    body = text[text.index("") + 1:]                 # after the header comment block
    assert text[0].startswith("# esostc design")
    changed = [(a, b) for a, b in zip(base, body) if a != b]
    assert len(body) == len(base)
    assert [b.split("=")[0].strip() for _, b in changed] == ["k1", "k2"]
    assert all(a.split("#", 1)[1] == b.split("#", 1)[1] for a, b in changed if "#" in a)   # comments kept
    assert load_config(out).controller.k1 == 9.5


@pytest.mark.slow
def test_design_checks_the_gains_over_the_uncertainty(tmp_path, capsys, cache_env):
    """The verdict also runs the robust engine over [uncertainty] and reports the worst plant."""
    out = tmp_path / "d.toml"
    rc, text, err = run_cli(capsys, "design", "--base", PAPER, "--k1", "9.5", "--k2", "200", "--out", out,
                            "--robust-samples", "4", "--workers", "1")
    assert rc == 0, err
    line = next(ln for ln in text.splitlines() if ln.startswith("ESO-STC: "))
    assert "of 4 samples fail the spec" in line and "worst sample" in line and "valve_tau = " in line
    assert "# robust check over [uncertainty], 4 samples" in out.read_text()
    rc, text, err = run_cli(capsys, "design", "--base", PAPER, "--k1", "9.5", "--k2", "200", "--out",
                            tmp_path / "e.toml", "--robust-samples", "0")
    assert rc == 0 and "robust check: skipped (--robust-samples 0)" in text
    rc, text, err = run_cli(capsys, "design", "--base", PAPER, "--out", tmp_path / "f.toml", "--robust-samples", "-1")
    assert rc == 2 and "--robust-samples" in err and not (tmp_path / "f.toml").exists()
