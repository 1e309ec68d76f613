"""Package marker: the wheel ships this folder as codegen.data.firmware (found by codegen.resources)."""
