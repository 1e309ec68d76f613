"""``esostc design``: choose the ESO-STC gains, check them in closed loop, write a config.

Observer gains (eq. 6-8) either from a bandwidth ``w_o`` (all three observer poles at -w_o):
``beta1 = 3 w_o, beta2 = 3 w_o^2, beta3 = w_o^3``, or given explicitly.

Super-twisting gains (eq. 30-31) from the auxiliary parameters ``chi, alpha, beta, gamma`` and
the bound ``L`` on the derivative of the observer's disturbance error:
``k1 = chi sqrt(2 gamma / ((1 - beta) alpha)) sqrt(L)``, ``k2 = (1 + beta) / (1 - beta) L``,
valid when ``chi > 0``, ``0 < beta < 1``, ``alpha > 0``, ``gamma > 1``, ``L > 0`` and (33)
``chi - (2/gamma) alpha > alpha^2 - beta (1 + chi) alpha + (1 + chi)^2 / 4``;
or ``k1, k2`` given explicitly.

The designed config is validated as ``generate`` would (including the discrete observer's
stability at the sample time), then simulated in closed loop on the configured ``[plant]``
with the generated C (``host_sim.simulate.LoopModule``), and written as TOML.

Settling criterion (``settles``): over the LAST reference period of the run,
  * ``Error_b = max |x1d - x1| <= SETTLE_ERROR_B`` (1e-3 m), and
  * the command is at ``u_min`` or ``u_max`` in fewer than ``SETTLE_SAT_FRACTION`` (20 %) of
    the samples (it does not chatter between the limits).
A design that does not settle is still written (it is a valid controller, just not a
recommended one): a ``warning:`` line is printed and the exit status is still 0.
Exit status 2: bad input (nothing written); 1: the host C build failed (nothing written).
"""
from __future__ import annotations

import dataclasses
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .config import SECTIONS, Config, ConfigError, load_config, parse_config

SETTLE_ERROR_B = 1e-3       # m, max tracking error over the last reference period
SETTLE_SAT_FRACTION = 0.2   # max fraction of samples with the command at a limit
MIN_DURATION = 8.0          # s, shortest default closed-loop run
MAX_DURATION = 3600.0       # s

OBSERVER_ARGS = ("beta1", "beta2", "beta3")
STC_AUX_ARGS = ("L", "chi", "alpha", "beta", "gamma")
STC_GAIN_ARGS = ("k1", "k2")


# ---------------------------------------------------------------------------------------------
# The design equations


def observer_gains_from_bandwidth(w_o: float) -> tuple[float, float, float]:
    """Triple pole at -w_o: (s + w_o)^3 = s^3 + 3 w_o s^2 + 3 w_o^2 s + w_o^3."""
    if not (math.isfinite(w_o) and w_o > 0.0):
        raise ConfigError("--w-o", f"must be > 0, got {w_o:g}")
    return 3.0 * w_o, 3.0 * w_o * w_o, w_o ** 3


def check_stc_conditions(L: float, chi: float, alpha: float, beta: float, gamma: float) -> None:
    """Raise ConfigError naming the first violated condition of eq. (30)-(33)."""
    if not chi > 0.0:
        raise ConfigError("--chi", f"must be > 0, got {chi:g}")
    if not 0.0 < beta < 1.0:
        raise ConfigError("--beta", f"must be in (0, 1), got {beta:g}")
    if not alpha > 0.0:
        raise ConfigError("--alpha", f"must be > 0, got {alpha:g}")
    if not gamma > 1.0:
        raise ConfigError("--gamma", f"must be > 1, got {gamma:g}")
    if not L > 0.0:
        raise ConfigError("--L", f"must be > 0, got {L:g}")
    lhs = chi - (2.0 / gamma) * alpha
    rhs = alpha * alpha - beta * (1.0 + chi) * alpha + (1.0 + chi) ** 2 / 4.0
    if not lhs > rhs:
        raise ConfigError(
            "--chi --alpha --beta --gamma",
            f"violate condition (33): chi - (2/gamma) alpha = {lhs:.6g} must exceed "
            f"alpha^2 - beta (1 + chi) alpha + (1 + chi)^2/4 = {rhs:.6g}")


def stc_gains(L: float, chi: float, alpha: float, beta: float, gamma: float) -> tuple[float, float]:
    """Eq. (30)-(31), after checking the conditions: returns (k1, k2)."""
    check_stc_conditions(L, chi, alpha, beta, gamma)
    k1 = chi * math.sqrt(2.0 * gamma / ((1.0 - beta) * alpha)) * math.sqrt(L)
    k2 = (1.0 + beta) / (1.0 - beta) * L
    return k1, k2


