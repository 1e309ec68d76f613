"""The study engine's speed and memory (issue 23), every figure measured side by side in one run.

Run: python3 benchmarks/robust_speed.py [--config examples/paper.toml] [--samples 256] [--repeats 3]
         [--tune-budget 24] [--big 100000] [--small 1000] [--skip-memory] [--results]

Prints, on the paper config with a 10 ms valve lag (the case issue 23 measured):
  (1) the bare controller step: the generated ESO-STC stepped in a C loop over a recorded run's
      inputs (ns per step, no plant);
  (2) the closed-loop step, controller + plant + metrics, per control period: "before" is the path
      robust took until issue 23 (the fixed RK4 grid of [plant] substeps, the C loop filling the trace
      arrays, the metrics in numpy), "after" the metrics-only C loop on the current integrator;
      "after" over (1) (goal: within 4x); on the config's own plant (the case the issue measured) and
      averaged over the sampled plants of (3) (their lags, delays and sensor noise drawn);
  (3) the per-run cost of a robust study over the sampled [uncertainty] plants: "before" is robust's
      own per-run path (run_chunk) in the tree the issue was filed against (ISSUE_TREE, taken from
      this checkout's git history and run in a subprocess; without the history, its reconstruction
      on today's code), "after" today's run_chunk, on the same plants, each drawn as it runs (goal:
      after <= 1/5 of before); and the engine (run_robust, local Dask cluster, on the [reference]
      alone) with one and two workers;
  (4) the tune overhead: `tune_config`'s wall time over the C time of its runs divided by the
      workers (the C time: what the workers measured around their runs; goal <= 1.3x);
  (5) the client's peak memory (its own process's maxrss, from wait4) of `esostc robust --scheduler`
      on a Dask scheduler with two workers started here on 127.0.0.1, at --small and --big samples
      (goal: within 1.2x), and a --big study killed with SIGKILL halfway, resumed with --resume:
      its runs.csv byte for byte the uninterrupted one's.
(5) runs a 10^5-sample study twice: minutes; --skip-memory leaves it out. ``--results`` writes the
figures into benchmarks/RESULTS.md (its "robust-speed" section).
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib.util
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import cffi
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))          # the checkout's packages first (also when run from a worktree)

import results_md  # noqa: E402

from codegen.config import Config, load_config, robust_duration  # noqa: E402
from codegen.config.schema import ROBUST_SETTLED_STEPS_MIN, EnvelopeConfig  # noqa: E402
from codegen.emit import write_output  # noqa: E402
from codegen.pipeline import render_full  # noqa: E402
from host_sim.loop.plant import c_x0, params_to_c  # noqa: E402
from host_sim.loop.simulate import _start, time_base  # noqa: E402
from host_sim.studies.cluster import dask_client  # noqa: E402
from host_sim.studies.robust import loop_module, run_chunk, run_metrics, run_robust, sample_config  # noqa: E402
from host_sim.studies.tune import tune_config  # noqa: E402

MARKER = "robust-speed"                # its section of RESULTS.md (benchmarks/results_md.py)
KIND = "eso-stc"
# the tree issue 23 was filed against (the last commit before its work): "today's default path" of its goals
ISSUE_TREE = "c60ffd5"
VALVE_TAU = 0.01                       # s: issue 23 measured with a 10 ms valve lag

_STEP_LOOP = """
void bench_steps(PFX_state_t *st, const float *y, const float *r, const float *rd, const float *rdd, uint32_t n,
                 float *u)
{
    uint32_t k;
    for (k = 0u; k < n; ++k) {
        u[k] = PFX_step(st, y[k], r[k], rd[k], rdd[k]);
    }
}
"""


def with_valve(cfg: Config) -> Config:
    return dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, valve_tau=VALVE_TAU))


# ------------------------------------------------------------------------------------- (1)

def controller_step_ns(cfg: Config, inputs: dict, repeats: int) -> float:
    """The float32 ESO-STC's step alone, in a C loop over a run's inputs: the fastest ns per step."""
    r = render_full(cfg, KIND)
    prefix = r.law.prefix
    tmp = Path(tempfile.mkdtemp(prefix="robust_speed_"))
    write_output(list(r.files), tmp)
    ffi = cffi.FFI()
    header = (tmp / f"{prefix}.h").read_text(encoding="utf-8")
    state = re.search(r"typedef struct\s*\{.*?\}\s*" + prefix + r"_state_t;", header, re.S)
    if state is None or getattr(r, "number_format", "float32") != "float32":
        raise SystemExit("robust_speed: (1) needs the float32 controller of the config")
    ffi.cdef(state.group(0) + f"\nvoid {prefix}_init({prefix}_state_t *st, float y0, float u0);\n"
             + _STEP_LOOP.split("{")[0].replace("PFX", prefix).strip() + ";")
    name = "_robust_speed_step"
    ffi.set_source(name, f'#include "{prefix}.h"\n' + _STEP_LOOP.replace("PFX", prefix),
                   sources=[str(tmp / f"{prefix}.c")], include_dirs=[str(tmp)],
                   extra_compile_args=["-std=c99", "-O2", "-ffp-contract=off"], libraries=["m"])
    so = ffi.compile(tmpdir=str(tmp), verbose=False)
    spec = importlib.util.spec_from_file_location(name, so)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    arrays = [np.ascontiguousarray(inputs[k], dtype=np.float32) for k in ("y", "r", "r_dot", "r_ddot")]
    n = len(arrays[0])
    u = np.empty(n, dtype=np.float32)
    st = mod.ffi.new(f"{prefix}_state_t *")
    best = float("inf")
    for _ in range(repeats):
        getattr(mod.lib, f"{prefix}_init")(st, float(arrays[0][0]), 1.2)
        ptrs = [mod.ffi.cast("float *", mod.ffi.from_buffer(a)) for a in arrays]
        t0 = time.perf_counter()
        for _ in range(10):
            mod.lib.bench_steps(st, *ptrs, n, mod.ffi.cast("float *", mod.ffi.from_buffer(u)))
        best = min(best, (time.perf_counter() - t0) / (10 * n))
    shutil.rmtree(tmp, ignore_errors=True)
    return best * 1e9


# ------------------------------------------------------------------------------------- (2), (3)

def run_before(lm, cfg: Config, duration: float) -> np.ndarray:
    """Robust's per-run path until issue 23: the C loop with the fixed RK4 grid filling its traces, the
    metrics in numpy (``run_metrics`` on the traced run)."""
    ffi, lib = lm.ffi, lm.lib
    t, (r, rd, rdd) = time_base(cfg, duration)
    n = len(t)
    x0, p0 = _start(cfg, cfg.plant, float(r[0]))
    params = ffi.new("pma_plant_params_t *", params_to_c(cfg.plant, fixed_grid=True))
    x, xdot, pres, y, u = (np.empty(n) for _ in range(5))
    st = np.empty(n * int(lib.closed_loop_state_words()), dtype=lm.lowered.fmt.state_dtype)
    arrs = [np.ascontiguousarray(a, dtype=float) for a in (r, rd, rdd)]

    def ptr(a):
        return ffi.cast("double *", ffi.from_buffer(a))

    lib.closed_loop_run(params, cfg.controller.sample_time, c_x0(x0), p0, *(ptr(a) for a in arrs), n, ptr(x),
                        ptr(xdot), ptr(pres), ptr(y), ptr(u), ffi.from_buffer(st), ffi.NULL, ffi.NULL)

    return run_metrics(cfg, SimpleNamespace(t=t, r=r, x=x, u=u))


_OLD_TREE_RUNS = """
import dataclasses, sys, time, tomllib
from codegen.config import parse_config, robust_duration
from codegen.config.schema import SECTIONS
from host_sim.studies import robust
# the keys and sections the old tree knows (those added since, e.g. [envelope] or plant.friction, are
# at values that leave its model as it was, or name what it cannot run: the [reference] is the study)
data = tomllib.loads(open(sys.argv[1], encoding="utf-8").read())
known = {name: {f for f in cls.__dataclass_fields__} for name, cls in SECTIONS.items()}
data = {sec: ({k: v for k, v in table.items() if k in known[sec]} if sec in known else table)
        for sec, table in data.items() if sec in known or sec == "uncertainty"}
