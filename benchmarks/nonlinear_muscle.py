"""A muscle outside identify's model: stiffness quadratic in pressure, for benchmarks/identify_goal.py.

The three-element model of eq. (1) has the stiffness ``k0 + k1 P``; this muscle has
``k0 + k1 P + k2 P^2`` (``k2`` in N/(m bar^2)), which no [plant] key can express. It is the
host's Python plant (host_sim.loop.plant.PmaPlant: the same valve, integrator, damping branches and
sensor) with only the stiffness changed, so with ``k2 = 0`` it is that plant to the bit. It lives
here, beside the benchmark, and never in the shipped plant.

Two runs on it: ``open_loop_log`` plays a valve program and measures it (a bench log), and
``closed_loop`` steps a generated controller's cffi build (host_sim.loop.simulate.LoopModule)
from Python against it, in the order of host_sim.loop.simulate.run_python (that loop builds its
own PmaPlant, so it cannot take this one).
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from codegen.config import Config, PlantConfig
from host_sim.loop.plant import PmaPlant
from host_sim.loop.simulate import LoopModule, Run, divergence_time, time_base


class QuadraticStiffnessPlant(PmaPlant):
    """PmaPlant whose stiffness is ``k0 + k1 P + k2 P^2``."""

    def __init__(self, cfg: PlantConfig, dt: float, k2: float):
        self.k2 = float(k2)          # before PmaPlant's constructor, whose reset uses the stiffness
        super().__init__(cfg, dt)

    def stiffness(self, p: float) -> float:
        c = self.cfg
        return (c.k0 + c.k1 * p) + self.k2 * p * p

    def acceleration(self, x: float, v: float, p: float) -> float:
        c = self.cfg
        b = (c.b0i + c.b1i * p) if v >= 0.0 else (c.b0d + c.b1d * p)
        return ((((c.f0 + c.f1 * p) - self._mg) - b * v) - self.stiffness(p) * x) / self._m

    def rest_position(self, p: float) -> float:
        """Where the muscle rests at constant pressure ``p``."""
        c = self.cfg
        return ((c.f0 + c.f1 * p) - self._mg) / self.stiffness(p)

    def holding_pressure(self, x: float) -> float:
        """The pressure in [p_min, p_max] that holds the muscle at rest at ``x`` (the nearer end of
        the range when none does)."""
        c = self.cfg

        def net_force(p: float) -> float:
            return ((c.f0 + c.f1 * p) - self._mg) - self.stiffness(p) * x

        lo, hi = net_force(c.p_min), net_force(c.p_max)
        if lo * hi > 0.0:
            return c.p_min if abs(lo) < abs(hi) else c.p_max
        return float(brentq(net_force, c.p_min, c.p_max, xtol=1e-12))

    def reset(self, x0: float | None = None, p0: float = 0.0) -> None:
        super().reset(x0 if x0 is not None else self.rest_position(self._clamp(float(p0))), p0)


def straight_line_miss(k0: float, k1: float, k2: float, p_max: float) -> tuple[float, float]:
    """How far ``k0 + k1 P + k2 P^2`` is from the nearest straight line over [0, p_max] (least
    squares on a fine grid): (the largest miss in N/m, that miss over the mean stiffness)."""
    p = np.linspace(0.0, p_max, 601)
    k = k0 + k1 * p + k2 * p * p
    line = np.polyval(np.polyfit(p, k, 1), p)
    miss = float(np.max(np.abs(k - line)))
    return miss, miss / float(np.mean(k))


def open_loop_log(plant: PlantConfig, k2: float, dt: float, u: np.ndarray, p0: float) -> np.ndarray:
    """The sensor's reading at each period of the muscle played the command ``u`` from rest at ``p0``."""
    muscle = QuadraticStiffnessPlant(plant, dt, k2)
    muscle.reset(None, p0)
    y = np.empty(len(u))
    for k, command in enumerate(u):
        y[k] = muscle.measure()
        muscle.step(float(command))
    return y


def closed_loop(cfg: Config, k2: float, loop: LoopModule, duration: float) -> Run:
    """``cfg``'s controller (the cffi build ``loop``) tracking ``cfg``'s reference on the muscle of
    ``cfg.plant`` with stiffness term ``k2``; the start as the simulator's: at rest at the
    reference's start (or ``x0``), the valve holding it there (a bumpless start)."""
    T = cfg.controller.sample_time
    t, (r, rd, rdd) = time_base(cfg, duration)
    n = len(t)
    muscle = QuadraticStiffnessPlant(cfg.plant, T, k2)
    x0 = cfg.plant.x0 if cfg.plant.x0 is not None else float(r[0])
    muscle.reset(x0, muscle.holding_pressure(x0))
    law = loop.law
    state = loop.ffi.new(f"{law.prefix}_state_t *")
    step = getattr(loop.lib, f"{law.prefix}_step")
    out = law.output.name
    q = loop.to_c
    getattr(loop.lib, f"{law.prefix}_init")(state, q("y", muscle.measure()), q(out, muscle.pressure))
    xs, ys, us, vs, ps = (np.empty(n) for _ in range(5))
    for k in range(n):
        y = muscle.measure()
        xs[k], ys[k], vs[k], ps[k] = muscle.x, y, muscle.xdot, muscle.pressure
        u = loop.state_value(out, step(state, q("y", y), q("r", r[k]), q("r_dot", rd[k]), q("r_ddot", rdd[k])))
        us[k] = u
        muscle.step(u)
    return Run(t, r, xs, ys, us, {}, {"y": ys, "r": r, "r_dot": rd, "r_ddot": rdd}, vs, ps,
               diverged_at=divergence_time(t, xs, vs, ps))
