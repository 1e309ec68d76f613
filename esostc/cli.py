"""The ``esostc`` command: argument specifications, dispatch, and the one map of errors to exit codes.

This module holds only the argument specifications, so ``esostc --help`` and ``--version``
import nothing heavy. Each command's work lives in ``esostc.commands.<name>``, which imports
what it needs at its top; the module is loaded by name once its command has been chosen.

Exit status: 0 success, 1 a check failed or a tool failed, 2 bad input (config, arguments,
output path), 130 interrupted.
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

from codegen import __version__
from codegen.boards import BOARDS, FAULTS
from codegen.constants import KINDS, OBSERVER_ARGS, SETTLE_ERROR_B, SETTLE_SAT_FRACTION
from codegen.errors import (
    BuildError,
    ClusterError,
    ConfigError,
    DivergedError,
    EmulateError,
    EsostcError,
    MisraError,
    MissingPackageError,
    OutputError,
    PilError,
    UsageError,
)
from codegen.resources import EXAMPLES
from codegen.targets import TARGETS

EXIT_OK, EXIT_FAIL, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130

# The one place where an error class becomes an exit status (most specific first).
EXIT_CODES: tuple[tuple[type[EsostcError], int], ...] = (
    (ConfigError, EXIT_USAGE),
    (UsageError, EXIT_USAGE),
    (OutputError, EXIT_USAGE),
    (MisraError, EXIT_USAGE),     # cppcheck missing: the machine is not set up
    (MissingPackageError, EXIT_USAGE),   # matplotlib missing: the machine is not set up
    (BuildError, EXIT_FAIL),
    (EmulateError, EXIT_FAIL),
    (PilError, EXIT_FAIL),
    (ClusterError, EXIT_FAIL),     # every worker lost: what finished is kept
    (DivergedError, EXIT_FAIL),    # the simulated plant went non-finite: a result
    (EsostcError, EXIT_FAIL),
)

PIL_DURATION = 8.0     # s, two periods of the paper's reference
PIL_TIMEOUT = 10.0     # s, longest wait for one reply of qemu


def exit_code(exc: EsostcError) -> int:
    return next(code for cls, code in EXIT_CODES if isinstance(exc, cls))


class _Parser(argparse.ArgumentParser):
    """argparse that reports one line and exits with status 2 (argparse's own default too)."""

    def error(self, message):
        raise UsageError(message)


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


# --force of a command writing a folder DIR (codegen.output): esostc's own files go, every other stays
FORCE_DIR_HELP = ("replace esostc's own files in DIR even where edited; what esostc did not write (your files, "
                  "subfolders, the config) is kept, and a new file never takes its name")
STAGES_QUIET_HELP = "no progress lines on stderr (one per stage otherwise)"


# Parent parsers: each option that several commands share is declared once here, and a command
# names the parents it takes (their options come first in its --help, in the order named).
def _parent(*options: tuple[tuple[str, ...], dict], exclusive: bool = False) -> argparse.ArgumentParser:
    """A parent parser holding ``options`` (each ``(flags, keywords)``), as one mutually exclusive
    group when ``exclusive``."""
    parent = argparse.ArgumentParser(add_help=False)
    holder = parent.add_mutually_exclusive_group() if exclusive else parent
    for flags, keywords in options:
        holder.add_argument(*flags, **keywords)
    return parent


def config_option(help: str = "TOML config", required: bool = True) -> argparse.ArgumentParser:
    return _parent((("--config",), {"required": required, "metavar": "F", "help": help}))


def out_option(metavar: str = "DIR", help: str = "output folder", required: bool = True) -> argparse.ArgumentParser:
    return _parent((("--out",), {"required": required, "metavar": metavar, "help": help}))


def force_option(help: str = FORCE_DIR_HELP) -> argparse.ArgumentParser:
    return _parent((("--force",), {"action": "store_true", "help": help}))


def quiet_option(help: str = STAGES_QUIET_HELP) -> argparse.ArgumentParser:
    return _parent((("--quiet",), {"action": "store_true", "help": help}))


def controller_option(with_all: bool, help: str) -> argparse.ArgumentParser:
    return _parent((("--controller",), {"choices": KINDS + (("all",) if with_all else ()), "default": "eso-stc",
                                        "help": help}))


def target_option(help: str) -> argparse.ArgumentParser:
    """--target T of a target profile (codegen.targets): its number format, its cross build."""
    return _parent((("--target",), {"choices": sorted(TARGETS), "metavar": "T", "help": help}))


def board_option(choices: list[str], help: str = "default cortex-m4f") -> argparse.ArgumentParser:
    """--target of a firmware board (codegen.boards)."""
    return _parent((("--target",), {"default": "cortex-m4f", "choices": choices, "help": help}))


CONFIG = config_option()
OUT_DIR = out_option()
FORCE_DIR = force_option()
QUIET_STAGES = quiet_option()
# where a study's runs go: a local cluster or a running one (robust, tune)
CLUSTER = _parent((("--workers",), {"type": int, "metavar": "K",
                                    "help": "worker processes of the local cluster (default: one per core)"}),
                  (("--scheduler",), {"metavar": "ADDRESS", "help": "submit to a running cluster, e.g. "
                                      "tcp://10.0.0.5:8786 (it must answer as a Dask scheduler within 10 s)"}),
                  exclusive=True)
QUIET_BAR = quiet_option("no progress bar on stderr")
TWO_PERIODS = _parent((("--duration",), {"type": float, "metavar": "S",
                                         "help": "run length, s (default: two periods of the reference, at least "
                                                 "8 s)"}))


def _add_generate(sub) -> None:
    g = sub.add_parser("generate", help="emit the controller C (header and source) from a config",
                       description="Discretise the configured controller, check the observer is "
                       "stable at the sample time, and write <prefix>.h, <prefix>.c and CMakeLists.txt into DIR "
                       "(atomically; an existing DIR is replaced only if it holds esostc's own, "
                       "unedited output).",
                       parents=[config_option("TOML config (`esostc init-config --out F` writes the example "
                                              "examples/paper.toml)"), OUT_DIR,
                                controller_option(True, "which law: the ESO-STC (default), a baseline (stc: no "
                                                        "observer; pid), or all three"),
                                target_option(f"target profile ({', '.join(sorted(TARGETS))}): picks the number "
                                              "format for number_format = \"auto\", compiles the output with its "
                                              "cross compiler and prints the sizes"),
                                FORCE_DIR])
    g.add_argument("--tests", action="store_true",
                   help="also write <prefix>_test.c: a cmocka test with golden vectors of the float64 reference")


def _add_verify(sub) -> None:
    v = sub.add_parser("verify", help="prove the generated C equals the float64 reference",
                       description="Generate the controller into a temporary folder, compile exactly "
                       "that C on the host with cffi, and step it beside the float64 reference: "
                       "open loop over random and edge-case vectors, and closed loop on the "
                       "configured plant. Exit 0 when every error is within its float32 bound, 1 "
                       "otherwise.",
                       parents=[CONFIG, controller_option(False, "which law to verify (default eso-stc)"),
                                target_option("target profile: its number format (for \"auto\"), and the "
                                              "cross-compiled step run in an instruction-set emulator on the "
                                              "open-loop vectors, bit-identical to the host build"),
                                QUIET_STAGES])
    v.add_argument("--vectors", type=int, metavar="N", help="random open-loop vectors (default: [verify] vectors)")
    v.add_argument("--keep", metavar="DIR", help="also write the verified C into DIR")
    v.add_argument("--emulate-vectors", type=int, default=1000, metavar="N",
                   help="vectors for the emulator comparison with --target (default 1000)")


def _add_design(sub) -> None:
    d = sub.add_parser(
        "design", allow_abbrev=False,
        help="choose ESO-STC gains (w_o or betas; eq. 30-31 or k1, k2), check the closed loop, write a config",
        description=(
            "Start from --base (default: the package defaults, the values of examples/paper.toml without its "
            "[uncertainty] and [[envelope.case]] tables, so no robust check: give --base for them), replace the "
            "[controller] gains, validate the config as `generate` does (observer Hurwitz and stable at "
            "the sample time), simulate the generated C in closed loop on the configured [plant] and "
            "write the config to --out. Observer: --w-o W gives beta1 = 3W, beta2 = 3W^2, beta3 = W^3; "
            "or give --beta1 --beta2 --beta3. STC: --L --chi --alpha --beta --gamma give k1, k2 by "
            "eq. (30)-(31) under the conditions chi > 0, 0 < beta < 1, alpha > 0, gamma > 1, L > 0 and "
            "(33); or give --k1 --k2. Gains not given are kept from the base. The loop 'settles' when, "
            f"over the last reference period, Error_b <= {SETTLE_ERROR_B:g} m and the command is at a "
            f"limit in fewer than {100 * SETTLE_SAT_FRACTION:g} % of the samples; otherwise a "
            "'warning:' line is printed. Exit status: 0 config written (also when the loop does not "
            "settle: see the warning), 1 host build failed, 2 bad input (nothing written)."),
        parents=[out_option("FILE.toml", "config file to write"), force_option("overwrite an existing --out"),
                 QUIET_STAGES])
    d.add_argument("--base", metavar="F", help="config to start from (default: package defaults)")
    d.add_argument("--w-o", dest="w_o", metavar="W", help="observer bandwidth, rad/s (triple pole at -W)")
    for n, unit in zip(OBSERVER_ARGS, ("1/s", "1/s^2", "1/s^3")):
        d.add_argument(_flag(n), dest=n, metavar=n.upper(), help=f"observer gain {n}, {unit}")
    d.add_argument("--L", dest="L", metavar="L",
                   help="bound L >= |d/dt (c1 x2_tilde)|, the rate of the perturbation of the sliding dynamics "
                   "under eq. (23) with x2_hat (c1 times the velocity-estimation error x2 - x2_hat; the paper "
                   "calls it the disturbance error) (eq. 30-31)")
    d.add_argument("--chi", metavar="X", help="auxiliary chi > 0")
    d.add_argument("--alpha", metavar="A", help="auxiliary alpha > 0")
    d.add_argument("--beta", metavar="B", help="auxiliary beta in (0, 1)")
    d.add_argument("--gamma", metavar="G", help="auxiliary gamma > 1")
    d.add_argument("--k1", metavar="K1", help="STC proportional gain (instead of eq. 30)")
    d.add_argument("--k2", metavar="K2", help="STC integral gain (instead of eq. 31)")
    d.add_argument("--c1", metavar="C1", help="sliding-surface slope, 1/s (default: base, 173.9)")
    d.add_argument("--g0", metavar="G0", help="nominal input gain, (m/s^2)/bar (default: base, 100.4)")
    d.add_argument("--sample-time", dest="sample_time", metavar="T", help="control period, s (default: base)")
    d.add_argument("--duration", metavar="S", help="closed-loop run, s (default: two reference periods, at least 8 s)")
    d.add_argument("--robust-samples", type=int, default=32, metavar="N",
                   help="also run the ESO-STC on N plants drawn from the config's [uncertainty] (the engine of "
                   "`esostc robust`) and print the worst case against the [robust] spec (default 32; 0: skip)")
    d.add_argument("--workers", type=int, metavar="K", help="worker processes for the robust check (default: cores)")


EXPERIMENT_HELP = ("experiment mode: play the program FILE of esostc experiment (experiment.csv: t,u the valve "
                   "follows, or t,r the controller follows), after a 2 s lead-in holding its first value, with "
                   "every fault check and the plausibility monitor active")


def _add_firmware(sub) -> None:
    p = sub.add_parser(
        "firmware", help="generate the controller and board_config.h, cross-build the firmware image",
        description="Generate the ESO-STC C and the firmware's board_config.h from the config, build the "
        "firmware with CMake and the target's toolchain, and write ELF, BIN, HEX, map, the sources and "
        "stack_usage.txt into DIR. Prints flash and RAM use and the worst-case stack of the control "
        "interrupt. With --experiment, the firmware plays an identification program instead of the reference "
        "(experiment mode). Exit status: 0 built, 1 build failed, 2 bad input.",
        parents=[CONFIG, board_option(sorted(BOARDS)), OUT_DIR, FORCE_DIR, QUIET_STAGES])
    p.add_argument("--experiment", metavar="FILE", help=EXPERIMENT_HELP)


def _add_pil(sub) -> None:
    pil_targets = sorted(t for t, v in BOARDS.items() if v.qemu_machine)
    p = sub.add_parser(
        "pil", help="processor-in-the-loop: the firmware on an emulated Cortex-M against the host plant",
        description="Build the firmware with the target's PIL port (cortex-m4f: pil on qemu's netduinoplus2; "
        "cortex-m0plus: pil_m0, the fixed-point controller, on qemu's microbit, a Cortex-M0), run it in "
        "qemu-system-arm (semihosting, binary "
        "frames, one exchange per control period in lock step with the simulated muscle), follow the "
        "configured reference and compare every command bit for bit with the host simulation of the same "
        "firmware modules. Exit status: 0 identical, 1 mismatch or qemu failure (timeout, exit), 2 bad input.",
        parents=[CONFIG, board_option(pil_targets, f"a target with an emulated board ({', '.join(pil_targets)}); "
                                                   "default cortex-m4f"),
                 force_option("overwrite an existing --samples or --log FILE"), QUIET_STAGES])
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help=f"run length, s (default {PIL_DURATION:g}: two periods of the paper's reference; with "
                   "--experiment the lead-in and the program)")
    p.add_argument("--timeout", type=float, default=PIL_TIMEOUT, metavar="S",
                   help=f"longest wait for one reply of qemu, s (default {PIL_TIMEOUT:g})")
    p.add_argument("--fault", choices=FAULTS, help="inject a fault (both sides)")
    p.add_argument("--fault-at", type=float, default=None, metavar="S", help="when, s (default 2; only with --fault)")
    p.add_argument("--samples", metavar="FILE", help="write the PIL samples as CSV (also those received "
                   "before a failure)")
    p.add_argument("--log", metavar="FILE", help="write the run as a bench log, decoded from the firmware's "
                   "telemetry frames (t, u, y, r: the format esostc identify reads, docs/identification.md; in "
                   "experiment mode the program's periods; up to the first fault; also after a failure)")
    p.add_argument("--experiment", metavar="FILE", help=EXPERIMENT_HELP + "; the run lasts the lead-in and the "
                   "program unless --duration is given")


