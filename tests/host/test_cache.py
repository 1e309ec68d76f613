"""The build cache (``host_sim.cache``, ``host_sim.toolchain.build_module``, ``esostc cache``): a bad
module is built again, the size bound evicts the least recently used, ``--clear`` empties it, and
build folders of killed builds are removed; the MISRA results (``misra/``) are entries like the others."""
from __future__ import annotations

import importlib.machinery
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from codegen.errors import ConfigError
from host_sim.toolchain import cache

from helpers import ROOT, run_cli

pytestmark = [pytest.mark.cc]   # builds cffi modules

SUFFIX = importlib.machinery.EXTENSION_SUFFIXES[0]

# a child process builds (or loads from the cache) a one-function module and calls it
_CHILD = """
import sys
from pathlib import Path
from host_sim.toolchain.host_module import build_module
src = Path(sys.argv[1])
m = build_module("cachetest", "int answer(void);", [src], [src.parent], "int answer(void);")
print(m.lib.answer())
"""


def _source(tmp: Path, value: int) -> Path:
    src = tmp / f"answer{value}.c"
    src.write_text(f"int answer(void);\nint answer(void) {{ return {value}; }}\n")
    return src


def _child(src: Path, cache_root: Path, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _CHILD, str(src)], capture_output=True, text=True, cwd=ROOT,
                          env=dict(os.environ, ESOSTC_CACHE=str(cache_root), PYTHONPATH=str(ROOT), **env))


def _modules(cache_root: Path) -> list[Path]:
    return sorted(p for p in (cache_root / "cffi").glob(f"_cachetest_*{SUFFIX}"))


def _dead_pid() -> int:
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


