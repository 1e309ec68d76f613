"""``esostc design``: choose the ESO-STC gains, check them in closed loop, write a config."""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from codegen import output
from codegen.config import (
    SAMPLE_TIME_MAX,
    Config,
    ConfigError,
    check_real,
    config_table,
    config_to_toml,
    default_duration,
    load_config,
    parse_config,
)
from codegen.constants import (
    MAX_DURATION,
    OBSERVER_ARGS,
    SETTLE_ERROR_B,
    SETTLE_SAT_FRACTION,
    STC_AUX_ARGS,
    STC_GAIN_ARGS,
)
from codegen.design import observer_gains_from_bandwidth, observer_poles, stc_gains
from codegen.discretize import discretize
from esostc.args import count, existing_path
from esostc.progress import stages
from host_sim.loop.design_check import closed_loop_check
from host_sim.loop.margins import controller_margins
from host_sim.studies.robust import SETTLED_B, loop_module, run_robust
from host_sim.studies.robust_text import summary_lines


def _number(args, name: str, flag: str) -> float | None:
    raw = getattr(args, name)
    if raw is None:
        return None
    try:
        x = float(raw)
    except ValueError:
        raise ConfigError(flag, f"expected a number, got {raw!r}") from None
    return check_real(flag, x)   # finite, 0 or of a magnitude the config accepts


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


def _check_out(path: Path, force: bool, base: str | None) -> None:
    """``codegen.output``'s checks: an existing file only with --force, never --base itself."""
    output.check_file(path, force=force, option="--out", protect=(base,))


def _fmt_pole(p) -> str:
    # a repeated root (the w_o design) comes back from np.roots split by ~eps^(1/3) |p|
    if abs(p.imag) < 1e-4 * max(1.0, abs(p)):
        return f"{p.real:.4g}"
    return f"{p.real:.4g} {'+' if p.imag >= 0 else '-'} {abs(p.imag):.4g}j"


def run(args) -> int:
    # 1. every argument, before any work
    count("--robust-samples", args.robust_samples, 0, 100_000)
    count("--workers", args.workers, 1, 256)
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
    if T is not None and T > SAMPLE_TIME_MAX:
        raise ConfigError("--sample-time", f"{T:g} s is not a control period (expected <= {SAMPLE_TIME_MAX:g} s)")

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

    out = existing_path("--out", args.out)   # a file name the file system takes
    _check_out(out, args.force, args.base)
    base = _load_base(args.base)

    # 2. the designed config, validated as `generate` would (round trip through the tables of a file)
    cfg = dataclasses.replace(base, controller=dataclasses.replace(base.controller, **ctl), source="")
    try:
        cfg = parse_config(config_table(cfg))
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

    # 3. closed loop on the nominal plant and over [uncertainty], then write (a failed build writes nothing)
    stage = stages(args)
    stage(f"simulating the designed ESO-STC in closed loop ({duration:g} s on [plant])")
    check = closed_loop_check(cfg, duration)
    margins = controller_margins(loop_module(cfg, "eso-stc"), cfg, "eso-stc", duration)
    robust = None
    if args.robust_samples and cfg.uncertainty.ranges:
        stage(f"checking it on {args.robust_samples} plants of [uncertainty] (a local Dask cluster)")
        robust = run_robust(cfg, ("eso-stc",), samples=args.robust_samples, workers=args.workers,
                            progress=sys.stderr.isatty() and not args.quiet)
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
              + ("settles" if check.settles else "DOES NOT SETTLE: " + check.reason),
              f"linearised loop on [plant]: {margins.text()}",
              _robust_header(robust, args.robust_samples, cfg))
    base_text = Path(args.base).read_text(encoding="utf-8") if args.base is not None else None
    text = config_to_toml(cfg, header, base_text, out=str(out))
    output.write_file(out, text, force=args.force, option="--out", protect=(args.base,), purpose="design")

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
    print(f"linearised loop on the configured plant: {margins.text()}")
    if check.settles:
        print(f"verdict: settles (Error_b <= {SETTLE_ERROR_B:g} m and < {100 * SETTLE_SAT_FRACTION:g} % "
              "at the limits over the last period)")
    else:
        print(f"warning: the loop does not settle: {check.reason}; config written but not recommended")
    if robust is None:
        print(f"robust check: {_robust_header(robust, args.robust_samples, cfg).split(': ', 1)[1]}")
    else:
        for line in summary_lines(robust):
            print(line)
        if robust.failures("eso-stc"):
            print(f"warning: {robust.failures('eso-stc')} of {robust.samples} plants of [uncertainty] miss the "
                  "[robust] spec; config written but not recommended")
    print(f"wrote {out}")
    return 0


def _robust_header(robust, samples: int, cfg) -> str:
    """One line on the robust check, for the written config's header."""
    if not samples:
        return "robust check: skipped (--robust-samples 0)"
    if robust is None:
        return "robust check: skipped (the config has no [uncertainty])"
    fails = robust.failures("eso-stc")
    worst = robust.metrics["eso-stc"][robust.worst("eso-stc", 1)[0]][SETTLED_B]
    return (f"robust check over [uncertainty], {robust.samples} samples (seed {robust.seed}): {fails} miss the "
            f"[robust] spec; worst settled Error_b {worst:.3e} m (limit {cfg.robust.error_b_max:g} m)")