def _add_misra(sub) -> None:
    m = sub.add_parser("misra", help="MISRA C:2012 check (cppcheck addon) of the generated C and firmware/",
                       description="Generate every controller kind of the config into a temporary folder "
                       "and run cppcheck's MISRA C:2012 addon over it and over firmware/ (one run per "
                       "port, when present), native and 32-bit platform models. Findings are justified "
                       "only by misra/suppressions.txt (reasons: misra/deviations.md). Exit status: 0 "
                       "no unjustified finding, 1 unjustified findings, 2 bad input or no cppcheck.",
                       parents=[CONFIG, QUIET_STAGES])
    which = m.add_mutually_exclusive_group()
    which.add_argument("--firmware", metavar="DIR",
                       help="firmware folder (default: the firmware/ esostc ships, the source tree's own)")
    which.add_argument("--no-firmware", action="store_true", help="check only the generated C")


def _add_prove(sub) -> None:
    sub.add_parser("prove", help="prove the generated step free of run-time errors for all inputs (Frama-C Eva)",
                   description="Generate each controller in both number formats into a temporary folder, "
                   "write an analysis harness from the config and run Frama-C's Eva abstract interpreter "
                   "on one step: fixed point with every raw input and state field any int32; float32 with "
                   "the inputs in [ranges] and the state in the verification ranges, and again with every "
                   "input and state any float, NaN and infinities included. Prints per controller, format "
                   "and harness the alarms (file:line and kind), the proved range of the command against "
                   "[u_min, u_max], each state's proved range after the step against its entry range and "
                   "the header's ACSL contracts; with the ESO-STC, also the firmware's control path on each "
                   "board (any ADC reading and status; alarms justified only by firmware/proof/alarms.md); "
                   "then a static bound on each step's cycles on each board (the costliest path of the compiled "
                   "step) beside the emulator's estimate, against [firmware] cycle_budget. "
                   "Exit status: 0 everything proved, 1 an alarm, a command outside its limits or a bound over "
                   "budget, 2 bad "
                   "input or no frama-c (apt-get install --no-install-recommends frama-c-base).",
                   parents=[CONFIG, controller_option(True, "which law to prove (default eso-stc; all: the "
                                                            "three)"),
                            target_option("target profile: the analysis takes its 32-bit integer and "
                                          "pointer sizes (Frama-C machdep x86_32), and only that board's "
                                          "steps are bounded"), QUIET_STAGES])


