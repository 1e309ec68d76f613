"""The one output writer (``codegen.output``): kill safety, and the attacks of issue 12 as a table.

Kill tests: a forked child (everything imported, caches warm) runs a write with an audit hook that
SIGKILLs it just before its k-th file-system step below the test's folder -- a write-mode
``open``, ``os.mkdir``, ``os.rename``, ``os.replace``, ``os.link``, ``os.remove``, ``os.rmdir``,
``shutil.rmtree``, and the writer's own ``esostc.output.exchange`` / ``esostc.output.noreplace``
events raised just before its ``renameat2`` calls -- for k = 1, 2, ... until a run completes.
After every kill the target holds the old or the new output byte for byte, and the next run
succeeds and leaves nothing beside it.

Attacks: one row of ``ATTACKS`` each (name, setup, command line, exit status, expected state);
a new attack is one more row.
"""
from __future__ import annotations

import hashlib
import importlib
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from typing import Callable, NamedTuple

import pytest

from codegen import emit, output
from codegen.boards import BOARDS
from codegen.config import KINDS, load_config
from codegen.errors import OutputError
from codegen.output import fs as output_fs
from codegen.output import guard as output_guard
from codegen.output import stage as output_stage
from codegen.pipeline import generate, output_names
from esostc.cli import main
from host_sim.firmware import image as firmware_build
from host_sim.studies import reproduce_output as reproduce

from helpers import PAPER, paper_text, run_cli, tree_digest

# every command's output folder, each command run
pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.riscv, pytest.mark.cmake,
              pytest.mark.qemu, pytest.mark.cppcheck, pytest.mark.dask, pytest.mark.frama_c]

# ------------------------------------------------------------------------------ kill harness

KILL_EVENTS = frozenset({"open", "os.mkdir", "os.rename", "os.replace", "os.link", "os.remove", "os.rmdir",
                         "shutil.rmtree", "esostc.output.exchange", "esostc.output.noreplace"})
_WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_TRUNC


def _fs_step(event: str, args: tuple, root: str) -> bool:
    """Is this audit event a file-system step of the writer (below ``root``)?"""
    if event not in KILL_EVENTS:
        return False
    if event == "open":
        path, _mode, flags = args
        if not (isinstance(flags, int) and flags & _WRITE_FLAGS):
            return False
        args = (path,)
    for a in args:
        if isinstance(a, (str, bytes, os.PathLike)):
            p = os.fsdecode(a)
            if p == root or p.startswith(root + os.sep):
                return True
    # inside shutil.rmtree: a name relative to an open folder descriptor
    return event in ("os.remove", "os.rmdir") and isinstance(args[-1], int) and args[-1] >= 0


def _run_killed_at(k: int, root: Path, action: Callable[[], int]) -> tuple[bool, int]:
    """Run ``action`` in a forked child that SIGKILLs itself just before its k-th step;
    returns (killed, exit status)."""
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:                                         # the child: never returns to pytest
        code = 99
        try:
            null = open(os.devnull, "w")
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            sys.stdout = sys.stderr = null
            steps = 0

            def hook(event, args):
                nonlocal steps
                if _fs_step(event, args, str(root)):
                    steps += 1
                    if steps == k:
                        os.kill(os.getpid(), signal.SIGKILL)

            sys.addaudithook(hook)
            code = action()
        except BaseException:
            code = 98
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        assert os.WTERMSIG(status) == signal.SIGKILL
        return True, -1
    return False, os.WEXITSTATUS(status)


def _containers(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if ".esostc-stage-" in p.name)


def _beside(folder: Path, keep: set[str]) -> list[str]:
    """What is in ``folder`` besides ``keep`` (leftovers)."""
    return sorted(n for n in os.listdir(folder) if n not in keep)


def _new_config(folder: Path) -> Path:
    p = folder / "new.toml"
    text = paper_text()
    assert "k1 = 7.97" in text
    p.write_text(text.replace("k1 = 7.97", "k1 = 9.5"))
    return p


# ---------------------------------------------------------------------------- kill tests

@pytest.mark.parametrize("mode", ["exchange", "fallback"])
@pytest.mark.slow
def test_kill_at_every_step_of_generate(tmp_path, capsys, monkeypatch, mode):
    """``generate`` over a previous output (old = paper.toml, new = k1 changed), killed before
    each of its file-system steps; ``fallback``: as if renameat2 were missing (two renames)."""
    if mode == "fallback":
        monkeypatch.setattr(output_fs, "_have_renameat2", False)
    root = tmp_path.resolve()
    out, new_cfg = root / "build", _new_config(root)
    keep = {"build", "new.toml"}

    def gen(cfg: Path) -> int:
        return main(["generate", "--config", str(cfg), "--out", str(out)])

    assert gen(new_cfg) == 0
    new = tree_digest(out)
    assert gen(PAPER) == 0
    old = tree_digest(out)
    assert old != new and len(old) == 3   # <prefix>.h, <prefix>.c, CMakeLists.txt
    seen = {"old": 0, "new": 0, "missing": 0}
    for k in range(1, 100):
        killed, rc = _run_killed_at(k, root, lambda: gen(new_cfg))
        if not out.exists():
            # only the fallback has this moment: the old folder is aside, in our marked container
            assert mode == "fallback" and killed, k
            [c] = _containers(root)
            assert tree_digest(c / ".esostc-old") == old, k
            seen["missing"] += 1
        else:
            state = tree_digest(out)
            assert state in (old, new), (k, state)
            seen["old" if state == old else "new"] += 1
        if not killed:
            assert rc == 0 and tree_digest(out) == new and _beside(root, keep) == [], k
            break
        # the next run succeeds and removes what the killed one left
        assert gen(new_cfg) == 0, k
        assert tree_digest(out) == new and _beside(root, keep) == [], (k, _beside(root, keep))
        assert gen(PAPER) == 0 and tree_digest(out) == old
    else:
        pytest.fail("generate never completed")
    capsys.readouterr()
    print(f"generate ({mode}): killed at {k - 1} steps, then completed; target states {seen}")
    assert k >= 12, k                                    # every step was a kill point
    assert seen["old"] >= 5 and seen["new"] >= 3, seen
    assert seen["missing"] == (1 if mode == "fallback" else 0), seen