cfg = parse_config(data)
cfg = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, valve_tau=float(sys.argv[2])))
samples, repeats = int(sys.argv[3]), int(sys.argv[4])
duration = robust_duration(cfg)
robust.run_chunk(cfg, "eso-stc", 0, 1, cfg.robust.seed, duration)   # built (or imported) first
best = float("inf")
for _ in range(repeats):
    t0 = time.perf_counter()
    robust.run_chunk(cfg, "eso-stc", 0, samples, cfg.robust.seed, duration)
    best = min(best, (time.perf_counter() - t0) / samples)
print(best)
"""


def per_run_issue_tree(config: str, samples: int, repeats: int) -> float | None:
    """The fastest mean seconds per run of robust's own per-run path (``run_chunk``) in the tree issue
    23 was filed against (``ISSUE_TREE``, from this checkout's git history, run in a subprocess with its
    own build cache) on the same sampled plants: "today's default path" of the goal, measured here.
    None when the history is not at hand (a copy without .git)."""
    with tempfile.TemporaryDirectory(prefix="robust_speed_tree_") as tmp:
        tree = Path(tmp) / "tree"
        tree.mkdir()
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", ISSUE_TREE], capture_output=True)
        if archive.returncode != 0:
            return None
        subprocess.run(["tar", "-x", "-C", str(tree)], input=archive.stdout, check=True)
        # its own templates as its codegen.templates (else the editable install's mapping finds this
        # checkout's, which the old code does not render)
        if not (tree / "codegen" / "templates").exists():
            (tree / "codegen" / "templates").symlink_to(tree / "templates", target_is_directory=True)
        env = dict(os.environ, PYTHONPATH=str(tree), ESOSTC_CACHE=str(Path(tmp) / "cache"))
        out = subprocess.run([sys.executable, "-c", _OLD_TREE_RUNS, str(Path(config).resolve()), repr(VALVE_TAU),
                              str(samples), str(repeats)], cwd=tmp, env=env, capture_output=True, text=True)
        if out.returncode != 0:
            raise SystemExit(f"robust_speed: the issue's tree {ISSUE_TREE} did not run:\n{out.stderr}")
        return float(out.stdout.split()[-1])


def per_run(lm, configs: list[Config], duration: float, before: bool, repeats: int) -> float:
    """The fastest mean seconds per run over ``configs`` (one process, one core)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for c in configs:
            if before:
                run_before(lm, c, duration)
            else:
                lm.run_metrics(c, duration)
        best = min(best, (time.perf_counter() - t0) / len(configs))
    return best


