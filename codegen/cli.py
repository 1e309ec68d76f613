"""The ``esostc`` command.  Thin: parse arguments, call the pipeline, map errors to exit codes.

Exit status: 0 success, 1 verification failed, 2 bad input (config, arguments, output path).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import __version__
from .config import ConfigError, load_config
from .discretize import KINDS
from .targets import TARGETS
from .emit import OutputError
from host_sim.build import BuildError
from .crossbuild import CrossBuildError
from host_sim.emulate import EmulateError

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2


def _default_config() -> Path:
    here = Path(__file__).resolve().parent.parent / "examples" / "paper.toml"
    return here


class UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse that reports one line and exits with status 2 (argparse's own default too)."""

    def error(self, message):
        raise UsageError(message)


def _generate(args) -> int:
    from .pipeline import generate

    from .pipeline import number_format, with_target

    cfg = with_target(load_config(args.config), args.target)
    out = Path(args.out)
    kinds = KINDS if args.controller == "all" else (args.controller,)
    files = generate(cfg, out, kinds, with_tests=args.tests)
    for f in files:
        print(f"wrote {out / f.name}")
    if cfg.target.name:
        from .crossbuild import build_sizes
        from .targets import TARGETS

        t = TARGETS[cfg.target.name]
        print(f"target {t.name} ({t.description}), {number_format(cfg)}: {t.compiler} {' '.join(t.cflags)}")
        for s in build_sizes(out, t.name):
            print(f"  {s.source:18s} .text {s.text:6d}  .data {s.data:4d}  .bss {s.bss:4d}  bytes")
    return EXIT_OK


def _verify(args) -> int:
    from .pipeline import verify, with_target

    cfg = with_target(load_config(args.config), args.target)
    if args.vectors is not None:
        import dataclasses
        if args.vectors < 100:
            raise UsageError("--vectors: must be at least 100")
        cfg = dataclasses.replace(cfg, verify=dataclasses.replace(cfg.verify, vectors=args.vectors))
    result, law = verify(cfg, keep=Path(args.keep) if args.keep else None, kind=args.controller)
    from .pipeline import number_format

    fmt = number_format(cfg)
    print(f"verify {cfg.source or 'config'}: {law.prefix}, {law.method} at T = {law.sample_time:g} s, "
          f"{fmt} C against the float64 reference")
    for line in result.lines:
        print(line)
    if cfg.target.name:
        from host_sim import emulate

        from host_sim.verify import Check

        if args.emulate_vectors < 10:
            raise UsageError("--emulate-vectors: must be at least 10")
        rep = emulate.compare_with_host(cfg, args.controller, cfg.target.name, args.emulate_vectors)
        for line in rep.lines():
            print(line)
        result.checks.append(Check(f"emulated {cfg.target.name} bit-identical", 0.0 if rep.passed else 1.0,
                                   0.0, rep.passed))
    bad = [c for c in result.checks if not c.ok]
    for c in bad:
        print(f"FAIL {c.name}: {c.value:.4g} > {c.limit:.4g} {c.note}".rstrip())
    print(f"{'PASS' if not bad else 'FAIL'}: {len(result.checks) - len(bad)} of {len(result.checks)} checks passed")
    return EXIT_OK if not bad else EXIT_FAIL


def _simulate(args) -> int:
    from host_sim import experiments, plots

    cfg = load_config(args.config)
    if args.load is not None and not (args.load >= 0.0 and args.load < 1e3):
        raise UsageError(f"--load: must be in [0, 1000) kg, got {args.load}")
    if args.duration is not None and not (0.0 < args.duration <= 3600.0):
        raise UsageError(f"--duration: must be in (0, 3600] s, got {args.duration}")
    for opt, path in (("--plot", args.plot), ("--csv", args.csv)):
        if path is not None:
            _check_new_file(opt, Path(path))
    sim = experiments.Simulator(cfg)
    run_cfg, run = sim.run(args.controller, args.load, args.duration)
    m = experiments.metrics(run_cfg, args.controller, run_cfg.plant.load, run)
    print(f"simulate {experiments.LABELS[args.controller]}: load {run_cfg.plant.load:g} kg, "
          f"{run.t[-1] + run_cfg.controller.sample_time:g} s at T = {run_cfg.controller.sample_time:g} s "
          f"({len(run.t)} steps, generated C in the C loop)")
    print(f"Error_a = {m.error_a:.4e} m   Error_b = {m.error_b:.4e} m   (whole run)")
    print(f"Error_a = {experiments._fmt(m.error_a_settled)} m   Error_b = {experiments._fmt(m.error_b_settled)} m"
          f"   (after the first period of the reference)")
    if args.plot:
        plots.save(plots.single(run_cfg, run, f"{experiments.LABELS[args.controller]}, load "
                                f"{run_cfg.plant.load:g} kg"), Path(args.plot))
        print(f"wrote {args.plot}")
    if args.csv:
        experiments.write_csv(Path(args.csv), run_cfg, run)
        print(f"wrote {args.csv}")
    return EXIT_OK


def _check_new_file(opt: str, path: Path) -> None:
    if path.exists() and path.is_dir():
        raise UsageError(f"{opt}: {path} is a directory")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{opt}: folder {parent} does not exist")