@pytest.mark.parametrize("existing", [True, False], ids=["replace", "new-file"])
def test_kill_at_every_step_of_a_single_file_write(tmp_path, existing):
    """``write_file`` (design --out, simulate --csv/--plot, pil --samples) killed before each step."""
    root = tmp_path.resolve()
    path = root / "run.csv"
    old, new = b"t,x\n" + b"0,1\n" * 500, b"t,x\n" + b"0,2\n" * 400

    def write() -> int:
        output.write_file(path, new, force=existing, option="--csv")
        return 0

    for k in range(1, 50):
        if existing:
            path.write_bytes(old)
        elif path.exists():
            path.unlink()
        killed, rc = _run_killed_at(k, root, write)
        state = path.read_bytes() if path.exists() else None
        assert state in ((old if existing else None), new), k
        if not killed:
            assert rc == 0 and state == new and _beside(root, {"run.csv"}) == [], k
            break
        if not existing and state == new:
            path.unlink()                                # a run without --force would refuse it
        output.write_file(path, new, force=existing, option="--csv")
        assert path.read_bytes() == new and _beside(root, {"run.csv"}) == [], (k, _beside(root, {"run.csv"}))
    else:
        pytest.fail("write_file never completed")
    print(f"write_file (existing={existing}): killed at {k - 1} steps, then completed")
    assert k >= 6, k


@pytest.mark.slow
def test_kill_at_every_step_of_a_manifest_folder(tmp_path):
    """A manifest folder (firmware, reproduce, robust) written over a previous one, killed at each step."""
    root = tmp_path.resolve()
    out = root / "fw"
    owner = output.manifest_owner("firmware")
    old_files = [("esostc_fw.bin", b"\x00\x01" * 300), ("stack_usage.txt", "old\n")]
    new_files = [("esostc_fw.bin", b"\x02" * 200), ("stack_usage.txt", "new\n"), ("firmware.json", "{}\n")]

    def write(files) -> int:
        output.write_dir(out, files, owner, manifest="firmware", purpose="firmware")
        return 0

    write(new_files)
    new = tree_digest(out)
    write(old_files)
    old = tree_digest(out)
    for k in range(1, 100):
        killed, rc = _run_killed_at(k, root, lambda: write(new_files))
        assert tree_digest(out) in (old, new), k
        if not killed:
            assert rc == 0 and tree_digest(out) == new and _beside(root, {"fw"}) == [], k
            break
        write(new_files)
        assert tree_digest(out) == new and _beside(root, {"fw"}) == [], k
        write(old_files)
    else:
        pytest.fail("write_dir never completed")
    print(f"write_dir (manifest): killed at {k - 1} steps, then completed")
    assert k >= 12, k


# ------------------------------------------------------------------------------- attacks

class Attack(NamedTuple):
    name: str
    setup: Callable          # setup(t, mp): prepare the folder t (mp: pytest's monkeypatch)
    argv: list[str]          # {T}: the folder t; {NEW}: t/new.toml (k1 changed); {PAPER}
    exit: int
    expect: Callable         # expect(t, before, err): before = tree_digest(t) after setup


def _quiet(*argv) -> None:
    with open(os.devnull, "w") as null:
        old = sys.stdout
        sys.stdout = null
        try:
            assert main([str(a) for a in argv]) == 0
        finally:
            sys.stdout = old


def gen_old(t, mp=None) -> None:
    _quiet("generate", "--config", PAPER, "--out", t / "build")


def _edit(path: Path, fn) -> None:
    path.write_bytes(fn(path.read_bytes()))


def symlink_to_output(t, mp):
    gen_old(t)
    os.symlink("build", t / "link")


def provenance_note(t, mp):          # sed -i '2a\ * REVIEWED by QA' build/esostc.c
    gen_old(t)
    lines = (t / "build" / "esostc.c").read_text().splitlines(keepends=True)
    (t / "build" / "esostc.c").write_text("".join(lines[:2] + [" * REVIEWED by QA\n"] + lines[2:]))


def crlf(t, mp):
    gen_old(t)
    _edit(t / "build" / "esostc.h", lambda b: b.replace(b"\n", b"\r\n"))


def user_folder(t, mp):
    (t / "build").mkdir()
    (t / "build" / "notes.txt").write_text("my notes\n")


def _dead_pid() -> int:
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def _container(t: Path, target: str, pid: int, hexid: str = "0123abcd", marker: bool = True) -> Path:
    c = t / f".{target}.esostc-stage-{hexid}"
    c.mkdir(mode=0o1700)
    if marker:
        (c / ".esostc-stage").write_text(json.dumps({"esostc": "stage", "target": target, "pid": pid,
                                                      "host": output_stage._HOST, "purpose": "generate"}))
    return c


def names_like_ours(t, mp):
    gen_old(t)
    for n in (".build.esostc-old", ".build.esostc-XXXX1234", ".build.esostc-stage-deadbeef"):
        (t / n).mkdir()
        (t / n / "mine.txt").write_text("mine\n")
    c = _container(t, "other", _dead_pid(), "0badf00d")     # a marker, but for another target
    (c / "mine.txt").write_text("mine\n")
    c.rename(t / ".build.esostc-stage-0badf00d")


