#!/usr/bin/env bash
# Undefined-behaviour fuzzing of the generated controller step (tests/fuzz/fuzz_step.c).
#   scripts/fuzz.sh [N] [SEED]       N inputs per controller (default 1000000), SEED (default 1)
# Environment: CONFIG (default examples/paper.toml), CONTROLLERS (default "eso-stc stc pid").
# Generates the controllers into a temporary folder, builds the harness with ASan + UBSan
# (-fno-sanitize-recover=all) and runs it; exit status 0 only if every run reports no failure
# and no sanitizer finding.
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-1000000}
SEED=${2:-1}
CONFIG=${CONFIG:-examples/paper.toml}
CONTROLLERS=${CONTROLLERS:-"eso-stc stc pid"}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/esostc-fuzz.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
status=0
for kind in $CONTROLLERS; do
    esostc generate --config "$CONFIG" --out "$tmp/gen-$kind" --controller "$kind" >/dev/null
    prefix=$(basename "$(ls "$tmp/gen-$kind"/*.h)" .h)
    tests/fuzz/build.sh "$CONFIG" "$tmp/gen-$kind" "$prefix" "$tmp/build-$kind/fuzz_step"
    echo "== $kind ($prefix): $N inputs, seed $SEED"
    ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=0:detect_leaks=1} \
    UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1} \
        "$tmp/build-$kind/fuzz_step" "$N" "$SEED" || status=1
done
[ "$status" -eq 0 ] && echo "fuzz: PASS" || echo "fuzz: FAIL"
exit "$status"
