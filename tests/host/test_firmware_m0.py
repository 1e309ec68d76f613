"""`esostc firmware --target cortex-m0plus`: the STM32G071 (Cortex-M0+) image with the fixed-point
controller, and the float <-> raw conversions of the firmware's controller adapter."""
from __future__ import annotations

import contextlib
import io
import json
import re
import struct
import subprocess

import numpy as np
import pytest

from codegen import boards, resources
from codegen.config import load_config
from codegen.firmware import render_controller_api
from codegen.formats.fixed import RAW_MAX
from codegen.pipeline import with_target
from esostc.cli import main
from host_sim.firmware import image as firmware_build
from host_sim.firmware.host_loop import FirmwareSim, fault_flags, safe_within_one_period, settle_start
from host_sim.loop.simulate import rendered_for
from host_sim.toolchain.host_module import build_module

from helpers import PAPER

pytestmark = [pytest.mark.cc, pytest.mark.arm, pytest.mark.cmake, pytest.mark.qemu]

needs_arm = pytest.mark.usefixtures("required_tools")  # scripts/setup.sh installs the toolchain

FLASH, RAM = 128 * 1024, 36 * 1024


@pytest.fixture(scope="module")
def m0_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("fw_m0") / "out"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["firmware", "--config", str(PAPER), "--target", "cortex-m0plus", "--out", str(out)])
    return rc, buf.getvalue(), out


def _objdump(elf) -> str:
    return subprocess.run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(elf)],
                          capture_output=True, text=True, check=True).stdout


def _functions(dis: str) -> dict[str, list[str]]:
    funcs, cur = {}, None
    for line in dis.splitlines():
        m = firmware_build._FUNC_RE.match(line)
        if m:
            cur = m.group(2)
            funcs[cur] = []
        elif cur is not None and line.strip():
            funcs[cur].append(line)
    return funcs


@needs_arm
@pytest.mark.slow
def test_m0_image_builds_warning_free_and_prints_figures(m0_out):
    rc, text, out = m0_out
    assert rc == 0, text
    assert "STM32G071" in text
    m = re.search(r"^flash (\d+) B of 131072", text, re.M)
    assert m and 0 < int(m.group(1)) < FLASH // 2
    assert re.search(r"^RAM\s+\d+ B of 36864", text, re.M)
    m = re.search(r"worst-case stack of TIM3_IRQHandler: (\d+) B = (\d+) B call chain \+ 36 B exception frame "
                  r"\(no FPU context", text)
    assert m and int(m.group(2)) > 0 and int(m.group(1)) == int(m.group(2)) + 36
    # the deepest chain runs through the controller adapter (the fixed-point step itself or, its frame
    # being small, the adapter's float conversion)
    for fn in ("control_task_step", "controller_step"):
        assert fn in text
    assert "warnings: 0" in text
    for name in ("esostc.h", "esostc.c", "board_config.h", "esostc_fw.elf", "esostc_fw.bin", "esostc_fw.hex",
                 "esostc_fw.map", "stack_usage.txt", "firmware.json"):
        assert (out / name).is_file(), name
    man = json.loads((out / "firmware.json").read_text())
    assert man["target"] == "cortex-m0plus"
    assert man["stack"]["total"] < man["size"]["stack_reserve"]
    assert man["stack"]["unresolved_indirect"] == [] and man["stack"]["recursion"] == []
    # the controller was regenerated in the fixed-point format of the target
    header = (out / "esostc.h").read_text()
    assert "number format: fixed" in header and "#define ESOSTC_U_FRAC_BITS" in header
    assert "float" not in (out / "esostc.c").read_text().split("*/", 1)[1]
    board = (out / "board_config.h").read_text()
    assert "#define BOARD_CORE_CLOCK_HZ         (64000000U)" in board
    assert "#define BOARD_CYCLE_BUDGET          (51200U)" in board   # 80 % of 1 ms at 64 MHz


@needs_arm
def test_m0_build_uses_the_profile_cpu_flags(m0_out):
    _, _, out = m0_out
    attrs = subprocess.run(["arm-none-eabi-readelf", "-A", str(out / "esostc_fw.elf")], capture_output=True,
                           text=True, check=True).stdout
    assert re.search(r"Tag_CPU_arch: v6S?-M", attrs), attrs
    assert "Tag_FP_arch" not in attrs and "VFP" not in attrs
    assert firmware_build.cpu_flags(boards.BOARDS["cortex-m0plus"]) == "-mcpu=cortex-m0plus -mthumb -mfloat-abi=soft"
    assert "-mfpu" not in firmware_build.cpu_flags(boards.BOARDS["cortex-m0plus"])