def _add_telemetry(sub) -> None:
    p = sub.add_parser(
        "telemetry", help="decode a capture of the firmware's telemetry (its UART bytes) into a bench log",
        description="Read FILE, the bytes a board's firmware streamed on its telemetry UART (one 18-byte frame "
        "per control period, firmware/include/telemetry.h; e.g. captured with a USB-UART adapter, "
        "firmware/README.md), find the frames by their sync bytes and CRC, and write the bench log esostc "
        "identify reads: t from the frames' sequence, u and y through the board's calibration, r unless the "
        "valve followed a program; in an experiment from the program's first period (the lead-in dropped), "
        "and up to the first fault. A lost frame is refused (a log needs every period). Exit status: 0 "
        "written, 2 bad input (nothing written).",
        parents=[CONFIG, board_option(sorted(BOARDS), "the board whose firmware sent it (its calibration); "
                                                      "default cortex-m4f"),
                 force_option("overwrite an existing --log FILE")])
    p.add_argument("--capture", required=True, metavar="FILE", help="the captured bytes")
    p.add_argument("--log", required=True, metavar="FILE", help="the bench log to write (CSV)")


def _add_simulate(sub) -> None:
    sm = sub.add_parser("simulate", help="run one controller's generated C on the simulated muscle",
                        description="Generate the chosen controller, build it with the C plant and "
                        "closed loop, follow the configured reference and print Error_a = mean "
                        "|x1d - x1| and Error_b = max |x1d - x1| (eq. 36, 37), over the whole run "
                        "and after the first period of the reference.",
                        parents=[CONFIG, controller_option(False, "default eso-stc"), TWO_PERIODS,
                                 force_option("overwrite an existing --plot, --csv or --log FILE"), QUIET_STAGES])
    sm.add_argument("--load", type=float, metavar="KG", help="extra load mass (default: [plant] load)")
    sm.add_argument("--plot", metavar="FILE", help="write a PNG of position, error and command")
    sm.add_argument("--csv", metavar="FILE", help="write the time series as CSV")
    sm.add_argument("--log", metavar="FILE", help="write the run as a bench log (t, u, y as measured, p, r: the "
                    "format esostc identify reads, docs/identification.md)")


