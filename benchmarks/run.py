"""esostc against the alternatives, measured side by side: writes benchmarks/RESULTS.md.

Run: bash benchmarks/run.sh   (installs CasADi, then this script)
     python3 benchmarks/run.py [--vectors 1000] [--out benchmarks/RESULTS.md]

Step cost on the target: executed instructions per step (Unicorn, on the verify vectors:
min/median/max), estimated cycles (each executed instruction weighted by the core's TRM timing,
host_sim.cycles), .text bytes of the step's object and its stack bytes (-fstack-usage), all
compiled with the same arm-none-eabi-gcc flags (each target's optimisation level,
codegen.targets), for esostc's generated C, CasADi's C of
the same discrete law as emitted and with sqrt/fabs/fmin/fmax -> float fixed, SymPy's plain
ccode in a minimal function, and a hand-written implementation; Cortex-M4F (float32) and
Cortex-M0+ (esostc's fixed point, and every float variant in soft float). Host: closed-loop
steps per second and `esostc generate` wall time. The Goals table's verdicts are computed from
these figures (``goal_rows``).

It rewrites only its own sections of RESULTS.md: "run" (the file's head: the step cost, the
goals, the host) and "cycle-model" (host_sim.cycles' documentation); the other scripts'
sections (fixed-cost, robust-speed, tune-goal) stay as they are (benchmarks/results_md.py).
"""
from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import sympy
import unicorn

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))          # the checkout's packages first (also when run from a worktree)
sys.path.insert(0, str(ROOT / "benchmarks"))

import results_md  # noqa: E402
import variants  # noqa: E402
from closed_loop_speed import rate  # noqa: E402
from fixed_cost import int64_helpers  # noqa: E402

from codegen.config import load_config  # noqa: E402
from codegen.discretize import discretize  # noqa: E402
from codegen.emit import write_output  # noqa: E402
from codegen.pipeline import with_target  # noqa: E402
from codegen.targets import COMMON_FLAGS, TARGETS  # noqa: E402
from codegen.transform import model_states  # noqa: E402
from host_sim.emulation import cycles  # noqa: E402
from host_sim.emulation.bit_exact import vectors_for  # noqa: E402
from host_sim.emulation.emulator import MAGIC_RETURN, TargetEmulator  # noqa: E402
from host_sim.loop.simulate import LoopModule, rendered_for, run_reference  # noqa: E402
from host_sim.toolchain.elf import sizes as elf_sizes  # noqa: E402
from host_sim.toolchain.emulator_image import build_target_object  # noqa: E402

# The goals the Goals table checks (issues "Benchmarks against the alternatives", 13 and "controller steps at the
# measured floor"): medians over the verify vectors, estimated cycles of host_sim.cycles
M4F_INSNS, M4F_CYCLES, M4F_TEXT = 70, 125, 1024             # float32 step on Cortex-M4F
M0_INSNS, M0_CYCLES, M0_TEXT = 350, 480, 1152               # fixed-point ESO-STC step on Cortex-M0+ (fast multiplier)
GENERATE_S = 2.0
GOALS = f"""\
Goals: the float32 step on Cortex-M4F within {M4F_INSNS} executed instructions and {M4F_CYCLES} estimated
cycles (medians) with contraction off, at most half of CasADi's instructions as emitted, under
{M4F_TEXT} B of object .text; the fixed-point ESO-STC step on Cortex-M0+ within {M0_INSNS} instructions and
{M0_CYCLES} estimated cycles (medians, single-cycle multiplier), at most {M0_TEXT} B of step code (object
.text, tables included), no int64 helper calls, and at least 5x fewer instructions than soft
float; `esostc generate` under {GENERATE_S:g} s."""


def _init_fn(name: str) -> str:
    return (f"\nvoid {name}_init({name}_state_t *st, float y0)\n{{\n    st->x1_hat = y0; st->x2_hat = 0.0f; "
            f"st->d_hat = 0.0f; st->v = 0.0f;\n}}\n")


def variant_sources(cfg, work: Path) -> dict[str, str]:
    law = discretize(cfg)
    casadi, casadi_fix = variants.casadi_sources(law, work / "casadi_gen")
    return {
        "casadi": casadi + _init_fn("casadi"),
        "casadi_fix": casadi_fix + _init_fn("casadi_fix"),
        "sympy": variants.sympy_ccode(law) + _init_fn("sympy"),
        "hand": variants.hand_written(law, cfg.controller) + _init_fn("hand"),
    }


