"""The generator's stages wired together: config -> DiscreteLaw -> number format -> C files.

Each stage lives in its own module; this one only passes the data structures along, and
``render_full`` is the one place they are composed.  Nothing here builds or runs C: a fixed-point
format needs the state ranges visited in closed loop, which the host side computes; it injects
that computation as a ``RangeProvider`` (``host_sim.loop.simulate.closed_loop_state_ranges``),
called only for a format that needs ranges, and gets plain data back
(``formats.base.StateRanges``), so the generator stays pure.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .config import Config
from .ctests import render_tests
from .discretize import DiscreteLaw, discretize
from .emit import CMAKE_LISTS, GeneratedFile, check_output_dir, render_cmake, render_controller, write_output
from .formats import Lowered, number_format_for
from .formats.base import StateRanges

# What the host injects into ``render_full``: (config, kind) -> the closed-loop state ranges of
# that controller; called only when the config's number format needs them.
RangeProvider = Callable[[Config, str], StateRanges]


@dataclass(frozen=True)
class Rendered(Lowered):
    """One controller through every stage: the product of lowering and the files rendered from it.

    A ``Lowered`` with its files, not a wrapper around one: whatever takes the product of lowering
    (the loop module, verify, the report, the emulator comparison, the test file) takes a
    ``Rendered`` as it is.
    """

    files: tuple[GeneratedFile, ...]


def number_format(cfg: Config) -> str:
    """The name of the format ``cfg`` emits (``formats.number_format_for``): float32 | fixed."""
    return number_format_for(cfg).name


def with_target(cfg: Config, target: str | None) -> Config:
    """The config with ``--target`` applied (it overrides ``[target] name``)."""
    if target is None:
        return cfg
    return dataclasses.replace(cfg, target=dataclasses.replace(cfg.target, name=target))


def as_float32(cfg: Config) -> Config:
    """The same law in float32 without a target (the build whose closed loop gives the ranges)."""
    return dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, number_format="float32"),
                               target=dataclasses.replace(cfg.target, name=""))


def render_full(cfg: Config, kind: str = "eso-stc",
                ranges: RangeProvider | StateRanges | None = None) -> Rendered:
    """Discretise (refusing an unstable observer), lower into the config's number format and render
    one controller.

    ``ranges``: the host's ``RangeProvider``, called (once) only when the format needs the
    closed-loop state ranges; or ranges computed already; without them a fixed-point config is
    refused (``UsageError``)."""
    fmt = number_format_for(cfg)
    law = discretize(cfg, kind)
    if callable(ranges):
        state_ranges = ranges(cfg, kind) if fmt.needs_state_ranges else None
    else:
        state_ranges = ranges
    lowered_law, plan = fmt.lower(law, cfg, state_ranges)
    return Rendered(lowered_law, fmt, plan, tuple(render_controller(fmt, lowered_law, plan)))


def render(cfg: Config, kind: str = "eso-stc",
           ranges: RangeProvider | StateRanges | None = None) -> tuple[DiscreteLaw, list[GeneratedFile]]:
    """Discretise and render the controller files (the law and the files of ``render_full``)."""
    r = render_full(cfg, kind, ranges)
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
             ranges: RangeProvider | None = None, force: bool = False) -> list[GeneratedFile]:
    """Write the C of each controller kind into ``out``; nothing is written if any check fails.

    The folder also gets a ``CMakeLists.txt`` (``cmake_lists``): ``add_subdirectory(out)`` and
    ``target_link_libraries(app PRIVATE <prefix>)``.
    ``with_tests`` adds each controller's cmocka test ``<prefix>_test.c`` (codegen.ctests);
    ``ranges`` is the host's ``RangeProvider`` (``render_full``; called for fixed point only, after
    the folder is checked);
    ``force`` replaces an ``out`` that holds files other than esostc's own unedited output.
    """
    check_output_dir(Path(out), force=force, force_flag="--force", names=output_names(cfg, kinds, with_tests))
    files: list[GeneratedFile] = []
    rendered = []
    for kind in kinds:
        r = render_full(cfg, kind, ranges)
        rendered.append(r)
        files += r.files
        if with_tests:
            files.append(render_tests(cfg, r))
    files.append(cmake_lists(rendered, with_tests))
    write_output(files, Path(out), force=force, force_flag="--force")
    return files