def _add_reproduce(sub) -> None:
    rp = sub.add_parser("reproduce", help="the paper's experiments: figures, table and report.md",
                        description="Run ESO-STC, STC and PID on the config's muscle with an ideal valve "
                        "and with a proportional pressure regulator (15 ms lag, 1.5 ms delay), each "
                        "at loads of 0, 1.5 and 2.5 kg, and against the valve lag 0-40 ms; judge the "
                        "paper's four claims from the numbers; write PNG figures (Fig. 1, 2, 4, 5 "
                        "analogues, valve command, lag sweep), CSV time series and report.md into DIR.",
                        parents=[out_option(help="output folder (replaced if it holds a previous report)"), FORCE_DIR,
                                 config_option("TOML config (default: the shipped examples/paper.toml)",
                                               required=False),
                                 TWO_PERIODS, QUIET_STAGES])
    rp.add_argument("--tuned", metavar="F",
                    help="a tuned config whose controllers join the valve-lag sweep (default: tuned.toml "
                    "beside --config, when it exists)")


def _add_report(sub) -> None:
    rp = sub.add_parser(
        "report", help="static HTML code-generation report: law, poles, Bode, formats, verify, MISRA, sizes, "
        "traceability",
        description="Write DIR/index.html (with its SVG figures and the generated C beside it; viewable "
        "offline from file://) for the config's ESO-STC: the continuous law as MathML, the discretisation "
        "and its matrices, spectral radius and margin, pole map and observer frequency responses, per "
        "variable the number format, range and per-step error bound, the folded constants, the verify "
        "result, the MISRA summary with deviations, sizes per target and the firmware's worst-case stack, "
        "and every line of the generated C linked to the step or equation it implements. One progress "
        "line per stage on stderr. Exit status: 0 written and every check passed, 1 written but a check "
        "failed (verify, MISRA, a build, an untraced step), 2 bad input (nothing written).",
        parents=[CONFIG, out_option(help="output folder (replaced only if it holds a previous report, unedited)"),
                 target_option("target profile: its number format for number_format = \"auto\" (as for generate)"),
                 quiet_option("no progress lines on stderr"), FORCE_DIR])
    rp.add_argument("--no-misra", action="store_true", help="skip the MISRA check (about 30 s); the report says so")
    rp.add_argument("--no-firmware", action="store_true",
                    help="skip the firmware builds (about 7 s per board) and their stack figures")


