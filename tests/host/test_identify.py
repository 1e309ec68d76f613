"""esostc identify: a simulated muscle with known, non-paper parameters is recovered within its intervals.

The logs are the project's simulation: the C plant (host_sim/loop/csrc/pma_plant.c) run open loop on
a staircase of valve commands, measured by its own sensor model (16-bit quantisation, 3 um noise).
"""
from __future__ import annotations

import dataclasses
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from codegen.config import load_config
from codegen.config.write import config_to_toml
from codegen.errors import ConfigError
from host_sim.identify import experiment
from host_sim.identify.estimate import ESTIMABLE_KEYS, identify
from host_sim.identify.log import BenchLog, read_log, write_log
from host_sim.identify.response import simulate_measured
from host_sim.loop.plant import static_equilibrium

from helpers import PAPER, paper_text, run_cli, write_config

pytestmark = [pytest.mark.cc]

NOMINAL = load_config(PAPER)
T = NOMINAL.controller.sample_time
# a muscle other than the paper's: f1 +30 %, k0 -25 %, b0i +35 %, a 10 ms valve lag, a 2 ms delay, 3 um noise
TRUE = dataclasses.replace(NOMINAL.plant, f1=1.3 * NOMINAL.plant.f1, k0=0.75 * NOMINAL.plant.k0,
                           b0i=1.35 * NOMINAL.plant.b0i, valve_tau=0.010, delay=0.002, sensor_noise=3e-6, seed=7)
HOLD = 2.0          # bar, the pressure the log starts at rest with
STEP_TIME = 0.4     # s between two levels of the staircase


