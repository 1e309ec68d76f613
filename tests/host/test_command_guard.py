"""The float32 step's command guard (generated C 0.6.0 and later): the command's binary32 bit pattern is kept when it
is a value of [u_min, u_max], replaced by u_min's otherwise. Checked against numpy's reading of the same
patterns (every edge pattern and 10^6 random ones) for limits of either sign and straddling zero, and the
condition the C prints is compiled and run on the edge patterns."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest
import sympy as sp

from codegen.config import load_config
from codegen.formats.float32.binary32 import literal
from codegen.formats.float32.command_block import float_saturation_lines, pattern_saturation_lines
from codegen.formats.float32.command_guard import bit_pattern, command_guard, pattern_intervals
from host_sim.loop.simulate import rendered_for

from helpers import PAPER

pytestmark = [pytest.mark.cc]     # the printed condition is compiled

LIMITS = [(0.0, 6.0), (0.5, 5.0), (-1.0, 5.0), (-3.0, -1.0), (-2.0, 0.0), (0.0, 1e-30)]


def edge_patterns(lo: float, hi: float) -> np.ndarray:
    """The limits' patterns and their neighbours, both zeros, the infinities, NaNs of both signs, the
    largest and smallest finite values."""
    core = [bit_pattern(lo), bit_pattern(hi), 0x00000000, 0x80000000, 0x7F800000, 0xFF800000, 0x7FC00000,
            0xFFC00000, 0x7F800001, 0xFFFFFFFF, 0x7F7FFFFF, 0xFF7FFFFF, 0x00000001, 0x80000001]
    return np.array(sorted({(c + d) % 2 ** 32 for c in core for d in (-1, 0, 1)}), dtype=np.uint32)


def accepted(patterns: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return np.array([any(a <= p <= b for a, b in pattern_intervals(lo, hi)) for p in patterns.tolist()])


@pytest.mark.parametrize("lo, hi", LIMITS)
def test_the_patterns_kept_are_the_values_within_the_limits(lo, hi):
    rng = np.random.default_rng(7)
    patterns = np.concatenate([edge_patterns(lo, hi), rng.integers(0, 2 ** 32, 10 ** 6, dtype=np.uint32)])
    with np.errstate(invalid="ignore"):
        values = patterns.view(np.float32).astype(np.float64)
    within = (values >= np.float32(lo)) & (values <= np.float32(hi))       # False for a NaN
    keep = np.zeros(patterns.size, dtype=bool)
    for a, b in pattern_intervals(lo, hi):
        keep |= (patterns >= a) & (patterns <= b)
    negative_zero = patterns == 0x80000000
    # every kept pattern is a value within the limits; every value within is kept, but -0 where 0 is the
    # lower limit (the saturation returns +0 there, and the guard's u_min is +0: the same value)
    assert not (keep & ~within).any()
    missed = within & ~keep
    assert np.array_equal(missed, negative_zero & (lo == 0.0))
    assert keep.any() and (~keep).any()


@pytest.mark.parametrize("lo, hi", LIMITS)
def test_the_printed_condition_is_the_intervals(lo, hi, tmp_path):
    """The C condition command_guard prints, compiled with the project's strict flags, rejects exactly the
    patterns outside the intervals."""
    guard = command_guard(lo, hi, "u")
    patterns = edge_patterns(lo, hi)
    cond = guard["outside"].replace(f"{guard['word']}.bits", "bits")
    src = tmp_path / "guard.c"
    src.write_text("#include <stdint.h>\n#include <stdio.h>\n"
                   "static const uint32_t patterns[] = {" + ", ".join(f"{int(p)}U" for p in patterns) + "};\n"
                   "int main(void)\n{\n"
                   "    for (unsigned int i = 0U; i < (unsigned int)(sizeof patterns / sizeof patterns[0]); ++i) {\n"
                   "        const uint32_t bits = patterns[i];\n"
                   f"        (void)printf(\"%d\\n\", ({cond}) ? 1 : 0);\n"
                   "    }\n    return 0;\n}\n", encoding="utf-8")
    exe = tmp_path / "guard"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wsign-conversion",
                    "-Werror", str(src), "-o", str(exe)], check=True)
    rejected = [ln == "1" for ln in subprocess.run([str(exe)], capture_output=True, text=True,
                                                   check=True).stdout.split()]
    assert rejected == (~accepted(patterns, lo, hi)).tolist()
    assert guard["fallback"] == f"0x{bit_pattern(lo):08X}U"


def test_each_float32_step_decides_its_command_on_the_pattern():
    """The ESO-STC and the STC saturate on the pattern (limits >= 0); the PID keeps its float saturation and
    ends with the guard."""
    cfg = load_config(PAPER)
    for kind in ("eso-stc", "stc", "pid"):
        src = next(f.text for f in rendered_for(cfg, kind).files if f.name.endswith(".c"))
        body = src[src.index("_step("):]
        if kind == "pid":
            assert "} u_word = { u };" in body and "if (u_word.bits > 0x40C00000U) {" in body
            assert body.rstrip().endswith("return u_word.value;\n}")
        else:
            assert "} u_word = { u_eq_ck };" in body and "if (u_word.bits <= 0x40C00000U) {" in body
            assert "const float u = u_word.value;" in body and body.rstrip().endswith("return u;\n}")


SAT_VALUES = ["0.0f", "-0.0f", "1e-30f", "3.0f", "5.999999f", "6.0f", "6.000001f", "1e30f", "-1e-30f", "-2.5f",
              "-1e30f", "nanf(\"\")", "-nanf(\"\")", "0.5f", "0.4999999f", "0.5000001f", "4.9999995f", "5.0f"]


@pytest.mark.parametrize("lo, hi", [(0.0, 6.0), (0.5, 5.0)])
def test_the_pattern_saturation_decides_as_the_float_one(lo, hi, tmp_path):
    """The sliding-mode block's two saturations, as printed, compiled side by side and run on every edge of
    u_eq (zeros of both signs, the limits and their neighbours, NaNs, large values) with the increments a
    step can hold (dvh, dvl each 0 or +/- T k2, nf 0 or NaN where u_eq is NaN): the same command and the
    same increment, bit for bit (a NaN increment as a NaN)."""
    pat = {"lo": sp.Float(lo), "hi": sp.Float(hi), "poison": True}
    lo_c, hi_c = literal(lo), literal(hi)
    new = pattern_saturation_lines(pat, "u", "uc", lo_c)
    old = float_saturation_lines("u", "uc", lo_c, hi_c, "((dvh + dvl) + nf)")

    def fn(name, lines):
        return "\n".join([f"static void {name}(float uc, float dvh, float dvl, float nf, float *uo, float *dvo)",
                          "{", *("    " + ln for ln in lines), "    *uo = u;", "    *dvo = dvg;", "}"])
    src = tmp_path / "sat.c"
    src.write_text("\n".join([
        "#include <math.h>", "#include <stdint.h>", "#include <stdio.h>", "#include <string.h>",
        fn("sat_pattern", new), fn("sat_float", old),
        "static uint32_t bits(float f) { uint32_t b = 0U; (void)memcpy(&b, &f, sizeof b); return b; }",
        "int main(void)", "{",
        f"    const float us[] = {{{', '.join(SAT_VALUES)}}};",
        "    const float incs[] = {0.0f, 0.0019282869f, -0.0019282869f};",
        "    int bad = 0;",
        "    for (unsigned int i = 0U; i < sizeof us / sizeof us[0]; ++i) {",
        "        for (unsigned int j = 0U; j < 3U; ++j) {",
        "            for (unsigned int k = 0U; k < 3U; ++k) {",
        "                const float nf = isnan(us[i]) ? us[i] : 0.0f;",
        "                float u1 = 0.0f, d1 = 0.0f, u2 = 0.0f, d2 = 0.0f;",
        "                const float dvh = (j == 2U) ? 0.0f : incs[j], dvl = (k == 1U) ? 0.0f : incs[k];",
        "                sat_pattern(us[i], dvh, dvl, nf, &u1, &d1);",
        "                sat_float(us[i], dvh, dvl, nf, &u2, &d2);",
        "                if (bits(u1) != bits(u2) || (bits(d1) != bits(d2) && !(isnan(d1) && isnan(d2)))) {",
        "                    (void)printf(\"%u %u %u: u %08x %08x dvg %08x %08x\\n\", i, j, k, (unsigned)bits(u1),",
        "                                 (unsigned)bits(u2), (unsigned)bits(d1), (unsigned)bits(d2));",
        "                    bad = 1;",
        "                }", "            }", "        }", "    }",
        "    (void)printf(\"checked\\n\");", "    return bad;", "}", ""]), encoding="utf-8")
    exe = tmp_path / "sat"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", str(src), "-o", str(exe), "-lm"],
                   check=True)
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.strip() == "checked", run.stdout
