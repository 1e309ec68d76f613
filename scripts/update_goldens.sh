#!/usr/bin/env bash
# Regenerate the golden generated C in tests/golden (examples/paper.toml, float32 and fixed
# point) from the current generator, then show what changed. Review the diff before committing:
# every line of it is a change to the C the users get.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pytest -q tests/host/test_golden.py --update-goldens "$@"
git status --short -- tests/golden