def leftover_of_killed_run(t, mp):
    gen_old(t)
    c = _container(t, "build", _dead_pid())
    shutil.copytree(t / "build", c / "build")


def leftover_of_live_run(t, mp):
    gen_old(t)
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    _LIVE.append(live)
    _container(t, "build", live.pid)


_LIVE: list = []


def fallback_interrupted_after_user_edit(t, mp):
    gen_old(t)
    _edit(t / "build" / "esostc.c", lambda b: b + b"/* mine */\n")
    c = _container(t, "build", _dead_pid())
    os.rename(t / "build", c / ".esostc-old")              # killed between the fallback's renames


def immutable_file(t, mp):
    gen_old(t)
    f = t / "build" / "esostc.h"
    if subprocess.run(["chattr", "+i", str(f)], capture_output=True).returncode == 0:
        _CHATTR.append(t)
    else:                           # no CAP_LINUX_IMMUTABLE here: the flag as the kernel would report it
        mp.setattr(output_fs, "inode_flags", lambda p: 0x10 if p == str(f) else 0)


_CHATTR: list = []


def file_added_before_swap(t, mp):
    gen_old(t)
    real = output_fs.fsync_tree

    def add_then_fsync(folder):
        (t / "build" / "notes.txt").write_text("added meanwhile\n")
        real(folder)
    mp.setattr(output_fs, "fsync_tree", add_then_fsync)


def file_added_at_exchange(t, mp):
    gen_old(t)
    real = output_fs.renameat2

    def add_then_rename(src, dst, flags):
        if flags == output.RENAME_EXCHANGE and not (t / "build" / "notes.txt").exists():
            (t / "build" / "notes.txt").write_text("added in the last instant\n")
        return real(src, dst, flags)
    mp.setattr(output_fs, "renameat2", add_then_rename)


def report_folder(t, mp, append: bool = True, manifest: bool = True):
    files = [("report.md", "# esostc: the paper's experiments on the simulated muscle\n"), ("run_pid.csv", "t\n")]
    if manifest:
        output.write_dir(t / "rep", files, output.manifest_owner("report"), manifest="report")
    else:
        (t / "rep").mkdir()
        for n, text in files:
            (t / "rep" / n).write_text(text)
    if append:
        with open(t / "rep" / "report.md", "a") as fh:
            fh.write("\nReviewed: the loads look right. -- QA\n")


def report_added_during_run(t, mp):
    report_folder(t, mp, append=False)                   # a previous report (its manifest lists it)
    real = reproduce.report_markdown

    def add_then_render(*a, **kw):
        (t / "rep" / "notes.txt").write_text("added meanwhile\n")
        return real(*a, **kw)
    mp.setattr(reproduce, "report_markdown", add_then_render)


def existing_file(name: str, text: str = "mine\n"):
    def setup(t, mp):
        (t / name).write_text(text)
    return setup


def hardlink_to_config(t, mp):
    os.link(t / "cfg.toml", t / "r.csv")


def symlink_file(t, mp):
    (t / "real.csv").write_text("mine\n")
    os.symlink("real.csv", t / "r.csv")


def nothing(t, mp):
    pass


# --- expected states

def unchanged(*words):
    def expect(t, before, err):
        assert tree_digest(t) == before, "something changed"
        assert err.count("\n") == 1 and all(w in err for w in words), err
    return expect


def holds_new(extra: set[str] = frozenset()):
    """build holds exactly what `generate --config new.toml` writes into a fresh folder; beside it
    only the configs and ``extra`` (user folders that must survive, unchanged)."""
    def expect(t, before, err):
        ref = t.parent / f"{t.name}-ref"
        _quiet("generate", "--config", t / "new.toml", "--out", ref)
        assert tree_digest(t / "build") == tree_digest(ref)
        assert _beside(t, {"build", "new.toml", "cfg.toml"} | set(extra)) == []
        for n in extra:
            assert {k: v for k, v in tree_digest(t / n).items()} == \
                {k[len(n) + 1:]: v for k, v in before.items() if k.startswith(n + "/")}
    return expect


def holds_new_keeping(*kept: str):
    """build holds what `generate --config new.toml` writes into a fresh folder, and the user's
    files ``kept`` (names in build) as they were; nothing beside it."""
    def expect(t, before, err):
        ref = t.parent / f"{t.name}-ref"
        _quiet("generate", "--config", t / "new.toml", "--out", ref)
        now = tree_digest(t / "build")
        assert {k: v for k, v in now.items() if k.split("/")[0] not in kept} == tree_digest(ref)
        assert {k: v for k, v in now.items() if k.split("/")[0] in kept} == \
            {k[len("build/"):]: v for k, v in before.items() if k.split("/")[1:2] and k.split("/")[1] in kept}
        assert _beside(t, {"build", "new.toml", "cfg.toml"}) == []
    return expect


def old_plus(name: str, *words):
    """The old folder kept as it was, with the file the user added meanwhile; nothing beside it."""
    def expect(t, before, err):
        folder = name.split("/")[0]
        now = tree_digest(t)
        assert name in now and {k: v for k, v in now.items() if k != name} == before
        assert _beside(t, {folder, "new.toml", "cfg.toml"}) == []
        assert all(w in err for w in words), err
    return expect


def restored_and_refused(t, before, err):
    assert (t / "build").is_dir() and b"/* mine */" in (t / "build" / "esostc.c").read_bytes()
    assert _beside(t, {"build", "new.toml", "cfg.toml"}) == []
    assert "was edited" in err, err


