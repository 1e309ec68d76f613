"""The closed-loop check of ``esostc design``: run the generated C on the plant, apply the settling criterion."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from codegen.config import Config
from codegen.constants import SETTLE_ERROR_B, SETTLE_SAT_FRACTION

from .simulate import LoopModule, tracking_errors


@dataclass(frozen=True)
class LoopCheck:
    duration: float
    error_a: float           # after the first reference period
    error_b: float
    last_error_b: float      # over the last reference period
    sat_fraction: float      # over the last reference period
    settles: bool
    reason: str              # why it does not settle ("" when it does)


def closed_loop_check(cfg: Config, duration: float) -> LoopCheck:
    """Run the generated C on the configured plant and apply the settling criterion."""
    period = 1.0 / cfg.reference.frequency
    run = LoopModule.build(cfg).run_c(cfg, duration)
    error_a, error_b = tracking_errors(run, period)
    last_start = run.t[-1] + cfg.controller.sample_time - period
    _, last_error_b = tracking_errors(run, last_start)
    sel = run.t >= last_start - 1e-12
    u = run.u[sel]
    c = cfg.controller
    tol = 1e-6 * max(1.0, abs(c.u_min), abs(c.u_max))   # the C returns float32-rounded limits
    at_limit = (u <= c.u_min + tol) | (u >= c.u_max - tol)
    sat = float(np.mean(at_limit)) if u.size else 0.0
    reasons = []
    if not last_error_b <= SETTLE_ERROR_B:
        reasons.append(f"Error_b over the last reference period {last_error_b:.3e} m > {SETTLE_ERROR_B:g} m")
    if not sat < SETTLE_SAT_FRACTION:
        reasons.append(f"command at a limit in {100 * sat:.1f} % of the last period "
                       f"(>= {100 * SETTLE_SAT_FRACTION:g} %)")
    return LoopCheck(duration, error_a, error_b, last_error_b, sat, not reasons, "; ".join(reasons))