def stack_bytes(obj_dir: Path, function: str) -> int:
    for su in obj_dir.glob("*.su"):
        for line in su.read_text().splitlines():
            parts = line.split()
            if len(parts) >= 2 and parts[0].split(":")[-1] == function:
                return int(parts[1])
    return -1


def measure(c_dir: Path, prefix: str, target: str, cpu_flags, float_args: bool, states, inputs, work: Path):
    opt = TARGETS[target].opt
    flags = ("-std=c99", *(opt if f == "-O2" else f for f in COMMON_FLAGS), *cpu_flags, "-fstack-usage")
    out = work / f"{prefix}-{target}-{'f' if float_args else 'q'}-{abs(hash(cpu_flags)) % 10000}"
    elf = build_target_object(c_dir, prefix, target, out, cflags=flags)
    model = cycles.model_for(target)
    emu = TargetEmulator(elf, prefix, target, float_args=float_args, trace=model is not None)
    code = cycles.disassemble(elf, target) if model is not None else {}
    names = list(states)
    counts, outs, cyc = [], [], []
    for i in range(len(inputs[0])):
        st = b"".join(np.asarray([states[k][i]], dtype=np.float32 if float_args else np.int32).tobytes()
                      for k in names)
        args = tuple(_bits(inputs[j][i], float_args) for j in range(4))
        r = emu.step(st, args)
        counts.append(r.insns)
        if model is not None:
            cyc.append(model.cycles(r.trace, code, MAGIC_RETURN))
        outs.append(np.frombuffer(r.ret.to_bytes(4, "little"), dtype=np.float32 if float_args else np.int32)[0])
    sizes = elf_sizes(elf.with_suffix(".o"))
    obj = elf.with_suffix(".o")
    nm = subprocess.run([TARGETS[target].compiler.replace("gcc", "nm"), "--size-sort", "-S", str(obj)],
                        capture_output=True, text=True).stdout
    step_size = next((int(ln.split()[1], 16) for ln in nm.splitlines() if ln.split()[-1] == f"{prefix}_step"), -1)
    return {"min": min(counts), "median": statistics.median(counts), "max": max(counts),
            "cycles": (min(cyc), statistics.median(cyc), max(cyc)) if cyc else None, "text": sizes["text"],
            "step_text": step_size, "stack": stack_bytes(out, f"{prefix}_step"), "u": np.array(outs, dtype=float),
            "helpers": int64_helpers(obj, target)}


def _bits(x, is_float: bool) -> int:
    if is_float:
        return int(np.asarray([x], dtype=np.float32).view(np.uint32)[0])
    return int(x) & 0xFFFFFFFF


def step_costs(cfg, n: int, work: Path) -> tuple[list[dict], dict]:
    rows = []
    float_r = rendered_for(with_target(cfg, "cortex-m4f"))
    fixed_r = rendered_for(with_target(cfg, "cortex-m0plus"))
    fdir, qdir = work / "esostc_f", work / "esostc_q"
    write_output(list(float_r.files), fdir)
    write_output(list(fixed_r.files), qdir)
    fstates, finputs = vectors_for(float_r, with_target(cfg, "cortex-m4f"), n, cfg.verify.seed)
    qstates, qinputs = vectors_for(fixed_r, with_target(cfg, "cortex-m0plus"), n, cfg.verify.seed)
    # the variants keep the model's states (d_hat, v in m/s^2): the same vectors in those units
    mstates = {k: np.asarray(v, dtype=np.float32).tolist() for k, v in model_states(float_r.law, fstates).items()
               if k in ("x1_hat", "x2_hat", "d_hat", "v")}
    srcs = variant_sources(cfg, work)
    vdir = work / "variants"
    vdir.mkdir(parents=True, exist_ok=True)
    for name, text in srcs.items():
        (vdir / f"{name}.c").write_text(text)
    m4f, m0 = TARGETS["cortex-m4f"].cpu_flags, TARGETS["cortex-m0plus"].cpu_flags
    jobs = [("cortex-m4f", "float32 (FPU)", "esostc", fdir, "esostc", m4f, True)]
    jobs += [("cortex-m4f", "float32 (FPU)", name, vdir, name, m4f, True) for name in srcs]
    jobs += [("cortex-m0plus", "fixed point", "esostc", qdir, "esostc", m0, False),
             ("cortex-m0plus", "soft float", "esostc", fdir, "esostc", m0, True)]
    jobs += [("cortex-m0plus", "soft float", name, vdir, name, m0, True) for name in srcs]
    ref_u = None
    for target, fmt, name, c_dir, prefix, cpu, is_float in jobs:
        states, inputs = ((fstates if name == "esostc" else mstates), finputs) if is_float else (qstates, qinputs)
        m = measure(c_dir, prefix, target, cpu, is_float, states, inputs, work)
        if name == "esostc" and is_float and target == "cortex-m4f":
            ref_u = m["u"]
        if is_float:
            m["du"] = float(np.max(np.abs(m["u"] - ref_u)))
        else:
            m["du"] = float("nan")     # other vectors (raw int32); its accuracy is what `verify` checks
        rows.append({"target": target, "format": fmt, "variant": name, **m})
    return rows, variants.op_count(float_r.law)