def live_left_alone(t, before, err):
    assert len(_containers(t)) == 1                       # the live run's container is still there
    holds_new({_containers(t)[0].name})(t, before, err)


GEN = ["generate", "--config", "{NEW}", "--out"]
SIM = ["simulate", "--config", "{T}/cfg.toml", "--duration", "1"]
EXPERIMENT = ["experiment", "--config", "{T}/cfg.toml", "--duration", "2", "--out"]
# identify with the config as its log: every output is refused before the log is read
IDENTIFY = ["identify", "--config", "{T}/cfg.toml", "--log", "{T}/cfg.toml"]
PIL = ["pil", "--config", "{T}/cfg.toml"]

ATTACKS = [
    # generate: the folder and what is beside it
    Attack("out-is-symlink-to-earlier-output", symlink_to_output, GEN + ["{T}/link"], 2,
           unchanged("--out:", "symbolic link")),
    Attack("out-is-symlink-with-force", symlink_to_output, GEN + ["{T}/link", "--force"], 2,
           unchanged("--out:", "symbolic link")),
    Attack("note-in-provenance-comment", provenance_note, GEN + ["{T}/build"], 2,
           unchanged("esostc.c was edited", "--force")),
    Attack("line-endings-converted", crlf, GEN + ["{T}/build"], 2, unchanged("esostc.h")),
    Attack("user-folder", user_folder, GEN + ["{T}/build"], 2, unchanged("notes.txt", "--force")),
    Attack("user-folder-with-force", user_folder, GEN + ["{T}/build", "--force"], 0, holds_new_keeping("notes.txt")),
    Attack("old-file-cannot-be-deleted", immutable_file, GEN + ["{T}/build"], 2,
           unchanged("esostc.h", "cannot be deleted")),
    Attack("user-folders-named-like-ours", names_like_ours, GEN + ["{T}/build"], 0,
           holds_new({".build.esostc-old", ".build.esostc-XXXX1234", ".build.esostc-stage-deadbeef",
                      ".build.esostc-stage-0badf00d"})),
    Attack("leftover-of-a-killed-run", leftover_of_killed_run, GEN + ["{T}/build"], 0, holds_new()),
    Attack("stage-of-a-running-esostc", leftover_of_live_run, GEN + ["{T}/build"], 0, live_left_alone),
    Attack("fallback-killed-between-renames", fallback_interrupted_after_user_edit, GEN + ["{T}/build"], 2,
           restored_and_refused),
    Attack("file-added-before-the-swap", file_added_before_swap, GEN + ["{T}/build"], 2,
           old_plus("build/notes.txt", "notes.txt")),
    Attack("file-added-at-the-exchange", file_added_at_exchange, GEN + ["{T}/build"], 2,
           old_plus("build/notes.txt", "notes.txt", "changed while")),
    # firmware and reproduce folders (refused before any build or simulation)
    Attack("firmware-into-symlink", symlink_to_output, ["firmware", "--config", "{PAPER}", "--out", "{T}/link"], 2,
           unchanged("--out:", "symbolic link")),
    Attack("firmware-into-generated-c", lambda t, mp: gen_old(t),
           ["firmware", "--config", "{PAPER}", "--out", "{T}/build"], 2, unchanged(".esostc-manifest.json")),
    Attack("report-the-user-appended-to", report_folder, ["reproduce", "--out", "{T}/rep", "--duration", "1"], 2,
           unchanged("report.md was changed", "--force")),
    Attack("report-without-manifest", lambda t, mp: report_folder(t, mp, append=False, manifest=False),
           ["reproduce", "--out", "{T}/rep", "--duration", "1"], 2, unchanged("holds no .esostc-manifest.json")),
    Attack("report-file-added-during-run", report_added_during_run,
           ["reproduce", "--out", "{T}/rep", "--duration", "1"], 2, old_plus("rep/notes.txt", "notes.txt")),
    # single files
    Attack("csv-exists", existing_file("r.csv"), SIM + ["--csv", "{T}/r.csv"], 2, unchanged("--csv:", "exists")),
    Attack("csv-is-the-config", nothing, SIM + ["--csv", "{T}/cfg.toml", "--force"], 2,
           unchanged("--csv:", "config file")),
    Attack("csv-hard-link-to-config", hardlink_to_config, SIM + ["--csv", "{T}/r.csv", "--force"], 2,
           unchanged("--csv:", "config file")),
    Attack("csv-is-a-symlink", symlink_file, SIM + ["--csv", "{T}/r.csv", "--force"], 2,
           unchanged("--csv:", "symbolic link")),
    Attack("plot-exists", existing_file("p.png"), SIM + ["--plot", "{T}/p.png"], 2, unchanged("--plot:", "exists")),
    Attack("csv-and-plot-the-same-file", nothing, SIM + ["--plot", "{T}/p.png", "--csv", "{T}/p.png"], 2,
           unchanged("--csv:", "--plot")),
    Attack("samples-is-the-config", nothing, ["pil", "--config", "{T}/cfg.toml", "--samples", "{T}/cfg.toml",
                                              "--force"], 2, unchanged("--samples:", "config file")),
    Attack("samples-exists", existing_file("s.csv"), ["pil", "--config", "{T}/cfg.toml", "--samples", "{T}/s.csv"],
           2, unchanged("--samples:", "exists")),
    # the identification's outputs and the logs (issue 22): refused before the experiment, the fit or the run
    Attack("experiment-into-symlink", symlink_to_output, EXPERIMENT + ["{T}/link"], 2,
           unchanged("--out:", "symbolic link")),
    Attack("experiment-into-generated-c", lambda t, mp: gen_old(t), EXPERIMENT + ["{T}/build"], 2,
           unchanged("holds no .esostc-manifest.json of esostc experiment output")),
    Attack("experiment-out-is-the-config", nothing, EXPERIMENT + ["{T}/cfg.toml", "--force"], 2,
           unchanged("--out:", "not a directory")),
    Attack("identify-out-exists", existing_file("id.toml"), IDENTIFY + ["--out", "{T}/id.toml"], 2,
           unchanged("--out:", "exists")),
    Attack("identify-out-is-the-config", nothing, IDENTIFY + ["--out", "{T}/cfg.toml", "--force"], 2,
           unchanged("--out:", "refusing to overwrite")),
    Attack("identify-out-is-the-log", existing_file("log.csv"), ["identify", "--config", "{T}/cfg.toml", "--log",
                                                                 "{T}/log.csv", "--out", "{T}/log.csv", "--force"], 2,
           unchanged("--out:", "refusing to overwrite")),
    Attack("identify-out-hard-link-to-config", hardlink_to_config, IDENTIFY + ["--out", "{T}/r.csv", "--force"], 2,
           unchanged("--out:", "config file")),
    Attack("identify-out-is-a-symlink", symlink_file, IDENTIFY + ["--out", "{T}/r.csv", "--force"], 2,
           unchanged("--out:", "symbolic link")),
    Attack("identify-plot-exists", existing_file("p.png"), IDENTIFY + ["--out", "{T}/id.toml", "--plot", "{T}/p.png"],
           2, unchanged("--plot:", "exists")),
    Attack("identify-plot-is-the-out", nothing, IDENTIFY + ["--out", "{T}/p.png", "--plot", "{T}/p.png"], 2,
           unchanged("--plot:", "--out file")),
    Attack("simulate-log-exists", existing_file("l.csv"), SIM + ["--log", "{T}/l.csv"], 2,
           unchanged("--log:", "exists")),
    Attack("simulate-log-is-the-config", nothing, SIM + ["--log", "{T}/cfg.toml", "--force"], 2,
           unchanged("--log:", "config file")),
    Attack("simulate-log-is-a-symlink", symlink_file, SIM + ["--log", "{T}/r.csv", "--force"], 2,
           unchanged("--log:", "symbolic link")),
    Attack("pil-log-is-the-config", nothing, PIL + ["--log", "{T}/cfg.toml", "--force"], 2,
           unchanged("--log:", "config file")),
    Attack("pil-log-exists", existing_file("l.csv"), PIL + ["--log", "{T}/l.csv"], 2, unchanged("--log:", "exists")),
    Attack("design-out-is-the-base", nothing, ["design", "--base", "{T}/cfg.toml", "--out", "{T}/cfg.toml", "--force",
                                               "--w-o", "300"], 2, unchanged("--out:", "config file")),
    Attack("design-out-is-a-symlink", symlink_file, ["design", "--out", "{T}/r.csv", "--force", "--w-o", "300"], 2,
           unchanged("--out:", "symbolic link")),
]