@pytest.mark.slow
def test_a_truncated_module_is_built_again(tmp_path):
    src = _source(tmp_path, 41)
    first = _child(src, tmp_path / "c")
    assert first.returncode == 0 and first.stdout.strip() == "41", first.stderr
    [so] = _modules(tmp_path / "c")
    assert so.with_name(so.name + ".sha256").read_text().strip() == cache.sha256_file(so)
    size = so.stat().st_size
    with open(so, "r+b") as fh:                      # what a full disk or a killed copy leaves
        fh.truncate(size // 3)
    again = _child(src, tmp_path / "c")
    assert again.returncode == 0 and again.stdout.strip() == "41", again.stderr
    assert so.stat().st_size == size and cache.verified(so)
    # a module without its checksum (a cache of an older esostc) is built again too
    so.with_name(so.name + ".sha256").unlink()
    assert _child(src, tmp_path / "c").stdout.strip() == "41"
    assert cache.verified(so)


def _fake_entry(folder: Path, n: int, size: int, age: float) -> Path:
    so = folder / f"_fake_{n:016x}{SUFFIX}"
    so.write_bytes(b"\0" * size)
    side = so.with_name(so.name + ".sha256")
    side.write_text(cache.sha256_file(so) + "\n")
    t = time.time() - age
    for p in (so, side):
        os.utime(p, (t, t))
    return so


def test_the_size_bound_evicts_the_least_recently_used(tmp_path, monkeypatch):
    monkeypatch.setenv("ESOSTC_CACHE", str(tmp_path / "c"))
    folder = cache.cache_dir()
    old = _fake_entry(folder, 1, 400_000, age=300)
    mid = _fake_entry(folder, 2, 400_000, age=200)
    new = _fake_entry(folder, 3, 400_000, age=100)
    assert cache.verified(old)                       # a use: now the most recently used
    gone = cache.evict(limit=900_000)
    assert [e.paths[0] for e in gone] == [mid]
    assert old.exists() and new.exists() and not mid.exists() and not mid.with_name(mid.name + ".sha256").exists()
    # a build bounds the cache (ESOSTC_CACHE_MAX_MB) and never evicts what it built
    big = _fake_entry(folder, 4, 1 << 20, age=50)
    r = _child(_source(tmp_path, 7), tmp_path / "c", ESOSTC_CACHE_MAX_MB="1")
    assert r.returncode == 0 and r.stdout.strip() == "7", r.stderr
    [built] = _modules(tmp_path / "c")
    # least recently used first: new (100 s ago), then big (50 s); old was used just now and fits
    assert built.exists() and not new.exists() and not big.exists() and old.exists()
    assert cache.usage()[1] <= 1 << 20


def test_a_bad_size_bound_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("ESOSTC_CACHE", str(tmp_path / "c"))
    monkeypatch.setenv("ESOSTC_CACHE_MAX_MB", "lots")
    rc, out, err = run_cli(capsys, "cache")
    assert rc == 2 and out == "" and err.count("\n") == 1 and "ESOSTC_CACHE_MAX_MB: must be a whole number" in err


def _fake_result(n: int, size: int, age: float) -> Path:
    key = f"{n:064x}"
    path = cache.write_result("misra", key, {"findings": [], "padding": "x" * size})
    t = time.time() - age
    os.utime(path, (t, t))
    return path


def test_cache_shows_and_clears(tmp_path, capsys, monkeypatch):
    root = tmp_path / "c"
    monkeypatch.setenv("ESOSTC_CACHE", str(root))
    folder = cache.cache_dir()
    _fake_entry(folder, 1, 1 << 20, age=10)
    _fake_entry(folder, 2, 1 << 19, age=10)
    (root / "pil" / ("ab" * 10)).mkdir(parents=True)
    (root / "pil" / ("ab" * 10) / "image.elf").write_bytes(b"\0" * (1 << 19))
    result = _fake_result(1, 1 << 19, age=10)
    (root / "notes.txt").write_text("not esostc's\n")           # a cache folder shared with other files
    (folder / "mine.so").write_text("not esostc's either\n")
    (root / "misra" / "mine.json").write_text("{}\n")
    rc, out, err = run_cli(capsys, "cache")
    assert rc == 0 and err == ""
    assert out.startswith(f"{root}: 4 entries, 2.5 MiB of at most 256.0 MiB"), out
    assert out.splitlines()[1:] == ["  cffi/: 2 entries, 1.5 MiB", "  pil/: 1 entry, 0.5 MiB",
                                    "  misra/: 1 entry, 0.5 MiB"], out
    rc, out, err = run_cli(capsys, "cache", "--clear")
    assert rc == 0 and out.strip() == f"cleared {root}: 4 entries, 2.5 MiB", out
    assert cache.usage()[:2] == (0, 0) and not result.exists()
    assert (root / "notes.txt").read_text() == "not esostc's\n" and (folder / "mine.so").exists()
    assert (root / "misra" / "mine.json").exists()
    rc, out, _ = run_cli(capsys, "cache")
    assert out.startswith(f"{root}: 0 entries, 0.0 MiB"), out


def test_a_result_is_read_back_and_a_damaged_one_is_a_miss(tmp_path, monkeypatch):
    monkeypatch.setenv("ESOSTC_CACHE", str(tmp_path / "c"))
    key = "ab" * 32
    value = {"returncode": 1, "findings": [["\0cwd\0/a.c", 3, 1, "style", "misra-c2012-2.5", "x"]]}
    assert cache.read_result("misra", key) is None
    path = cache.write_result("misra", key, value)
    assert path == tmp_path / "c" / "misra" / f"{key}.json"
    t = time.time() - 100
    os.utime(path, (t, t))
    assert cache.read_result("misra", key) == value and path.stat().st_mtime > t + 50   # a use marks it used
    other = "cd" * 32
    os.replace(path, path.with_name(f"{other}.json"))            # a value stored under another key
    assert cache.read_result("misra", other) is None
    path = cache.write_result("misra", key, value)
    with open(path, "r+b") as fh:                                # what a full disk leaves
        fh.truncate(path.stat().st_size // 2)
    assert cache.read_result("misra", key) is None
    cache.write_result("misra", key, value)
    assert cache.read_result("misra", key) == value
    assert not [p for p in path.parent.iterdir() if p.name.startswith("esostc-misra-")]   # no build folder left
    with pytest.raises(ValueError):
        cache.read_result("misra", "../../etc/passwd")


def test_results_are_bounded_with_the_modules(tmp_path, monkeypatch):
    """The least recently used go first whatever their part; a result just stored is never evicted."""
    monkeypatch.setenv("ESOSTC_CACHE", str(tmp_path / "c"))
    old_module = _fake_entry(cache.cache_dir(), 1, 400_000, age=300)
    old_result = _fake_result(2, 400_000, age=200)
    new_module = _fake_entry(cache.cache_dir(), 3, 400_000, age=100)
    monkeypatch.setenv("ESOSTC_CACHE_MAX_MB", "1")
    kept = _fake_result(4, 400_000, age=0)                      # stores, then bounds the cache to 1 MiB
    assert not old_module.exists() and not old_result.exists() and new_module.exists() and kept.exists()
    assert cache.usage_by_part()["misra"] == (1, kept.stat().st_size)


def test_results_go_to_the_users_cache_folder_by_default(tmp_path, monkeypatch):
    monkeypatch.delenv("ESOSTC_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    path = cache.write_result("misra", "ef" * 32, {"findings": []})
    assert path == tmp_path / "xdg" / "esostc" / "misra" / f"{'ef' * 32}.json"


@pytest.mark.slow
def test_build_folders_of_killed_builds_are_removed(tmp_path):
    folder = tmp_path / "c" / "cffi"
    folder.mkdir(parents=True)
    host = cache.build_prefix("cffi").split("-")[3]
    dead = folder / f"esostc-cffi-{_dead_pid()}-{host}-abc123"
    live = folder / f"esostc-cffi-{os.getpid()}-{host}-abc123"   # a build of a process still running
    ancient = folder / "esostc-cffi-x7y8z9"                      # an older esostc's, untouched for 2 days
    other = folder / "esostc-cffi-notes"                         # a recent folder named like it: kept
    for d in (dead, live, ancient, other):
        d.mkdir()
        (d / "src0.o").write_bytes(b"\0" * 100)
    t = time.time() - 2 * 24 * 3600
    os.utime(ancient, (t, t))
    r = _child(_source(tmp_path, 3), tmp_path / "c")
    assert r.returncode == 0 and r.stdout.strip() == "3", r.stderr
    assert not dead.exists() and not ancient.exists() and live.exists() and other.exists()
    assert sorted(p.name for p in folder.iterdir() if p.name.startswith("esostc-cffi-")) == \
        sorted([live.name, other.name])                           # the build's own folder is gone too


@pytest.mark.parametrize("value", ["0", "-5", "1.5", "9" * 30])
def test_size_bound_values(value, monkeypatch):
    monkeypatch.setenv("ESOSTC_CACHE_MAX_MB", value)
    with pytest.raises(ConfigError) as exc:
        cache.max_bytes()
    assert "ESOSTC_CACHE_MAX_MB" in str(exc.value)
