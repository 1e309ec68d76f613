"""Bad configs and command lines: one clear line naming the field, exit 2, nothing written."""
from __future__ import annotations

import dataclasses
import importlib.util
import re
import tomllib
from pathlib import Path

import pytest

from codegen import resources
from codegen.config import SECTIONS, Config, ConfigError, Spec, load_config, parse_config, spec_of
from codegen.config.schema import EnvelopeCase
from codegen.config.validate import refusal

from helpers import PAPER, ROOT, paper_text, run_cli, tree_digest, write_config


def _sub(pattern: str, repl: str) -> str:
    text, n = re.subn(pattern, repl, paper_text(), count=1, flags=re.M)
    assert n == 1, pattern
    return text


# (id, config text, field expected in the message, word expected in the reason)
BAD_CONFIGS = [
    ("toml-syntax", _sub(r"^beta1 = 113.4", "beta1 = = 113.4"), "--config", "TOML syntax"),
    ("unknown-section", paper_text() + "\n[gains]\nk = 1\n", "gains", "unknown section"),
    ("unknown-key", _sub(r"^c1 = 173.9", "c1 = 173.9\ngamma = 2.0"), "controller.gamma", "unknown key"),
    ("missing-section", re.sub(r"(?s)\[controller\].*?\n\[ranges\]", "[ranges]", paper_text()),
     "controller", "missing section"),
    ("missing-gain", _sub(r"^k2 = 193.6.*$", ""), "controller.k2", "missing"),
    ("string-gain", _sub(r"^beta1 = 113.4", 'beta1 = "113.4"'), "controller.beta1", "expected a number"),
    ("bool-gain", _sub(r"^beta1 = 113.4", "beta1 = true"), "controller.beta1", "expected a number"),
    ("nan-gain", _sub(r"^beta2 = 1.4e5", "beta2 = nan"), "controller.beta2", "finite"),
    ("inf-gain", _sub(r"^beta3 = 1.0e6", "beta3 = inf"), "controller.beta3", "finite"),
    ("negative-gain", _sub(r"^k1 = 7.97", "k1 = -7.97"), "controller.k1", "positive"),
    ("zero-g0", _sub(r"^g0 = 100.4", "g0 = 0.0"), "controller.g0", "positive"),
    ("zero-period", _sub(r"^sample_time = 0.001", "sample_time = 0"), "controller.sample_time", "positive"),
    ("huge-period", _sub(r"^sample_time = 0.001", "sample_time = 5.0"), "controller.sample_time", "period"),
    ("limits-crossed", _sub(r"^u_min = 0.0", "u_min = 7.0"), "controller.u_min", "below"),
    ("bad-method", _sub(r'^discretization = "zoh"', 'discretization = "rk4"'), "controller.discretization",
     "not one of"),
    ("euler-unstable", _sub(r'^discretization = "zoh"', 'discretization = "euler"'),
     "controller.discretization", "unstable"),
    ("not-hurwitz", _sub(r"^beta3 = 1.0e6", "beta3 = 1.0e8"), "controller.beta3", "Hurwitz"),
    ("bad-margin", _sub(r"^stability_margin = 0.001", "stability_margin = 1.5"),
     "controller.stability_margin", "[0, 1)"),
    ("prefix-keyword", _sub(r'^prefix = "esostc"', 'prefix = "while"'), "controller.prefix", "keyword"),
    ("prefix-digit", _sub(r'^prefix = "esostc"', 'prefix = "9ctl"'), "controller.prefix", "identifier"),
    ("prefix-dash", _sub(r'^prefix = "esostc"', 'prefix = "my-ctl"'), "controller.prefix", "identifier"),
    ("prefix-long", _sub(r'^prefix = "esostc"', 'prefix = "' + "c" * 40 + '"'), "controller.prefix", "longer"),
    ("prefix-reserved", _sub(r'^prefix = "esostc"', 'prefix = "strain"'), "controller.prefix", "reserves"),
    ("prefix-type", _sub(r'^prefix = "esostc"', "prefix = 3"), "controller.prefix", "expected a string"),
    ("bad-format", _sub(r'^number_format = "auto"', 'number_format = "float64"'),
     "controller.number_format", "not one of"),
    ("range-reversed", _sub(r"^y = \[-0.05, 0.2\]", "y = [0.2, -0.05]"), "ranges.y", "below"),
    ("range-type", _sub(r"^r = \[0.0, 0.2\]", 'r = "wide"'), "ranges.r", "[min, max]"),
    ("negative-mass", _sub(r"^mass = 2.9", "mass = -2.9"), "plant.mass", "positive"),
    ("float-bits", _sub(r"^sensor_bits = 16", "sensor_bits = 16.5"), "plant.sensor_bits", "integer"),
    ("few-vectors", _sub(r"^vectors = 10000", "vectors = 5"), "verify.vectors", "100"),
    ("zero-frequency", _sub(r"^frequency = 0.25", "frequency = 0.0"), "reference.frequency", "positive"),
    ("section-not-table", "controller = 3\n", "controller", "table"),
    ("bad-target", _sub(r'^name = ""', 'name = "cortex-a53"'), "target.name", "not one of"),
    ("reference-outside-r", _sub(r"^r = \[0.0, 0.2\]", "r = [0.05, 0.1]"), "reference.amplitude", "ranges.r"),
    ("reference-outside-r-ddot", _sub(r"^frequency = 0.25", "frequency = 5.0"), "reference.frequency",
     "ranges.r_ddot"),
    ("infeasible-q-ranges", _sub(r'^name = ""', 'name = "cortex-m0plus"').replace(
        "r_ddot = [-10.0, 10.0]", "r_ddot = [-1.0e9, 1.0e9]"), "ranges.max_command_error", "fixed point"),
]


