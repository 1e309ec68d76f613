"""The folders shipped beside the code, as packages of the wheel (pyproject.toml maps them):
``codegen.data.firmware`` is the top-level ``firmware/``, ``codegen.data.misra`` is ``misra/``,
``codegen.data.examples`` is ``examples/``. Nothing lives here in the source tree; find the
folders with ``codegen.resources``."""
