"""The generator's stages wired together: config -> DiscreteLaw -> number format -> C files.

Each stage lives in its own module; this one only passes the data structures along. Nothing
here builds or runs C: a fixed-point format needs the state ranges visited in closed loop, which
the host side (``host_sim.simulate.closed_loop_state_ranges``) computes and hands in as plain
data (``formats.base.StateRanges``), so the generator stays pure.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from .config import Config
from .ctests import render_tests
from .discretize import DiscreteLaw, discretize
from .emit import CMAKE_LISTS, GeneratedFile, check_output_dir, render_cmake, render_controller, write_output
from .formats import NumberFormat, number_format_for
from .formats.base import StateRanges
from .formats.fixed.ops import FixedPlan
from .targets import resolve_number_format

# Loads the fixed-point range simulation covers besides the configured one (the paper's, kg).
RANGE_LOADS = (0.0, 1.5, 2.5)


@dataclass(frozen=True)
class Rendered:
    """One controller through the number-format stage: what verify and the targets need."""

    law: DiscreteLaw          # the law the reference evaluates (with the fixed-point limits, if any)
    fmt: NumberFormat         # the number format (formats.FORMATS)
    plan: FixedPlan | None    # the format's lowering of the law (the fixed-point plan; None for float32)
    files: tuple[GeneratedFile, ...]

    @property
    def number_format(self) -> str:
        """The format's name: float32 | fixed."""
        return self.fmt.name


def number_format(cfg: Config) -> str:
    return resolve_number_format(cfg.controller.number_format, cfg.target.name or None)


def needs_state_ranges(cfg: Config) -> bool:
    """Whether rendering ``cfg`` needs the closed-loop ``StateRanges`` (fixed point does)."""
    return number_format_for(cfg).needs_state_ranges


def with_target(cfg: Config, target: str | None) -> Config:
    """The config with ``--target`` applied (it overrides ``[target] name``)."""
    if target is None:
        return cfg
    return dataclasses.replace(cfg, target=dataclasses.replace(cfg.target, name=target))


def as_float32(cfg: Config) -> Config:
    """The same law in float32 without a target (the build whose closed loop gives the ranges)."""
    return dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, number_format="float32"),
                               target=dataclasses.replace(cfg.target, name=""))


def render_full(cfg: Config, kind: str = "eso-stc", state_ranges: StateRanges | None = None) -> Rendered:
    """Discretise (refusing an unstable observer) and render one controller in its number format."""
    fmt = number_format_for(cfg)
    law, plan = fmt.lower(discretize(cfg, kind), cfg, state_ranges)
    return Rendered(law, fmt, plan, tuple(render_controller(fmt, law, plan)))


def render(cfg: Config, kind: str = "eso-stc",
           state_ranges: StateRanges | None = None) -> tuple[DiscreteLaw, list[GeneratedFile]]:
    """Discretise and render the controller files (the law and the files of ``render_full``)."""
    r = render_full(cfg, kind, state_ranges)
    return r.law, list(r.files)


def cmake_lists(rendered: list[Rendered], with_tests: bool = False) -> GeneratedFile:
    """The folder's ``CMakeLists.txt``: one static library per controller of ``rendered``, named
    after its prefix (``emit.render_cmake``), and with ``with_tests`` each one's cmocka test."""
    laws = [r.law for r in rendered]
    return render_cmake(laws, rendered[0].number_format, {law.prefix for law in laws} if with_tests else set())


def controller_prefix(cfg: Config, kind: str) -> str:
    """The prefix the files of ``kind`` are named after (``<prefix>.h``, ``<prefix>.c``): the same as
    ``discretize(cfg, kind).prefix``, known without discretising."""
    prefixes: dict[str, str] = {"eso-stc": cfg.controller.prefix, "stc": cfg.stc.prefix, "pid": cfg.pid.prefix}
    return prefixes[kind]


def output_names(cfg: Config, kinds: tuple[str, ...] = ("eso-stc",), with_tests: bool = False) -> tuple[str, ...]:
    """The files ``generate`` writes into its folder, known from the config before any rendering
    (``check_output_dir`` refuses one in the place of a file of the user's before the work)."""
    names = []
    for kind in kinds:
        prefix = controller_prefix(cfg, kind)
        names += [f"{prefix}.h", f"{prefix}.c"] + ([f"{prefix}_test.c"] if with_tests else [])
    return (*names, CMAKE_LISTS)


def generate(cfg: Config, out: Path, kinds: tuple[str, ...] = ("eso-stc",), with_tests: bool = False,
             state_ranges: dict[str, StateRanges] | None = None, force: bool = False) -> list[GeneratedFile]:
    """Write the C of each controller kind into ``out``; nothing is written if any check fails.

    The folder also gets a ``CMakeLists.txt`` (``cmake_lists``): ``add_subdirectory(out)`` and
    ``target_link_libraries(app PRIVATE <prefix>)``.
    ``with_tests`` adds each controller's cmocka test ``<prefix>_test.c`` (codegen.ctests);
    ``state_ranges`` maps a kind to its closed-loop ranges (needed for fixed point only);
    ``force`` replaces an ``out`` that holds files other than esostc's own unedited output.
    """
    check_output_dir(Path(out), force=force, force_flag="--force", names=output_names(cfg, kinds, with_tests))
    files: list[GeneratedFile] = []
    rendered = []
    for kind in kinds:
        r = render_full(cfg, kind, (state_ranges or {}).get(kind))
        rendered.append(r)
        files += r.files
        if with_tests:
            files.append(render_tests(cfg, r))
    files.append(cmake_lists(rendered, with_tests))
    write_output(files, Path(out), force=force, force_flag="--force")
    return files