def staircase(duration: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``(t, u)``: a hold, then random levels in 0.5..5.5 bar (both directions, the whole valve range)."""
    n = int(round(duration / T))
    t = np.arange(n) * T
    levels = np.random.default_rng(seed).uniform(0.5, 5.5, size=int(duration / STEP_TIME) + 2)
    u = levels[(t / STEP_TIME).astype(int)]
    u[: int(0.5 / T)] = HOLD
    return t, u


def simulated_log(path: Path, plant, duration: float, seed: int, u: np.ndarray | None = None) -> Path:
    t, steps = staircase(duration, seed)
    u = steps if u is None else u
    _, y = simulate_measured(dataclasses.replace(plant, seed=seed), T, u, static_equilibrium(plant, float(u[0])))
    write_log(path, BenchLog(t, u, y, None, None, ""), [f"simulated open loop, seed {seed}"])
    return path


def table(out: str) -> dict[str, tuple[float, float, float]]:
    """The printed estimates: key -> (estimate, low, high)."""
    rows = re.findall(r"^(\w+) \(.*?\)\s+(\S+)\s+\[(\S+), (\S+)\]$", out, flags=re.M)
    return {k: (float(v), float(lo), float(hi)) for k, v, lo, hi in rows}


def fits(out: str) -> list[float]:
    return [float(f) for f in re.findall(r"NRMSE fit (\S+) %", out)]


@pytest.fixture(scope="module")
def logs(tmp_path_factory, cache_env):
    d = tmp_path_factory.mktemp("logs")
    return {"fit": simulated_log(d / "fit.csv", TRUE, 6.0, 11), "check": simulated_log(d / "check.csv", TRUE, 3.0, 12)}


FAST_FREE = ("f1", "k0", "b0i", "valve_tau", "delay")


def test_identify_recovers_the_muscle_within_its_intervals(tmp_path, capsys, logs):
    out = tmp_path / "id.toml"
    plot = tmp_path / "id.png"
    rc, stdout, err = run_cli(capsys, "identify", "--config", PAPER, "--log", logs["fit"], "--validate",
                              logs["check"], "--out", out, "--free", ",".join(FAST_FREE), "--plot", plot, "--quiet")
    assert rc == 0, err
    assert plot.read_bytes().startswith(b"\x89PNG")
    found = table(stdout)
    assert set(found) == {*FAST_FREE, "g0"}
    m = TRUE.mass + TRUE.load
    for key in FAST_FREE:
        value, low, high = found[key]
        truth = getattr(TRUE, key)
        assert low <= truth <= high, (key, truth, found[key])        # inside the 95 % interval
        assert abs(value - truth) <= 0.02 * truth, (key, value, truth)  # and within 2 %
    assert abs(found["g0"][0] - TRUE.f1 / m) <= 0.01 * TRUE.f1 / m
    assert all(f >= 95.0 for f in fits(stdout)) and len(fits(stdout)) == 2
    assert re.search(r"residual whiteness: \d+ of 20 lags outside", stdout)
    # ID.toml: loads, carries the estimates, and its [uncertainty] holds the truth
    written = load_config(out)
    ranges = {k: (lo, hi) for k, lo, hi in written.uncertainty.ranges}
    for key in FAST_FREE:
        assert getattr(written.plant, key) == pytest.approx(found[key][0], rel=1e-5)
        lo, hi = ranges[key]
        assert lo <= getattr(TRUE, key) <= hi
        assert hi - lo >= 0.1 * abs(getattr(written.plant, key)) * (1 - 1e-12)   # at least +-5 %
    assert written.controller.g0 == pytest.approx(written.plant.f1 / m)
    assert written.plant.sensor_noise == pytest.approx(TRUE.sensor_noise, rel=0.2)
    assert written.plant.mass == NOMINAL.plant.mass and written.plant.k1 == NOMINAL.plant.k1   # not estimated
    assert ranges["load"] == (0.0, 2.5)                        # the config's own uncertainty is kept
    text = out.read_text()
    assert text.startswith("# identified by esostc identify") and "fit.csv" in text
    assert "# Units: SI" in text                               # the user's comments are kept


def test_the_valve_alone_keeps_the_configs_g0(tmp_path, capsys, logs):
    # the config knows the muscle but takes the valve for ideal: only valve_tau and delay are estimated
    known = dataclasses.replace(TRUE, valve_tau=0.0, delay=0.0)
    cfg = write_config(tmp_path, config_to_toml(dataclasses.replace(NOMINAL, plant=known), base_text=paper_text()))
    out = tmp_path / "id.toml"
    rc, stdout, err = run_cli(capsys, "identify", "--config", cfg, "--log", logs["fit"], "--out", out,
                              "--free", "valve_tau", "--free", "delay", "--quiet")
    assert rc == 0, err
    found = table(stdout)
    assert set(found) == {"valve_tau", "delay"}
    for key in found:
        assert found[key][1] <= getattr(TRUE, key) <= found[key][2], (key, found[key])
    assert "with the config's f1 (not estimated: [controller] g0 is kept)" in stdout
    assert load_config(out).controller.g0 == NOMINAL.controller.g0


def test_the_config_itself_is_never_the_output(tmp_path, capsys, logs):
    cfg = write_config(tmp_path, paper_text())
    before = cfg.read_bytes()
    rc, _, err = run_cli(capsys, "identify", "--config", cfg, "--log", logs["fit"], "--out", cfg, "--force")
    assert rc == 2 and err.startswith("esostc: error: --out: ") and err.count("\n") == 1
    assert cfg.read_bytes() == before


@pytest.mark.parametrize("role, option", [("--log", "--out"), ("--validate", "--plot")])
def test_an_input_log_is_never_an_output_and_is_named_by_its_role(tmp_path, capsys, logs, role, option):
    log = tmp_path / "log.png"
    shutil.copy(logs["fit"], log)
    before = log.read_bytes()
    inputs = ["--log", logs["check"], "--validate", log] if role == "--validate" else ["--log", log]
    target = ["--out", tmp_path / "id.toml", "--plot", log] if option == "--plot" else ["--out", log]
    rc, _, err = run_cli(capsys, "identify", "--config", PAPER, *inputs, *target, "--force")
    assert rc == 2 and err.count("\n") == 1, err
    assert err.startswith(f"esostc: error: {option}: {log} is the {role} file {log}; refusing to overwrite it")
    assert log.read_bytes() == before and not (tmp_path / "id.toml").exists()


@pytest.mark.parametrize("free, words", [("f1,gain", "'gain' is not a key identify estimates"),
                                         ("mass", "mass is not separable from a position log"),
                                         ("f1,f1", "f1 is named twice")])
def test_a_bad_free_key_is_refused(tmp_path, capsys, logs, free, words):
    out = tmp_path / "id.toml"
    rc, stdout, err = run_cli(capsys, "identify", "--config", PAPER, "--log", logs["fit"], "--out", out,
                              "--free", free)
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("esostc: error: --free: ") and words in err
    assert not out.exists()


def test_a_log_the_model_does_not_explain_exits_1(tmp_path, capsys, logs):
    # the log's muscle differs from the config's in k0, b0i and the valve, and only f1 is free: the
    # best f1 leaves a fit under a min_fit of 99.9 %
    cfg = write_config(tmp_path, paper_text().replace("min_fit = 90.0", "min_fit = 99.9"))
    out = tmp_path / "id.toml"
    rc, stdout, err = run_cli(capsys, "identify", "--config", cfg, "--log", logs["fit"], "--out", out,
                              "--free", "f1", "--quiet")
    assert rc == 1, err
    fit = fits(stdout)[0]
    assert fit < 99.9
    assert f"the model does not explain this log: {logs['fit']} fit {fit:.2f} % < [identify] min_fit 99.9 %" in stdout
    assert not out.exists()


def test_a_residual_that_is_not_white_is_refused_unless_allowed(tmp_path, capsys, logs):
    # the delay held at the config's 0 while the log's muscle has 2 ms: the other keys bend to fit the log
    # to 99.8 %, but the residual is the unmodelled delay's response, not the sensor's noise
    out = tmp_path / "id.toml"
    command = ("identify", "--config", PAPER, "--log", logs["fit"], "--out", out, "--free", "f1,k0,b0i,valve_tau",
               "--quiet")
    rc, stdout, err = run_cli(capsys, *command)
    assert rc == 1, err
    assert fits(stdout)[0] >= 99.0
    refusal = [line for line in stdout.splitlines() if "not white" in line]
    assert len(refusal) == 1 and refusal == stdout.splitlines()[-1:]
    assert refusal[0].startswith(f"the residual is not white, the model leaves structure: {logs['fit']} has ")
    assert refusal[0].endswith(f"{out} not written (--allow-coloured-residual writes it)")
    assert int(re.search(r"has (\d+) of 20 lags outside", refusal[0]).group(1)) > 10
    assert not out.exists()
    rc, stdout, err = run_cli(capsys, *command, "--allow-coloured-residual")
    assert rc == 0, err
    assert "not white" not in stdout and load_config(out).plant.f1 == pytest.approx(table(stdout)["f1"][0], rel=1e-5)


def test_a_long_valve_lag_is_not_taken_for_small_forces():
    """Issue 22's muscle B (benchmarks/identify_goal.py) on a 4 s chirp: a 25 ms valve behind a 4 kg muscle
    fits the log to 99 % as a 2.5 ms valve behind forces 14 times too small too (a coloured residual);
    the second search, from the other basin, finds the muscle."""
    p = NOMINAL.plant
    true = dataclasses.replace(p, f1=0.8 * p.f1, k0=1.2 * p.k0, k1=0.9 * p.k1, b0d=1.2 * p.b0d, mass=4.0, load=0.0,
                               valve_tau=0.025, delay=0.0005, sensor_noise=5e-6, sensor_bits=16)
    played = []
    for seed in (12, 112):
        program = experiment.design(NOMINAL, "chirp", 4.0, seed)
        _, y = simulate_measured(dataclasses.replace(true, seed=seed), T, program.u,
                                 static_equilibrium(true, program.p0))
        played.append(BenchLog(program.t, program.u, y, None, None, f"chirp seed {seed}"))
    ident = identify(NOMINAL, played[:1], NOMINAL.identify.free, played[1])
    m, mg = ident.mass, ident.mass * p.gravity
    for e in ident.estimates:      # the truth as the config's mass sees it (eq. 1 over the mass)
        truth = {"f0": mg + (true.f0 - true.mass * p.gravity) * m / true.mass,
                 "valve_tau": true.valve_tau, "delay": true.delay}.get(e.key, getattr(true, e.key) * m / true.mass)
        assert e.low <= truth <= e.high, (e, truth)
    assert abs(ident.g0.value - true.f1 / true.mass) <= 0.02 * true.f1 / true.mass
    assert ident.validation is not None and not ident.validation.whiteness.coloured
    assert not any(f.whiteness.coloured for f in ident.fits)


def test_a_key_the_log_does_not_excite_is_refused(tmp_path, capsys):
    # a constant command on the config's own muscle: it rests, so its response says nothing of the valve's lag
    cfg = write_config(tmp_path, config_to_toml(dataclasses.replace(NOMINAL, plant=TRUE), base_text=paper_text()))
    t, _ = staircase(2.5, 3)
    log = simulated_log(tmp_path / "rest.csv", TRUE, 2.5, 3, u=np.full(t.shape[0], HOLD))
    out = tmp_path / "id.toml"
    rc, stdout, err = run_cli(capsys, "identify", "--config", cfg, "--log", log, "--out", out,
                              "--free", "valve_tau", "--quiet")
    assert rc == 2, stdout
    assert err.count("\n") == 1 and err.startswith("esostc: error: --log: ") and "valve_tau" in err
    assert "excitation" in err
    assert not out.exists()


def test_a_log_whose_position_never_moves_is_refused_before_the_fit():
    """A railed or disconnected sensor (y one value) under a moving command: refused by name, as --log or
    --validate (the fit divided by its zero response, or met NaNs, and crashed)."""
    t = np.arange(3000) * NOMINAL.controller.sample_time
    u = np.where(t < 1.5, 0.0, 3.0)
    for y_value in (0.0, 0.2):
        flat = BenchLog(t=t, u=u, y=np.full(t.shape, y_value), p=None, r=None, source="rail.csv")
        with pytest.raises(ConfigError) as exc:
            identify(NOMINAL, [flat], ("f0", "k0"))
        assert exc.value.field == "--log" and "rail.csv: the position never moves" in exc.value.reason
    moving = BenchLog(t=t, u=u, y=0.01 + 0.001 * np.sin(t), p=None, r=None, source="ok.csv")
    with pytest.raises(ConfigError) as exc:
        identify(NOMINAL, [moving], ("f0",), validate=dataclasses.replace(moving, y=np.full(t.shape, 0.01)))
    assert exc.value.field == "--validate" and "never moves" in exc.value.reason


def test_every_key_identify_estimates_has_its_unit_from_the_schema():
    """--free friction crashed on a unit table that missed it: the units now come from the schema."""
    from esostc.commands.identify import UNITS  # noqa: PLC0415
    assert set(ESTIMABLE_KEYS) | {"g0"} <= set(UNITS)
    assert UNITS["friction"] == "N" and UNITS["k1"] == "N/(m bar)" and UNITS["g0"] == "(m/s^2)/bar"


@pytest.mark.slow
def test_default_free_set_on_a_20_s_log(tmp_path):
    """The default [identify] free set on 20 s at 1 kHz (its time, the 30 s goal: benchmarks/identify_goal.py)."""
    fit_log = read_log(simulated_log(tmp_path / "fit.csv", TRUE, 20.0, 21), NOMINAL)
    check = read_log(simulated_log(tmp_path / "check.csv", TRUE, 5.0, 22), NOMINAL, "--validate")
    ident = identify(NOMINAL, [fit_log], NOMINAL.identify.free, check)
    for e in ident.estimates:
        truth = getattr(TRUE, e.key)
        assert e.low <= truth <= e.high, (e, truth)
        tolerance = {"valve_tau": 0.002, "delay": 0.001}.get(e.key, 0.02 * abs(truth))
        assert abs(e.value - truth) <= tolerance, (e, truth)
    assert ident.validation is not None and ident.validation.fit >= 98.0
    assert abs(ident.g0.value - TRUE.f1 / (TRUE.mass + TRUE.load)) <= 0.05 * TRUE.f1 / (TRUE.mass + TRUE.load)


@pytest.mark.slow
def test_an_experiment_s_program_identifies_the_config_s_own_muscle(tmp_path):
    """esostc experiment's program (prbs) played on the simulated muscle of valve.toml (docs/identification.md:
    a 15 ms, 1.5 ms valve, 4 um noise) and identified from the paper's config (an ideal valve)."""
    true = dataclasses.replace(NOMINAL.plant, valve_tau=0.015, delay=0.0015, sensor_noise=4e-6)
    designed = experiment.design(dataclasses.replace(NOMINAL, plant=true), "prbs", 20.0, 1)
    checked = experiment.design(dataclasses.replace(NOMINAL, plant=true), "prbs", 5.0, 2)
    played = []
    for program, seed in ((designed, 1), (checked, 2)):
        _, y = simulate_measured(dataclasses.replace(true, seed=seed), T, program.u,
                                 static_equilibrium(true, program.p0))
        played.append(BenchLog(program.t, program.u, y, None, None, f"prbs seed {seed}"))
    ident = identify(NOMINAL, played[:1], NOMINAL.identify.free, played[1])
    for e in ident.estimates:
        truth = getattr(true, e.key)
        assert e.low <= truth <= e.high, (e, truth)
        assert abs(e.value - truth) <= 0.01 * abs(truth), (e, truth)
    assert ident.validation is not None and ident.validation.fit >= 98.0


