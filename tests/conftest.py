"""Fixtures, hooks and command-line options of the test suite (shared helper functions: tests/helpers.py)."""
from __future__ import annotations

import os
import shutil
import stat
import tempfile
from pathlib import Path

import pytest

from helpers import build_wheel, make_lowest_env

# The programs a test may run only when it carries the marker (pyproject.toml lists the markers).
# A test without the marker finds, first on PATH (and as CC), a stand-in of the same name that
# fails, so a test that compiles without declaring it fails here instead of needing a compiler
# wherever it runs; the pure generator tests (no "cc") thereby run without any C compiler.
TOOLS_BY_MARKER = {
    "cc": ("gcc", "cc"),                        # host C compiler: cffi modules, test programs
    "arm": ("arm-none-eabi-gcc",),
    "riscv": ("riscv64-unknown-elf-gcc",),
    "qemu": ("qemu-system-arm",),
    "cppcheck": ("cppcheck",),
    "cmake": ("cmake", "ctest"),
    "frama_c": ("frama-c",),                    # with "cc": Frama-C preprocesses with gcc
}
REAL_PATH = os.environ.get("PATH", "")          # the tools' own places, before any stand-in
STAND_IN_ROOT = pytest.StashKey[Path]()        # the session's folder of stand-in folders
# per test: the variables set for it and their values before
ENVIRONMENT_BEFORE = pytest.StashKey[tuple[dict[str, str], dict[str, str | None]]]()
_STAND_INS: dict[frozenset[str], Path] = {}     # one folder of stand-ins per set of undeclared tools
_STAND_IN = """#!/bin/sh
echo "$(basename "$0") run by a test not marked '{marker}' (tests/conftest.py, pyproject.toml markers)" >&2
exit 127
"""


def pytest_addoption(parser):
    parser.addoption("--update-goldens", action="store_true", default=False,
                     help="rewrite tests/golden from the current generator instead of comparing "
                          "(tests/host/test_golden.py; scripts/update_goldens.sh)")


@pytest.fixture
def update_goldens(request) -> bool:
    """True when pytest runs with --update-goldens: the golden test rewrites instead of comparing."""
    return bool(request.config.getoption("--update-goldens"))


@pytest.fixture(scope="session")
def cache_env(tmp_path_factory):
    """One cffi build cache for the whole session (keeps host builds out of the user's cache)."""
    d = tmp_path_factory.mktemp("esostc-cache")
    old = os.environ.get("ESOSTC_CACHE")
    os.environ["ESOSTC_CACHE"] = str(d)
    yield d
    if old is None:
        os.environ.pop("ESOSTC_CACHE", None)
    else:
        os.environ["ESOSTC_CACHE"] = old


def pytest_configure(config):
    config.stash[STAND_IN_ROOT] = Path(tempfile.mkdtemp(prefix="esostc-stand-ins-"))


def pytest_unconfigure(config):
    shutil.rmtree(config.stash[STAND_IN_ROOT], ignore_errors=True)


def _stand_in_dir(root: Path, undeclared: dict[str, str]) -> Path:
    """A folder holding a failing stand-in for each undeclared tool (``undeclared``: tool -> marker)."""
    key = frozenset(undeclared)
    if key not in _STAND_INS:
        d = Path(tempfile.mkdtemp(dir=root))
        for tool, marker in undeclared.items():
            (d / tool).write_text(_STAND_IN.format(marker=marker), encoding="utf-8")
            (d / tool).chmod(stat.S_IRWXU)
        _STAND_INS[key] = d
    return _STAND_INS[key]


def _stand_in_environment(item: pytest.Item) -> dict[str, str]:
    """The environment variables that hide from ``item`` every tool it does not declare."""
    undeclared = {tool: marker for marker, tools in TOOLS_BY_MARKER.items()
                  if item.get_closest_marker(marker) is None for tool in tools}
    if not undeclared:
        return {}
    d = _stand_in_dir(item.config.stash[STAND_IN_ROOT], undeclared)
    changes = {"PATH": f"{d}{os.pathsep}{os.environ.get('PATH', '')}"}
    if "gcc" in undeclared:
        # CC for host_sim's builds and setuptools; an empty build cache, so that no module an
        # earlier run compiled stands in for the compiler either
        changes.update(CC=str(d / "gcc"), ESOSTC_CACHE=str(d / "empty-cache"))
    return changes


# From the start of a test's set-up to the end of its tear-down (its fixtures' too: a monkeypatch
# of PATH restores the stand-ins' PATH, which is then restored here) it sees only the tools it declares.
@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item):
    changes = _stand_in_environment(item)
    item.stash[ENVIRONMENT_BEFORE] = (changes, {name: os.environ.get(name) for name in changes})
    os.environ.update(changes)
    return (yield)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_teardown(item):
    try:
        return (yield)
    finally:
        changes, before = item.stash.get(ENVIRONMENT_BEFORE, ({}, {}))
        for name, value in before.items():
            if os.environ.get(name) != changes[name]:
                continue                # set since by a session fixture (cache_env): it stays
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


@pytest.fixture(scope="session", autouse=True)
def required_tools(request):
    """Every tool the selected tests declare is installed by scripts/setup.sh: a missing one is a
    set-up defect, reported once and loudly, never a silently skipped test. Tests that declare
    none (-m "not cc and not slow") need none."""
    declared = {m.name for item in request.session.items for m in item.iter_markers()}
    missing = [tool for marker, tools in TOOLS_BY_MARKER.items() if marker in declared for tool in tools
               if shutil.which(tool, path=REAL_PATH) is None]
    if "cc" in declared and not Path("/usr/include/cmocka.h").exists():
        missing.append("libcmocka-dev (/usr/include/cmocka.h)")
    assert not missing, f"missing {', '.join(missing)}: run scripts/setup.sh"


@pytest.fixture(scope="session")
def wheel_file(tmp_path_factory) -> Path:
    """The wheel of the source tree, built once a session (helpers.build_wheel)."""
    return build_wheel(tmp_path_factory.mktemp("wheel"))


@pytest.fixture(scope="session")
def lowest_env(tmp_path_factory, wheel_file) -> Path:
    """A clean virtual environment with the oldest dependency versions pyproject allows and the
    wheel installed (helpers.make_lowest_env; about a minute with pip's cache)."""
    return make_lowest_env(tmp_path_factory.mktemp("lowest-env"), wheel_file)
