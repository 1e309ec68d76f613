#!/usr/bin/env bash
# Every test of the project: set-up (idempotent), then pytest, which also builds and runs the
# C unit tests through CTest and compiles the generated C for the host and the ARM target.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
PY=${PYTHON:-python3}
# the interpreter set-up installed into (PYTHON=DIR/bin/python: a virtual environment), its
# scripts (esostc, cppcheck) first on PATH
PATH="$("$PY" -c "import os, sys; print(os.path.dirname(sys.executable))"):$PATH"
export PATH
# on every core (pytest-xdist): the suite takes about 11 min on 2 cores instead of 17
exec "$PY" -m pytest -n "${ESOSTC_TEST_JOBS:-auto}" "$@"
