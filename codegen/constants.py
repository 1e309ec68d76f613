"""Plain constants the command line shows: the controller kinds, the paper's loads, and the names and thresholds
of ``esostc design``.

This module imports nothing: the argument specifications (``esostc.cli``) take these for
``--help`` without loading numpy (``codegen.design`` does) or the config parser
(``codegen.config``, which re-exports ``KINDS``).
"""
from __future__ import annotations

KINDS = ("eso-stc", "stc", "pid")   # the controller laws: ESO-STC and the two baselines
KIND_LABELS = {"eso-stc": "ESO-STC", "stc": "STC", "pid": "PID"}   # how reports name them

# The paper's payloads (kg): the loads ``esostc reproduce`` compares the controllers at, and those the
# fixed-point range simulation covers besides the configured one (codegen.pipeline, host_sim.loop.simulate).
PAPER_LOADS = (0.0, 1.5, 2.5)

# Settling criterion of the designed loop (codegen.design, host_sim.design_check), over the LAST
# reference period of the closed-loop run:
SETTLE_ERROR_B = 1e-3       # m, max tracking error over the last reference period
SETTLE_SAT_FRACTION = 0.2   # max fraction of samples with the command at a limit
MAX_DURATION = 3600.0       # s, longest closed-loop run of `esostc design`

OBSERVER_ARGS = ("beta1", "beta2", "beta3")             # the observer gains (--beta1 --beta2 --beta3)
STC_AUX_ARGS = ("L", "chi", "alpha", "beta", "gamma")   # eq. (30)-(31) auxiliary parameters
STC_GAIN_ARGS = ("k1", "k2")                             # the super-twisting gains
