"""[identify]: its defaults, its refusals (one line naming identify.key), and that it changes no C."""
from __future__ import annotations

import tomllib

import pytest

from codegen.config import Config, ConfigError, config_to_toml, load_config, parse_config

from helpers import PAPER

DEFAULT_FREE = ("f0", "f1", "k0", "k1", "b0i", "b0d", "valve_tau", "delay")


def test_defaults_and_the_paper_example_spell_them():
    ident = Config().identify
    assert (ident.min_fit, ident.free, ident.interval_floor) == (90.0, DEFAULT_FREE, 0.05)
    assert load_config(PAPER).identify == ident
    assert tomllib.loads(PAPER.read_text())["identify"]["free"] == list(DEFAULT_FREE)


@pytest.mark.parametrize("changes", [
    {"min_fit": 100.0}, {"min_fit": 1e-3}, {"interval_floor": 0.0}, {"interval_floor": 0.5},
    {"free": ["f1"]}, {"free": ["valve_tau", "delay", "sensor_noise"]}, {"free": ["x0", "b1i", "b1d"]},
])
def test_accepted(changes):
    ident = Config().with_changes(identify=changes).identify
    for key, value in changes.items():
        assert getattr(ident, key) == (tuple(value) if isinstance(value, list) else value)


REFUSED = [
    ("min_fit", 0.0, "must be in (0, 100], got 0.0"),
    ("min_fit", 100.5, "must be in (0, 100], got 100.5"),
    ("min_fit", "90", "expected a number, got str '90'"),
    ("interval_floor", -0.01, "must be in [0, 1) (a fraction of the estimate), got -0.01"),
    ("interval_floor", 1.0, "must be in [0, 1) (a fraction of the estimate), got 1"),
    ("free", "f0", "expected a list of names, got str 'f0'"),
    ("free", ["f0", 3], "expected a string, got int 3"),
    ("free", ["f0", "k0", "f0"], "'f0' is listed twice"),
    ("free", [], "names no key: identify needs at least one [plant] key to estimate"),
    ("free", ["f2"], "'f2' is not a real-valued [plant] key (those are: mass, load, f0,"),
    ("free", ["sensor_bits"], "'sensor_bits' is not a real-valued [plant] key"),
    ("free", ["seed"], "'seed' is not a real-valued [plant] key"),
]


@pytest.mark.parametrize("key,value,reason", REFUSED, ids=[f"{k}={v!r}" for k, v, _ in REFUSED])
def test_refused_naming_the_key(key, value, reason):
    with pytest.raises(ConfigError) as exc:
        Config().with_changes(identify={key: value})
    assert exc.value.field == f"identify.{key}"
    assert exc.value.reason.startswith(reason), exc.value.reason


def test_unknown_key_of_the_section():
    with pytest.raises(ConfigError) as exc:
        parse_config({**tomllib.loads(PAPER.read_text()), "identify": {"min_fits": 95.0}})
    assert exc.value.field == "identify.min_fits" and "did you mean 'min_fit'?" in exc.value.reason


def test_not_part_of_the_codegen_hash():
    """[identify] chooses what identify estimates; the emitted C does not depend on it."""
    base = load_config(PAPER)
    other = base.with_changes(identify={"min_fit": 97.5, "free": ["f1", "valve_tau"], "interval_floor": 0.1})
    for kind in ("eso-stc", "stc", "pid"):
        assert other.codegen_hash(kind) == base.codegen_hash(kind)


def test_written_and_read_back():
    cfg = Config().with_changes(identify={"free": ["k0", "delay"], "min_fit": 95.0})
    back = parse_config(tomllib.loads(config_to_toml(cfg)))
    assert back.identify == cfg.identify and back.identify.free == ("k0", "delay")
    # an edited base keeps its layout: only the changed key is rewritten
    text = PAPER.read_text()
    edited = config_to_toml(load_config(PAPER).with_changes(identify={"min_fit": 95.0}), base_text=text)
    changed = [(a, b) for a, b in zip(text.splitlines(), edited.splitlines()) if a != b]
    assert len(changed) == 1 and changed[0][1].startswith("min_fit = 95.0")
