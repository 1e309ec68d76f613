"""The fixed-point square root (codegen/formats/fixed/isqrt.py) over every normalised argument.

    python3 benchmarks/isqrt_exhaustive.py

Prints the largest |root - sqrt(a)| over all 3 * 2^30 arguments in [2^30, 2^32), before the final
rounded shift, beside the bound the error analysis proves (``isqrt.ERROR``); a few minutes (numpy).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from codegen.formats.fixed import isqrt  # noqa: E402


def main() -> int:
    t0 = time.perf_counter()
    worst = isqrt.exhaustive_error()
    print(f"isqrt: {isqrt.ENTRIES}-entry table, exhaustive max |root - sqrt(a)| = {worst:.4f} "
          f"(proved bound {isqrt.ERROR:.4f}) in {time.perf_counter() - t0:.0f} s")
    return 0 if worst <= isqrt.ERROR else 1


if __name__ == "__main__":
    raise SystemExit(main())
