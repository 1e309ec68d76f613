#!/usr/bin/env bash
# Build the sanitizer harness tests/fuzz/fuzz_step.c against one generated controller.
#   tests/fuzz/build.sh CONFIG GEN_DIR PREFIX OUT_EXE
# GEN_DIR holds <PREFIX>.h/.c (esostc generate). The declared [ranges] of CONFIG go into a
# fuzz_config.h next to OUT_EXE. gcc (or $CC) with ASan + UBSan, no recovery: the first report
# aborts the run with a non-zero status. The harness is built with the project's strict flags.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
[ $# -eq 4 ] || { echo "usage: $0 CONFIG GEN_DIR PREFIX OUT_EXE" >&2; exit 2; }
config=$1 gen=$2 prefix=$3 out=$4
outdir=$(dirname "$out")
mkdir -p "$outdir"
PY=${PYTHON:-python3}
"$PY" - "$config" "$prefix" > "$outdir/fuzz_config.h" <<'PYEOF'
import sys
from codegen.config import load_config
from codegen.formats.float32 import literal
cfg = load_config(sys.argv[1])
prefix = sys.argv[2]
print("/* written by tests/fuzz/build.sh from", sys.argv[1], "*/")
print(f'#define CTRL_HEADER "{prefix}.h"')
print(f"#define CTRL_PREFIX {prefix}")
print(f"#define CTRL_UPREFIX {prefix.upper()}")
for name in ("y", "r", "r_dot", "r_ddot"):
    lo, hi = getattr(cfg.ranges, name)
    print(f"#define RANGE_{name.upper()}_MIN ({literal(lo)})")
    print(f"#define RANGE_{name.upper()}_MAX ({literal(hi)})")
PYEOF
CC=${CC:-gcc}
STRICT=(-std=c99 -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wdouble-promotion -Wshadow -Werror)
SAN=(-fsanitize=address,undefined -fsanitize=float-cast-overflow -fno-sanitize-recover=all -fno-omit-frame-pointer)
"$CC" "${STRICT[@]}" "${SAN[@]}" -O1 -g -ffp-contract=off -I"$outdir" -I"$gen" \
    "$here/fuzz_step.c" "$gen/$prefix.c" -lm -o "$out"
