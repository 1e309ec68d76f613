#!/usr/bin/env bash
# Refresh constraints/tools.txt: the newest release of each pinned test tool, resolved in a
# throw-away virtual environment together with esostc's test extra. Review the diff, run
# `bash scripts/test.sh` (it installs the new pins), fix what the new tools report, commit.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
venv=$(mktemp -d)
trap 'rm -rf "$venv"' EXIT
"$PY" -m venv "$venv"
tools=$(grep -Ev '^\s*(#|$)' constraints/tools.txt | sed 's/[=<>!~].*//')
# shellcheck disable=SC2086
"$venv/bin/pip" install -q --disable-pip-version-check --upgrade $tools
{
    grep -E '^\s*#' constraints/tools.txt
    for t in $tools; do
        echo "$t==$("$venv/bin/python" -c 'import importlib.metadata as m, sys; print(m.version(sys.argv[1]))' "$t")"
    done
} > constraints/tools.txt.new
mv constraints/tools.txt.new constraints/tools.txt
git --no-pager diff --stat -- constraints/tools.txt || true