@pytest.fixture
def attack_folder(tmp_path):
    t = tmp_path.resolve() / "t"
    t.mkdir()
    shutil.copy(PAPER, t / "cfg.toml")
    _new_config(t)
    yield t
    for d in _CHATTR:
        subprocess.run(["chattr", "-R", "-i", str(d)], capture_output=True)
    _CHATTR.clear()
    for p in _LIVE:
        p.kill()
        p.wait()
    _LIVE.clear()


@pytest.mark.parametrize("attack", ATTACKS, ids=[a.name for a in ATTACKS])
@pytest.mark.slow
def test_attack(attack, attack_folder, capsys, monkeypatch, cache_env):
    t = attack_folder
    attack.setup(t, monkeypatch)
    capsys.readouterr()
    before = tree_digest(t)
    argv = [a.format(T=t, NEW=t / "new.toml", PAPER=PAPER) for a in attack.argv]
    rc, out, err = run_cli(capsys, *argv)
    assert rc == attack.exit, (rc, out, err)
    assert "Traceback" not in out + err
    monkeypatch.undo()
    attack.expect(t, before, err)


def test_attack_table_covers_every_writer():
    commands = {a.argv[0] for a in ATTACKS}
    assert commands >= {"generate", "firmware", "reproduce", "simulate", "pil", "design", "experiment", "identify"}, \
        commands
    assert len({a.name for a in ATTACKS}) == len(ATTACKS)


# ------------------------------------------------------------------------------ the API

def test_renameat2_exchange_is_used_here(tmp_path):
    """On this machine the swap is one renameat2(RENAME_EXCHANGE), announced by its audit event."""
    events = []
    out = tmp_path / "o"
    output.write_dir(out, [("a.txt", "1\n")], output.manifest_owner("x"), manifest="x")
    sys.addaudithook(lambda e, a: events.append(e) if e.startswith("esostc.output.") else None)
    output.write_dir(out, [("a.txt", "2\n")], output.manifest_owner("x"), manifest="x")
    assert "esostc.output.exchange" in events
    assert (out / "a.txt").read_text() == "2\n" and _beside(tmp_path, {"o"}) == []


def test_fallback_when_exchange_is_unsupported(tmp_path, monkeypatch):
    """ENOSYS/EINVAL from renameat2 (an old kernel, some filesystems): two renames in our container."""
    monkeypatch.setattr(output_fs, "_have_renameat2", False)
    out = tmp_path / "o"
    for text in ("1\n", "2\n"):
        output.write_dir(out, [("a.txt", text)], output.manifest_owner("x"), manifest="x")
    assert (out / "a.txt").read_text() == "2\n" and _beside(tmp_path, {"o"}) == []