def _add_robust(sub) -> None:
    rb = sub.add_parser(
        "robust", help="Monte Carlo over the uncertain plant ([uncertainty]) on Dask: the spec met by every sample?",
        description="Draw [robust] samples plants from the config's [uncertainty] ranges (each sample from its "
        "own random stream: numpy SeedSequence(seed, spawn_key=(i,))), run each controller's generated C in "
        "the C closed loop on each, and check the settled Error_a and Error_b against [robust] error_a_max and "
        "error_b_max. With --out, runs.csv grows row by row in sample order while the study runs (in the folder's "
        "stage, swapped in at the end): a killed study is continued by the same command with --resume. Runs on a "
        "local Dask cluster (one single-threaded worker process per core, or --workers "
        "K) or on a running cluster (--scheduler tcp://HOST:PORT, started with `dask scheduler` and `dask "
        "worker`). runs.csv is byte-identical for the same config and seed, whatever the workers. A run whose "
        "plant state goes non-finite fails, its row saying when it diverged. Ctrl-C or SIGTERM writes the runs "
        "that finished, marked PARTIAL (exit 130); a cluster without any worker for 30 s stops the study the "
        "same way (one line, exit 1). Exit status: 0 every sample meets the spec, 1 any fails (the count and "
        "the worst are printed), 2 bad input, 130 interrupted.",
        parents=[config_option("TOML config with [uncertainty] and [robust]"),
                 controller_option(True, "which law (default eso-stc), or all three"), CLUSTER,
                 out_option(help="write runs.csv, summary.md and the figures into DIR", required=False),
                 FORCE_DIR, QUIET_BAR])
    rb.add_argument("--samples", type=int, metavar="N", help="plants drawn (default: [robust] samples)")
    rb.add_argument("--seed", type=int, metavar="S", help="study seed, 0..2^64-1 (default: [robust] seed)")
    rb.add_argument("--worst-case", type=int, metavar="N", help="instead of sampling, search the worst plant of "
                    "the [uncertainty] box with N runs per controller (and per [envelope] case): each key's ends, "
                    "their corner, then CMA-ES; prints `worst case ...` lines, exit 1 when one exceeds [robust] "
                    "error_b_max; with --out DIR writes each corner as a config")
    rb.add_argument("--resume", action="store_true", help="continue the study a killed run left for --out DIR "
                    "(the same config, controllers, seed and samples), writing the runs.csv an uninterrupted one "
                    "writes")


