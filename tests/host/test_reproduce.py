"""esostc reproduce: the paper's claims judged from the report's own tables, the valve-lag sweep with a
tuned config beside the paper's, bumpless starts, the verdict logic, and the output folder's safety."""
from __future__ import annotations

import contextlib
import csv
import io
import math
import re
import shutil

import pytest

from codegen.config import load_config
from codegen.constants import KINDS, PAPER_LOADS
from codegen.operating_point import holding_pressure
from esostc.cli import main
from host_sim.studies import plots
from host_sim.studies import reproduce as rp
from host_sim.studies import reproduce_output as rp_out
from host_sim.studies.comparison import LABELS, Metrics, Simulator, metrics

from helpers import PAPER, run_cli, tree_digest

pytestmark = [pytest.mark.cc, pytest.mark.slow]   # esostc reproduce: about 100 closed-loop runs

KIND = {label: kind for kind, label in LABELS.items()}
NUM = r"([0-9.e+-]+|n/a)"


def _stand_in_tuned(text: str) -> str:
    """A stand-in for ``examples/tuned.toml`` (not a tuning result): the paper's config with a
    faster observer (bandwidth 500 rad/s) and a different PID, its STC left as the paper's."""
    subs = {r"^beta1 = .*$": "beta1 = 1500.0", r"^beta2 = .*$": "beta2 = 7.5e5", r"^beta3 = .*$": "beta3 = 1.25e8",
            r"^kp = .*$": "kp = 300.0"}
    for pat, rep in subs.items():
        text, n = re.subn(pat, rep, text, count=1, flags=re.M)
        assert n == 1, pat
    return text


@pytest.fixture(scope="module")
def run(tmp_path_factory, cache_env):
    """One full ``esostc reproduce`` (default duration) with ``tuned.toml`` beside the config;
    records every figure's lines as the command saves it."""
    t = tmp_path_factory.mktemp("reproduce")
    shutil.copy(PAPER, t / "paper.toml")
    (t / "tuned.toml").write_text(_stand_in_tuned(PAPER.read_text()))
    lines: dict[str, list[tuple[str, str]]] = {}
    real_save = plots.save

    def save(fig, path):
        lines[path.name] = [(ln.get_label(), ln.get_linestyle()) for ax in fig.axes for ln in ax.lines]
        real_save(fig, path)

    out, err = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        mp.setattr(plots, "save", save)
        rc = main(["reproduce", "--config", str(t / "paper.toml"), "--out", str(t / "rep")])
    assert rc == 0, err.getvalue()
    return {"dir": t / "rep", "report": (t / "rep" / "report.md").read_text(), "stdout": out.getvalue(),
            "lines": lines, "cfg": load_config(t / "paper.toml"),
            "tuned": load_config(t / "tuned.toml")}


# ------------------------------------------------------------------------------ parsing report.md

def _section(report: str, heading: str) -> str:
    start = report.index(heading)
    nxt = re.search(r"^#{1,%d} " % heading.count("#"), report[start + len(heading):], re.M)
    return report[start:start + len(heading) + (nxt.start() if nxt else len(report))]


def _paragraph(report: str, start: str) -> str:
    i = report.index(start)
    j = report.find("\n\n", i)
    return report[i:j if j >= 0 else len(report)]


def _rows(text: str) -> list[list[str]]:
    """The body rows of the first markdown table in ``text``, as cells."""
    rows = []
    for line in text.splitlines():
        if line.startswith("|") and not line.startswith("|---"):
            rows.append([c.strip() for c in line.strip().strip("|").split("|")])
        elif rows and not line.startswith("|"):
            break
    return rows[1:]


def _num(cell: str) -> float:
    return math.nan if cell == "n/a" else float(cell)


