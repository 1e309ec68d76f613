"""Worker processes that do not run the calling script again.

``distributed.LocalCluster`` starts its workers with multiprocessing's "spawn": each new process
imports the main module of the caller again (as ``__mp_main__``) before it runs anything.  A plain
script that calls ``esostc.run_robust`` or ``tune_config`` at its top level, without an
``if __name__ == "__main__":`` guard, would run its whole body again in every worker, which then
tries to start a cluster of its own ("Nanny failed to start").  The workers need nothing of that
script (they run ``host_sim`` functions), so ``main_not_reimported`` hides the main module's file
and spec from multiprocessing while the cluster starts: without them, spawn imports no main
module.  A worker process that imports the script anyway (a restart by a nanny, a cluster
started elsewhere) is refused in one line saying what to add.
"""
from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager

from codegen.errors import UsageError

GUARD_HINT = ('put the calls of the script under  if __name__ == "__main__":  (a worker process imported '
              "the script again and reached the study)")


@contextmanager
def main_not_reimported() -> Iterator[None]:
    """While the block starts worker processes, spawn does not import ``__main__`` in them."""
    main = sys.modules.get("__main__")
    if main is None:
        yield
        return
    if getattr(main, "__name__", "") == "__mp_main__":   # this is a spawned process importing the script
        raise UsageError(f"esostc: a study started inside a worker process: {GUARD_HINT}")
    saved = {key: main.__dict__[key] for key in ("__file__", "__spec__") if key in main.__dict__}
    main.__dict__.pop("__file__", None)
    if "__spec__" in saved:
        main.__spec__ = None
    try:
        yield
    finally:
        main.__dict__.update(saved)