def per_run_chunk(cfg: Config, samples: int, duration: float, repeats: int) -> float:
    """The fastest mean seconds per run of today's ``run_chunk`` over ``samples`` plants (one process, one
    core): each run's plant drawn as it runs, as in the issue's tree (``_OLD_TREE_RUNS``)."""
    run_chunk(cfg, KIND, 0, 1, cfg.robust.seed, duration)        # built (or imported) first
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        run_chunk(cfg, KIND, 0, samples, cfg.robust.seed, duration)
        best = min(best, (time.perf_counter() - t0) / samples)
    return best


def engine_per_run(cfg: Config, samples: int, workers: int, repeats: int) -> tuple[float, float]:
    """(the study phase per run, the set-up s) of run_robust on a local cluster of ``workers``: the
    default path once (cluster start, modules loaded on the workers), then the fastest of ``repeats``
    studies on that cluster kept (the engine's steady state). On the [reference] alone (no
    [[envelope.case]]), so that a run is the bare loop's run (a case's run costs more: friction's
    stiff smoothing takes 11 RK4 steps a period)."""
    cfg = dataclasses.replace(cfg, envelope=EnvelopeConfig())
    first = run_robust(cfg, KIND, samples=samples, workers=workers, progress=False)
    walls = [first.timing["runs"] / (samples * len(first.kinds))]
    with dask_client(workers) as (client, _):
        address = client.scheduler.address
        for _ in range(repeats):
            r = run_robust(cfg, KIND, samples=samples, scheduler=address, progress=False)
            walls.append(r.timing["runs"] / (samples * len(r.kinds)))   # per run: every column of the study
    return min(walls), first.timing["setup"]