def observer_poles(beta1: float, beta2: float, beta3: float):
    """Continuous observer poles: roots of s^3 + beta1 s^2 + beta2 s + beta3."""
    import numpy as np

    return np.roots([1.0, beta1, beta2, beta3])


# ---------------------------------------------------------------------------------------------
# TOML writer for the flat sections of Config


def _toml_string(s: str) -> str:
    out = ['"']
    for ch in s:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _toml_value(name: str, v) -> str:
    if isinstance(v, bool):
        raise TypeError(f"{name}: booleans are not config values")
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"{name}: non-finite value {v}")
        return repr(v)          # shortest text that reads back to the same double; valid TOML
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml_value(name, x) for x in v) + "]"
    raise TypeError(f"{name}: cannot write {type(v).__name__}")


def config_to_toml(cfg: Config, header: tuple[str, ...] = ()) -> str:
    """TOML text of every section of ``cfg`` (all keys spelled out; ``None`` keys omitted)."""
    lines = [f"# {h}" if h else "#" for h in header]
    for section in SECTIONS:
        if lines:
            lines.append("")
        lines.append(f"[{section}]")
        obj = getattr(cfg, section)
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if v is None:
                lines.append(f"# {f.name} = (unset: default)")
                continue
            lines.append(f"{f.name} = {_toml_value(f'{section}.{f.name}', v)}")
    return "\n".join(lines) + "\n"


