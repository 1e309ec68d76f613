"""``esostc cache``: where the build cache is and how big, per part (``--clear``: empty it)."""
from __future__ import annotations

from host_sim.toolchain import cache


def _mib(size: int) -> str:
    return f"{size / (1 << 20):.1f} MiB"


def _entries(n: int) -> str:
    return f"{n} entr{'y' if n == 1 else 'ies'}"


def run(args) -> int:
    root = cache.cache_root()
    limit = cache.max_bytes()           # a bad ESOSTC_CACHE_MAX_MB is refused here too (exit 2)
    if args.clear:
        n, size = cache.clear()
        print(f"cleared {root}: {_entries(n)}, {_mib(size)}")
        return 0
    n, size, _total = cache.usage()
    print(f"{root}: {_entries(n)}, {_mib(size)} of at most {_mib(limit)} "
          f"({cache.MAX_ENV}; the least recently used go first)")
    # one line per part: cffi modules, PIL images, MISRA results
    for part, (n, size) in cache.usage_by_part().items():
        print(f"  {part}/: {_entries(n)}, {_mib(size)}")
    return 0