def _parsed_tables(report: str) -> tuple[dict, float]:
    """plant name -> load -> kind -> Metrics, from the report's Table 1 and load tables."""
    load = float(re.search(r"compare in order, not in value\. Load ([0-9.]+) kg\.", report).group(1))
    loads_sec = _section(report, "## Fig. 4 and 5 analogues")
    table1_sec = _section(report, "## Table 1 analogue")
    tables: dict = {}
    for plant in rp.PLANTS:
        title = plant.title[0].upper() + plant.title[1:]
        t = tables.setdefault(plant.name, {})
        for ld, label, ea, eb, eas, ebs in _rows(_section(loads_sec, f"### {title}")):
            t.setdefault(float(ld), {})[KIND[label]] = Metrics(KIND[label], float(ld), *map(_num, (ea, eb, eas, ebs)))
        # Table 1 (at the config's load) says the same as the load table's row of that load
        for label, ea, eb, eas, ebs, *_ in _rows(_section(table1_sec, f"### {title}:")):
            m = t[load][KIND[label]]
            assert [_num(x) for x in (ea, eb, eas, ebs)] == [m.error_a, m.error_b, m.error_a_settled,
                                                             m.error_b_settled], (plant.name, label)
    return tables, load


def _claims_table(report: str) -> list[list[str]]:
    return _rows(_section(report, "## The paper's claims"))


# ------------------------------------------------------------------------------ the report

def test_the_folder_holds_exactly_the_names_checked_before_the_runs(run):
    """``rp_out.NAMES`` (what ``check_report_dir`` is given to refuse a user's file of an output name
    before the runs) is the folder ``reproduce`` writes, besides its manifest."""
    assert sorted(p.name for p in run["dir"].iterdir()) == sorted({*rp_out.NAMES, ".esostc-manifest.json"})


def test_report_lists_the_four_claims_with_verdicts_of_its_own_tables(run):
    report = run["report"]
    rows = _claims_table(report)
    assert [r[0].split(".")[0] for r in rows] == ["1", "2", "3", "4"]
    assert [r[0] for r in rows] == [f"{c}. {t}" for c, t in (
        (1, "PID is the worst"), (2, "the STC is close to the ESO-STC without load"),
        (3, "the ESO-STC is more robust under load"), (4, "the error grows with the load"))]
    # the verdicts recomputed from the numbers the same report prints
    tables, load = _parsed_tables(report)
    judged = rp.claims(tables, load)
    for row, claim in zip(rows, judged):
        _, _, ideal, regulator, verdict, _, whole, noisy = row
        assert verdict == f"**{claim.verdict}**", (row, claim)
        assert whole == claim.whole_verdict, (row, claim)       # from the whole-run columns of its tables
        m = re.fullmatch(r"(.+) \(holds on ideal valve (\d+) of (\d+), pressure regulator (\d+) of (\d+) seeds\)",
                         noisy)
        assert m and m.group(1) in (*rp.VERDICTS, rp.SCATTER), noisy
        assert int(m.group(3)) == int(m.group(5)) == rp.NOISE_SEEDS
        assert claim.verdict in rp.VERDICTS[:4]
        assert (ideal, regulator) == (rp_out.holds_word(claim.findings["ideal"]),
                                      rp_out.holds_word(claim.findings["regulator"]))
        # each claim's paragraph names the verdict and the deciding numbers
        para = _paragraph(report, f"**{claim.number}. ")
        assert f": {claim.verdict}.**" in para.splitlines()[0]
        for p in rp.PLANTS:     # (ratios and growths are computed from the unrounded numbers)
            errors = re.findall(r"\d\.\d{3}e[+-]\d\d", claim.findings[p.name].numbers)
            line = next(ln for ln in para.splitlines() if ln.startswith(f"- {p.title}: "))
            assert errors and re.findall(r"\d\.\d{3}e[+-]\d\d", line) == errors, (line, errors)
    # and the command's summary says the same
    for claim in judged:
        assert f"  {claim.number}. {claim.title}: {claim.verdict} (" in run["stdout"]