def write_text_atomic(path: Path, text: str, force: bool) -> None:
    """Write ``text`` to ``path`` via a temporary file beside it; never clobber unless ``force``."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".esostc-tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)     # mkstemp makes 0600; look like an ordinary new file
        if force:
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)       # atomic, and fails if path appeared meanwhile
            except FileExistsError:
                raise ConfigError("--out", f"{path} exists (use --force to overwrite)") from None
            except OSError:              # no hard links on this filesystem
                if path.exists():
                    raise ConfigError("--out", f"{path} exists (use --force to overwrite)") from None
                os.replace(tmp, path)
    except OSError as exc:
        raise ConfigError("--out", f"{path}: {exc.strerror or exc}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


# ---------------------------------------------------------------------------------------------
# Closed-loop check


@dataclass(frozen=True)
class LoopCheck:
    duration: float
    error_a: float           # after the first reference period
    error_b: float
    last_error_b: float      # over the last reference period
    sat_fraction: float      # over the last reference period
    settles: bool
    reason: str              # why it does not settle ("" when it does)


def default_duration(cfg: Config) -> float:
    """Two reference periods, at least MIN_DURATION seconds."""
    return max(MIN_DURATION, 2.0 / cfg.reference.frequency)


def closed_loop_check(cfg: Config, duration: float) -> LoopCheck:
    """Run the generated C on the configured plant and apply the settling criterion."""
    import numpy as np

    from host_sim.simulate import LoopModule, tracking_errors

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


# ---------------------------------------------------------------------------------------------
# Command line


def _number(args, name: str, flag: str) -> float | None:
    raw = getattr(args, name)
    if raw is None:
        return None
    try:
        x = float(raw)
    except ValueError:
        raise ConfigError(flag, f"expected a number, got {raw!r}") from None
    if not math.isfinite(x):
        raise ConfigError(flag, f"must be finite, got {raw!r}")
    return x


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _all_or_none(args, names: tuple[str, ...], what: str) -> dict | None:
    vals = {n: _number(args, n, _flag(n)) for n in names}
    given = [n for n, v in vals.items() if v is not None]
    if not given:
        return None
    missing = [n for n in names if vals[n] is None]
    if missing:
        raise ConfigError(_flag(missing[0]), f"missing: {what} needs {' '.join(_flag(n) for n in names)} "
                                            f"together (got {' '.join(_flag(n) for n in given)})")
    return vals


def _positive_arg(flag: str, v: float) -> None:
    if not v > 0.0:
        raise ConfigError(flag, f"must be > 0, got {v:g}")


def _load_base(path: str | None) -> Config:
    if path is None:
        return Config()
    try:
        return load_config(path)
    except ConfigError as exc:
        if exc.field == "--config":
            raise ConfigError("--base", exc.reason) from None
        raise ConfigError(exc.field, f"{exc.reason} (in --base {path})") from None


def _check_out(path: Path, force: bool) -> None:
    if path.is_dir():
        raise ConfigError("--out", f"{path} is a directory")
    if not path.parent.is_dir():
        raise ConfigError("--out", f"{path.parent} is not an existing directory")
    if path.exists() and not force:
        raise ConfigError("--out", f"{path} exists (use --force to overwrite)")
    if path.exists() and not path.is_file():
        raise ConfigError("--out", f"{path} is not a regular file")


def _fmt_pole(p) -> str:
    # a repeated root (the w_o design) comes back from np.roots split by ~eps^(1/3) |p|
    if abs(p.imag) < 1e-4 * max(1.0, abs(p)):
        return f"{p.real:.4g}"
    return f"{p.real:.4g} {'+' if p.imag >= 0 else '-'} {abs(p.imag):.4g}j"


def run(args) -> int:
    from .discretize import discretize

    # 1. every argument, before any work
    def given(names):
        return any(getattr(args, n) is not None for n in names)

    if args.w_o is not None and given(OBSERVER_ARGS):
        raise ConfigError("--w-o", "give either --w-o or --beta1 --beta2 --beta3, not both")
    if given(STC_AUX_ARGS) and given(STC_GAIN_ARGS):
        raise ConfigError("--k1", "give either --L --chi --alpha --beta --gamma or --k1 --k2, not both")
    w_o = _number(args, "w_o", "--w-o")
    betas = _all_or_none(args, OBSERVER_ARGS, "an explicit observer")
    aux = _all_or_none(args, STC_AUX_ARGS, "the design by eq. (30)-(31)")
    ks = _all_or_none(args, STC_GAIN_ARGS, "explicit STC gains")
    c1 = _number(args, "c1", "--c1")
    g0 = _number(args, "g0", "--g0")
    T = _number(args, "sample_time", "--sample-time")
    duration = _number(args, "duration", "--duration")
    for flag, v in (("--c1", c1), ("--g0", g0), ("--sample-time", T)):
        if v is not None:
            _positive_arg(flag, v)
    if T is not None and T > 1.0:
        raise ConfigError("--sample-time", f"{T:g} s is not a control period (expected <= 1 s)")

    ctl: dict[str, float] = {}
    source: dict[str, str] = {}
    if w_o is not None:
        ctl.update(zip(OBSERVER_ARGS, observer_gains_from_bandwidth(w_o)))
        source.update(dict.fromkeys(OBSERVER_ARGS, "--w-o"))
    elif betas is not None:
        for n, v in betas.items():
            _positive_arg(_flag(n), v)
        ctl.update(betas)
        source.update({n: _flag(n) for n in OBSERVER_ARGS})
    if aux is not None:
        ctl.update(zip(STC_GAIN_ARGS, stc_gains(**aux)))
        source.update(dict.fromkeys(STC_GAIN_ARGS, "--L --chi --alpha --beta --gamma"))
    elif ks is not None:
        for n, v in ks.items():
            _positive_arg(_flag(n), v)
        ctl.update(ks)
        source.update({n: _flag(n) for n in STC_GAIN_ARGS})
    for n, v in (("c1", c1), ("g0", g0), ("sample_time", T)):
        if v is not None:
            ctl[n] = v
            source[n] = _flag(n)

    out = Path(args.out)
    _check_out(out, args.force)
    base = _load_base(args.base)

    # 2. the designed config, validated as `generate` would (round trip through the parser)
    cfg = dataclasses.replace(base, controller=dataclasses.replace(base.controller, **ctl), source="")
    try:
        data = {s: {f.name: getattr(getattr(cfg, s), f.name) for f in dataclasses.fields(getattr(cfg, s))
                    if getattr(getattr(cfg, s), f.name) is not None} for s in SECTIONS}
        data = {s: {k: list(v) if isinstance(v, tuple) else v for k, v in t.items()} for s, t in data.items()}
        cfg = parse_config(data)
        law = discretize(cfg)
    except ConfigError as exc:
        key = exc.field.split(".", 1)[1] if exc.field.startswith("controller.") else None
        if key in source:
            raise ConfigError(source[key], f"{exc.reason} ({exc.field})") from None
        raise

    if duration is None:
        duration = default_duration(cfg)
    period = 1.0 / cfg.reference.frequency
    if not 2.0 * period <= duration <= MAX_DURATION:
        raise ConfigError("--duration", f"must be in [{2.0 * period:g}, {MAX_DURATION:g}] s "
                                        f"(at least two reference periods), got {duration:g}")

    # 3. closed loop, then write (a failed build writes nothing)
    check = closed_loop_check(cfg, duration)
    c = cfg.controller
    header = ("esostc design: ESO-STC gains chosen by `esostc design`",
              "observer: " + (f"bandwidth w_o = {w_o:g} rad/s (triple pole)" if w_o is not None
                              else "explicit --beta1 --beta2 --beta3" if betas is not None
                              else "from the base config"),
              "STC: " + ("eq. (30)-(31) with " + ", ".join(f"{k} = {v:g}" for k, v in aux.items())
                         if aux is not None else "explicit --k1 --k2" if ks is not None
                         else "from the base config"),
              f"closed loop ({duration:g} s on [plant]): Error_a {check.error_a:.3e} m, "
              f"Error_b {check.error_b:.3e} m after the first period; "
              + ("settles" if check.settles else "DOES NOT SETTLE: " + check.reason))
    text = config_to_toml(cfg, header)
    write_text_atomic(out, text, args.force)

    # 4. summary
    poles = observer_poles(c.beta1, c.beta2, c.beta3)
    print(f"observer  beta1 = {c.beta1:.6g}  beta2 = {c.beta2:.6g}  beta3 = {c.beta3:.6g}")
    print(f"  continuous poles {', '.join(_fmt_pole(p) for p in poles)}")
    print(f"  {c.discretization} at T = {c.sample_time:g} s: spectral radius {law.spectral_radius:.6f} "
          f"(limit {1.0 - c.stability_margin:.6f})")
    print(f"STC       c1 = {c.c1:.6g}  k1 = {c.k1:.6g}  k2 = {c.k2:.6g}  g0 = {c.g0:.6g}")
    print(f"closed loop {duration:g} s on the configured plant (after the first {period:g} s period):")
    print(f"  Error_a {check.error_a:.4e} m   Error_b {check.error_b:.4e} m")
    print(f"  last period: Error_b {check.last_error_b:.4e} m, command at a limit "
          f"{100 * check.sat_fraction:.1f} % of samples")
    if check.settles:
        print(f"verdict: settles (Error_b <= {SETTLE_ERROR_B:g} m and < {100 * SETTLE_SAT_FRACTION:g} % "
              "at the limits over the last period)")
    else:
        print(f"warning: the loop does not settle: {check.reason}; config written but not recommended")
    print(f"wrote {out}")
    return 0


def register(sub) -> None:
    """Add the ``design`` subcommand to the ``esostc`` subparsers."""
    d = sub.add_parser(
        "design", allow_abbrev=False,
        help="choose ESO-STC gains (w_o or betas; eq. 30-31 or k1, k2), check the closed loop, write a config",
        description=(
            "Start from --base (default: the package defaults, i.e. examples/paper.toml), replace the "
            "[controller] gains, validate the config as `generate` does (observer Hurwitz and stable at "
            "the sample time), simulate the generated C in closed loop on the configured [plant] and "
            "write the config to --out. Observer: --w-o W gives beta1 = 3W, beta2 = 3W^2, beta3 = W^3; "
            "or give --beta1 --beta2 --beta3. STC: --L --chi --alpha --beta --gamma give k1, k2 by "
            "eq. (30)-(31) under the conditions chi > 0, 0 < beta < 1, alpha > 0, gamma > 1, L > 0 and "
            "(33); or give --k1 --k2. Gains not given are kept from the base. The loop 'settles' when, "
            f"over the last reference period, Error_b <= {SETTLE_ERROR_B:g} m and the command is at a "
            f"limit in fewer than {100 * SETTLE_SAT_FRACTION:g} % of the samples; otherwise a "
            "'warning:' line is printed. Exit status: 0 config written (also when the loop does not "
            "settle: see the warning), 1 host build failed, 2 bad input (nothing written)."))
    d.add_argument("--base", metavar="F", help="config to start from (default: package defaults)")
    d.add_argument("--w-o", dest="w_o", metavar="W", help="observer bandwidth, rad/s (triple pole at -W)")
    for n, unit in zip(OBSERVER_ARGS, ("1/s", "1/s^2", "1/s^3")):
        d.add_argument(_flag(n), dest=n, metavar=n.upper(), help=f"observer gain {n}, {unit}")
    d.add_argument("--L", dest="L", metavar="L", help="bound on the derivative of the disturbance error (eq. 30-31)")
    d.add_argument("--chi", metavar="X", help="auxiliary chi > 0")
    d.add_argument("--alpha", metavar="A", help="auxiliary alpha > 0")
    d.add_argument("--beta", metavar="B", help="auxiliary beta in (0, 1)")
    d.add_argument("--gamma", metavar="G", help="auxiliary gamma > 1")
    d.add_argument("--k1", metavar="K1", help="STC proportional gain (instead of eq. 30)")
    d.add_argument("--k2", metavar="K2", help="STC integral gain (instead of eq. 31)")
    d.add_argument("--c1", metavar="C1", help="sliding-surface slope, 1/s (default: base, 173.9)")
    d.add_argument("--g0", metavar="G0", help="nominal input gain, (m/s^2)/bar (default: base, 100.4)")
    d.add_argument("--sample-time", dest="sample_time", metavar="T", help="control period, s (default: base)")
    d.add_argument("--out", required=True, metavar="FILE.toml", help="config file to write")
    d.add_argument("--duration", metavar="S", help="closed-loop run, s (default: two reference periods, at least 8 s)")
    d.add_argument("--force", action="store_true", help="overwrite an existing --out")
    d.set_defaults(func=run)
