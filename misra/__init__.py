"""Package marker: the wheel ships this folder as codegen.data.misra (found by codegen.resources)."""
