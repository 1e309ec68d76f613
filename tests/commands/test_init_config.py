"""`esostc init-config` and codegen.resources: the shipped folders and example configs."""
from __future__ import annotations

import pytest

from codegen import resources
from codegen.config import load_config

from helpers import PAPER, ROOT, run_cli


def test_resources_are_the_source_tree_in_an_editable_install():
    assert resources.firmware_dir() == ROOT / "firmware"
    assert resources.misra_dir() == ROOT / "misra"
    assert resources.examples_dir() == ROOT / "examples"
    assert resources.example_config() == PAPER
    assert sorted(resources.EXAMPLES) == sorted(p.stem for p in (ROOT / "examples").glob("*.toml"))
    with pytest.raises(ValueError, match="no example config 'nope'"):
        resources.example_config("nope")


@pytest.mark.parametrize("example", resources.EXAMPLES)
def test_writes_the_shipped_example_byte_for_byte(tmp_path, capsys, example):
    out = tmp_path / "my.toml"
    rc, text, err = run_cli(capsys, "init-config", "--out", out, "--example", example)
    assert rc == 0 and err == ""
    assert out.read_bytes() == (ROOT / "examples" / f"{example}.toml").read_bytes()
    assert text == f"wrote {out} (examples/{example}.toml); next: esostc generate --config {out} --out gen\n"
    load_config(out)                                   # a config every command takes
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my.toml"]   # no staging file left


def test_paper_is_the_default(tmp_path, capsys):
    rc, _, _ = run_cli(capsys, "init-config", "--out", tmp_path / "c.toml")
    assert rc == 0
    assert (tmp_path / "c.toml").read_bytes() == PAPER.read_bytes()


def test_refuses_to_overwrite_without_force(tmp_path, capsys):
    out = tmp_path / "mine.toml"
    out.write_text("# my settings\n")
    rc, text, err = run_cli(capsys, "init-config", "--out", out)
    assert rc == 2 and text == ""
    assert err == f"esostc: error: --out: {out} exists (use --force to overwrite)\n"
    assert out.read_text() == "# my settings\n"
    rc, text, err = run_cli(capsys, "init-config", "--out", out, "--force", "--example", "tuned")
    assert rc == 0 and err == ""
    assert out.read_bytes() == (ROOT / "examples" / "tuned.toml").read_bytes()


@pytest.mark.parametrize("args, word", [
    (["--example", "nope"], "--example"),
    (["--example", ""], "--example"),
    ([], "--out"),                                      # --out is required
])
def test_bad_arguments_are_one_line_and_exit_2(tmp_path, capsys, args, word):
    argv = (["--out", str(tmp_path / "c.toml")] if word != "--out" else []) + args
    rc, text, err = run_cli(capsys, "init-config", *argv)
    assert rc == 2 and text == ""
    assert len(err.splitlines()) == 1 and word in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_refuses_a_folder_or_a_missing_parent(tmp_path, capsys):
    rc, _, err = run_cli(capsys, "init-config", "--out", tmp_path)
    assert rc == 2 and f"--out: {tmp_path} is a directory" in err
    rc, _, err = run_cli(capsys, "init-config", "--out", tmp_path / "no" / "c.toml")
    assert rc == 2 and "is not an existing directory" in err and len(err.splitlines()) == 1