# ------------------------------------------------------------------------------------- (4)

def tune_overhead(cfg: Config, budget: int, samples: int, workers: int) -> tuple[float, float, int]:
    """(wall s, C s of its runs over the workers, candidates run) of a tune of ``budget`` candidates x
    ``samples`` plants: the C time is what the workers measured around their runs (``timing``)."""
    t0 = time.perf_counter()
    result = tune_config(cfg, budget=budget, samples=samples, workers=workers, progress=False)
    wall = time.perf_counter() - t0
    c_time = result.timing.get("runs", 0.0) + result.timing.get("check_runs", 0.0)
    return wall, c_time / workers, sum(1 for e in result.evaluations if e.metrics is not None)


# ------------------------------------------------------------------------------------- (5)

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def dask_scheduler_with_workers(n: int, env: dict):
    """A real `distributed` scheduler and ``n`` workers (one thread each) on 127.0.0.1, stopped after."""
    port = _free_port()
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", ":0"],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)]
    address = f"tcp://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), timeout=1):
                break
            time.sleep(0.2)
        for _ in range(n):
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                           "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                                           "--dashboard-address", ":0"], env=env, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, start_new_session=True))
        time.sleep(3)
        yield address
    finally:
        for p in reversed(procs):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


def robust_cli(argv: list[str], env: dict, cwd: Path) -> tuple[int, float, float]:
    """(exit status, the client's own peak RSS in MiB, wall s) of `esostc robust ARGV` as a subprocess."""
    t0 = time.perf_counter()
    p = subprocess.Popen([sys.executable, "-m", "esostc", "robust", *argv, "--quiet"], cwd=cwd, env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    err = p.stderr.read().decode(errors="replace") if p.stderr else ""
    if p.returncode not in (0, 1):
        raise SystemExit(f"robust_speed: esostc robust {' '.join(argv)} exited {p.returncode}: {err.strip()}")
    return p.returncode, usage.ru_maxrss / 1024.0, time.perf_counter() - t0


def killed_and_resumed(argv: list[str], out: Path, env: dict, half_bytes: int) -> bytes:
    """The study killed (SIGKILL) once its stage's runs.csv holds ``half_bytes`` (about half its rows:
    the size is read, not the file), then --resume: the runs.csv it writes."""
    p = subprocess.Popen([sys.executable, "-m", "esostc", "robust", *argv, "--out", str(out), "--quiet"],
                         cwd=out.parent, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True)
    try:
        while p.poll() is None:
            stages = sorted(out.parent.glob(f".{out.name}.esostc-stage-*/{out.name}/runs.csv"))
            if stages and stages[0].stat().st_size > half_bytes:
                break
            time.sleep(0.2)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        p.wait()
    robust_cli([*argv, "--out", str(out), "--resume"], env, out.parent)
    return (out / "runs.csv").read_bytes()


def memory_and_resume(cfg_path: Path, small: int, big: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    with tempfile.TemporaryDirectory(prefix="robust_speed_mem_") as tmp, dask_scheduler_with_workers(2, env) as addr:
        tmp = Path(tmp)
        base = ["--config", str(cfg_path), "--controller", KIND, "--scheduler", addr]
        _, peak_small, wall_small = robust_cli([*base, "--samples", str(small), "--out", str(tmp / "small")], env, tmp)
        _, peak_big, wall_big = robust_cli([*base, "--samples", str(big), "--out", str(tmp / "big")], env, tmp)
        whole = (tmp / "big" / "runs.csv").read_bytes()
        resumed = killed_and_resumed([*base, "--samples", str(big)], tmp / "resumed", env, len(whole) // 2)
        return {"peak_small": peak_small, "peak_big": peak_big, "wall_small": wall_small, "wall_big": wall_big,
                "same": resumed == whole, "rows": whole.count(b"\n") - 1}


# ------------------------------------------------------------------------------------- report

def results_section(f: dict) -> str:
    lines = ["## Study engine (issue 23: `esostc robust`, `esostc tune`)", "",
             f"`python3 benchmarks/robust_speed.py --results`: {f['head']}", "",
             "| figure | measured | goal | verdict |", "|---|---|---|---|"]
    lines.extend(f"| {a} | {b} | {c} | {d} |" for a, b, c, d in f["rows"])
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "examples" / "paper.toml"))
    ap.add_argument("--samples", type=int, default=256, help="sampled plants for (3) (default 256)")
    ap.add_argument("--repeats", type=int, default=3, help="best of this many measurements (default 3)")
    ap.add_argument("--tune-budget", type=int, default=None, help="candidates of the tune of (4) (default [tune])")
    ap.add_argument("--tune-samples", type=int, default=None, help="plants per candidate in (4) (default [tune])")
    ap.add_argument("--small", type=int, default=1000, help="samples of the small study of (5)")
    ap.add_argument("--big", type=int, default=100000, help="samples of the big study of (5)")
    ap.add_argument("--skip-memory", action="store_true", help="leave (5) out")
    ap.add_argument("--results", action="store_true", help="write the figures into benchmarks/RESULTS.md")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    cfg = with_valve(load_config(args.config))
    dur = robust_duration(cfg)
    T = cfg.controller.sample_time
    steps = round(dur / T)
    lm = loop_module(cfg, KIND)
    configs = [sample_config(cfg, i) for i in range(args.samples)]
    rows = []

    inputs = lm.run_c(cfg, dur).inputs
    step_ns = controller_step_ns(cfg, inputs, args.repeats)
    before = per_run(lm, configs, dur, True, args.repeats)
    after = per_run(lm, configs, dur, False, args.repeats)
    own_before = per_run(lm, [cfg], dur, True, 10 * args.repeats)
    own_after = per_run(lm, [cfg], dur, False, 10 * args.repeats)
    chunk = per_run_chunk(cfg, args.samples, dur, args.repeats)
    issue_tree = per_run_issue_tree(args.config, args.samples, args.repeats)
    print(f"(1) controller step alone          {step_ns:9.1f} ns")
    rows.append(("controller step alone (C loop over a run's inputs)", f"{step_ns:.0f} ns", "-", "-"))
    for label, b, a in ((f"the config's plant ({VALVE_TAU * 1e3:g} ms lag)", own_before, own_after),
                        (f"mean over the {args.samples} sampled plants", before, after)):
        step_before, step_after = b / steps * 1e9, a / steps * 1e9
        print(f"(2) {label}: closed-loop step before {step_before:.1f} ns ({step_before / step_ns:.1f}x the step), "
              f"after {step_after:.1f} ns ({step_after / step_ns:.1f}x the step; goal <= 4x)")
        rows.append((f"closed-loop step (controller + plant + metrics), {label}, after / the step alone",
                     f"{step_after:.0f} ns = {step_after / step_ns:.2f}x (before {step_before:.0f} ns)", "<= 4x",
                     "met" if step_after <= 4 * step_ns else "MISSED"))
    # the goal's "today": robust's per-run path in the tree the issue was filed against when the history
    # is here; otherwise its reconstruction on today's code (the fixed grid, traces, numpy metrics)
    today, what = (issue_tree, f"robust's run_chunk at {ISSUE_TREE}") if issue_tree else (before, "reconstructed")
    ratio = today / chunk
    print(f"(3) per run, one core: before {today * 1e3:.2f} ms ({what}; reconstructed on today's code "
          f"{before * 1e3:.2f} ms), after {chunk * 1e3:.2f} ms (today's run_chunk; the C loop alone "
          f"{after * 1e3:.2f} ms): {ratio:.1f}x cheaper (goal >= 5x)")
    rows.append((f"robust per run ({args.samples} sampled plants, {dur:g} s), before ({what}) / after (run_chunk)",
                 f"{today * 1e3:.2f} ms / {chunk * 1e3:.2f} ms = {ratio:.2f}x (before reconstructed on today's "
                 f"code: {before * 1e3:.2f} ms, {before / chunk:.1f}x)", ">= 5x",
                 "met" if ratio >= 5 else "MISSED"))
    one, setup = engine_per_run(cfg, args.samples, 1, args.repeats)
    two, _ = engine_per_run(cfg, args.samples, 2, args.repeats)
    print(f"    engine: 1 worker {one * 1e3:.2f} ms per run ({100 * (one / after - 1):+.0f} % over the bare loop), "
          f"2 workers {two * 1e3:.2f} ms ({one / two:.2f}x); a study's set-up {setup:.1f} s")
    rows.append(("engine per run, 1 / 2 workers (local Dask cluster, set-up apart)",
                 f"{one * 1e3:.2f} ms ({100 * (one / after - 1):+.0f} % over the bare loop) / {two * 1e3:.2f} ms "
                 f"({one / two:.2f}x)", "-", "-"))

    budget = args.tune_budget if args.tune_budget is not None else cfg.tune.budget
    tsamples = args.tune_samples if args.tune_samples is not None else cfg.tune.samples
    wall, c_time, ran = tune_overhead(cfg, budget, tsamples, 2)
    print(f"(4) tune: {budget} candidates x {tsamples} plants ({ran} simulated) on 2 workers: wall "
          f"{wall:.1f} s, C time / workers {c_time:.1f} s: {wall / c_time:.2f}x (goal <= 1.3x)")
    rows.append((f"tune wall over the C time of its runs / workers ({budget} x {tsamples}, "
                 "2 workers)", f"{wall:.1f} s / {c_time:.1f} s = {wall / c_time:.2f}x", "<= 1.3x",
                 "met" if wall <= 1.3 * c_time else "MISSED"))

    if not args.skip_memory:
        with tempfile.TemporaryDirectory(prefix="robust_speed_cfg_") as tmp:
            text = Path(args.config).read_text(encoding="utf-8")
            # the memory figure is about the sample count: the [reference] alone, no [[envelope.case]]
            text = re.split(r"^\[\[envelope\.case\]\]", text, maxsplit=1, flags=re.M)[0]
            text, n = re.subn(r"^valve_tau = 0\.0 ", f"valve_tau = {VALVE_TAU!r} ", text, count=1, flags=re.M)
            # the memory figure is about the sample count, not the run's length: the shortest run [robust] allows
            shortest = 1.0 / cfg.reference.frequency + ROBUST_SETTLED_STEPS_MIN * T
            text, m_ = re.subn(r"^duration = [0-9.]+( +# s per run)", f"duration = {shortest!r}\\1", text, count=1,
                               flags=re.M)
            if n != 1 or m_ != 1:
                raise SystemExit("robust_speed: the config has no plain valve_tau / [robust] duration line to set")
            cfg_path = Path(tmp) / "cfg.toml"
            cfg_path.write_text(text, encoding="utf-8")
            m = memory_and_resume(cfg_path, args.small, args.big)
        growth = m["peak_big"] / m["peak_small"]
        print(f"(5) client peak memory: {args.small} samples {m['peak_small']:.0f} MiB ({m['wall_small']:.0f} s), "
              f"{args.big} samples {m['peak_big']:.0f} MiB ({m['wall_big']:.0f} s): {growth:.2f}x (goal <= 1.2x)")
        print(f"    killed halfway with SIGKILL and resumed: runs.csv identical to the uninterrupted one: {m['same']} "
              f"({m['rows']} rows)")
        rows.append((f"client peak memory, {args.big} / {args.small} samples (scheduler + 2 workers)",
                     f"{m['peak_big']:.0f} / {m['peak_small']:.0f} MiB = {growth:.2f}x", "<= 1.2x",
                     "met" if growth <= 1.2 else "MISSED"))
        rows.append((f"{args.big} samples killed halfway (SIGKILL), resumed", "runs.csv byte-identical" if m["same"]
                     else "runs.csv DIFFERS", "identical", "met" if m["same"] else "MISSED"))
    missed = [r for r in rows if r[3] == "MISSED"]
    print("goals: " + ("all met" if not missed else f"{len(missed)} missed"))
    if args.results:
        head = (f"paper config with a {VALVE_TAU * 1e3:g} ms valve lag, {dur:g} s runs ({steps} steps), "
                f"{os.cpu_count()} cores, load average {load:.1f} at the start; best of {args.repeats}.")
        path = ROOT / "benchmarks" / "RESULTS.md"
        results_md.write_section(path, MARKER, results_section({"head": head, "rows": rows}))
        print(f"wrote {path}")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
