"""Fixtures of the host tests shared by several modules."""
from __future__ import annotations

import importlib.util

import cffi
import pytest

from host_sim.loop.plant import C_SOURCE, CSRC_DIR, c_cdef


@pytest.fixture(scope="module")
def clib(tmp_path_factory):
    """The C plant alone (pma_plant.c), built with cffi once per test module."""
    tmp = tmp_path_factory.mktemp("pma_plant_cffi")
    ffi = cffi.FFI()
    ffi.cdef(c_cdef())
    name = "_pma_plant_test"
    ffi.set_source(name, '#include "pma_plant.h"', sources=[str(C_SOURCE)], include_dirs=[str(CSRC_DIR)],
                   extra_compile_args=["-std=c99", "-O2", "-ffp-contract=off"], libraries=["m"])
    so = ffi.compile(tmpdir=str(tmp), verbose=False)
    spec = importlib.util.spec_from_file_location(name, so)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
