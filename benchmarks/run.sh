#!/usr/bin/env bash
# The benchmarks in one command: set-up, CasADi (benchmark-only dependency), then the run,
# which writes benchmarks/RESULTS.md. Not part of the test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
python3 -c "import casadi" 2>/dev/null || python3 -m pip install -q --disable-pip-version-check -e ".[bench]"
python3 benchmarks/closed_loop_speed.py
exec python3 benchmarks/run.py "$@"