@needs_arm
def test_m0_vector_table_at_flash_start(m0_out):
    _, _, out = m0_out
    elf = out / "esostc_fw.elf"
    n = 16 + 32
    sec = subprocess.run(["arm-none-eabi-objdump", "-h", str(elf)], capture_output=True, text=True).stdout
    m = re.search(r"\.isr_vector\s+([0-9a-f]+)\s+([0-9a-f]+)\s+([0-9a-f]+)", sec)
    assert m and int(m.group(2), 16) == 0x08000000 and int(m.group(1), 16) == n * 4
    nm = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True).stdout
    syms = {ln.split()[2]: int(ln.split()[0], 16) for ln in nm.splitlines() if len(ln.split()) == 3}
    words = struct.unpack(f"<{n}I", (out / "esostc_fw.bin").read_bytes()[:n * 4])
    assert words[0] == 0x20000000 + RAM                        # initial SP: top of SRAM
    assert words[1] & 1 == 1                                   # reset vector odd (Thumb)
    assert words[1] == syms["Reset_Handler"] | 1
    assert words[16 + 16] == syms["TIM3_IRQHandler"] | 1       # IRQ 16 = TIM3
    assert all(w & 1 for w in words[1:] if w)                  # every handler Thumb
    assert all(0x08000000 <= w < 0x08000000 + FLASH for w in words[1:] if w)
    hexfile = (out / "esostc_fw.hex").read_text().splitlines()
    assert hexfile[0] == ":020000040800F2" and hexfile[-1] == ":00000001FF"


@needs_arm
def test_m0_image_has_no_vfp_and_the_step_no_soft_float(m0_out):
    _, _, out = m0_out
    dis = _objdump(out / "esostc_fw.elf")
    insn = re.compile(r"^\s*[0-9a-f]+:\s+([a-z][a-z0-9.]*)")
    mnemonics = {m.group(1) for line in dis.splitlines() if (m := insn.match(line))}
    assert mnemonics, "no instructions parsed"
    vfp = sorted(x for x in mnemonics if x.startswith("v"))     # vadd, vmul, vldr, vmov, vmrs, ...
    assert vfp == [], vfp
    funcs = _functions(dis)
    # everything esostc_step reaches: integer only
    seen, todo = set(), ["esostc_step"]
    while todo:
        fn = todo.pop()
        if fn in seen:
            continue
        seen.add(fn)
        for line in funcs.get(fn, []):
            c = firmware_build._CALL_RE.search(line)
            if c and c.group(3) != fn:
                todo.append(c.group(3))
    assert "esostc_step" in funcs
    soft = sorted(f for f in seen if re.match(r"__aeabi_[fd]|__(add|sub|mul|div)[sd]f3|sqrtf?$|__.*[sd]f", f))
    assert soft == [], soft
    # the adapter and the firmware modules are the float32 part (soft float on the M0+)
    adapter_calls = {firmware_build._CALL_RE.search(ln).group(3) for ln in funcs["controller_step"]
                     if firmware_build._CALL_RE.search(ln)}
    assert any(c.startswith("__aeabi_f") for c in adapter_calls), adapter_calls


# ----------------------------------------------------------------- adapter conversions (cffi)

ADAPTER_CDEF = """
typedef struct { int32_t x1_hat; int32_t x2_hat; int32_t d_bar; int32_t v_bar; } esostc_state_t;
typedef struct { float u; bool ok; } controller_output_t;
bool controller_q_from_float(float x, float scale, int32_t *raw);
float controller_q_to_float(int32_t raw, float inv_scale);
void controller_init(esostc_state_t *st, float y0, float u0);
controller_output_t controller_step(esostc_state_t *st, float y, float r, float r_dot, float r_ddot);
bool controller_matches(float dt_s, float p_min_bar, float p_max_bar);
"""


