"""The Python API is the command line's equal (issue 20 item 4): every entry validates what it is
given by the CLI's rules, a Config changed in code included, raises only esostc's error classes
(exported from ``esostc``), and the studies run from a plain script without a ``__main__`` guard."""
from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys

import pytest

import esostc
from codegen import errors as codegen_errors
from codegen.config import Config, load_config, parse_config
from codegen.config.write import config_table
from host_sim.studies import mainguard

from attacks import API_ATTACKS, ApiAttack
from helpers import PAPER, ROOT, paper_text, run_cli, tree_digest, write_config


@pytest.fixture(scope="module")
def cfg():
    return esostc.load_config(PAPER)


def _k1(cfg: Config, value) -> Config:
    return dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, k1=value))


def test_every_error_class_is_exported_and_is_esostcs():
    public = {n for n, v in vars(codegen_errors).items() if isinstance(v, type)
              and issubclass(v, codegen_errors.EsostcError) and not n.startswith("_")}
    assert {"EsostcError", "ConfigError", "UsageError", "OutputError", "BuildError"} <= public
    for name in public:
        assert getattr(esostc, name) is getattr(codegen_errors, name) and name in esostc.__all__
    assert issubclass(esostc.ConfigError, esostc.EsostcError)
    # a study's Ctrl-C: docs/python-api.md names it as esostc's; a KeyboardInterrupt, not an EsostcError
    from host_sim.studies.robust import StudyInterrupted  # noqa: PLC0415
    assert esostc.StudyInterrupted is StudyInterrupted and "StudyInterrupted" in esostc.__all__
    assert issubclass(StudyInterrupted, KeyboardInterrupt) and not issubclass(StudyInterrupted, esostc.EsostcError)


def test_the_shipped_examples_survive_revalidation_unchanged():
    # parsed again from the table check_config builds (check_config itself answers a config it validated
    # before from its cache, so comparing its result with the loaded one compared the object with itself)
    for name in ("paper", "tuned"):
        loaded = load_config(ROOT / "examples" / f"{name}.toml")
        again = parse_config(config_table(loaded), source=loaded.source)
        assert again is not loaded and again == loaded


@pytest.mark.parametrize("entry", ["generate", "verify", "simulate", "render", "run_robust", "tune_config"])
def test_a_config_changed_in_code_is_refused_as_the_file_would_be(cfg, entry, tmp_path, capsys):
    """k1 = -5 set with dataclasses.replace: the same one line as the CLI gives for the file, nothing written."""
    text = paper_text().replace("k1 = 7.97 ", "k1 = -5 ", 1)
    rc, out, err = run_cli(capsys, "generate", "--config", write_config(tmp_path, text), "--out", tmp_path / "o")
    assert rc == 2
    cli_reason = err.strip().removeprefix("esostc: error: ")
    assert cli_reason.startswith("controller.k1: ")
    call = {"generate": lambda c: esostc.generate(c, tmp_path / "out"), "verify": esostc.verify,
            "simulate": esostc.simulate, "render": esostc.render, "run_robust": esostc.run_robust,
            "tune_config": esostc.tune_config}[entry]
    before = tree_digest(tmp_path)
    with pytest.raises(esostc.ConfigError) as exc:
        call(_k1(cfg, -5))
    assert str(exc.value) == cli_reason
    assert tree_digest(tmp_path) == before


@pytest.mark.parametrize("attack", API_ATTACKS, ids=[a.name for a in API_ATTACKS])
def test_api_attack(cfg, attack: ApiAttack, tmp_path):
    """Each row of tests/attacks.py's API table: esostc's error class, one line with the fragment, nothing written."""
    scope = {"esostc": esostc, "cfg": cfg, "replace": dataclasses.replace, "PAPER": PAPER, "tmp": tmp_path}
    with pytest.raises(esostc.EsostcError) as exc:
        eval(attack.call, scope)   # noqa: S307 -- the rows of the table are this repository's test data
    assert type(exc.value) is getattr(esostc, attack.error), (type(exc.value), str(exc.value))
    assert attack.fragment in str(exc.value) and "\n" not in str(exc.value), str(exc.value)
    assert list(tmp_path.iterdir()) == []


def test_every_api_attack_has_a_unique_name():
    assert len({a.name for a in API_ATTACKS}) == len(API_ATTACKS)


def test_with_changes_validates_and_keeps_the_rest(cfg):
    changed = cfg.with_changes(controller={"k1": 9.5}, plant={"load": 1, "x0": 0.01}, uncertainty={"load": None})
    assert changed.controller.k1 == 9.5 and changed.plant.load == 1.0 and isinstance(changed.plant.load, float)
    assert changed.plant.x0 == 0.01 and "load" not in changed.uncertainty.keys
    assert changed.controller.beta1 == cfg.controller.beta1 and changed.source == cfg.source
    assert changed.with_changes(plant={"x0": None}).plant.x0 is None        # None: the default
    for changes, field in [({"controller": {"k1": -5}}, "controller.k1"),
                           ({"controller": {"k1": "8"}}, "controller.k1"),
                           ({"controller": {"k1": math.nan}}, "controller.k1"),
                           ({"controler": {"k1": 8.0}}, "controler"),
                           ({"controller": {"k3": 8.0}}, "controller.k3"),
                           ({"plant": {"x0": 5.0}}, "plant.x0"),
                           ({"uncertainty": {"valve_tau": (0.0, 1e6)}}, "uncertainty.valve_tau"),
                           ({"verify": {"vectors": 0}}, "verify.vectors")]:
        with pytest.raises(esostc.ConfigError) as exc:
            cfg.with_changes(**changes)
        assert exc.value.field == field, (changes, str(exc.value))