def _add_tune(sub) -> None:
    tn = sub.add_parser(
        "tune", help="tune the ESO-STC gains (CMA-ES) for the p95 settled Error_b over [uncertainty]; write a config",
        description="Search the ESO-STC gains (default: the observer bandwidth w_o, c1, k1, k2; in log space within "
        "bounds from the sample time, docs/studies.md 'Gain tuning') with CMA-ES for the lowest p95 settled Error_b "
        "over "
        "[tune] samples plants of [uncertainty] (the same plants for every candidate), subject to a stable discrete "
        "observer, the command rate within [tune] max_command_rate (default 1.5x the starting gains') and every "
        "sample within the [robust] spec. Candidates run as in `esostc robust`, one Dask cluster for the whole "
        "run. Writes OUT: the config with only the tuned gains changed and a comment block saying how they were "
        "found; the same seed and budget write the same bytes. Ctrl-C or SIGTERM writes the best so far, marked "
        "INTERRUPTED (a cluster that lost every worker too, then one line, exit 1). Exit status: 0 written, "
        "1 no candidate meets the constraints (nothing written), 2 bad "
        "input (nothing written), 130 interrupted.",
        parents=[config_option("TOML config to start from (its gains, [uncertainty])"),
                 out_option("TUNED.toml", "config file to write (never F itself)"), CLUSTER,
                 force_option("overwrite an existing OUT"), QUIET_BAR])
    tn.add_argument("--budget", type=int, metavar="N", help="candidate evaluations, the start included "
                    "(default: [tune] budget, 240)")
    tn.add_argument("--samples", type=int, metavar="M", help="plants per candidate (default: [tune] samples, 48)")
    tn.add_argument("--seed", type=int, metavar="S", help="plants and optimiser seed (default: [tune] seed, 1)")
    tn.add_argument("--free", action="append", metavar="NAMES",
                    help="the gains to tune, comma-separated: beta (the bandwidth w_o), or beta1, beta2, beta3 one by "
                    "one; c1, k1, k2, g0 (default beta,c1,k1,k2)")


