"""What the host side reads from an ELF file (object or linked image), by pyelftools.

* ``read_image``: the loadable segments and the function/object symbols of a linked image
  (the emulator loads the one and calls the other);
* ``section_sizes``: every allocated section's size, as ``size -A`` lists them;
* ``sizes``: the ``text``/``data``/``bss`` totals of GNU ``size`` in its default (Berkeley)
  format, computed from the section headers the way binutils does (``berkeley_or_gnu_sum``
  in ``binutils/size.c``): of the sections that occupy memory (``SHF_ALLOC``), executable or
  read-only ones count as text (``.text``, ``.rodata``, ``.ARM.exidx``, the vector table, even
  a read-only ``NOBITS`` one), writable ones with contents as data (``PROGBITS``,
  ``INIT_ARRAY``...), writable ``NOBITS`` ones as bss (``.bss``, a reserved stack).
  tests/host/test_elf.py checks the figures against ``arm-none-eabi-size`` and
  ``riscv64-unknown-elf-size`` for objects and for the firmware image.

Errors are ``BuildError`` (the file is missing or is no ELF file).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from elftools.common.exceptions import ELFError
from elftools.elf.constants import SH_FLAGS
from elftools.elf.elffile import ELFFile
from elftools.elf.sections import SymbolTableSection

from codegen.errors import BuildError


@dataclass(frozen=True)
class ElfImage:
    """A linked image's loadable segments and function/object symbols."""

    machine: str                                 # e_machine, e.g. "EM_ARM", "EM_RISCV"
    entry: int
    segments: list[tuple[int, bytes, int]]       # PT_LOAD: (vaddr, file bytes, memsz), memsz > 0
    symbols: dict[str, tuple[int, int]]          # STT_FUNC/STT_OBJECT name -> (value, size)


def _open(path: Path):
    try:
        return open(path, "rb")
    except OSError as exc:
        raise BuildError(f"{path}: {exc.strerror}") from None


def _elf(fh, path: Path) -> ELFFile:
    try:
        return ELFFile(fh)
    except ELFError as exc:
        raise BuildError(f"{path}: not an ELF file ({exc})") from None


def read_image(path: Path) -> ElfImage:
    """Segments and symbols of the linked ELF at ``path``."""
    path = Path(path)
    with _open(path) as fh:
        elf = _elf(fh, path)
        segments = [(seg["p_vaddr"], seg.data(), seg["p_memsz"]) for seg in elf.iter_segments()
                    if seg["p_type"] == "PT_LOAD" and seg["p_memsz"]]
        symbols = {}
        for sec in elf.iter_sections():
            if not isinstance(sec, SymbolTableSection) or sec["sh_type"] != "SHT_SYMTAB":
                continue
            for sym in sec.iter_symbols():
                if sym.name and sym["st_info"]["type"] in ("STT_FUNC", "STT_OBJECT"):
                    symbols[sym.name] = (sym["st_value"], sym["st_size"])
        return ElfImage(elf.header["e_machine"], elf.header["e_entry"], segments, symbols)


@dataclass(frozen=True)
class Section:
    name: str
    size: int
    address: int
    kind: str       # "text", "data" or "bss": the Berkeley total the section counts in


def _kind(flags: int, sh_type: str) -> str:
    if flags & SH_FLAGS.SHF_EXECINSTR or not flags & SH_FLAGS.SHF_WRITE:
        return "text"
    return "bss" if sh_type == "SHT_NOBITS" else "data"


def sections(path: Path) -> list[Section]:
    """The allocated sections (``SHF_ALLOC``) of an object or image, in file order."""
    path = Path(path)
    with _open(path) as fh:
        elf = _elf(fh, path)
        return [Section(sec.name, sec["sh_size"], sec["sh_addr"], _kind(sec["sh_flags"], sec["sh_type"]))
                for sec in elf.iter_sections() if sec["sh_flags"] & SH_FLAGS.SHF_ALLOC]


def section_sizes(path: Path) -> dict[str, int]:
    """Size of each allocated section by name (``size -A``; equal names are summed)."""
    out: dict[str, int] = {}
    for s in sections(path):
        out[s.name] = out.get(s.name, 0) + s.size
    return out


def sizes(path: Path) -> dict[str, int]:
    """``text``/``data``/``bss`` bytes as GNU ``size`` (Berkeley format) prints them."""
    out = {"text": 0, "data": 0, "bss": 0}
    for s in sections(path):
        out[s.kind] += s.size
    return out
