#!/usr/bin/env bash
# Sanitizer fuzzing (ASan + UBSan, -fno-sanitize-recover=all: the first report aborts) of
#   1. the generated float32 step of each controller (tests/fuzz/fuzz_step.c),
#   2. the generated fixed-point step of each controller (tests/fuzz/fuzz_fixed_step.c; generated
#      with --controller all --target $FIXED_TARGET; arbitrary int32 inputs, command within
#      [U_MIN_RAW, U_MAX_RAW], state within its proved range),
#   3. the firmware modules on the host port with the generated float32 controller
#      (tests/fuzz/fuzz_firmware.c: sensor, valve, trajectory, control_task).
#
#   scripts/fuzz.sh [N] [SEED]
#
# N inputs per target (default 1000000: one input is one step call; the firmware harness runs
# N inputs for each of its four targets), SEED (default 1).
# Environment: CONFIG (default examples/paper.toml), CONTROLLERS (default "eso-stc stc pid"),
# FIXED_TARGET (default cortex-m0plus), PARTS (default "float32 fixed firmware").
# Exit status 0 only if every run reports no failure and no sanitizer finding.
# At the default N the whole script takes about 20 s on one core (this machine), about half of it
# generation and builds.
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-1000000}
SEED=${2:-1}
CONFIG=${CONFIG:-examples/paper.toml}
CONTROLLERS=${CONTROLLERS:-"eso-stc stc pid"}
FIXED_TARGET=${FIXED_TARGET:-cortex-m0plus}
PARTS=${PARTS:-"float32 fixed firmware"}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/esostc-fuzz.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
export ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=0:detect_leaks=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
status=0
has() { case " $PARTS " in *" $1 "*) return 0 ;; *) return 1 ;; esac; }

if has float32; then
    for kind in $CONTROLLERS; do
        esostc generate --config "$CONFIG" --out "$tmp/gen-$kind" --controller "$kind" >/dev/null
        prefix=$(basename "$(ls "$tmp/gen-$kind"/*.h)" .h)
        tests/fuzz/build.sh "$CONFIG" "$tmp/gen-$kind" "$prefix" "$tmp/build-$kind/fuzz_step"
        echo "== float32 $kind ($prefix): $N inputs, seed $SEED"
        "$tmp/build-$kind/fuzz_step" "$N" "$SEED" || status=1
    done
fi

if has fixed; then
    esostc generate --config "$CONFIG" --out "$tmp/gen-fixed" --controller all --target "$FIXED_TARGET" >/dev/null
    for h in "$tmp/gen-fixed"/*.h; do
        prefix=$(basename "$h" .h)
        tests/fuzz/build_fixed.sh "$CONFIG" "$tmp/gen-fixed" "$prefix" "$tmp/build-fixed-$prefix/fuzz_fixed_step" \
            "$FIXED_TARGET"
        echo "== fixed ($FIXED_TARGET) $prefix: $N inputs, seed $SEED"
        "$tmp/build-fixed-$prefix/fuzz_fixed_step" "$N" "$SEED" || status=1
    done
fi

if has firmware; then
    # the controller and the controller_api.h the firmware includes (what `esostc firmware` writes)
    python3 - "$CONFIG" "$tmp/gen-fw" <<'PY'
import sys
from pathlib import Path

from codegen.config import load_config
from codegen.firmware import render_controller_api
from host_sim.loop.simulate import rendered_for

r = rendered_for(load_config(sys.argv[1]), "eso-stc")
out = Path(sys.argv[2])
out.mkdir(parents=True, exist_ok=True)
for f in [*r.files, render_controller_api(r)]:
    (out / f.name).write_text(f.text, encoding="utf-8")
PY
    tests/fuzz/build_firmware.sh "$tmp/gen-fw" "$tmp/build-fw/fuzz_firmware"
    echo "== firmware (host port, generated float32 controller): $N inputs per target, seed $SEED"
    "$tmp/build-fw/fuzz_firmware" "$N" "$SEED" || status=1
fi

[ "$status" -eq 0 ] && echo "fuzz: PASS" || echo "fuzz: FAIL"
exit "$status"