def test_manifest_lists_every_file(tmp_path):
    out = tmp_path / "o"
    output.write_dir(out, [("a.bin", b"\x00\x01"), ("b.txt", "b\n")], output.manifest_owner("robust"),
                     manifest="robust")
    doc = json.loads((out / output.MANIFEST).read_text())
    assert doc["kind"] == "robust" and sorted(doc["files"]) == ["a.bin", "b.txt"]
    assert output.check_manifest(out, "robust") is None
    assert "not firmware" in output.check_manifest(out, "firmware")     # another kind is not ours
    (out / "b.txt").write_text("edited\n")
    assert "b.txt was changed" in output.check_manifest(out, "robust")


def test_whole_generated_file_is_hashed(tmp_path, capsys):
    out = tmp_path / "g"
    assert run_cli(capsys, "generate", "--config", PAPER, "--out", out)[0] == 0
    f = out / "esostc.h"
    text = f.read_text()
    assert emit.is_pristine_generated(f)
    digest = text.split("content hash:  sha256:")[1][:64]
    for edit in (text.replace(" * generator:", " * generator: (checked)", 1),          # in the comment
                 text.replace(digest, digest[::-1], 1),                                # the hash line
                 text + " ",                                                           # at the end
                 text.replace("\n", "\r\n")):
        f.write_text(edit, newline="")
        assert not emit.is_pristine_generated(f)
    f.write_text(text)
    assert emit.is_pristine_generated(f)
    assert emit.seal(text) == text                          # sealing is idempotent


def test_legacy_firmware_folder_is_still_ours(tmp_path):
    """A firmware DIR of an esostc before the one writer: firmware.json with a hash of every file."""
    d = tmp_path / "fw"
    d.mkdir()
    (d / "esostc_fw.bin").write_bytes(b"\x00" * 10)
    (d / "firmware.json").write_text(json.dumps({"files": {"esostc_fw.bin": hashlib.sha256(b"\x00" * 10).hexdigest()}}))
    assert firmware_build.firmware_owner(d) is None
    (d / "notes.txt").write_text("x")
    assert "notes.txt" in firmware_build.firmware_owner(d)


def test_single_file_refusals(tmp_path):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text("x")
    with pytest.raises(OutputError, match="exists"):
        output.write_file(cfg, "y", option="--csv")
    with pytest.raises(OutputError, match="config file"):
        output.write_file(cfg, "y", force=True, option="--csv", protect=(cfg,))
    with pytest.raises(OutputError, match="is a directory"):
        output.write_file(tmp_path, "y", force=True, option="--csv")
    with pytest.raises(OutputError, match="not an existing directory"):
        output.write_file(tmp_path / "no" / "f.csv", "y", option="--csv")
    assert cfg.read_text() == "x" and _beside(tmp_path, {"cfg.toml"}) == []
    output.write_file(tmp_path / "n.csv", "new\n", option="--csv")
    assert (tmp_path / "n.csv").read_text() == "new\n" and _beside(tmp_path, {"cfg.toml", "n.csv"}) == []


def test_a_failed_run_leaves_nothing(tmp_path):
    out = tmp_path / "o"
    with pytest.raises(RuntimeError):
        with output.staged_dir(out, None) as stage:
            (stage / "a").write_text("x")
            raise RuntimeError("the build failed")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------ --force keeps what esostc did not write (issue 20 item 1)

def _project(root: Path) -> Path:
    """The issue's project: the config and the user's sources in the folder given as --out."""
    proj = root / "proj"
    (proj / "src" / "sub").mkdir(parents=True)
    shutil.copy(PAPER, proj / "ctl.toml")
    (proj / "src" / "main.c").write_text("int main(void){return 0;}\n")
    (proj / "src" / "sub" / "deep.h").write_text("#define DEEP 1\n")
    os.symlink("src/main.c", proj / "main-link.c")
    return proj


def _user_state(proj: Path) -> dict:
    """The user's entries of proj: content, and inode (the same file, not a copy)."""
    state = {}
    for p in sorted(proj.rglob("*")):
        rel = str(p.relative_to(proj))
        if rel in ("ctl.toml", "main-link.c") or rel.startswith("src"):
            st = os.lstat(p)
            state[rel] = (os.readlink(p) if p.is_symlink() else p.read_bytes() if p.is_file() else "dir",
                          st.st_ino if p.is_file() and not p.is_symlink() else None)
    return state


def test_force_keeps_the_config_and_the_users_files(tmp_path, capsys):
    """The issue's case: without --force one line saying what --force would do; with it the C is
    written beside the config and src/, which stay the same files."""
    proj = _project(tmp_path)
    before = _user_state(proj)
    rc, out, err = run_cli(capsys, "generate", "--config", proj / "ctl.toml", "--out", proj)
    assert rc == 2 and err.count("\n") == 1, err
    assert "give --force to write esostc's files into it and keep the 3 entries esostc did not write " \
           "(ctl.toml, main-link.c, src)" in err, err
    assert _user_state(proj) == before
    rc, out, err = run_cli(capsys, "generate", "--config", proj / "ctl.toml", "--out", proj, "--force")
    assert rc == 0, err
    assert _user_state(proj) == before
    ref = tmp_path / "ref"
    assert run_cli(capsys, "generate", "--config", proj / "ctl.toml", "--out", ref)[0] == 0
    assert {k: v for k, v in tree_digest(proj).items() if k in tree_digest(ref)} == tree_digest(ref)
    assert sorted(os.listdir(proj)) == sorted(["ctl.toml", "main-link.c", "src", *os.listdir(ref)])
    assert _beside(tmp_path, {"proj", "ref"}) == []
    # again: now esostc's files are its own, unedited, yet the folder holds the user's: the hint says so
    rc, out, err = run_cli(capsys, "generate", "--config", proj / "ctl.toml", "--out", proj)
    assert rc == 2 and "give --force to replace esostc's files in it (CMakeLists.txt, esostc.c, esostc.h)" in err


