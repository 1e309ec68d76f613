"""The declarations a hand-written host C header hands to cffi: the text between its
``/* CDEF-BEGIN */`` and ``/* CDEF-END */`` markers (plain declarations, no preprocessor lines).

Pure standard library, unlike ``host_module`` (cffi): the plant model reads its header's
declarations without loading the compiler side.
"""
from __future__ import annotations

from pathlib import Path

BEGIN = "/* CDEF-BEGIN */"
END = "/* CDEF-END */"


def marked_cdef(header: Path) -> str:
    """The declarations of ``header`` between its CDEF markers, for ``FFI.cdef()``."""
    text = Path(header).read_text(encoding="utf-8")
    return text[text.index(BEGIN) + len(BEGIN):text.index(END)]
