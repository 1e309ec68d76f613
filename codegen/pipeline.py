"""The stages wired together: config -> DiscreteLaw -> C files -> host build -> verification.

Each stage lives in its own module; this one only passes the data structure along.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

from .config import Config
from .discretize import DiscreteLaw, discretize
from .emit import GeneratedFile, check_output_dir, render_controller, write_output


def render(cfg: Config, kind: str = "eso-stc") -> tuple[DiscreteLaw, list[GeneratedFile]]:
    """Discretise (refusing an unstable observer) and render the controller files."""
    law = discretize(cfg, kind)
    return law, list(render_controller(law))


def generate(cfg: Config, out: Path, kinds: tuple[str, ...] = ("eso-stc",)) -> list[GeneratedFile]:
    """Write the C of each controller kind into ``out``; nothing is written if any check fails."""
    check_output_dir(Path(out))
    files = [f for kind in kinds for f in render(cfg, kind)[1]]
    write_output(files, Path(out))
    return files


def verify(cfg: Config, keep: Path | None = None, kind: str = "eso-stc"):
    """Generate into a temporary folder, build exactly those files, verify; returns (result, law)."""
    from host_sim.build import build_closed_loop
    from host_sim.verify import verify as run_verify

    if keep is not None:
        check_output_dir(keep)
    law, files = render(cfg, kind)
    with tempfile.TemporaryDirectory(prefix="esostc-verify-") as tmp:
        write_output(files, Path(tmp) / "c")
        module = build_closed_loop(Path(tmp) / "c", law.prefix)
    result = run_verify(law, cfg, module)
    if keep is not None:
        write_output(files, keep)
    return result, law