def test_force_replaces_esostc_files_even_edited_and_drops_stale_ones(tmp_path, capsys):
    out = tmp_path / "gen"
    assert run_cli(capsys, "generate", "--config", PAPER, "--out", out, "--controller", "all")[0] == 0
    stale = {"esostc_stc.c", "esostc_pid.h"}
    assert stale <= set(os.listdir(out))
    with open(out / "esostc.c", "a") as fh:
        fh.write("/* my fix */\n")
    (out / "notes.txt").write_text("mine\n")
    rc, _, err = run_cli(capsys, "generate", "--config", PAPER, "--out", out)
    assert rc == 2 and "esostc.c was edited" in err and "keep the 1 entry esostc did not write (notes.txt)" in err
    rc, _, err = run_cli(capsys, "generate", "--config", PAPER, "--out", out, "--force")
    assert rc == 0, err
    assert b"my fix" not in (out / "esostc.c").read_bytes() and emit.is_pristine_generated(out / "esostc.c")
    assert sorted(os.listdir(out)) == ["CMakeLists.txt", "esostc.c", "esostc.h", "notes.txt"]
    assert (out / "notes.txt").read_text() == "mine\n"


def test_force_never_overwrites_a_foreign_file_of_an_output_name(tmp_path, capsys):
    out = tmp_path / "gen"
    out.mkdir()
    (out / "esostc.h").write_text("/* my own header */\n")
    rc, _, err = run_cli(capsys, "generate", "--config", PAPER, "--out", out, "--force")
    assert rc == 2 and err.count("\n") == 1 and "esostc.h was not written by esostc" in err, err
    assert os.listdir(out) == ["esostc.h"] and (out / "esostc.h").read_text() == "/* my own header */\n"
    assert _beside(tmp_path, {"gen"}) == []


def test_a_file_being_read_is_kept_even_if_esostc_wrote_it(tmp_path):
    """A config that is esostc's own output (listed in the folder's manifest) and is being read:
    kept by the swap, even with force; a new file of its name is refused."""
    out = tmp_path / "rep"
    owner = output.manifest_owner("report")
    output.write_dir(out, [("tuned.toml", "a = 1\n"), ("report.md", "old\n")], owner, manifest="report")
    ino = (out / "tuned.toml").stat().st_ino
    key = (os.stat(out / "tuned.toml").st_dev, ino)
    output.reading(out / "tuned.toml")
    try:
        output.write_dir(out, [("report.md", "new\n")], owner, manifest="report")
        assert (out / "tuned.toml").stat().st_ino == ino and (out / "report.md").read_text() == "new\n"
        with pytest.raises(OutputError, match="tuned.toml is a file esostc is reading"):
            output.write_dir(out, [("tuned.toml", "b = 2\n")], owner, force=True, manifest="report")
        assert (out / "tuned.toml").read_text() == "a = 1\n"
    finally:
        output_guard._INPUTS.discard(key)
    assert _beside(tmp_path, {"rep"}) == []


@pytest.mark.parametrize("mode", ["exchange", "fallback"])
@pytest.mark.slow
def test_kill_at_every_step_of_a_forced_write_keeps_the_users_files(tmp_path, monkeypatch, mode):
    """``--force`` over a manifest folder holding the user's file and subfolder, killed before each
    step: the folder holds the old or the new output, always with the user's entries, unchanged."""
    if mode == "fallback":
        monkeypatch.setattr(output_fs, "_have_renameat2", False)
    root = tmp_path.resolve()
    out = root / "fw"
    owner = output.manifest_owner("firmware")
    old_files = [("esostc_fw.bin", b"\x00\x01" * 300), ("stack_usage.txt", "old\n"), ("stale.txt", "s\n")]
    new_files = [("esostc_fw.bin", b"\x02" * 200), ("stack_usage.txt", "new\n"), ("firmware.json", "{}\n")]

    def write(files) -> int:
        output.write_dir(out, files, owner, force=True, manifest="firmware", purpose="firmware")
        return 0

    def add_user_files() -> None:
        (out / "notes.txt").write_text("mine\n")
        (out / "src" / "a").mkdir(parents=True)
        (out / "src" / "a" / "x.c").write_text("int x;\n")

    output.write_dir(out, new_files, owner, manifest="firmware")
    add_user_files()
    new = tree_digest(out)
    shutil.rmtree(out)
    output.write_dir(out, old_files, owner, manifest="firmware")
    old_manifest = (out / output.MANIFEST).read_bytes()

    def restore_old() -> None:
        """The old esostc files (one edited) beside the same user entries."""
        for name in os.listdir(out):
            if name not in ("notes.txt", "src"):
                (out / name).unlink()
        for name, data in old_files:
            (out / name).write_bytes(data if isinstance(data, bytes) else data.encode())
        (out / output.MANIFEST).write_bytes(old_manifest)
        with open(out / "stack_usage.txt", "a") as fh:   # an edited esostc file: --force replaces it
            fh.write("edited\n")

    restore_old()
    add_user_files()
    old = tree_digest(out)
    inode = (out / "notes.txt").stat().st_ino
    for k in range(1, 100):
        killed, rc = _run_killed_at(k, root, lambda: write(new_files))
        if not out.exists():
            assert mode == "fallback" and killed, k
            [c] = _containers(root)
            assert tree_digest(c / ".esostc-old") == old, k
        else:
            assert tree_digest(out) in (old, new), k
        if not killed:
            assert rc == 0 and tree_digest(out) == new and _beside(root, {"fw"}) == [], k
            break
        write(new_files)
        assert tree_digest(out) == new and _beside(root, {"fw"}) == [], k
        assert (out / "notes.txt").stat().st_ino == inode, k
        restore_old()
        assert tree_digest(out) == old, k
    else:
        pytest.fail("the forced write never completed")
    assert (out / "notes.txt").stat().st_ino == inode
    assert k >= 12, k