def host_figures(cfg) -> dict:
    T = cfg.controller.sample_time
    lm = LoopModule.build(cfg)

    out = {"c_loop": rate(lambda: lm.run_c(cfg, 60.0), int(60 / T), 5),
           "py_loop": rate(lambda: lm.run_python(cfg, 2.0), int(2 / T), 3),
           "numpy_ref": rate(lambda: run_reference(cfg, lm.law, 0.5), int(0.5 / T), 3)}
    gen, imp = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(5):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "esostc.cli", "generate", "--config",
                            str(ROOT / "examples" / "paper.toml"), "--out", f"{tmp}/g{i}"], check=True,
                           capture_output=True, cwd=ROOT)
            gen.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", "import esostc.cli, codegen.pipeline"], check=True, cwd=ROOT)
            imp.append(time.perf_counter() - t0)
    out["generate"] = statistics.median(gen)
    out["imports"] = statistics.median(imp)
    return out


def versions() -> list[str]:
    def first(cmd):
        try:
            return subprocess.run(cmd, capture_output=True, text=True).stdout.splitlines()[0]
        except (OSError, IndexError):
            return "n/a"
    import casadi  # noqa: PLC0415 -- optional benchmark dependency (benchmarks/run.sh installs it)
    with open("/proc/cpuinfo", encoding="utf-8") as f:
        cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), platform.machine())
    return [f"machine: {cpu}, {platform.system()} {platform.release()}, Python {platform.python_version()}",
            f"compilers: {first(['arm-none-eabi-gcc', '--version'])}; {first(['gcc', '--version'])}",
            f"CasADi {casadi.__version__}, SymPy {sympy.__version__}, Unicorn {unicorn.__version__}"]


SECTION = "run"                        # its section of RESULTS.md (benchmarks/results_md.py)
LABELS = {"esostc": "esostc", "casadi": "CasADi (as emitted)", "casadi_fix": "CasADi (float calls fixed)",
          "sympy": "SymPy ccode", "hand": "hand-written"}


def _verdict(ok: bool) -> str:
    return "met" if ok else "missed"


def goal_rows(rows: list[dict], host: dict) -> list[tuple[str, str, str]]:
    """The Goals table: (goal, measured, verdict) computed from the measured rows and host figures."""
    get = {(r["target"], r["format"], r["variant"]): r for r in rows}
    f32 = get[("cortex-m4f", "float32 (FPU)", "esostc")]
    cas = get.get(("cortex-m4f", "float32 (FPU)", "casadi"))
    q = get[("cortex-m0plus", "fixed point", "esostc")]
    soft = get[("cortex-m0plus", "soft float", "esostc")]
    f32_cyc = f32["cycles"][1] if f32.get("cycles") else None
    q_cyc = q["cycles"][1] if q.get("cycles") else None
    helpers = q.get("helpers", [])
    out = [
        (f"Cortex-M4F float32 step <= {M4F_INSNS} instructions (median)", f"{f32['median']:g}",
         f"{_verdict(f32['median'] <= M4F_INSNS)} ({100 * (f32['median'] - M4F_INSNS) / M4F_INSNS:+.0f} %)"),
        (f"... and <= {M4F_CYCLES} estimated cycles (median)", "-" if f32_cyc is None else f"{f32_cyc:g}",
         "no cycle model" if f32_cyc is None else _verdict(f32_cyc <= M4F_CYCLES)),
    ]
    if cas is not None:
        out.append((f"... and <= half of CasADi as emitted ({cas['median']:g})",
                    f"{f32['median'] / cas['median']:.3f} of it", _verdict(f32["median"] <= cas["median"] / 2)))
    out += [
        (f"... and < {M4F_TEXT} B of flash (object .text)", f"{f32['text']} B", _verdict(f32["text"] < M4F_TEXT)),
        (f"Cortex-M0+ fixed-point ESO-STC step <= {M0_INSNS} instructions (median)", f"{q['median']:g}",
         _verdict(q["median"] <= M0_INSNS)),
        (f"... and <= {M0_CYCLES} estimated cycles (median, single-cycle multiplier)",
         "-" if q_cyc is None else f"{q_cyc:g}", "no cycle model" if q_cyc is None else _verdict(q_cyc <= M0_CYCLES)),
        (f"... and <= {M0_TEXT} B of step code (object .text, tables included)", f"{q['text']} B",
         _verdict(q["text"] <= M0_TEXT)),
        ("... and no int64 helper calls", ", ".join(helpers) or "none", _verdict(not helpers)),
        (f"... and >= 5x fewer instructions than soft float ({soft['median']:g})",
         f"{soft['median'] / q['median']:.2f}x", _verdict(soft["median"] >= 5 * q["median"])),
        (f"`esostc generate` < {GENERATE_S:g} s", f"{host['generate']:.2f} s", _verdict(host["generate"] < GENERATE_S)),
    ]
    return out