def test_regulator_class_judgements_follow_its_csv(run):
    """The per-regulator table and the claims table's counts are the claims judged on the class's
    errors as ``regulator_class.csv`` gives them; the class's middle is the regulator above."""
    report = run["report"]
    tables: dict = {}
    for r in csv.DictReader(open(run["dir"] / "regulator_class.csv")):
        key = (float(r["valve_tau_s"]), float(r["delay_s"]))
        tables.setdefault(key, {}).setdefault(float(r["load_kg"]), {})[r["controller"]] = Metrics(
            r["controller"], float(r["load_kg"]), *(float(r[c]) for c in (
                "error_a_m", "error_b_m", "error_a_settled_m", "error_b_settled_m")))
    assert sorted(tables) == sorted(rp.REGULATOR_CLASS)
    parsed, load = _parsed_tables(report)
    judged = rp.claims(parsed, load, tables)
    rows = _rows(_section(report, "### How much rests on the regulator"))
    assert len(rows) == len(rp.REGULATOR_CLASS)
    for row, key in zip(rows, rp.REGULATOR_CLASS):
        assert float(row[0].split()[0]) == pytest.approx(key[0] * 1e3) and float(row[1]) == pytest.approx(key[1] * 1e3)
        assert row[2:] == [rp_out.holds_word(rp.Finding(c.regulators[key], "")) for c in judged]
        if key == (rp.REGULATOR.valve_tau, rp.REGULATOR.delay):
            assert "(the regulator above)" in row[0]
            assert [c.regulators[key] for c in judged] == [c.findings["regulator"].holds for c in judged]
    for row, c in zip(_claims_table(report), judged):
        assert row[5] == rp_out.holds_count(c)


def test_failed_claims_state_the_observer_limit_from_the_config(run):
    report, c = run["report"], run["cfg"].controller
    rows = _claims_table(report)
    limit = _section(report, "### The observer limit")
    if any(r[-1] != "**supported**" for r in rows):
        assert "observer limit below" in _section(report, "## The paper's claims")
    slow = min(abs(z.real) for z in __import__("numpy").roots([1, c.beta1, c.beta2, c.beta3]))
    assert f"The slow one, {-slow:.3g} rad/s" in limit
    assert f"{c.c1 / slow:.3g} times slower than the sliding surface (c1 = {c.c1:g}" in limit
    assert f"(beta1/beta3) h = {c.beta1 / c.beta3:.4g} s^2" in limit
    assert f"beta2/g0 = {c.beta2 / c.g0:.4g} bar/m" in limit
    # the measured velocity error is of the size the formula predicts
    h, pred, meas = (float(x) for x in re.search(
        r"peaks at ([0-9.e+-]+) m/s\^3: predicted\s+([0-9.e+-]+) m/s, measured max \|x2 - x2_hat\| ([0-9.e+-]+) m/s",
        limit).groups())
    assert pred == pytest.approx(c.beta1 / c.beta3 * h, rel=2e-2)
    assert 0.5 < meas / pred < 2.0


def test_regulator_plant_is_documented_and_simulated(run):
    report = run["report"]
    assert "Festo VPPM" in report and f"first-order lag {rp.REGULATOR.valve_tau * 1e3:g} ms" in report
    assert f"transport delay {rp.REGULATOR.delay * 1e3:g} ms" in report
    # the regulator's Table 1 row of the ESO-STC is a run of that plant
    cfg = run["cfg"]
    c = rp.REGULATOR.apply(cfg)
    m = metrics(c, "eso-stc", c.plant.load, Simulator(c).module("eso-stc").run_c(c, 8.0))
    tables, _ = _parsed_tables(report)
    assert tables["regulator"][0.0]["eso-stc"].error_b_settled == pytest.approx(m.error_b_settled, rel=2e-3)
    assert set(PAPER_LOADS) <= set(tables["regulator"]) and set(PAPER_LOADS) <= set(tables["ideal"])