@pytest.fixture(scope="module")
def adapter(tmp_path_factory):
    cfg = load_config(PAPER)
    r = rendered_for(with_target(cfg, "cortex-m0plus"), "eso-stc")
    assert r.plan is not None
    gen = tmp_path_factory.mktemp("adapter_gen")
    for f in [*r.files, render_controller_api(r)]:
        (gen / f.name).write_text(f.text, encoding="utf-8", newline="\n")
    fw = resources.firmware_dir()
    module = build_module("fwadapter", ADAPTER_CDEF, [gen / "esostc.c", fw / "src" / "controller.c",
                                                      fw / "src" / "fw_float.c"],
                          [gen, fw / "include"], '#include "controller.h"\n')
    return module.ffi, module.lib, r.plan, (gen / "esostc.h").read_text()


def _pow2(n):
    return float(np.float32(2.0 ** n))


def _to_raw(ffi, lib, x, n):
    raw = ffi.new("int32_t *", 12345)
    ok = lib.controller_q_from_float(float(np.float32(x)), _pow2(n), raw)
    return bool(ok), int(raw[0])


def _expect(x, n):
    """host_sim.loop.simulate's conversion: np.rint (ties to even) of the exact product, saturated."""
    v = float(np.float32(x)) * 2.0 ** n
    if v >= 2.0 ** 31:
        return RAW_MAX
    if v <= -2.0 ** 31:
        return -RAW_MAX
    return max(-RAW_MAX, min(RAW_MAX, int(np.rint(v))))


@pytest.mark.parametrize("n", [0, 1, 20, 26, 30, 31, 32, 40, 62])
def test_adapter_float_to_raw_matches_rint(adapter, n):
    ffi, lib, _, _ = adapter
    rng = np.random.default_rng(n)
    lim = 2.0 ** (31 - n)
    xs = list(rng.uniform(-1.2 * lim, 1.2 * lim, 400).astype(np.float32))
    # ties (k + 1/2) / 2^n, both parities and signs, their float neighbours, tiny values
    for k in (0, 1, 2, 3, 7, 8, 1000, 2 ** 22 - 1, 2 ** 22):
        for sgn in (1.0, -1.0):
            t = np.float32(sgn * (k + 0.5) / 2.0 ** n)
            xs += [t, np.nextafter(t, np.float32(np.inf)), np.nextafter(t, np.float32(-np.inf))]
    xs += [np.float32(0.0), np.float32(-0.0), np.float32(1e-30), np.float32(-1e-30),
           np.float32(3.4e38), np.float32(-3.4e38), np.float32(lim), np.float32(-lim)]
    for x in xs:
        ok, raw = _to_raw(ffi, lib, x, n)
        assert ok and raw == _expect(x, n), (float(x), n, raw, _expect(x, n))


def test_adapter_saturates_at_the_int32_limits(adapter):
    ffi, lib, _, _ = adapter
    for n in (20, 32):
        top = np.float32(2.0 ** (31 - n))                       # exactly 2^31 raw
        below = np.nextafter(top, np.float32(0.0))              # 2^31 - 128 (or less) raw
        assert _to_raw(ffi, lib, top, n) == (True, RAW_MAX)
        assert _to_raw(ffi, lib, -top, n) == (True, -RAW_MAX)   # symmetric: INT32_MIN never produced
        assert _to_raw(ffi, lib, below, n) == (True, int(float(below) * 2.0 ** n))
        assert _to_raw(ffi, lib, -below, n) == (True, -int(float(below) * 2.0 ** n))
        assert _to_raw(ffi, lib, 1e30, n) == (True, RAW_MAX)
        assert _to_raw(ffi, lib, -1e30, n) == (True, -RAW_MAX)
        for bad in (np.inf, -np.inf, np.nan):
            assert _to_raw(ffi, lib, bad, n) == (False, 0)


def test_adapter_round_trip(adapter):
    ffi, lib, plan, header = adapter
    fu = int(re.search(r"#define ESOSTC_U_FRAC_BITS \((\d+)\)", header).group(1))
    fy = int(re.search(r"#define ESOSTC_Y_FRAC_BITS \((\d+)\)", header).group(1))
    assert fy == 30                              # the paper's y takes the position state's format, Q1.30
    for n in (fu, fy, 26, 30, 32):
        for raw in (0, 1, -1, 2, 12345, -12345, 2 ** 23, -(2 ** 23), 6291456, 2 ** 24 - 1):
            x = lib.controller_q_to_float(raw, 1.0 / _pow2(n))
            assert x == raw * 2.0 ** -n                          # exact below 2^24
            assert _to_raw(ffi, lib, x, n) == (True, raw)
    # representative physical values: float -> raw -> float within half an LSB
    for y in (0.0, 0.015, 0.03, 0.1, 0.19999):
        ok, raw = _to_raw(ffi, lib, y, fy)
        assert ok and abs(raw * 2.0 ** -fy - float(np.float32(y))) <= 2.0 ** -(fy + 1)
    for u in (0.0, 1.5, 2.153, 5.999999, 6.0):
        ok, raw = _to_raw(ffi, lib, u, fu)
        back = lib.controller_q_to_float(raw, 1.0 / _pow2(fu))
        assert ok and abs(back - float(np.float32(u))) <= 2.0 ** -(fu + 1)


