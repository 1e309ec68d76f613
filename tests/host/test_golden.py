"""Golden generated C: the output of examples/paper.toml is kept in the repository (tests/golden).

Every change to the generated C shows up as a diff of these files in review, and an unintended
change fails here with the diff. The goldens are regenerated in memory and compared byte for byte
(what each folder holds: tests/golden_cases.py). tests/commands/test_environments.py compares the same
files generated with the oldest library versions pyproject allows.

The MANIFEST records the generator version that made the goldens and each file's sha256, and
the version is the one of ``esostc --version`` and of the newest CHANGELOG entry: the generated C
cannot change without a new version. After an intended change to the generated C, bump
``codegen.__version__``, add its CHANGELOG entry, refresh the goldens and review the diff::

    scripts/update_goldens.sh        # = python3 -m pytest tests/host/test_golden.py --update-goldens
"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from codegen import GENERATOR, __version__

from golden_cases import (
    MANIFEST,
    compare,
    generate_all,
    manifest_text,
    parse_manifest,
)
from helpers import ROOT

pytestmark = [pytest.mark.cc]   # the fixed-point goldens take their ranges from a closed-loop run

GOLDEN = ROOT / "tests" / "golden"
CHANGELOG = ROOT / "CHANGELOG.md"


def _update(files: dict[str, str]) -> list[str]:
    """Rewrite tests/golden from ``files``; refuse a changed digest under an unchanged version."""
    old_generator, old = parse_manifest((GOLDEN / MANIFEST).read_text()) if (GOLDEN / MANIFEST).is_file() else ("", {})
    new_generator, new = parse_manifest(manifest_text(files))
    if old_generator == new_generator and old != new:
        changed = sorted(k for k in old.keys() | new.keys() if old.get(k) != new.get(k))
        pytest.fail(f"the generated C changed ({', '.join(changed)}) but the generator version did not "
                    f"({GENERATOR}): bump codegen.__version__, add its entry to CHANGELOG.md, then update "
                    "the goldens again", pytrace=False)
    changed = []
    for stale in sorted(p for p in GOLDEN.rglob("*") if p.is_file() and p.name != MANIFEST
                        and str(p.relative_to(GOLDEN)) not in files):
        stale.unlink()
        changed.append(f"removed {stale.relative_to(GOLDEN)}")
    for name, text in sorted({**files, MANIFEST: manifest_text(files)}.items()):
        path = GOLDEN / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.is_file() or path.read_bytes() != text.encode("utf-8"):
            path.write_bytes(text.encode("utf-8"))
            changed.append(f"wrote {name}")
    return changed


def test_generated_c_matches_the_goldens(update_goldens, cache_env, capsys):
    files = generate_all()
    if update_goldens:
        changed = _update(files)
        with capsys.disabled():
            print("\n--update-goldens: tests/golden: " + ("; ".join(changed) if changed else "unchanged"))
        return
    problems = compare(GOLDEN, files)
    assert not problems, ("generated C differs from tests/golden; if the change is intended, bump the "
                          "generator version (codegen.__version__ and CHANGELOG.md), run "
                          "scripts/update_goldens.sh and review the diff\n\n" + "\n".join(problems))


def _changelog_version() -> str:
    m = re.search(r"^## (\d+\.\d+\.\d+)\b", CHANGELOG.read_text(), flags=re.MULTILINE)
    assert m, "CHANGELOG.md has no '## X.Y.Z' entry"
    return m.group(1)


def test_manifest_holds_the_digests_of_the_goldens_and_the_current_version():
    """A golden file edited by hand, or goldens refreshed without a new version, fail here."""
    generator, digests = parse_manifest((GOLDEN / MANIFEST).read_text())
    on_disk = {str(p.relative_to(GOLDEN)): p.read_text(encoding="utf-8")
               for p in sorted(GOLDEN.rglob("*")) if p.is_file() and p.name != MANIFEST}
    assert parse_manifest(manifest_text(on_disk, generator))[1] == digests, \
        "tests/golden differs from its MANIFEST: refresh it with scripts/update_goldens.sh"
    assert generator == GENERATOR, (f"the goldens were made by {generator}, this is {GENERATOR}: "
                                    "run scripts/update_goldens.sh")


def test_version_stamp_command_and_changelog_agree():
    """The version in every generated file, ``esostc --version`` and the CHANGELOG's newest entry."""
    assert _changelog_version() == __version__, (f"CHANGELOG.md's newest entry is {_changelog_version()}, "
                                                 f"codegen.__version__ is {__version__}")
    out = subprocess.run([sys.executable, "-m", "esostc", "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["esostc", __version__]
    stamps = set()
    for p in sorted(GOLDEN.rglob("*")):
        if p.is_file() and p.name != MANIFEST:
            stamps |= set(re.findall(r"generator:\s+(esostc \S+)", p.read_text()))
    assert stamps == {GENERATOR}


def test_update_refuses_changed_goldens_under_the_same_version(tmp_path, monkeypatch):
    """The guard of scripts/update_goldens.sh: other C under the recorded version is refused and
    nothing is written; the same C is accepted."""
    golden = tmp_path / "golden"
    files = {"float32/a.c": "int a;\n"}
    monkeypatch.setattr(sys.modules[__name__], "GOLDEN", golden)
    golden.mkdir()
    (golden / MANIFEST).write_text(manifest_text(files))
    assert _update(files) == ["wrote float32/a.c"]
    with pytest.raises(pytest.fail.Exception, match="bump codegen.__version__"):
        _update({"float32/a.c": "int b;\n"})
    assert (golden / "float32" / "a.c").read_text() == "int a;\n"
    assert Path(golden / MANIFEST).read_text() == manifest_text(files)


# a local declared in a function body without an initialiser: a type, a name, ";" (struct and union members
# are skipped: they sit between "typedef struct" or "union {" and the closing "}")
_BARE_LOCAL = re.compile(r"^\s+(?:const\s+)?(?:size_t|float|int|bool|u?int(?:8|16|32|64)_t|\w+_t)\s+\w+(?:\[\w*\])?;$")


def test_every_local_of_the_generated_c_is_initialised_at_its_declaration():
    """The standard: every variable initialised. The generated tests declared their loop counters,
    states and commands bare (0.6.0); the controllers never did. Over every golden .c file."""
    files = sorted(GOLDEN.glob("*/*.c"))
    assert len(files) >= 8
    bare = []
    for path in files:
        in_struct = False
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
            if line.startswith(("typedef struct", "struct ")) or line.strip() in ("union {", "struct {"):
                in_struct = True            # members, of a typedef or of a local union (the command's bits)
            elif in_struct and line.strip().startswith("}"):
                in_struct = False
            elif not in_struct and _BARE_LOCAL.match(line):
                bare.append(f"{path.relative_to(GOLDEN)}:{number}: {line.strip()}")
    assert bare == [], bare
