"""The number-format interface (codegen.formats): one object per format, asked instead of names."""
from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from codegen.config import KINDS, load_config
from codegen.errors import UsageError
from codegen.formats import FIXED, FLOAT32, FORMATS, NumberFormat, number_format_for
from codegen.pipeline import render_full, with_target
from host_sim.loop.simulate import rendered_for

from helpers import PAPER

pytestmark = [pytest.mark.cc]   # the fixed-point format is scaled from a closed-loop run

# What each config name means, known without the registry: the C type of the controller's state
# in the generated header (float32 keeps float states; fixed point keeps Q-format int32 states).
STATE_C_TYPE = {"float32": "float", "fixed": "int32_t"}


@pytest.mark.parametrize("name", sorted(STATE_C_TYPE))
def test_registry_holds_each_format_once_by_its_config_name(name):
    paper = load_config(PAPER)
    cfg = dataclasses.replace(paper, controller=dataclasses.replace(paper.controller, number_format=name))
    fmt = number_format_for(cfg)
    assert isinstance(fmt, NumberFormat)
    assert set(FORMATS) == set(STATE_C_TYPE) and [n for n, f in FORMATS.items() if f is fmt] == [name]
    header = next(f.text for f in rendered_for(cfg).files if f.name.endswith(".h"))
    struct = re.search(r"typedef struct\s*\{(.*?)\}\s*\w+_state_t;", header, re.S)
    assert struct, "no state struct in the header"
    member_types = {line.split()[0] for line in struct.group(1).splitlines() if re.match(r"\s*\w", line)}
    assert member_types == {STATE_C_TYPE[name]}


@pytest.mark.parametrize("target, expected", [(None, FLOAT32), ("cortex-m4f", FLOAT32), ("cortex-m0plus", FIXED),
                                              ("rv32imac", FIXED)])
def test_number_format_for_resolves_auto_against_the_target(target, expected):
    cfg = with_target(load_config(PAPER), target)
    assert number_format_for(cfg) is expected
    # the flag says what the lowering does: fixed point refuses to render without the closed-loop ranges
    try:
        render_full(cfg)
        refused = False
    except UsageError:
        refused = True
    assert refused == (expected is FIXED) == expected.needs_state_ranges


@pytest.fixture(scope="module")
def fixed_rendered(cache_env):
    cfg = with_target(load_config(PAPER), "cortex-m0plus")
    return {kind: rendered_for(cfg, kind) for kind in KINDS}


@pytest.mark.parametrize("kind", KINDS)
def test_fixed_helpers_are_exactly_those_the_printed_c_calls(fixed_rendered, kind):
    """The helpers are chosen from the plan's operations; here the printed C is searched instead."""
    r = fixed_rendered[kind]
    pr = r.fmt.printer(r.law, r.plan)
    text = "\n".join(pr.rhs(op) for op in r.plan.ops + r.plan.init_ops)
    called = {h for h in ("out", "offset", "mul_sign", "sgn", "sqrt") if re.search(rf"_q_{h}\(", text)}
    assert pr.helpers() == called
    source = next(f.text for f in r.files if f.name.endswith(".c"))
    for h in ("out", "offset", "mul_sign", "sgn", "sqrt"):
        defined = re.search(rf"^static \w+ {r.law.prefix}_q_{h}\(", source, re.M) is not None
        assert defined == (h in called), h


def test_fixed_values_cross_the_c_interface_as_saturated_raw_integers(fixed_rendered):
    r = fixed_rendered["eso-stc"]
    f = r.plan.frac["y"]
    assert FIXED.to_c(r.plan, "y", 0.1) == int(np.rint(0.1 * 2.0 ** f))
    assert FIXED.to_c(r.plan, "y", 1e30) == 2 ** 31 - 1 and FIXED.to_c(r.plan, "y", -1e30) == -(2 ** 31 - 1)
    assert FIXED.from_c(r.plan, "y", FIXED.to_c(r.plan, "y", 0.1)) == pytest.approx(0.1, abs=2.0 ** -f)
    assert FLOAT32.to_c(None, "y", 0.1) == 0.1 and FLOAT32.from_c(None, "y", 0.25) == 0.25
    assert r.number_format == "fixed" and r.fmt is FIXED
