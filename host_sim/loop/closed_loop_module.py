"""The closed loop as one cffi module: the generated controller, exactly as emitted, built with the C
plant (``csrc/pma_plant.c``) and the C closed loop (``csrc/closed_loop.c``)."""
from __future__ import annotations

from pathlib import Path
from types import ModuleType

from host_sim.toolchain.cdef import marked_cdef
from host_sim.toolchain.host_module import build_module, cdef_from_header, generated_pair

from .plant import CSRC_DIR, c_cdef


def build_closed_loop(c_dir: Path, prefix: str, fixed: bool = False, tunable: bool = False) -> ModuleType:
    """Build the generated controller together with the C plant and the C closed loop.

    The module exposes the controller API too, so one build serves per-step calls from
    Python and whole runs in C. ``tunable``: the files of ``c_dir`` are a tuning build, whose
    coefficients the runs set (``closed_loop.h``, CTRL_TUNABLE).
    """
    c_dir = Path(c_dir)
    header, source = generated_pair(c_dir, prefix)
    cdef = "\n".join([cdef_from_header(header.read_text(encoding="utf-8")), c_cdef(),
                      marked_cdef(CSRC_DIR / "closed_loop.h")])
    flags = [f'-DCTRL_HEADER="{prefix}.h"', f"-DCTRL_PREFIX={prefix}", f"-DCTRL_PREFIX_UPPER={prefix.upper()}"]
    if fixed:
        flags.append("-DCTRL_FIXED")
    if tunable:
        flags.append("-DCTRL_TUNABLE")
    return build_module(f"loop_{prefix}", cdef,
                        [source, CSRC_DIR / "pma_plant.c", CSRC_DIR / "closed_loop.c"], [c_dir, CSRC_DIR],
                        f'#include "{prefix}.h"\n#include "closed_loop.h"\n', extra_cflags=flags)