def test_adapter_nan_input_gives_u_min_and_keeps_the_state(adapter):
    ffi, lib, _, header = adapter
    u_min_raw = int(re.search(r"#define ESOSTC_U_MIN_RAW \((-?\d+)\)", header).group(1))
    fu = int(re.search(r"#define ESOSTC_U_FRAC_BITS \((\d+)\)", header).group(1))
    st = ffi.new("esostc_state_t *")
    lib.controller_init(st, 0.015, 1.18)
    good = lib.controller_step(st, 0.015, 0.02, 0.0, 0.0)
    assert good.ok and 0.0 <= good.u <= 6.0
    before = bytes(ffi.buffer(st))
    for args in ((np.nan, 0.02, 0.0, 0.0), (0.015, np.nan, 0.0, 0.0), (0.015, 0.02, np.inf, 0.0),
                 (0.015, 0.02, 0.0, -np.inf)):
        out = lib.controller_step(st, *args)
        assert not out.ok and out.u == u_min_raw * 2.0 ** -fu
        assert bytes(ffi.buffer(st)) == before                   # not stepped
    assert lib.controller_matches(0.001, 0.0, 6.0)
    assert not lib.controller_matches(0.002, 0.0, 6.0)
    assert not lib.controller_matches(0.001, 0.0, 5.0)


def test_adapter_init_is_bumpless(adapter):
    """controller_init(y0, u0) through the adapter: at rest on the reference the first command is
    u0 (within 2 LSB of the command's format); a non-finite u0 starts at raw 0 (u = u_min)."""
    ffi, lib, plan, header = adapter
    fu = int(re.search(r"#define ESOSTC_U_FRAC_BITS \((\d+)\)", header).group(1))
    st = ffi.new("esostc_state_t *")
    for u0 in (0.0, 0.5, 1.1769013, 2.9, 6.0):
        lib.controller_init(st, 0.015, u0)
        out = lib.controller_step(st, 0.015, 0.015, 0.0, 0.0)
        # (2 LSB of the command's format, or the float32 the adapter returns when that is coarser)
        assert out.ok and abs(out.u - u0) <= 2 * 2.0 ** -fu + float(np.spacing(np.float32(u0))), (u0, out.u)
    for bad in (np.nan, np.inf, -np.inf):
        lib.controller_init(st, 0.015, bad)
        assert st.d_bar == 0 and lib.controller_step(st, 0.015, 0.015, 0.0, 0.0).u == 0.0
    lib.controller_init(st, 0.015, 100.0)                        # limited to u_max
    assert lib.controller_step(st, 0.015, 0.015, 0.0, 0.0).u == pytest.approx(6.0, abs=2 * 2.0 ** -fu)


def test_m0_firmware_host_sim_tracks_and_latches_nan_input():
    """The M0+ firmware (fixed-point controller through the adapter) on the host HAL: tracks the
    paper's reference like the float32 build, and a NaN position input latches
    CONTROL_FAULT_CONTROLLER with u = u_min and the vent code in the same period."""

    cfg = load_config(PAPER)
    sim = FirmwareSim.build(cfg, "cortex-m0plus")
    run = sim.run(8.0)
    assert not run.faults.any()
    ea, eb = run.errors(settle_start(cfg))
    assert ea < 1.0e-4 and eb < 2.0e-4, (ea, eb)
    n, k = sim.periods(2.0), 1000
    r = sim.run(2.0, fault_flags(n, "nan-input", k))
    first, safe = safe_within_one_period(r, k)
    assert first == k and safe
    assert r.faults[k] & 0x04 and r.u[k] == 0.0 and r.u[k - 1] > 0.0
