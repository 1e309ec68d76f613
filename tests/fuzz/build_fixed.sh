#!/usr/bin/env bash
# Build the sanitizer harness tests/fuzz/fuzz_fixed_step.c against one generated fixed-point controller.
#   tests/fuzz/build_fixed.sh CONFIG GEN_DIR PREFIX OUT_EXE [TARGET]
# GEN_DIR holds <PREFIX>.h/.c (esostc generate --target TARGET, a fixed-point target; default
# cortex-m0plus). The plan of the same config and target gives fuzz_fixed_config.h next to
# OUT_EXE: the raw range the generated C can leave in every state and the declared range of
# every input (raw). gcc (or $CC) with ASan + UBSan, no recovery, strict flags.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
[ $# -eq 4 ] || [ $# -eq 5 ] || { echo "usage: $0 CONFIG GEN_DIR PREFIX OUT_EXE [TARGET]" >&2; exit 2; }
config=$1 gen=$2 prefix=$3 out=$4 target=${5:-cortex-m0plus}
outdir=$(dirname "$out")
mkdir -p "$outdir"
PY=${PYTHON:-python3}
"$PY" - "$config" "$prefix" "$target" > "$outdir/fuzz_fixed_config.h" <<'PYEOF'
import sys
from codegen.config import load_config
from codegen.config import KINDS
from codegen.discretize import discretize
from codegen.formats.fixed import to_raw
from codegen.pipeline import with_target
from host_sim.loop.simulate import rendered_for
cfg = with_target(load_config(sys.argv[1]), sys.argv[3])
prefix = sys.argv[2]
kind = next((k for k in KINDS if discretize(cfg, k).prefix == prefix), None)
if kind is None:
    sys.exit(f"build_fixed.sh: no controller kind of {sys.argv[1]} has prefix {prefix}")
r = rendered_for(cfg, kind)
if r.plan is None:
    sys.exit(f"build_fixed.sh: target {sys.argv[3]} does not select fixed point")
plan = r.plan
def lit(v):
    return "INT32_MIN" if v == -2**31 else str(v)
def rng(name):
    iv = plan.ranges[name]
    return to_raw(iv.lo, plan.frac[name]), to_raw(iv.hi, plan.frac[name])
print(f"/* written by tests/fuzz/build_fixed.sh from {sys.argv[1]}, target {sys.argv[3]}, kind {kind} */")
print(f'#define CTRL_HEADER "{prefix}.h"')
print(f"#define CTRL_PREFIX {prefix}")
print(f"#define CTRL_UPREFIX {prefix.upper()}")
print("/* X(state, lo raw, hi raw): the raw range the generated C can leave in each state (the step")
print("   limits every state to its proved range on entry and stores the update unlimited; the init")
print("   limits each initial value to the proved range): plan.stored_limits() */")
rows = []
for s, (lo, hi) in plan.stored_limits().items():
    iv, (elo, ehi) = plan.ranges[s], plan.entry[s]
    print(f"/*   {s}: proved [{iv.lo:.9g}, {iv.hi:.9g}], Q{plan.frac[s]}, limited on entry to [{elo}, {ehi}] */")
    rows.append(f"    X({s}, {lit(lo)}, {lit(hi)}) \\")
print("#define STATE_FIELDS \\")
print("\n".join(rows))
print("")
lo, hi = [], []
for name in ("y", "r", "r_dot", "r_ddot"):
    a, b = rng(name) if name in plan.inputs else (0, 0)   # an input the law does not use: no range
    lo.append(lit(a)); hi.append(lit(b))
print("#define INPUT_LO_RAW { " + ", ".join(lo) + " }")
print("#define INPUT_HI_RAW { " + ", ".join(hi) + " }")
PYEOF
CC=${CC:-gcc}
STRICT=(-std=c99 -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wdouble-promotion -Wshadow -Werror)
SAN=(-fsanitize=address,undefined,signed-integer-overflow -fno-sanitize-recover=all -fno-omit-frame-pointer)
"$CC" "${STRICT[@]}" "${SAN[@]}" -O1 -g -I"$outdir" -I"$gen" "$here/fuzz_fixed_step.c" "$gen/$prefix.c" -o "$out"
