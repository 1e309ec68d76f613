"""The report's figures as SVG: the pole map (observer and sliding surface, continuous and discrete) and
the observer's frequency responses (continuous and discrete law)."""
from __future__ import annotations

import io

import numpy as np
from matplotlib import rc_context
from matplotlib.figure import Figure as MplFigure

from codegen.config import Config
from codegen.discretize import DiscreteLaw, observer_numeric

from .records import Figure, PoleRow

BODE_POINTS = 400


# ----------------------------------------------------------------------------- figures
def svg_bytes(fig) -> bytes:
    buf = io.BytesIO()
    with rc_context({"svg.hashsalt": "esostc-report", "svg.fonttype": "path"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    return buf.getvalue()


def pole_data(cfg: Config, law: DiscreteLaw) -> list[PoleRow]:
    A, _ = observer_numeric(cfg)
    T = law.sample_time
    cont = sorted(np.linalg.eigvals(A), key=lambda p: (p.real, p.imag))
    disc = list(np.linalg.eigvals(np.array(law.Ad))) if law.Ad else []
    rows = []
    for i, p in enumerate(cont):
        zm = np.exp(p * T)
        z = min(disc, key=lambda q: abs(q - zm)) if disc else complex("nan")
        if disc:
            disc.remove(z)
        wn = abs(p)
        rows.append(PoleRow(f"observer pole {i + 1}", complex(p), complex(z), complex(zm), float(wn),
                            float(-p.real / wn) if wn else 1.0))
    c1 = cfg.controller.c1
    rows.append(PoleRow("sliding surface s = c1 e + e_dot", complex(-c1), complex(np.exp(-c1 * T)),
                        complex(np.exp(-c1 * T)), float(c1), 1.0))
    return rows


def pole_figure(cfg: Config, law: DiscreteLaw, poles: list[PoleRow]) -> bytes:
    fig = MplFigure(figsize=(10, 4.4), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    obs = [p for p in poles if p.what.startswith("observer")]
    sl = [p for p in poles if not p.what.startswith("observer")]
    a1.plot([p.s.real for p in obs], [p.s.imag for p in obs], "x", ms=10, mew=2, label="observer (eig A)")
    a1.plot([p.s.real for p in sl], [p.s.imag for p in sl], "o", ms=8, mfc="none", mew=2,
            label="sliding surface (-c1)")
    a1.axhline(0, color="0.6", lw=0.8)
    a1.axvline(0, color="0.6", lw=0.8)
    a1.set_xlabel("Re s (1/s)")
    a1.set_ylabel("Im s (1/s)")
    a1.set_title("continuous (s-plane)")
    a1.legend(loc="best", fontsize=8)
    a1.grid(True, alpha=0.3)
    th = np.linspace(0, 2 * np.pi, 400)
    a2.plot(np.cos(th), np.sin(th), color="0.4", lw=0.8, label="unit circle")
    lim = 1.0 - law.stability_margin
    a2.plot(lim * np.cos(th), lim * np.sin(th), "--", color="0.6", lw=0.8,
            label=f"1 - margin = {lim:g}")
    a2.plot([p.z.real for p in obs], [p.z.imag for p in obs], "x", ms=10, mew=2,
            label=f"observer (eig Ad, {law.method})")
    a2.plot([p.z_mapped.real for p in obs], [p.z_mapped.imag for p in obs], "+", ms=12, mew=1,
            label="exp(s T) of the continuous poles")
    a2.plot([p.z.real for p in sl], [p.z.imag for p in sl], "o", ms=8, mfc="none", mew=2,
            label="sliding surface exp(-c1 T)")
    a2.set_aspect("equal")
    a2.set_xlabel("Re z")
    a2.set_ylabel("Im z")
    rho = law.spectral_radius if law.spectral_radius is not None else float("nan")
    a2.set_title(f"discrete (z-plane), T = {law.sample_time:g} s, radius {rho:.6f}")
    a2.legend(loc="lower left", fontsize=7)
    a2.grid(True, alpha=0.3)
    # an inset of the cluster near z = 1, where the poles of a fast sample rate sit
    zs = [p.z for p in poles] + [p.z_mapped for p in obs]
    lo_x = min(z.real for z in zs)
    if lo_x > 0.5:
        ins = a2.inset_axes([0.56, 0.56, 0.42, 0.42])
        ins.plot(np.cos(th), np.sin(th), color="0.4", lw=0.8)
        ins.plot(lim * np.cos(th), lim * np.sin(th), "--", color="0.6", lw=0.8)
        ins.plot([p.z.real for p in obs], [p.z.imag for p in obs], "x", ms=8, mew=2)
        ins.plot([p.z_mapped.real for p in obs], [p.z_mapped.imag for p in obs], "+", ms=10, mew=1)
        ins.plot([p.z.real for p in sl], [p.z.imag for p in sl], "o", ms=7, mfc="none", mew=2)
        span = max(1.0 - lo_x, max(abs(z.imag) for z in zs), 1e-3) * 1.3
        ins.set_xlim(1.0 - span, 1.0 + 0.2 * span)
        ins.set_ylim(-span * 0.6, span * 0.6)
        ins.tick_params(labelsize=6)
        ins.grid(True, alpha=0.3)
    return svg_bytes(fig)


def frequency_responses(cfg: Config, law: DiscreteLaw, w: np.ndarray) -> dict[str, np.ndarray]:
    """Observer responses at w (rad/s): y -> x2_hat and d* -> d_hat, continuous and discrete.

    d* -> d_hat: the plant x1'' = d* + g0 u with u = 0 gives y = d* / s^2 exactly (also at the
    sampling instants of a sinusoid), so the response is the observer's y -> d_hat times 1/(jw)^2;
    the u path cancels for the observer's exact model.
    """
    A, B = observer_numeric(cfg)
    T = law.sample_time
    n = A.shape[0]
    By = B[:, 1]
    Ad, Bd, Cd, Dd = (np.array(m, dtype=float) for m in (law.Ad, law.Bd, law.Cd, law.Dd))
    s = 1j * w
    z = np.exp(s * T)
    cont = np.array([np.linalg.solve(si * np.eye(n) - A, By) for si in s])            # (len(w), 3)
    disc = np.array([Cd @ np.linalg.solve(zi * np.eye(n) - Ad, Bd[:, 1]) + Dd[:, 1] for zi in z])
    return {"y_x2_c": cont[:, 1], "y_x2_d": disc[:, 1], "d_dhat_c": cont[:, 2] / s ** 2,
            "d_dhat_d": disc[:, 2] / s ** 2, "ideal": s}


def bode_figure(cfg: Config, law: DiscreteLaw) -> tuple[bytes, np.ndarray, dict]:
    T = law.sample_time
    nyq = np.pi / T
    w = np.logspace(0.0, np.log10(nyq), BODE_POINTS)
    H = frequency_responses(cfg, law, w)
    fig = MplFigure(figsize=(10, 6.4), layout="constrained")
    ax = fig.subplots(2, 2, sharex=True)

    def db(h):
        return 20.0 * np.log10(np.abs(h))

    def deg(h):
        return np.degrees(np.unwrap(np.angle(h)))

    for col, (key, title, ideal) in enumerate((("y_x2", "y -> x2_hat (velocity estimate)", True),
                                               ("d_dhat", "d* -> d_hat (disturbance estimate)", False))):
        hc, hd = H[f"{key}_c"], H[f"{key}_d"]
        ax[0, col].semilogx(w, db(hc), lw=1.5, label="continuous")
        ax[0, col].semilogx(w, db(hd), "--", lw=1.2, label=f"discrete ({law.method}, T = {T:g} s)")
        ax[1, col].semilogx(w, deg(hc), lw=1.5, label="continuous")
        ax[1, col].semilogx(w, deg(hd), "--", lw=1.2, label="discrete")
        if ideal:
            ax[0, col].semilogx(w, db(H["ideal"]), ":", color="0.4", lw=1.0, label="ideal derivative s")
            ax[1, col].semilogx(w, deg(H["ideal"]), ":", color="0.4", lw=1.0, label="ideal derivative s")
        ax[0, col].set_title(title)
        ax[0, col].set_ylabel("magnitude (dB)")
        ax[1, col].set_ylabel("phase (deg)")
        ax[1, col].set_xlabel("frequency (rad/s)")
        for a in ax[:, col]:
            a.axvline(nyq, color="0.5", lw=0.8, ls="-.")
            a.grid(True, which="both", alpha=0.3)
        ax[0, col].legend(loc="best", fontsize=8)
    ax[1, 0].annotate("Nyquist", (nyq, 0.02), xycoords=("data", "axes fraction"), fontsize=7, ha="right")
    return svg_bytes(fig), w, H


def report_figures(cfg: Config, law: DiscreteLaw, poles: list[PoleRow]) -> list[Figure]:
    bode, _, _ = bode_figure(cfg, law)
    poles_svg, bode_svg = FIGURE_NAMES
    return [Figure(poles_svg, "Pole map",
                   "Observer poles (eig A; eig Ad of the emitted discrete observer, with exp(s T) of the "
                   "continuous poles for comparison) and the sliding-surface pole -c1 (exp(-c1 T)).",
                   pole_figure(cfg, law, poles)),
            Figure(bode_svg, "Observer frequency responses",
                   "Bode magnitude and phase of the observer from the measured position y to the velocity "
                   "estimate x2_hat, and from the lumped disturbance d* (through the plant x1'' = d* + g0 u, "
                   "u = 0) to the disturbance estimate d_hat; continuous law and the emitted discrete law, up "
                   "to the Nyquist frequency pi/T.", bode)]


FIGURE_NAMES = ("poles.svg", "bode.svg")     # the figures of every report (``report_figures``)
