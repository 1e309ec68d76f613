"""Package marker: the wheel ships this folder as codegen.data.examples (found by codegen.resources)."""
