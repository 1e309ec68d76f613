"""C++ callers (issue 14 item 2): every generated header and every firmware header has extern "C"
guards, so a C++17 translation unit links against the C objects of the generated controller and of
the firmware's controller adapter, in both number formats."""
from __future__ import annotations

import glob
import re
import subprocess

import pytest

from codegen.config import load_config
from codegen.firmware import render_controller_api
from codegen.pipeline import with_target
from host_sim.loop.simulate import rendered_for

from helpers import PAPER, ROOT, STRICT

pytestmark = [pytest.mark.cc]   # gcc and g++ callers
FW = ROOT / "firmware"
CXXFLAGS = ["-std=c++17", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]

MAIN = r"""
#include <cstdio>
#include "esostc.h"
#include "controller.h"   // the firmware's adapter (controller_api.h maps it to esostc_*)
#include "control_task.h"
#include "fw_float.h"
#include "hal.h"
#include "sensor.h"
#include "trajectory.h"
#include "valve.h"

int main()
{
    // the generated API called directly from C++
    esostc_state_t st;
    #if CONTROLLER_FIXED_POINT
    esostc_init(&st, 15 << 20, 0);
    const long long u_raw = esostc_step(&st, 15 << 20, 15 << 20, 0, 0);
    std::printf("direct raw %lld\n", u_raw);
    #else
    esostc_init(&st, 0.015f, 1.0f);
    const float u = esostc_step(&st, 0.015f, 0.015f, 0.0f, 0.0f);
    std::printf("direct %.6f finite %d\n", static_cast<double>(u), esostc_state_is_finite(&st) ? 1 : 0);
    #endif
    // and through the firmware's C adapter
    controller_state_t cst;
    controller_init(&cst, 0.015f, 1.0f);
    controller_output_t out = controller_step(&cst, 0.015f, 0.015f, 0.0f, 0.0f);
    for (int k = 0; k < 99; ++k) {
        out = controller_step(&cst, 0.015f, 0.015f, 0.0f, 0.0f);
    }
    std::printf("adapter %.6f ok %d finite %d\n", static_cast<double>(out.u), out.ok ? 1 : 0,
                fw_float_is_finite(out.u) ? 1 : 0);
    return (out.ok && out.u >= 0.0f && out.u <= 6.0f) ? 0 : 1;
}
"""


def test_every_header_has_extern_c_guards():
    headers = sorted(glob.glob(str(FW / "include" / "*.h"))) + [str(ROOT / "templates" / n) for n in
                                                               ("controller.h.j2", "controller_fixed.h.j2",
                                                                "controller_api.h.j2")]
    for h in headers:
        text = open(h, encoding="utf-8").read()
        assert re.search(r'#ifdef __cplusplus\nextern "C" \{\n#endif\n', text), h
        assert re.search(r"#ifdef __cplusplus\n\}\n#endif\n\n#endif", text), h


@pytest.mark.parametrize("target", [None, "cortex-m0plus"], ids=["float32", "fixed"])
@pytest.mark.slow
def test_cpp17_caller_links_against_the_c(tmp_path, cache_env, target):
    cfg = with_target(load_config(PAPER), target)
    r = rendered_for(cfg, "eso-stc")
    assert r.number_format == ("fixed" if target else "float32")
    gen = tmp_path / "gen"
    gen.mkdir()
    for f in [*r.files, render_controller_api(r)]:
        (gen / f.name).write_text(f.text, encoding="utf-8")
    inc = [f"-I{gen}", f"-I{FW / 'include'}"]
    objs = []
    for src in (gen / "esostc.c", FW / "src" / "controller.c", FW / "src" / "fw_float.c"):
        obj = tmp_path / (src.stem + ".o")
        proc = subprocess.run(["gcc", *STRICT, *inc, "-c", str(src), "-o", str(obj)], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        objs.append(str(obj))
    main = tmp_path / "main.cpp"
    main.write_text(MAIN, encoding="utf-8")
    exe = tmp_path / "main"
    proc = subprocess.run(["g++", *CXXFLAGS, *inc, str(main), *objs, "-lm", "-o", str(exe)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    m = re.search(r"adapter ([-0-9.]+) ok 1 finite 1", run.stdout)
    assert m, run.stdout
    assert abs(float(m.group(1)) - 1.0) < 0.2   # bumpless start: about the held pressure