def _add_experiment(sub) -> None:
    ex = sub.add_parser(
        "experiment", help="design an identification experiment for the bench: the program, how to run it, what it "
        "can identify",
        description="Design an experiment that identifies the config's muscle (the free [plant] keys): an open-loop "
        "valve program t,u (steps, chirp, prbs) within [controller] u_min..u_max and the valve slew, narrowed until "
        "the nominal plant stays within [ranges] y and the [firmware] stroke limit, rising and falling; or a "
        "multi-sine reference t,r the configured ESO-STC follows (closed-loop). Deterministic from --seed. Computes "
        "the expected standard deviation of each free key from the Fisher information of the nominal C plant at the "
        "sensor noise, and refuses an experiment that cannot identify one (relative std above 50 %). Writes "
        "experiment.csv, README.md (how to run it, what to log) and identifiability.md into DIR. Exit status: 0 "
        "written, 2 bad input or an experiment that cannot identify a key (nothing written).",
        parents=[CONFIG, OUT_DIR, FORCE_DIR, QUIET_STAGES])
    ex.add_argument("--kind", choices=("steps", "chirp", "prbs", "closed-loop"), default="chirp",
                    help="the excitation (default chirp)")
    ex.add_argument("--duration", type=float, default=20.0, metavar="S", help="length, s (default 20)")
    ex.add_argument("--seed", type=int, default=1, metavar="N", help="seed of the program's random draws (default 1)")


def _add_identify(sub) -> None:
    idf = sub.add_parser(
        "identify", help="identify the muscle from logged experiments: the [plant] with its uncertainty, as a config",
        description="Grey-box identification of the three-element model (eq. 1-2) with the valve from bench logs "
        "(t, u, y CSV: docs/identification.md): an equation-error start refined by output-error least squares on "
        "the C plant's response to the logged command. Estimates the --free [plant] keys (default [identify] free) "
        "with 95 % intervals from the covariance at the optimum, and sensor_noise from the residual; the moving "
        "mass is the config's (a position log gives only the parameters over it). Prints the estimates, the NRMSE "
        "fit of each log and of --validate, and a residual whiteness check. Writes OUT: the config with [plant] "
        "replaced by the estimates, [controller] g0 = f1 / m and [uncertainty] from the intervals (at least "
        "+-[identify] interval_floor), comments kept. Exit status: 0 written (the validation fit, or the fit, is at "
        "least [identify] min_fit), 1 below it (the model does not explain the log) or a residual not white (the "
        "model leaves structure; --allow-coloured-residual writes OUT anyway): OUT not written, 2 bad input "
        "or a key the logs do not excite (nothing written).",
        parents=[CONFIG, out_option("ID.toml", "config file to write (never F itself)"),
                 force_option("overwrite an existing OUT or --plot FILE"), QUIET_STAGES])
    idf.add_argument("--log", action="append", required=True, metavar="LOG.csv",
                     help="a bench log to identify from (repeat for several; each starts at rest)")
    idf.add_argument("--validate", metavar="LOG.csv", help="a log kept out of the fit, on which the model is judged")
    idf.add_argument("--free", action="append", metavar="KEYS",
                     help="the [plant] keys to estimate, comma-separated, of f0, f1, k0, k1, b0i, b1i, b0d, b1d, "
                     "friction, valve_tau, delay (default [identify] free)")
    idf.add_argument("--plot", metavar="FILE", help="write a PNG of measured against model position and the residual")
    idf.add_argument("--allow-coloured-residual", action="store_true",
                     help="write OUT even when a residual is not white (more than half of its 20 lags outside the "
                     "band: the model leaves structure; exit 1 without)")
    idf.add_argument("--resample", action="store_true",
                     help="take a uniform log at another period than [controller] sample_time T, from T/50 to 4 T, "
                     "resampled onto the controller's grid: u held (the command in force at each instant), y, p, r "
                     "linearly interpolated (without: such a log is refused)")