@pytest.mark.parametrize("call,field", [
    (lambda cfg, tmp: esostc.load_config(PAPER, vectors=0), "vectors"),
    (lambda cfg, tmp: esostc.load_config(PAPER, vectors=True), "vectors"),
    (lambda cfg, tmp: esostc.load_config(PAPER, target="cortex-m99"), "target"),
    (lambda cfg, tmp: esostc.load_config(42), "path"),
    (lambda cfg, tmp: esostc.simulate(cfg, load=-1), "load"),
    (lambda cfg, tmp: esostc.simulate(cfg, load=math.nan), "load"),
    (lambda cfg, tmp: esostc.simulate(cfg, load="1.5"), "load"),
    (lambda cfg, tmp: esostc.simulate(cfg, duration=1e-9), "duration"),
    (lambda cfg, tmp: esostc.simulate(cfg, "lqr"), "kind"),
    (lambda cfg, tmp: esostc.render(cfg, kind=None), "kind"),
    (lambda cfg, tmp: esostc.generate(cfg, tmp / "o", kinds="e"), "kinds"),
    (lambda cfg, tmp: esostc.generate(cfg, tmp / "o", kinds=("pid", "pid")), "kinds"),
    (lambda cfg, tmp: esostc.generate(cfg, tmp / "o", force="yes"), "force"),
    (lambda cfg, tmp: esostc.generate({"controller": {}}, tmp / "o"), "cfg"),
    (lambda cfg, tmp: esostc.verify(cfg, stage="loud"), "stage"),
    (lambda cfg, tmp: esostc.run_robust(cfg, sampels=4), "sampels"),
    (lambda cfg, tmp: esostc.run_robust(cfg, progress="no"), "progress"),
    (lambda cfg, tmp: esostc.tune_config(cfg, max_command_rate=-1.0), "max_command_rate"),
    (lambda cfg, tmp: esostc.tune_config(cfg, free=123), "free"),
    (lambda cfg, tmp: esostc.render(dataclasses.replace(cfg, controller=dataclasses.replace(
        cfg.controller, discretization=None))), "controller.discretization"),
])
def test_bad_arguments_raise_one_config_error_naming_the_argument(cfg, tmp_path, call, field):
    with pytest.raises(esostc.ConfigError) as exc:
        call(cfg, tmp_path)
    assert exc.value.field == field, str(exc.value)
    assert "\n" not in str(exc.value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("call", [
    lambda cfg: esostc.run_robust(cfg, samples=0),
    lambda cfg: esostc.run_robust(cfg, seed=-1),
    lambda cfg: esostc.run_robust(cfg, workers=0),
    lambda cfg: esostc.tune_config(cfg, budget=0),
    lambda cfg: esostc.tune_config(cfg, free="w_o,zeta"),
])
def test_bad_study_options_are_esostc_errors_before_any_work(cfg, call):
    with pytest.raises(esostc.EsostcError):
        call(cfg)


def test_generate_takes_one_kind_as_a_string(cfg, tmp_path, cache_env):
    files = esostc.generate(cfg, tmp_path / "one", kinds="eso-stc")
    assert {f.name for f in files} >= {"esostc.h", "esostc.c"} and (tmp_path / "one" / "esostc.c").is_file()
    assert not any(f.name.startswith("esostc_pid") for f in files)


PLAIN_SCRIPT = """\
import esostc
print("body ran")
cfg = esostc.load_config(esostc.PAPER_CONFIG).with_changes(robust={"duration": 5.5})   # the load steps at 5 s
study = esostc.run_robust(cfg, samples=2, workers=1, progress=False)
print("robust", study.samples, study.workers)
tuned = esostc.tune_config(cfg, budget=1, samples=2, workers=1)
print("tune", len(tuned.evaluations))
"""


@pytest.mark.cc
@pytest.mark.dask
@pytest.mark.slow
def test_studies_run_from_a_plain_script_without_a_main_guard(tmp_path, cache_env):
    """No ``if __name__ == "__main__":``: the workers do not run the script again (its body once)."""
    script = tmp_path / "study.py"
    script.write_text(PLAIN_SCRIPT, encoding="utf-8")
    env = dict(os.environ, ESOSTC_CACHE=str(cache_env))
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.splitlines() == ["body ran", "robust 2 1", "tune 1"], r.stdout
    assert "Nanny" not in r.stderr and "Traceback" not in r.stderr, r.stderr[-3000:]


def test_a_worker_that_imports_the_script_is_refused_in_one_line(tmp_path, monkeypatch):
    """What a spawned process sees when it imports an unguarded script (``__main__`` is ``__mp_main__``)."""
    fake = type(sys)("__mp_main__")
    monkeypatch.setitem(sys.modules, "__main__", fake)
    with pytest.raises(esostc.UsageError) as exc:
        with mainguard.main_not_reimported():
            pass
    assert 'if __name__ == "__main__":' in str(exc.value) and "\n" not in str(exc.value)


def test_the_main_module_is_restored_after_the_workers_started(monkeypatch):
    fake = type(sys)("__main__")
    fake.__file__, fake.__spec__ = "/somewhere/script.py", None
    monkeypatch.setitem(sys.modules, "__main__", fake)
    with mainguard.main_not_reimported():
        assert not hasattr(fake, "__file__") and fake.__spec__ is None
    assert fake.__file__ == "/somewhere/script.py"