def _reproduce(args) -> int:
    from host_sim import experiments

    cfg = load_config(args.config)
    if args.duration is not None and not (0.0 < args.duration <= 3600.0):
        raise UsageError(f"--duration: must be in (0, 3600] s, got {args.duration}")
    out = Path(args.out)
    experiments.check_report_dir(out)
    table, load_table = experiments.reproduce(cfg, out, args.duration)
    print("Table 1 analogue (simulated muscle; paper: hardware)")
    print(experiments.table_markdown(table))
    print()
    print("ESO-STC under loads (Fig. 5 analogue)")
    print(experiments.load_table_markdown(load_table))
    print(f"wrote {out / 'report.md'} and its figures")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    from . import design, firmware, misra
    from host_sim import pil

    p = _Parser(prog="esostc", description="Generate and verify embedded C for an ESO-based "
                "super-twisting controller of a pneumatic muscle actuator.")
    p.add_argument("--version", action="version", version=f"esostc {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    g = sub.add_parser("generate", help="emit the controller C (header and source) from a config",
                       description="Discretise the configured controller, check the observer is "
                       "stable at the sample time, and write <prefix>.h and <prefix>.c into DIR "
                       "(atomically; an existing DIR is replaced only if it holds esostc's own, "
                       "unedited output).")
    g.add_argument("--config", required=True, metavar="F", help="TOML config (see examples/paper.toml)")
    g.add_argument("--out", required=True, metavar="DIR", help="output folder")
    g.add_argument("--controller", choices=KINDS + ("all",), default="eso-stc",
                   help="which law: the ESO-STC (default), a baseline (stc: no observer; pid), or all three")
    g.add_argument("--target", choices=sorted(TARGETS), metavar="T",
                   help=f"target profile ({', '.join(sorted(TARGETS))}): picks the number format for "
                   "number_format = \"auto\", compiles the output with its cross compiler and prints the sizes")
    g.add_argument("--tests", action="store_true",
                   help="also write <prefix>_test.c: a cmocka test with golden vectors of the float64 reference")
    g.set_defaults(func=_generate)

    v = sub.add_parser("verify", help="prove the generated C equals the float64 reference",
                       description="Generate the controller into a temporary folder, compile exactly "
                       "that C on the host with cffi, and step it beside the float64 reference: "
                       "open loop over random and edge-case vectors, and closed loop on the "
                       "configured plant. Exit 0 when every error is within its float32 bound, 1 "
                       "otherwise.")
    v.add_argument("--config", required=True, metavar="F", help="TOML config")
    v.add_argument("--vectors", type=int, metavar="N", help="random open-loop vectors (default: [verify] vectors)")
    v.add_argument("--keep", metavar="DIR", help="also write the verified C into DIR")
    v.add_argument("--controller", choices=KINDS, default="eso-stc", help="which law to verify (default eso-stc)")
    v.add_argument("--target", choices=sorted(TARGETS), metavar="T",
                   help="target profile: its number format (for \"auto\"), and the cross-compiled step run in an "
                   "instruction-set emulator on the open-loop vectors, bit-identical to the host build")
    v.add_argument("--emulate-vectors", type=int, default=1000, metavar="N",
                   help="vectors for the emulator comparison with --target (default 1000)")
    v.set_defaults(func=_verify)
    design.register(sub)
    firmware.register(sub)
    pil.register(sub)
    misra.register(sub)

    sm = sub.add_parser("simulate", help="run one controller's generated C on the simulated muscle",
                        description="Generate the chosen controller, build it with the C plant and "
                        "closed loop, follow the configured reference and print Error_a = mean "
                        "|x1d - x1| and Error_b = max |x1d - x1| (eq. 36, 37), over the whole run "
                        "and after the first period of the reference.")
    sm.add_argument("--config", required=True, metavar="F", help="TOML config")
    sm.add_argument("--controller", choices=KINDS, default="eso-stc", help="default eso-stc")
    sm.add_argument("--load", type=float, metavar="KG", help="extra load mass (default: [plant] load)")
    sm.add_argument("--duration", type=float, metavar="S",
                    help="run length, s (default: two periods of the reference, at least 8 s)")
    sm.add_argument("--plot", metavar="FILE", help="write a PNG of position, error and command")
    sm.add_argument("--csv", metavar="FILE", help="write the time series as CSV")
    sm.set_defaults(func=_simulate)

    rp = sub.add_parser("reproduce", help="the paper's experiments: figures, table and report.md",
                        description="Run ESO-STC, STC and PID on the nominal plant and the ESO-STC "
                        "under loads of 0, 1.5 and 2.5 kg; write PNG figures (Fig. 1, 2, 4, 5 "
                        "analogues and the valve command), CSV time series and report.md into DIR.")
    rp.add_argument("--out", required=True, metavar="DIR", help="output folder (replaced if it holds a previous report)")
    rp.add_argument("--config", default=str(_default_config()), metavar="F",
                    help="TOML config (default: examples/paper.toml)")
    rp.add_argument("--duration", type=float, metavar="S",
                    help="run length, s (default: two periods of the reference, at least 8 s)")
    rp.set_defaults(func=_reproduce)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        return args.func(args)
    except (ConfigError, OutputError) as exc:
        print(f"esostc: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except UsageError as exc:
        print(f"esostc: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (BuildError, CrossBuildError, EmulateError) as exc:
        print(f"esostc: error: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except KeyboardInterrupt:
        print("esostc: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (e.g. `| head`): stop quietly, as Unix tools do
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_FAIL


if __name__ == "__main__":
    sys.exit(main())