def _add_init_config(sub) -> None:
    ic = sub.add_parser(
        "init-config", help="write an example config (the paper's, or its tuned gains) to start from",
        description="Write one of the example configs esostc ships, byte for byte, to FILE: paper "
        "(examples/paper.toml: the paper's ESO-STC at 1 kHz on the nominal muscle; every key spelled out "
        "with its default, so the file documents the format, and an operating envelope of [[envelope.case]] "
        "tables) or tuned (examples/tuned.toml: the same with the gains of `esostc tune`). Needs no source "
        "tree. Exit status: 0 written, 2 bad input (FILE exists without --force, or cannot be written: nothing "
        "written).",
        parents=[out_option("FILE", "config file to write, e.g. esostc.toml"),
                 force_option("overwrite an existing FILE")])
    ic.add_argument("--example", choices=EXAMPLES, default="paper", help="which example (default paper)")


def _add_cache(sub) -> None:
    c = sub.add_parser(
        "cache", help="the build cache of compiled modules and PIL images: where and how big; --clear empties it",
        description="Show the build cache: its folder ($ESOSTC_CACHE, else $XDG_CACHE_HOME/esostc, else "
        "~/.cache/esostc), its entries and size, and its bound ($ESOSTC_CACHE_MAX_MB MiB, default 256: after a "
        "build the least recently used entries are deleted). A cached module is verified by its checksum before "
        "it is loaded (a bad one is built again). Exit status: 0, 2 bad input.")
    c.add_argument("--clear", action="store_true",
                   help="delete every cached module and image, and build folders of killed builds "
                   "(rebuilt when needed)")


# command name -> the function adding its arguments; the command's work is esostc.commands.<name>.run
# (a name with a dash: the module's name has an underscore, init-config -> esostc.commands.init_config)
COMMANDS = {
    "init-config": _add_init_config,
    "generate": _add_generate,
    "verify": _add_verify,
    "design": _add_design,
    "firmware": _add_firmware,
    "pil": _add_pil,
    "telemetry": _add_telemetry,
    "misra": _add_misra,
    "prove": _add_prove,
    "simulate": _add_simulate,
    "reproduce": _add_reproduce,
    "report": _add_report,
    "robust": _add_robust,
    "tune": _add_tune,
    "cache": _add_cache,
    "experiment": _add_experiment,
    "identify": _add_identify,
}


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="esostc", description="Generate and verify embedded C for an ESO-based "
                "super-twisting controller of a pneumatic muscle actuator.")
    p.add_argument("--version", action="version", version=f"esostc {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for add in COMMANDS.values():
        add(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        command = importlib.import_module(f"esostc.commands.{args.command.replace('-', '_')}")
        rc = int(command.run(args))
    except EsostcError as exc:
        print(f"esostc: error: {exc}", file=sys.stderr)
        return exit_code(exc)
    except KeyboardInterrupt:
        print("esostc: interrupted", file=sys.stderr)
        rc = EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader went away (e.g. `| head`): stop quietly, as Unix tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_FAIL
    if rc == EXIT_INTERRUPTED and argv is None:
        # the process's own command was interrupted: a further Ctrl-C while it shuts down (a Dask
        # cluster closing, exit handlers) would end it by SIGINT (status -2) instead of 130
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return rc


if __name__ == "__main__":
    sys.exit(main())