def test_a_closed_loop_log_whose_search_slides_along_the_common_scale(tmp_path, capsys, cache_env):
    """Muscle D of benchmarks/identify_goal.py (f1 x1.15, k0 x0.9, b0i x1.2, 2.5 kg, 15 ms lag, 1 ms delay,
    4 um noise), 20 s of the paper's ESO-STC on it, noise seed 14: both searches ran the common scale 74x
    from the equation-error start (the fast pole b / m traded against a 3.4 ms delay; g0 off 42x, the
    residual coloured). The third search, from the start's mechanical lag and delay, finds the muscle."""
    base = load_config(PAPER)
    p = base.plant
    truth = dataclasses.replace(p, f1=1.15 * p.f1, k0=0.9 * p.k0, b0i=1.2 * p.b0i, mass=2.5, load=0.0,
                                valve_tau=0.015, delay=0.001, sensor_noise=4e-6, seed=14)
    muscle = tmp_path / "muscle.toml"
    muscle.write_text(config_to_toml(dataclasses.replace(base, plant=truth)), encoding="utf-8")
    log = tmp_path / "closed-loop.csv"
    rc, _, err = run_cli(capsys, "simulate", "--config", muscle, "--duration", "20", "--log", log, "--quiet")
    assert rc == 0, err
    ident = identify(base, [read_log(log, base)], base.identify.free)
    g0_true = truth.f1 / truth.mass
    assert abs(ident.g0.value / g0_true - 1.0) < 0.05
    assert abs(ident.plant.valve_tau - truth.valve_tau) < 0.002 and abs(ident.plant.delay - truth.delay) < 0.5e-3
    assert not ident.fits[0].whiteness.coloured


