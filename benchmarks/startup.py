"""Start-up time of the esostc command: median of N runs of each, against a bare interpreter.

    python3 benchmarks/startup.py [--runs 5]

Prints one line per command (median, min, max wall time in s). The goals: `esostc --version` and
`--help` within 0.1 s of `python3 -c pass` (they import no numpy: tests/commands/test_layers.py); `esostc
generate --config examples/paper.toml` at most 1.0 s. Measured as installed, with bytecode caches
(PYTHONDONTWRITEBYTECODE is ignored; the first run writes them).
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def wall(cmd: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=ROOT)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    esostc = shutil.which("esostc") or sys.exit("esostc is not installed (bash scripts/setup.sh)")
    tmp = Path(tempfile.mkdtemp(prefix="esostc-startup-"))
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    cases = [
        ("python3 -c pass", [sys.executable, "-c", "pass"]),
        ("esostc --version", [esostc, "--version"]),
        ("esostc --help", [esostc, "--help"]),
        ("esostc generate --config examples/paper.toml", None),
    ]
    results = {}
    for name, cmd in cases:
        times = []
        for i in range(args.runs):
            c = cmd or [esostc, "generate", "--config", "examples/paper.toml", "--out", str(tmp / f"g{i}")]
            times.append(wall(c, env))
        results[name] = statistics.median(times)
        print(f"{name:48s} median {results[name]:.3f} s   (min {min(times):.3f}, max {max(times):.3f}, "
              f"{args.runs} runs)")
    base = results["python3 -c pass"]
    print(f"--version over bare python: {results['esostc --version'] - base:+.3f} s (goal <= 0.1); "
          f"--help: {results['esostc --help'] - base:+.3f} s (goal <= 0.1); "
          f"generate: {results['esostc generate --config examples/paper.toml']:.3f} s (goal <= 1.0)")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