def test_force_keeps_a_folder_in_the_place_of_an_esostc_file(tmp_path):
    """A manifest lists report.md, but the user has made report.md a folder of their own: kept."""
    out = tmp_path / "rep"
    owner = output.manifest_owner("report")
    output.write_dir(out, [("report.md", "old\n"), ("fig.png", b"\x89PNG")], owner, manifest="report")
    (out / "report.md").unlink()
    (out / "report.md").mkdir()
    (out / "report.md" / "draft.txt").write_text("mine\n")
    with pytest.raises(OutputError, match="report.md was not written by esostc"):
        output.write_dir(out, [("report.md", "new\n")], owner, force=True, manifest="report")
    output.write_dir(out, [("summary.md", "new\n")], owner, force=True, manifest="report")
    assert (out / "report.md" / "draft.txt").read_text() == "mine\n"
    assert sorted(os.listdir(out)) == [".esostc-manifest.json", "report.md", "summary.md"]


def test_check_dir_refuses_a_collision_before_the_work(tmp_path):
    """``names`` (the files an output may hold): with force, one in the place of a user's file is
    refused by the check before the work; esostc's own, even edited, is not."""
    out = tmp_path / "study"
    owner = output.manifest_owner("robust")
    output.write_dir(out, [("runs.csv", "old\n")], owner, manifest="robust")
    (out / "runs.csv").write_text("edited\n")
    (out / "summary.md").write_text("my summary\n")
    output.check_dir(out, owner, force=True, names=("runs.csv", "fig.png"))
    with pytest.raises(OutputError, match="summary.md was not written by esostc"):
        output.check_dir(out, owner, force=True, names=("runs.csv", "summary.md"))
    assert (out / "summary.md").read_text() == "my summary\n" and _beside(tmp_path, {"study"}) == []


# --- with --force, a file of the user's where the command writes one of its own is refused in one line
# (exit 2) before the work, naming the file: every folder writer passes the names its output will hold.
# The work itself is replaced by a failure, so a refusal found only at the swap would fail the test.
def _no_work(*args, **kwargs):
    raise AssertionError("the work ran before the output was checked")


FORCE_COLLISIONS = (
    ("generate", "esostc.c", ("codegen.pipeline", "render_full"), ()),
    ("generate", "esostc_pid_test.c", ("codegen.pipeline", "render_full"), ("--controller", "all", "--tests")),
    ("generate", "CMakeLists.txt", ("codegen.pipeline", "render_full"), ()),
    ("report", "index.html", ("host_sim.report", "gather"), ("--no-misra", "--no-firmware")),
    ("report", "esostc.h", ("host_sim.report", "gather"), ("--no-misra", "--no-firmware")),
    ("reproduce", "report.md", ("host_sim.studies.reproduce_output", "run_all"), ()),
    ("reproduce", "run_pid_regulator.csv", ("host_sim.studies.reproduce_output", "run_all"), ()),
    ("firmware", "esostc_fw.elf", ("host_sim.firmware.image", "firmware_sources"), ("--target", "cortex-m4f")),
    ("firmware", "board_config.h", ("host_sim.firmware.image", "firmware_sources"), ("--target", "cortex-m4f")),
    ("experiment", "experiment.csv", ("host_sim.identify.experiment", "design"), ()),
    ("experiment", "README.md", ("host_sim.identify.experiment", "design"), ()),
)


@pytest.mark.parametrize("command, name, work, extra", FORCE_COLLISIONS,
                         ids=[f"{c[0]}-{c[1]}" for c in FORCE_COLLISIONS])
def test_force_refuses_a_users_file_of_an_output_name_before_the_work(command, name, work, extra, tmp_path,
                                                                     capsys, monkeypatch):
    monkeypatch.setattr(importlib.import_module(work[0]), work[1], _no_work)
    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / name).write_text("mine\n")
    before = tree_digest(tmp_path)
    rc, out, err = run_cli(capsys, command, "--config", PAPER, "--out", proj, "--force", *extra)
    assert rc == 2 and out == "" and len(err.splitlines()) == 1, (rc, out, err)
    assert f"{proj / name} was not written by esostc" in err, err
    assert tree_digest(tmp_path) == before and sorted(os.listdir(tmp_path)) == ["proj"]


def test_output_names_are_the_files_generate_writes(tmp_path):
    """``pipeline.output_names`` (what check_dir is given) is exactly what ``generate`` writes."""
    cfg = load_config(PAPER)
    for kinds, tests in ((("eso-stc",), False), (KINDS, True)):
        out = tmp_path / f"out{len(kinds)}"
        files = generate(cfg, out, kinds, with_tests=tests)
        assert [f.name for f in files] == list(output_names(cfg, kinds, tests))


def test_firmware_names_cover_the_rendered_sources():
    """``firmware_build.firmware_names`` holds every source ``build`` renders into DIR (the images,
    stack_usage.txt and firmware.json besides: tests/host/test_firmware.py checks the built folder)."""
    cfg = load_config(PAPER)
    for board in BOARDS.values():
        names = firmware_build.firmware_names(cfg, board)
        assert {f.name for f in firmware_build.firmware_sources(cfg, board)} <= set(names)
        assert len(names) == len(set(names)) and all(n in names for n in ("stack_usage.txt", "firmware.json"))