@pytest.mark.parametrize("friction", [20.0, 0.0])
def test_coulomb_friction_is_estimated_beside_the_default_keys(friction):
    """A muscle with 20 N of Coulomb friction (and one without), 20 s of a chirp experiment behind a 10 ms
    valve, 3 um of noise: identify with the default free keys and plant.friction finds the friction (0.3 %
    off and +-0.07 N measured; 5e-4 N without), and the rest as well as without it."""
    cfg = NOMINAL
    truth = dataclasses.replace(cfg.plant, friction=friction, f1=1.1 * cfg.plant.f1, valve_tau=0.01, delay=0.001,
                                sensor_noise=3e-6)

    def log(seconds: float, seed: int) -> BenchLog:
        prog = experiment.design(cfg, "chirp", seconds, seed)
        _, y = simulate_measured(dataclasses.replace(truth, seed=seed), T, prog.u, static_equilibrium(truth, prog.p0))
        return BenchLog(prog.t, prog.u, y, None, None, "")

    ident = identify(cfg, [log(20.0, 3)], (*cfg.identify.free, "friction"), log(5.0, 4))
    found = ident.estimate("friction")
    if friction > 0.0:
        assert abs(found.value / friction - 1.0) < 0.02
        assert abs(found.value - friction) < 1.5 * (found.high - found.low)   # within three half-widths
    else:
        assert found.value < 0.05
    assert abs(ident.g0.value / (truth.f1 / truth.mass) - 1.0) < 0.01
    assert abs(ident.plant.valve_tau - truth.valve_tau) < 1e-4 and ident.validation.fit > 99.0


def test_identify_help_names_every_key_it_estimates(capsys):
    with pytest.raises(SystemExit):
        run_cli(capsys, "identify", "--help")
    text = " ".join(capsys.readouterr().out.split())
    listed = re.search(r"comma-separated, of (.*?) \(default", text)
    assert listed and tuple(k.strip() for k in listed.group(1).split(",")) == ESTIMABLE_KEYS
