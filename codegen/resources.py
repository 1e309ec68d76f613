"""Where the files shipped beside the code are: the firmware, the MISRA deviations, the example configs.

In the source tree they are the top-level folders ``firmware/``, ``misra/`` and ``examples/``.
The wheel ships them as the packages ``codegen.data.firmware``, ``codegen.data.misra`` and
``codegen.data.examples`` (pyproject.toml maps each package to its folder, so an editable install
finds the same folders); this module is the one place that looks them up, through
``importlib.resources``. Each function returns a real file-system ``Path``: cmake, cppcheck and
the C compilers read these files by name, so a zipped install is refused (MissingPackageError).
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from .errors import MissingPackageError

EXAMPLES = ("paper", "tuned")   # the example configs: examples/<name>.toml
FIRMWARE_PACKAGE = "codegen.data.firmware"
MISRA_PACKAGE = "codegen.data.misra"
EXAMPLES_PACKAGE = "codegen.data.examples"


def _folder(package: str) -> Path:
    try:
        folder = resources.files(package)
    except ModuleNotFoundError:
        raise MissingPackageError(f"{package} is not installed: this esostc lacks its data folders (reinstall it; "
                                  "from the source tree: bash scripts/setup.sh)") from None
    if not isinstance(folder, Path) or not folder.is_dir():
        raise MissingPackageError(f"{package} is not a folder on disk ({folder}); install esostc unzipped")
    return folder


def firmware_dir() -> Path:
    """The hand-written firmware (``firmware/``: CMakeLists.txt, cmake, include, ports, src)."""
    return _folder(FIRMWARE_PACKAGE)


def misra_dir() -> Path:
    """The MISRA deviations (``misra/``: suppressions.txt, deviations.md)."""
    return _folder(MISRA_PACKAGE)


def examples_dir() -> Path:
    """The example configs (``examples/``)."""
    return _folder(EXAMPLES_PACKAGE)


def example_config(name: str = "paper") -> Path:
    """The example config ``examples/<name>.toml``, ``name`` one of ``EXAMPLES``."""
    if name not in EXAMPLES:
        raise ValueError(f"no example config {name!r} (one of {', '.join(EXAMPLES)})")
    return examples_dir() / f"{name}.toml"
