#!/usr/bin/env bash
# Every test of the project: set-up (idempotent), then pytest, which also builds and runs the
# C unit tests through CTest and compiles the generated C for the host and the ARM target.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec python3 -m pytest "$@"
