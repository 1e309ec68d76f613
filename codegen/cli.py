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
from .emit import OutputError
from host_sim.build import BuildError

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2


class UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse that reports one line and exits with status 2 (argparse's own default too)."""

    def error(self, message):
        raise UsageError(message)


def _generate(args) -> int:
    from .pipeline import generate

    cfg = load_config(args.config)
    out = Path(args.out)
    kinds = KINDS if args.controller == "all" else (args.controller,)
    files = generate(cfg, out, kinds)
    for f in files:
        print(f"wrote {out / f.name}")
    return EXIT_OK


def _verify(args) -> int:
    from .pipeline import verify

    cfg = load_config(args.config)
    if args.vectors is not None:
        import dataclasses
        if args.vectors < 100:
            raise UsageError("--vectors: must be at least 100")
        cfg = dataclasses.replace(cfg, verify=dataclasses.replace(cfg.verify, vectors=args.vectors))
    result, law = verify(cfg, keep=Path(args.keep) if args.keep else None, kind=args.controller)
    print(f"verify {cfg.source or 'config'}: {law.prefix}, {law.method} at T = {law.sample_time:g} s, "
          f"float32 C against the float64 reference")
    for line in result.lines:
        print(line)
    bad = [c for c in result.checks if not c.ok]
    for c in bad:
        print(f"FAIL {c.name}: {c.value:.4g} > {c.limit:.4g} {c.note}".rstrip())
    print(f"{'PASS' if not bad else 'FAIL'}: {len(result.checks) - len(bad)} of {len(result.checks)} checks passed")
    return EXIT_OK if not bad else EXIT_FAIL


def build_parser() -> argparse.ArgumentParser:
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
    v.set_defaults(func=_verify)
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
    except BuildError as exc:
        print(f"esostc: error: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except KeyboardInterrupt:
        print("esostc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