def test_lag_figure_has_the_expected_series(run):
    d, report = run["dir"], run["report"]
    assert (d / "lag_sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "![lag sweep](lag_sweep.png)" in report
    # the stand-in tuned config differs in its ESO-STC and its PID, not in its STC
    series = [ln for ln in run["lines"]["lag_sweep.png"] if not ln[0].startswith("_")]
    assert series == [("ESO-STC", "-"), ("STC", "-"), ("PID", "-"), ("ESO-STC (tuned)", "--"), ("PID (tuned)", "--")]
    assert "STC equal to the config's, not repeated" in report
    rows = list(csv.reader(open(d / "lag_sweep.csv")))
    assert rows[0] == ["valve_tau_s", "delay_s", *(f"{s} error_b_settled_m" for s, _ in series)]
    assert [float(r[0]) for r in rows[1:]] == pytest.approx([0.005 * i for i in range(9)])
    assert all(float(r[1]) == rp.REGULATOR.delay for r in rows[1:])
    # the report's sweep table holds the CSV's numbers
    table = _rows(_section(report, "## Settled Error_b against the valve lag"))
    assert len(table) == 9
    for trow, crow in zip(table, rows[1:]):
        assert float(trow[0]) == pytest.approx(float(crow[0]) * 1e3)
        assert [float(x) for x in trow[1:]] == pytest.approx([float(x) for x in crow[2:]], rel=1e-3)
    # the tuned column is the tuned controller: its ESO-STC on the regulator plant, directly
    cfg, tuned = run["cfg"], run["tuned"]
    c = rp.REGULATOR.apply(cfg)
    hybrid = rp.REGULATOR.apply(tuned)
    m = metrics(hybrid, "eso-stc", 0.0, Simulator(tuned).module("eso-stc").run_c(hybrid, 8.0))
    i15 = [round(float(r[0]), 6) for r in rows[1:]].index(rp.REGULATOR.valve_tau)
    assert float(rows[1 + i15][2 + 3]) == pytest.approx(m.error_b_settled, rel=1e-9)
    assert float(rows[1 + i15][2]) != float(rows[1 + i15][2 + 3])
    assert c.plant.valve_tau == rp.REGULATOR.valve_tau


def test_every_figure_and_time_series_is_written(run):
    d, report = run["dir"], run["report"]
    for name in rp_out.FIGURES:
        assert (d / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert f"]({name})" in report, name
    assert {ln[0] for ln in run["lines"]["fig4_controllers_regulator.png"]} >= {"ESO-STC", "STC", "PID"}
    # a time series per controller on each plant, named in the report: the whole default run of the
    # paper's config (two periods of its 0.25 Hz reference, 8 s) at its 1 ms sample time
    for kind in ("eso-stc", "stc", "pid"):
        for name in (f"run_{kind}.csv", f"run_{kind}_regulator.csv"):
            assert f"`{name}`" in report, name
            rows = list(csv.reader(open(d / name)))
            assert rows[0][:5] == ["t_s", "r_m", "x_m", "y_m", "u_bar"], name
            assert len(rows) == 1 + 8000, name
            assert [float(r[0]) for r in rows[1:]] == pytest.approx([k * 0.001 for k in range(8000)], abs=1e-6)
            assert all(math.isfinite(float(v)) for r in rows[1:] for v in r), name


def test_every_run_starts_bumpless(run):
    """The first command of every controller on both plants is the pressure holding the muscle
    at rest (give or take the reference's initial velocity), not the ~0 bar of a cold start."""
    cfg = run["cfg"]
    for plant in rp.PLANTS:
        pc = plant.apply(cfg)
        for kind in KINDS:
            name = f"run_{kind}{'' if plant is rp.IDEAL else '_' + plant.name}.csv"
            rows = list(csv.DictReader(open(run["dir"] / name)))
            x0, u0 = float(rows[0]["x_m"]), float(rows[0]["u_bar"])
            assert x0 == pytest.approx(float(rows[0]["r_m"]), abs=1e-12)
            assert abs(u0 - holding_pressure(pc.plant, x0)) < 0.1, (name, u0)


def test_default_tuned_is_the_tuned_toml_beside_the_config(tmp_path):
    shutil.copy(PAPER, tmp_path / "paper.toml")
    cfg = load_config(tmp_path / "paper.toml")
    assert rp.default_tuned(cfg) is None
    (tmp_path / "tuned.toml").write_text(PAPER.read_text())
    assert rp.default_tuned(cfg) == (tmp_path / "tuned.toml").resolve()
    assert rp.default_tuned(load_config(tmp_path / "tuned.toml")) is None      # not the config itself


# ------------------------------------------------------------------------------ the verdict logic

def _metrics(kind: str, load: float, a: float, b: float) -> Metrics:
    return Metrics(kind, load, a, b, a, b)


def _tables(eso, stc, pid):
    """One plant's Table from (Error_a, Error_b) per load of each controller."""
    return {ld: {"eso-stc": _metrics("eso-stc", ld, *eso[i]), "stc": _metrics("stc", ld, *stc[i]),
                 "pid": _metrics("pid", ld, *pid[i])} for i, ld in enumerate(PAPER_LOADS)}


BASE = dict(eso=[(1.0e-4, 3.0e-4), (1.1e-4, 3.2e-4), (1.2e-4, 3.4e-4)],
            stc=[(1.1e-4, 3.3e-4), (1.3e-4, 3.6e-4), (1.5e-4, 3.9e-4)],
            pid=[(2.0e-4, 4.0e-4), (2.1e-4, 4.1e-4), (2.2e-4, 4.2e-4)])


def _with(**changes):
    t = {k: list(v) for k, v in BASE.items()}
    for key, (i, pair) in changes.items():
        t[key][i] = pair
    return _tables(**t)


def test_verdict_truth_table():
    assert rp.verdict(True, True) == "supported"
    assert rp.verdict(False, False) == "not supported"
    assert rp.verdict(False, True) == "supported only with the valve lag"
    assert rp.verdict(True, False) == "supported only with the ideal valve"
    assert rp.verdict(None, True).startswith("undecided")


def test_each_claim_flips_with_its_numbers():
    base = _with()
    assert [f.holds for f in (rp.pid_worst(base, 0.0), rp.stc_close(base), rp.eso_most_robust(base),
                              rp.error_grows(base))] == [True, True, True, True]
    # 1. a PID better than the STC in Error_b
    assert rp.pid_worst(_with(pid=(0, (2.0e-4, 3.2e-4))), 0.0).holds is False
    # 2. the STC 1.3 times the ESO-STC (outside CLOSE = 1.25), or 1/1.3 of it
    assert rp.stc_close(_with(stc=(0, (1.3e-4, 3.3e-4)))).holds is False
    assert rp.stc_close(_with(stc=(0, (1.0e-4 / 1.3, 3.3e-4)))).holds is False
    assert rp.stc_close(_with(stc=(0, (1.24e-4, 3.3e-4)))).holds is True
    # 3. the ESO-STC's worst Error_b at 2.5 kg above the STC's worst
    assert rp.eso_most_robust(_with(eso=(2, (1.2e-4, 4.0e-4)))).holds is False
    # 4. an error that falls from 1.5 to 2.5 kg
    assert rp.error_grows(_with(eso=(2, (1.05e-4, 3.4e-4)))).holds is False
    # a run too short to settle decides nothing
    assert rp.pid_worst(_with(pid=(0, (math.nan, math.nan))), 0.0).holds is None


def test_claims_combine_both_plants():
    good, bad = _with(), _with(pid=(0, (2.0e-4, 3.2e-4)), stc=(0, (1.3e-4, 3.3e-4)))
    by_number = {c.number: c.verdict for c in rp.claims({"ideal": bad, "regulator": good}, 0.0)}
    assert by_number == {1: "supported only with the valve lag", 2: "supported only with the valve lag",
                         3: "supported", 4: "supported"}
    by_number = {c.number: c.verdict for c in rp.claims({"ideal": good, "regulator": bad}, 0.0)}
    assert by_number[1] == "supported only with the ideal valve"
    by_number = {c.number: c.verdict for c in rp.claims({"ideal": bad, "regulator": bad}, 0.0)}
    assert by_number[1] == by_number[2] == "not supported"
    # runs too short to settle: every claim undecided, on the regulator class too
    nan = _tables(*([[(math.nan, math.nan)] * 3] * 3))
    found = rp.claims({"ideal": nan, "regulator": nan}, 0.0, {(0.01, 0.001): nan, (0.02, 0.002): good})
    assert {c.verdict for c in found} == {rp.VERDICTS[4]}
    assert [rp_out.holds_count(c) for c in found] == ["1 of 2"] * 4
    assert rp_out.holds_count(rp.claims({"ideal": nan, "regulator": nan}, 0.0, {(0.01, 0.001): nan})[0]) == "n/a"



def _whole(table, factor: float):
    """``table`` with its whole-run metrics ``factor`` times the settled ones (the start-up added)."""
    return {ld: {k: Metrics(m.controller, m.load, factor * m.error_a_settled, factor * m.error_b_settled,
                            m.error_a_settled, m.error_b_settled) for k, m in row.items()} for ld, row in table.items()}


def test_claims_judged_on_the_whole_run_and_with_noise():
    good = _with()
    # the same start-up on every controller: the whole-run verdict is the settled one, no caveat
    same = rp.claims({"ideal": _whole(good, 2.0), "regulator": _whole(good, 2.0)}, 0.0,
                     noisy={"ideal": [good] * 3, "regulator": [good] * 3})
    assert [c.whole_verdict for c in same] == [c.verdict for c in same] == ["supported"] * 4
    assert [c.noisy_verdict for c in same] == ["supported"] * 4 and all(not c.caveats() for c in same)
    # PID settles best but starts worst: claim 1 holds on the settled metrics only
    pid_starts_worse = {ld: {k: (Metrics(m.controller, m.load, 9e-3, 9e-3, m.error_a_settled, m.error_b_settled)
                                 if k == "pid" else m) for k, m in row.items()}
                        for ld, row in _whole(_with(pid=(0, (2.0e-4, 3.2e-4))), 1.0).items()}
    c1 = rp.claims({"ideal": pid_starts_worse, "regulator": pid_starts_worse}, 0.0)[0]
    assert (c1.verdict, c1.whole_verdict) == ("not supported", "supported")
    assert c1.caveats() == ["flips with the metric: supported on the whole-run one"]
    # with the noise, claim 1 holds on two of three seeds on the ideal valve: within the scatter
    bad = _with(pid=(0, (2.0e-4, 3.2e-4)))
    c1 = rp.claims({"ideal": good, "regulator": good}, 0.0, noisy={"ideal": [good, bad, good],
                                                                   "regulator": [good] * 3})[0]
    assert c1.seeds_holding("ideal") == (2, 3) and c1.seeds_holding("regulator") == (3, 3)
    assert c1.noisy_verdict == rp.SCATTER
    assert c1.caveats()[-1].startswith("rests on a margin below the run-to-run scatter")
    assert "2 of 3" in c1.caveats()[-1]
    # every seed against it on the regulator: the noise flips the verdict
    c1 = rp.claims({"ideal": good, "regulator": good}, 0.0, noisy={"ideal": [good] * 3, "regulator": [bad] * 3})[0]
    assert c1.noisy_verdict == "supported only with the ideal valve"
    assert c1.caveats() == [f"flips with sensor noise: supported only with the ideal valve with {rp.NOISE * 1e6:g} um"]

# ------------------------------------------------------------------------------ the output folder

def test_reproduce_refuses_a_missing_or_bad_tuned_config_before_any_work(tmp_path, capsys):
    out = tmp_path / "rep"
    rc, _, err = run_cli(capsys, "reproduce", "--out", out, "--tuned", tmp_path / "no.toml", "--duration", "1")
    assert rc == 2 and "--tuned:" in err, err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER.read_text().replace("beta1 = 113.4", "beta1 = -1.0"))
    rc, _, err = run_cli(capsys, "reproduce", "--out", out, "--tuned", bad, "--duration", "1")
    assert rc == 2 and f"(in --tuned {bad})" in err and not out.exists(), err


def test_reproduce_leaves_a_folder_that_is_not_its_report_alone(tmp_path, capsys, cache_env):
    user = tmp_path / "notes"
    user.mkdir()
    (user / "todo.txt").write_text("mine\n")
    before = tree_digest(tmp_path)
    rc, _, err = run_cli(capsys, "reproduce", "--out", user, "--duration", "1")
    assert rc == 2 and "--out" in err and tree_digest(tmp_path) == before
    # a generated-C folder is not a report either
    rc, _, err = run_cli(capsys, "generate", "--config", PAPER, "--out", tmp_path / "c")
    assert rc == 0, err
    before = tree_digest(tmp_path)
    rc, _, err = run_cli(capsys, "reproduce", "--out", tmp_path / "c", "--duration", "1")
    assert rc == 2 and tree_digest(tmp_path) == before