def markdown(rows, ops, host, vers, n) -> str:
    """run.py's section of RESULTS.md (the file's head; the cycle model is a section of its own)."""
    L = ["# esostc benchmarks", "", *[f"- {v}" for v in vers], f"- {n} verify vectors per cell; generated by "
         "`bash benchmarks/run.sh`", "", GOALS, "", "## Step cost on the target (paper's ESO-STC, ZOH at 1 kHz)", "",
         f"Operation-count lower bound: {ops['total']} operations ({ops['add']} add/sub, {ops['mul']} mul, "
         f"{ops['sqrt']} sqrt, {ops['abs']} abs, {ops['compare']} comparisons), counted on the DiscreteLaw's own "
         "expressions (benchmarks/variants.py `op_count`): a step cannot execute fewer instructions than "
         "operations it must perform (loads, stores and the call are not counted).", "",
         "| target | arithmetic | implementation | instructions min / median / max | est. cycles min / median / max "
         "| x esostc | x lower bound | object .text (B) | step .text (B) | stack (B) | "
         "max abs u diff to esostc float32 (bar) |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    base = {}
    for r in rows:
        if r["variant"] == "esostc":
            base[(r["target"], r["format"])] = r["median"]
    for r in rows:
        b = base.get((r["target"], r["format"])) or base.get((r["target"], "fixed point"))
        cyc = " / ".join(f"{x:g}" for x in r["cycles"]) if r.get("cycles") else "-"
        du = "(verify)" if r["du"] != r["du"] else f"{r['du']:.2e}"
        L.append(f"| {r['target']} | {r['format']} | {LABELS[r['variant']]} | "
                 f"{r['min']} / {r['median']:g} / {r['max']} | {cyc} | {r['median'] / b:.2f} | "
                 f"{r['median'] / ops['total']:.2f} | {r['text']} | {r['step_text']} | {r['stack']} | {du} |")
    L += ["", "### Goals", "", "| goal | measured | verdict |", "|---|---|---|",
          *[f"| {goal} | {got} | {verdict} |" for goal, got, verdict in goal_rows(rows, host)]]
    L += ["", "The x esostc column compares with esostc's build of the same arithmetic on the same target "
          "(for soft float: esostc's float32 C in soft float). The last column shows every variant computes "
          "the same law (differences are float32 rounding, SymPy's and CasADi's double constants, and for the "
          "fixed point its quantisation). Estimated cycles: see the section \"Cycle model\".", "", "## Host", "",
          f"- closed-loop steps per second, one core: C loop {host['c_loop']:,.0f}; Python loop with per-step cffi "
          f"calls {host['py_loop']:,.0f}; float64 numpy reference {host['numpy_ref']:,.0f}",
          f"- `esostc generate --config examples/paper.toml` wall time, median of 5: {host['generate']:.2f} s, "
          f"of which importing the package {host['imports']:.2f} s"]
    return "\n".join(L)


def write_results(path: Path, text: str) -> None:
    """Replace run.py's section (the file's head) and the cycle model's in ``path``; the other
    scripts' sections (fixed-cost, robust-speed, tune-goal) and any other text stay as they are."""
    results_md.write_section(path, SECTION, text, first=True)
    results_md.write_section(path, "cycle-model", results_md.cycle_model_section(), after=SECTION)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vectors", type=int, default=1000)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "RESULTS.md"))
    args = ap.parse_args()
    cfg = load_config(ROOT / "examples" / "paper.toml")
    with tempfile.TemporaryDirectory(prefix="esostc-bench-") as tmp:
        rows, ops = step_costs(cfg, args.vectors, Path(tmp))
    host = host_figures(cfg)
    text = markdown(rows, ops, host, versions(), args.vectors)
    write_results(Path(args.out), text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
