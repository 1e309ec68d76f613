"""The stages wired together: config -> DiscreteLaw -> number format -> C files -> host build -> verification.

Each stage lives in its own module; this one only passes the data structures along.
"""
from __future__ import annotations

import dataclasses
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .config import Config
from .discretize import DiscreteLaw, discretize
from .emit import GeneratedFile, check_output_dir, render_controller, render_fixed, write_output
from .targets import resolve_number_format

# Loads the fixed-point range simulation covers besides the configured one (the paper's, kg).
RANGE_LOADS = (0.0, 1.5, 2.5)


@dataclass(frozen=True)
class Rendered:
    """One controller through the number-format stage: what verify and the targets need."""

    law: DiscreteLaw          # the law the reference evaluates (with the fixed-point limits, if any)
    number_format: str        # float32 | fixed
    plan: object | None       # formats.fixed.FixedPlan for fixed point
    files: tuple[GeneratedFile, ...]


def number_format(cfg: Config) -> str:
    return resolve_number_format(cfg.controller.number_format, cfg.target.name or None)


def with_target(cfg: Config, target: str | None) -> Config:
    """The config with ``--target`` applied (it overrides ``[target] name``)."""
    if target is None:
        return cfg
    return dataclasses.replace(cfg, target=dataclasses.replace(cfg.target, name=target))


def render_full(cfg: Config, kind: str = "eso-stc") -> Rendered:
    law = discretize(cfg, kind)
    fmt = number_format(cfg)
    if fmt == "float32":
        return Rendered(law, fmt, None, tuple(render_controller(law)))
    from .formats import fixed
    simulated = simulated_state_ranges(cfg, kind)
    plan = fixed.build_plan(law, fixed.state_ranges_from(law, simulated, cfg.ranges.y))
    fixed.check_feasible(plan, cfg.ranges.max_command_error)
    return Rendered(plan.law, fmt, plan, tuple(render_fixed(plan)))


def render(cfg: Config, kind: str = "eso-stc") -> tuple[DiscreteLaw, list[GeneratedFile]]:
    """Discretise (refusing an unstable observer) and render the controller files."""
    r = render_full(cfg, kind)
    return r.law, list(r.files)


def simulated_state_ranges(cfg: Config, kind: str) -> dict:
    """State ranges visited by the float32 build of the same law in closed loop on the plant."""
    from host_sim.simulate import LoopModule, with_load

    float_cfg = dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, number_format="float32"),
                                    target=dataclasses.replace(cfg.target, name=""))
    lm = LoopModule.build(float_cfg, kind)
    ranges: dict = {}
    for load in sorted({cfg.plant.load, *RANGE_LOADS}):
        run = lm.run_c(with_load(float_cfg, load), cfg.verify.duration)
        for name, values in run.states.items():
            lo, hi = float(values.min()), float(values.max())
            old = ranges.get(name, (lo, hi))
            ranges[name] = (min(old[0], lo), max(old[1], hi))
    return ranges


def generate(cfg: Config, out: Path, kinds: tuple[str, ...] = ("eso-stc",),
             with_tests: bool = False) -> list[GeneratedFile]:
    """Write the C of each controller kind into ``out``; nothing is written if any check fails.

    ``with_tests`` adds each controller's cmocka test ``<prefix>_test.c`` (codegen.ctests).
    """
    check_output_dir(Path(out))
    files = []
    for kind in kinds:
        r = render_full(cfg, kind)
        files += r.files
        if with_tests:
            from .ctests import render_tests
            files.append(render_tests(cfg, r))
    write_output(files, Path(out))
    return files


def verify(cfg: Config, keep: Path | None = None, kind: str = "eso-stc"):
    """Generate into a temporary folder, build exactly those files, verify; returns (result, law)."""
    from host_sim.build import build_closed_loop
    from host_sim.verify import verify as run_verify

    if keep is not None:
        check_output_dir(keep)
    r = render_full(cfg, kind)
    with tempfile.TemporaryDirectory(prefix="esostc-verify-") as tmp:
        write_output(list(r.files), Path(tmp) / "c")
        module = build_closed_loop(Path(tmp) / "c", r.law.prefix, fixed=r.plan is not None)
    result = run_verify(r, cfg, module)
    if keep is not None:
        write_output(list(r.files), keep)
    return result, r.law
