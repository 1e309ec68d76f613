"""``esostc tune``: CMA-ES over the ESO-STC gains against the robust study, written as a config."""
from __future__ import annotations

import importlib

from codegen import output
from codegen.config import TUNE_BUDGET_MAX, TUNE_SAMPLES_MAX, read_config_text
from codegen.errors import ClusterError, MissingPackageError
from esostc import api
from esostc.args import count, existing_path, new_file
from host_sim.studies.cluster import WORKERS_MAX, terminate_as_interrupt

EXIT_OK, EXIT_INFEASIBLE, EXIT_INTERRUPTED = 0, 1, 130


def _tune_module():
    """``host_sim.tune``, refused in one line when its optimiser (the ``cma`` package) is missing."""
    try:
        return importlib.import_module("host_sim.studies.tune")
    except ImportError as exc:
        raise MissingPackageError(f"esostc tune needs the cma package (CMA-ES), which is not installed ({exc}): "
                                  "pip install cma") from None


def run(args) -> int:
    tune = _tune_module()
    # every argument, before any work (exit 2, nothing written)
    count("--budget", args.budget, 1, TUNE_BUDGET_MAX)
    count("--samples", args.samples, 1, TUNE_SAMPLES_MAX)
    count("--seed", args.seed, 0, 2 ** 64 - 1)
    count("--workers", args.workers, 1, WORKERS_MAX)
    free = tune.parse_free(args.free)
    config = existing_path("--config", args.config)
    out = new_file("--out", args.out)      # a file in a folder that takes one, before any work
    output.check_file(out, force=args.force, option="--out", protect=(config,))
    cfg = api.load_config(config)
    base_text = read_config_text(config)    # the text TUNED.toml keeps, read with load_config's checks

    with terminate_as_interrupt():   # SIGTERM stops the search as Ctrl-C does: the best so far is written
        result = tune.tune_config(cfg, budget=args.budget, samples=args.samples, seed=args.seed, free=free,
                                  workers=args.workers, scheduler=args.scheduler, progress=not args.quiet)
        status = _write(importlib.import_module("host_sim.studies.tune_text"), result, args, out, config, base_text)
    if result.cluster_error:          # the cluster lost every worker: the best so far is written, one line
        raise ClusterError(result.cluster_error)
    return status


def _write(tune_text, result, args, out, config, base_text) -> int:
    """Print the summary and write the best so far (module docstring of host_sim.studies.tune)."""
    for line in tune_text.summary_lines(result):
        print(line)
    if result.best is None:
        print("interrupted before the starting gains were evaluated: nothing written")
        return EXIT_INTERRUPTED
    if not result.feasible:
        print(f"nothing written: no candidate meets the constraints (command rate <= "
              f"{result.max_command_rate:.4g} bar/s, every sample within the [robust] spec)")
        return EXIT_INTERRUPTED if result.interrupted else EXIT_INFEASIBLE
    text = tune_text.tuned_text(result, base_text, source=str(args.config), out=str(out))
    output.write_file(out, text, force=args.force, option="--out", protect=(config,), purpose="tune")
    if result.interrupted:
        print(f"wrote {out}: the best so far ({result.stop})")
        return EXIT_INTERRUPTED
    print(f"wrote {out}")
    return EXIT_OK
