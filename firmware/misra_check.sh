#!/bin/sh
# MISRA C:2012 check (cppcheck misra addon) of the firmware sources, one run per port
# (the ports define the same HAL functions, so they must not be analysed together).
# Usage: firmware/misra_check.sh <dir with esostc.h>   (the generated controller header)
# Exit status non-zero when any finding is reported. Findings that are deviations are
# suppressed inline (with the reason) or by cppcheck-suppressions.txt; see MISRA_DEVIATIONS.md.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
gen=${1:?usage: misra_check.sh <ESOSTC_GENERATED_DIR>}
status=0
for port in host stm32f405 stm32g071 pil; do
    # the pil port reuses the STM32F405 startup header (only part of its register macros: 2.5) and
    # is analysed with the fault-injection hooks it is always built with
    extra=""
    if [ "$port" = pil ]; then
        extra="-I$here/ports/stm32f405 -DFW_FAULT_INJECTION=1 --suppress=misra-c2012-2.5:*stm32f405_regs.h"
    fi
    for plat in native unix32; do
        # shellcheck disable=SC2086
        out=$(cppcheck --addon=misra --std=c99 --enable=style,warning,performance,portability \
              --platform="$plat" --inline-suppr --suppressions-list="$here/cppcheck-suppressions.txt" \
              --error-exitcode=1 -q -I"$here/include" -I"$here/ports/$port" -I"$gen" $extra \
              "$here/src" "$here/ports/$port" "$here/include" 2>&1) || status=1
        if [ -n "$out" ]; then
            echo "== $port ($plat)"; echo "$out"; status=1
        fi
    done
done
[ "$status" -eq 0 ] && echo "misra_check: no findings (host, stm32f405, stm32g071, pil; native and 32-bit platforms)"
exit "$status"