def _assert_one_clear_line(rc: int, out: str, err: str, field: str, word: str) -> None:
    assert rc == 2, (rc, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("esostc: error: "), err
    assert field in lines[0] and word in lines[0], err
    assert "Traceback" not in err + out


# the infeasible fixed-point row takes its ranges from a closed-loop run (the host C compiler)
_NEEDS_CC = {"infeasible-q-ranges"}


@pytest.mark.parametrize("name,text,field,word", [
    pytest.param(*c, id=c[0], marks=[pytest.mark.cc, pytest.mark.slow] if c[0] in _NEEDS_CC else [])
    for c in BAD_CONFIGS])
def test_bad_config_is_refused_without_writing(tmp_path, capsys, name, text, field, word):
    cfg = write_config(tmp_path, text)
    # a fresh output path stays absent ...
    out_new = tmp_path / "new_out"
    rc, out, err = run_cli(capsys, "generate", "--config", cfg, "--out", out_new)
    _assert_one_clear_line(rc, out, err, field, word)
    assert not out_new.exists()
    # ... and an existing generated folder stays byte-identical
    existing = tmp_path / "existing"
    assert run_cli(capsys, "generate", "--config", PAPER, "--out", existing)[0] == 0
    before = tree_digest(tmp_path)
    rc, out, err = run_cli(capsys, "generate", "--config", cfg, "--out", existing)
    _assert_one_clear_line(rc, out, err, field, word)
    assert tree_digest(tmp_path) == before
    # verify refuses the same config the same way
    rc, out, err = run_cli(capsys, "verify", "--config", cfg)
    _assert_one_clear_line(rc, out, err, field, word)


def _bad_command_lines(tmp: Path):
    """(id, argv, expected word) for command lines that must be refused; paths below ``tmp``."""
    gen = tmp / "generated"
    user = tmp / "users_folder"
    afile = tmp / "a_file.txt"
    return [
        ("out-is-a-file", ["generate", "--config", PAPER, "--out", afile], "not a directory"),
        ("out-unwritable", ["generate", "--config", PAPER, "--out", "/proc/esostc-out"], "/proc"),
        ("out-has-user-files", ["generate", "--config", PAPER, "--out", user], "notes.txt"),
        ("out-edited", ["generate", "--config", PAPER, "--out", gen], "was edited"),
        ("config-missing", ["generate", "--config", tmp / "nope.toml", "--out", tmp / "o"], "no such file"),
        ("config-is-dir", ["generate", "--config", tmp, "--out", tmp / "o"], "directory"),
        ("no-command", [], "required"),
        ("unknown-command", ["frobnicate"], "invalid choice"),
        ("bad-target-option", ["generate", "--config", PAPER, "--out", tmp / "o", "--target", "z80"], "invalid choice"),
        ("bad-controller", ["verify", "--config", PAPER, "--controller", "lqr"], "invalid choice"),
        ("vectors-not-int", ["verify", "--config", PAPER, "--vectors", "ten"], "invalid int"),
        ("vectors-few", ["verify", "--config", PAPER, "--vectors", "5"], "--vectors"),
        ("load-negative", ["simulate", "--config", PAPER, "--load", "-1"], "--load"),
        ("duration-zero", ["simulate", "--config", PAPER, "--duration", "0"], "--duration"),
        ("plot-is-dir", ["simulate", "--config", PAPER, "--plot", tmp], "--plot"),
        ("reproduce-into-user-folder", ["reproduce", "--out", user, "--duration", "1"], "refusing"),
        ("design-bad-gamma", ["design", "--out", tmp / "d.toml", "--L", "100", "--chi", "1", "--alpha", "0.5",
                              "--beta", "0.5", "--gamma", "0.5"], "--gamma"),
        ("design-out-exists", ["design", "--out", afile], "exists"),
        ("firmware-bad-target", ["firmware", "--config", PAPER, "--target", "z80", "--out", tmp / "fw"],
         "invalid choice"),
    ]


def test_bad_command_lines_table(tmp_path, capsys):
    """Each bad command line: one clear line, exit 2, no traceback, every existing file unchanged."""
    (tmp_path / "a_file.txt").write_text("mine\n")
    (tmp_path / "users_folder").mkdir()
    (tmp_path / "users_folder" / "notes.txt").write_text("my notes\n")
    assert run_cli(capsys, "generate", "--config", PAPER, "--out", tmp_path / "generated")[0] == 0
    src = tmp_path / "generated" / "esostc.c"
    src.write_text(src.read_text().replace("173.9f", "170.0f"))
    cases = _bad_command_lines(tmp_path)
    assert len(cases) + len(BAD_CONFIGS) >= 30
    before = tree_digest(tmp_path)
    for name, argv, word in cases:
        rc, out, err = run_cli(capsys, *argv)
        lines = err.strip().splitlines()
        assert rc == 2 and len(lines) == 1 and lines[0].startswith("esostc") and word in lines[0], (name, err)
        assert "Traceback" not in out + err, name
        assert tree_digest(tmp_path) == before, name


def test_missing_and_directory_config(tmp_path, capsys):
    rc, out, err = run_cli(capsys, "generate", "--config", tmp_path / "nope.toml", "--out", tmp_path / "o")
    _assert_one_clear_line(rc, out, err, "--config", "no such file")
    rc, out, err = run_cli(capsys, "generate", "--config", tmp_path, "--out", tmp_path / "o")
    _assert_one_clear_line(rc, out, err, "--config", "directory")
    assert not (tmp_path / "o").exists()


def test_bad_command_lines(tmp_path, capsys):
    for args, word in ((["generate", "--config", PAPER], "--out"),
                       (["frobnicate"], "invalid choice"),
                       (["verify", "--config", PAPER, "--vectors", "ten"], "invalid int"),
                       (["verify", "--config", PAPER, "--vectors", "5"], "--vectors")):
        rc, out, err = run_cli(capsys, *args)
        assert rc == 2 and len(err.strip().splitlines()) == 1 and word in err, (args, err)


def test_output_path_is_a_file(tmp_path, capsys):
    target = tmp_path / "file.txt"
    target.write_text("mine\n")
    rc, out, err = run_cli(capsys, "generate", "--config", PAPER, "--out", target)
    _assert_one_clear_line(rc, out, err, "--out", "not a directory")
    assert target.read_text() == "mine\n"


def test_output_folder_with_user_files_is_refused(tmp_path, capsys):
    out_dir = tmp_path / "gen"
    out_dir.mkdir()
    (out_dir / "notes.txt").write_text("my notes\n")
    before = tree_digest(tmp_path)
    rc, out, err = run_cli(capsys, "generate", "--config", PAPER, "--out", out_dir)
    _assert_one_clear_line(rc, out, err, "--out", "notes.txt")
    assert tree_digest(tmp_path) == before


def test_edited_generated_file_is_refused(tmp_path, capsys):
    out_dir = tmp_path / "gen"
    assert run_cli(capsys, "generate", "--config", PAPER, "--out", out_dir)[0] == 0
    src = out_dir / "esostc.c"
    src.write_text(src.read_text().replace("173.9f", "170.0f"))
    before = tree_digest(tmp_path)
    rc, out, err = run_cli(capsys, "generate", "--config", PAPER, "--out", out_dir)
    _assert_one_clear_line(rc, out, err, "--out", "esostc.c was edited")
    assert tree_digest(tmp_path) == before


def test_unwritable_location(capsys):
    rc, out, err = run_cli(capsys, "generate", "--config", PAPER, "--out", "/proc/esostc-out")
    _assert_one_clear_line(rc, out, err, "--out", "/proc")


def test_defaults_fill_optional_sections(tmp_path):
    text = "[controller]\n" + "\n".join(
        f"{k} = {v}" for k, v in dict(beta1=113.4, beta2=1.4e5, beta3=1.0e6, c1=173.9, k1=7.97, k2=193.6,
                                      g0=100.4, sample_time=0.001).items())
    cfg = load_config(write_config(tmp_path, text))
    assert cfg.controller == Config().controller
    assert cfg.plant.mass == 2.9 and cfg.controller.discretization == "zoh"


def test_paper_example_spells_out_every_setting():
    """examples/paper.toml documents the format: every known key appears in it."""
    data = tomllib.loads(paper_text())
    for section, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            if f.default is None and f.name not in data[section]:   # optional, shown as a comment
                assert f"# {f.name} =" in paper_text(), f"{section}.{f.name} missing from examples/paper.toml"
                continue
            if f.name in ("x0", "max_command_rate"):   # optional, shown as a comment
                assert f"# {f.name} =" in paper_text()
                continue
            assert f.name in data[section], f"{section}.{f.name} missing from examples/paper.toml"
    # and the file equals the defaults, so it documents them too
    assert load_config(PAPER).controller == Config().controller
    assert load_config(PAPER).plant == Config().plant
    assert load_config(PAPER).firmware == Config().firmware


def test_config_error_carries_field():
    with pytest.raises(ConfigError) as exc:
        parse_config({"controller": {"beta1": "x"}})
    assert exc.value.field.startswith("controller.")


def _config_reference_script():
    spec = importlib.util.spec_from_file_location("config_reference", ROOT / "scripts" / "config_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_config_reference_is_the_schema_rendered():
    """docs/config.md is what scripts/config_reference.py makes of the schema today (it cannot go stale)."""
    text = _config_reference_script().render()
    assert (ROOT / "docs" / "config.md").read_text(encoding="utf-8") == text, \
        "docs/config.md is stale: run python3 scripts/config_reference.py"
    for name, cls in SECTIONS.items():          # every key of every section has its row
        for f in dataclasses.fields(cls):
            assert f"| `{f.name}` |" in text.split(f"## [{name}]", 1)[1].split("\n## ", 1)[0]


def _outside(s: Spec, default) -> list:
    """Values that each break one bound of ``s`` (the sign first, then either end of the interval)."""
    integer = isinstance(default, int) or isinstance(s.lo, int)
    if s.sign:
        return [0.0 if s.sign == "positive" else (-1 if integer else -1.0)]
    values = []
    if s.lo is not None:
        values.append(s.lo - 1 if integer else s.lo - 1.0)
    if s.hi is not None and s.hi < 1e9:           # a larger one is refused as no 64-bit integer first
        values.append(s.hi + 1 if integer else s.hi * 2.0 + 1.0)
    if s.choices and not isinstance(s.choices[0], str):
        values.append(max(s.choices) + 1)
    return values


@pytest.mark.parametrize("section,key,bad", [(name, f.name, bad) for name, cls in SECTIONS.items()
                                             for f in dataclasses.fields(cls)
                                             for bad in _outside(spec_of(f), f.default)])
def test_each_bound_of_the_schema_is_checked_with_its_message(section, key, bad):
    """The range check of every key is the one its metadata declares: a value beyond the bound is
    refused naming the key, with the reason the Spec gives."""
    f = {f.name: f for f in dataclasses.fields(SECTIONS[section])}[key]
    with pytest.raises(ConfigError) as exc:
        Config().with_changes(**{section: {key: bad}})
    assert exc.value.field == f"{section}.{key}"
    assert exc.value.reason == refusal(spec_of(f), bad)


# a stated bound: "in [lo, hi]" or ", lo..hi" ending its clause (not "0..10 V", a scale)
_BOUNDS = re.compile(r"\bin \[([-0-9.e]+), ([-0-9.e]+)\]|(?:^|, )(\d+)\.\.(\d+(?:\^\d+)?)(?=$|[,;)])")


def _commented_keys(text: str):
    """(section, key, comment) of every ``key = value  # comment`` line of a config text."""
    section = None
    for line in text.splitlines():
        head = re.match(r"\[(\w+)\]", line) or re.match(r"\[\[(\w+\.\w+)\]\]", line)
        if head:
            section = head.group(1)
            continue
        m = re.match(r"(\w+)\s*=\s*[^#]*?\s*#\s*(.*)$", line)
        if m and section is not None:
            yield section, m.group(1), m.group(2)


def _number(text: str) -> float:
    base, _, power = text.partition("^")
    return float(base) ** float(power) if power else float(base)


@pytest.mark.parametrize("example", resources.EXAMPLES)
def test_example_comments_state_the_schema_units_and_bounds(example):
    """Every commented key of a shipped example (what ``esostc init-config`` writes, byte for byte)
    is a key of the schema, names the unit the schema gives it and states no other bounds."""
    text = resources.example_config(example).read_text(encoding="utf-8")
    seen = set()
    for section, key, comment in _commented_keys(text):
        of = "plant" if section == "uncertainty" else section     # [uncertainty] ranges [plant] keys
        tables = {**SECTIONS, "envelope.case": EnvelopeCase}     # [[envelope.case]]: one case's keys
        fields_ = {f.name: f for f in dataclasses.fields(tables[of])} if of in tables else {}
        assert key in fields_, f"{example}: [{section}] {key} is no key of the schema"
        s, name = spec_of(fields_[key]), f"{section}.{key}"
        named = bool(s.unit) and re.search(rf"(^|[\s,(]){re.escape(s.unit)}($|[\s,;:)])", comment) is not None
        if s.unit:
            assert named, f"{example}: {name}'s comment {comment!r} does not name its unit {s.unit!r}"
        for m in _BOUNDS.finditer(comment):
            lo, hi = (_number(m.group(1)), _number(m.group(2))) if m.group(1) else \
                (_number(m.group(3)), _number(m.group(4)))
            assert (lo, hi) == (s.lo if s.lo is not None else 0.0, s.hi), \
                f"{example}: {name}'s comment states [{lo:g}, {hi:g}], the schema {s.lo}..{s.hi}"
        seen.add(name)
    assert {"controller.beta1", "plant.mass"} <= seen
