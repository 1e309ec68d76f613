"""Fixtures, hooks and command-line options of the test suite (shared helper functions: tests/helpers.py)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from helpers import build_wheel, have, make_lowest_env

REQUIRED_TOOLS = ("gcc", "cmake", "ctest", "arm-none-eabi-gcc", "riscv64-unknown-elf-gcc", "qemu-system-arm",
                  "cppcheck")


def pytest_addoption(parser):
    parser.addoption("--update-goldens", action="store_true", default=False,
                     help="rewrite tests/golden from the current generator instead of comparing "
                          "(tests/test_golden.py; scripts/update_goldens.sh)")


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


@pytest.fixture(scope="session", autouse=True)
def required_tools():
    """Everything the suite needs is installed by scripts/setup.sh: a missing tool is a set-up
    defect, reported once and loudly, never a silently skipped test."""
    missing = [t for t in REQUIRED_TOOLS if not have(t)]
    if not Path("/usr/include/cmocka.h").exists():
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
