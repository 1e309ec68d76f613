"""Bad input that once gave a traceback, a silent overwrite or a misleading message: as data.

One row per attack: ``Attack(name, argv, config, exit, fragment, setup)``.  ``argv`` is the command
line; in it ``{config}`` is the (mutated) config file, ``{paper}`` examples/paper.toml, ``{tmp}``
an empty folder of the test (the current folder is another empty folder, ``{tmp}/cwd``).
``config`` mutates examples/paper.toml: a tuple of ``(pattern, replacement)`` applied in turn, each
to its first match (multi-line regex; ``APPEND`` adds text at the end), or a callable returning the
whole text.  ``exit`` is the expected status; ``fragment`` must appear in the one line on stderr
(exit 2) or on stdout (exit 0).  ``setup`` names an environment of tests/commands/test_attacks.py
(``"no-matplotlib"``, ``"no-unicorn"``).  A new attack is one line here.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

APPEND = r"\Z"
BIG = "9" * 400                     # a 400-digit integer
HUGE_VALUE = "x" * 1_000_000        # a 1 MB value (messages must not echo it; a config is at most 1 MiB)


class Attack(NamedTuple):
    name: str
    argv: tuple[str, ...]
    config: tuple[tuple[str, str], ...] | Callable[[str], str] = ()
    exit: int = 2
    fragment: str = ""
    setup: str = ""


def _gen(*extra: str) -> tuple[str, ...]:
    return ("generate", "--config", "{config}", "--out", "{tmp}/out", *extra)


def _verify(*extra: str) -> tuple[str, ...]:
    return ("verify", "--config", "{config}", *extra)


def _sim(*extra: str) -> tuple[str, ...]:
    return ("simulate", "--config", "{config}", *extra)


# a 10 ms valve lag: the plant integrates by RK4 there (an ideal valve is solved exactly: a 5 g mass
# diverges only behind a lag)
_LAG_10_MS = (r"^valve_tau = 0\.0 ", "valve_tau = 0.01 ")


def _pil(*extra: str) -> tuple[str, ...]:
    return ("pil", "--config", "{config}", *extra)


def _design(*extra: str) -> tuple[str, ...]:
    return ("design", "--out", "{tmp}/d.toml", *extra)


def _experiment(*extra: str) -> tuple[str, ...]:
    return ("experiment", "--config", "{config}", "--out", "{tmp}/exp", "--duration", "2", *extra)


def _identify(*extra: str) -> tuple[str, ...]:
    """identify of the config taken as its own log: every refusal of an argument comes before the log is read."""
    return ("identify", "--config", "{config}", "--log", "{config}", *extra)


def _uniform_log(period: float, rows: int, skip: int = -1) -> Callable[[str], str]:
    """The config file's text replaced by a log of ``rows`` constant rows every ``period`` s (row
    ``skip`` left out)."""
    return lambda _: "t,u,y\n" + "".join(f"{k * period!r},1.5,0.01\n" for k in range(rows) if k != skip)


def _identify_on_log(*extra: str) -> tuple[str, ...]:
    """identify of the paper's config on the log the mutated config file holds."""
    return ("identify", "--config", "{paper}", "--log", "{config}", "--out", "{tmp}/id.toml", *extra)


CTL_PREFIX = r'^prefix = "esostc"'
STC_PREFIX = r'^prefix = "esostc_stc"'
PID_PREFIX = r'^prefix = "esostc_pid"'

ATTACKS: tuple[Attack, ...] = (
    # --- prefixes: one folder holds all three controllers; <prefix>.h must not shadow a header
    Attack("prefix-equal-across-sections", _gen("--controller", "all"), ((CTL_PREFIX, 'prefix = "esostc_stc"'),),
           2, "stc.prefix: 'esostc_stc' is also controller.prefix"),
    Attack("prefix-equal-stc-pid", _gen(), ((PID_PREFIX, 'prefix = "esostc_stc"'),), 2, "pid.prefix"),
    Attack("prefix-guard-collision-case", _gen(), ((STC_PREFIX, 'prefix = "Esostc"'),), 2, "differ only in case"),
    Attack("prefix-test-file-collision", _gen("--tests"), ((STC_PREFIX, 'prefix = "esostc_test"'),), 2,
           "esostc_test.c"),
    Attack("prefix-math-header", _gen(), ((CTL_PREFIX, 'prefix = "math"'),), 2, "<math.h>"),
    Attack("prefix-stdint-header", _gen(), ((PID_PREFIX, 'prefix = "stdint"'),), 2, "pid.prefix: 'stdint'"),
    Attack("prefix-header-case", _gen(), ((CTL_PREFIX, 'prefix = "Limits"'),), 2, "<limits.h>"),
    Attack("prefix-stdbool-header", _gen(), ((STC_PREFIX, 'prefix = "stdbool"'),), 2, "<stdbool.h>"),
    Attack("prefix-firmware-source", _gen(), ((CTL_PREFIX, 'prefix = "controller"'),), 2, "firmware"),
    # --- issue 20 item 6 (prefixes the C library reserves): C11 7.31 future library directions and
    # POSIX.1 2.2.2, the rule named; C++'s keywords called C++'s
    Attack("prefix-posix-sem", _gen(), ((CTL_PREFIX, 'prefix = "sem"'),), 2,
           "controller.prefix: 'sem' gives sem_init, a name the C library reserves: POSIX.1 2.2.2"),
    Attack("prefix-posix-pthread-mutex", _gen(), ((CTL_PREFIX, 'prefix = "pthread_mutex"'),), 2,
           "<pthread.h>: pthread_"),
    Attack("prefix-c11-mtx", _gen(), ((STC_PREFIX, 'prefix = "mtx"'),), 2,
           "stc.prefix: 'mtx' gives mtx_init, a name the C library reserves: C11 7.31"),
    Attack("prefix-c11-sig-ign", _gen(), ((PID_PREFIX, 'prefix = "sig_ign"'),), 2,
           "pid.prefix: 'sig_ign' gives SIG_IGN_H, a name the C library reserves: C11 7.31"),
    Attack("prefix-c11-sigx", _gen(), ((CTL_PREFIX, 'prefix = "SIGx"'),), 2, "<signal.h>: SIG or SIG_"),
    Attack("prefix-c11-lc-all", _gen(), ((CTL_PREFIX, 'prefix = "lc_all"'),), 2, "<locale.h>: LC_"),
    Attack("prefix-c11-prix", _gen(), ((CTL_PREFIX, 'prefix = "prix"'),), 2, "<inttypes.h>: PRI or SCN"),
    Attack("prefix-posix-t-suffix", _gen(), ((CTL_PREFIX, 'prefix = "int8_t"'),), 2,
           "'int8_t' is a name the C library reserves: POSIX.1 2.2.2 (reserved name space): names ending in _t"),
    Attack("prefix-c11-uint-t", _gen(), ((CTL_PREFIX, 'prefix = "uint32_tx"'),), 2,
           "gives uint32_tx_state_t, a name the C library reserves: C11 7.31 (future library directions), "
           "<stdint.h>: int or uint"),
    Attack("prefix-c11-atomic", _gen(), ((CTL_PREFIX, 'prefix = "atomic"'),), 2, "<stdatomic.h>"),
    Attack("prefix-c11-errno", _gen(), ((CTL_PREFIX, 'prefix = "EPIPE"'),), 2, "<errno.h>: E + a digit"),
    Attack("prefix-c11-ctype", _gen(), ((CTL_PREFIX, 'prefix = "tolerance"'),), 2, "<ctype.h> and <wctype.h>"),
    Attack("prefix-posix-sched", _gen(), ((CTL_PREFIX, 'prefix = "sched"'),), 2, "<sched.h>: sched_"),
    Attack("prefix-posix-timer", _gen(), ((CTL_PREFIX, 'prefix = "timer"'),), 2, "<time.h>: clock_, timer_"),
    Attack("prefix-cpp-keyword", _gen(), ((CTL_PREFIX, 'prefix = "class"'),), 2,
           "controller.prefix: 'class' is a C++ keyword"),
    Attack("prefix-c-keyword", _gen(), ((CTL_PREFIX, 'prefix = "while"'),), 2,
           "controller.prefix: 'while' is a C keyword"),
    # --- issue 20 item 5 (values no muscle has): physical plausibility of [plant], with the reason
    Attack("plant-x0-outside-sensor-span", _verify(), ((r"^# x0 = 0.015 ", "x0 = 5.0 "),), 2,
           "plant.x0: 5 m is outside the sensor span [-0.05, 0.2] m"),
    Attack("plant-valve-tau-1e6", _verify(), ((r"^valve_tau = 0.0 ", "valve_tau = 1e6 "),), 2,
           "plant.valve_tau: 1e+06 s is longer than 1 s"),
    Attack("plant-sensor-noise-1m", _verify(), ((r"^sensor_noise = 0.0 ", "sensor_noise = 1.0 "),), 2,
           "plant.sensor_noise: 1 m is not well below the sensor span 0.25 m"),
    Attack("plant-sensor-bias-half-span", _gen(), ((r"^sensor_bias = 0.0 ", "sensor_bias = -0.2 "),), 2,
           "plant.sensor_bias: -0.2 m is not well below the sensor span"),
    Attack("plant-load-5000kg", _sim(), ((r"^load = 0.0 ", "load = 5000.0 "),), 2, "plant.load: 5000 kg"),
    Attack("uncertainty-valve-tau-1e6", ("robust", "--config", "{config}", "--samples", "2"),
           ((r"^valve_tau = \[0.0, 0.02\]", "valve_tau = [0, 1e6]"),), 2,
           "uncertainty.valve_tau: 1e+06 is not a valid plant.valve_tau: 1e+06 s is longer than 1 s"),
    Attack("uncertainty-x0-outside-sensor-span", ("robust", "--config", "{config}", "--samples", "2"),
           ((r"^b0d = \[1413.0, 1727.0\]", "b0d = [1413.0, 1727.0]\nx0 = [0.0, 0.3]"),), 2,
           "uncertainty.x0: 0.3 is not a valid plant.x0"),
    # --- numbers in the config: finite, in range, representable in the emitted format
    Attack("u_max-1e300", _gen(), ((r"^u_max = 6.0", "u_max = 1e300"), (r"^p_max = 6.0", "p_max = 1e301")), 2,
           "controller.u_max: 1e+300 is out of range"),
    Attack("k1-1e300", _gen(), ((r"^k1 = 7.97", "k1 = 1e300"),), 2, "controller.k1: 1e+300 is out of range"),
    Attack("g0-1e-300", _gen(), ((r"^g0 = 100.4", "g0 = 1e-300"),), 2, "controller.g0: 1e-300 is out of range"),
    # in range, yet a term the fixed-point step cannot carry (its C had an unused variable the strict flags refuse)
    Attack("c1-1e-6-fixed", _gen("--target", "cortex-m0plus"), ((r"^c1 = 173.9", "c1 = 1e-6"),), 2,
           "controller.number_format: fixed point: ey (eq. (19): position error) adds nothing to the step"),
    Attack("k1-1e12-fixed", _gen("--target", "cortex-m0plus"), ((r"^k1 = 7.97", "k1 = 1e12"),), 2,
           "controller.number_format: fixed point: u_eq_t2"),
    Attack("float-400-digit-int", _gen(), ((r"^k2 = 193.6", f"k2 = {BIG}"),), 2, "controller.k2: 999"),
    Attack("int-400-digit-seed", _verify(), ((r"^seed = 12345", f"seed = {BIG}"),), 2, "verify.seed: 999"),
    Attack("int-5000-digit", _gen(), ((r"^seed = 12345", "seed = " + "9" * 5000),), 2, "TOML value out of range"),
    Attack("nested-arrays-100000", _gen(), lambda text: text + "\n[gains]\nx = " + "[" * 100_000 + "\n", 2,
           "nesting too deep"),
    Attack("verify-seed-negative", _verify(), ((r"^seed = 12345", "seed = -5"),), 2, "verify.seed"),
    Attack("plant-seed-negative", _gen(), ((r"^seed = 1 ", "seed = -1 "),), 2, "plant.seed"),
    Attack("y-1e-300-fixed-m0plus", _gen("--target", "cortex-m0plus"), ((r"^y = \[-0.05, 0.2\]", "y = [0, 1e-300]"),),
           2, "ranges.y: 1e-300 is out of range"),
    Attack("sample-time-1e-9", _gen(), ((r"^sample_time = 0.001", "sample_time = 1e-9"),), 2,
           "controller.sample_time"),
    Attack("observer-too-fast", _gen(), ((r"^beta1 = 113.4", "beta1 = 9e4"), (r"^beta2 = 1.4e5", "beta2 = 2.7e9"),
                                         (r"^beta3 = 1.0e6", "beta3 = 2.7e13")), 2, "too fast for sample_time"),
    Attack("frequency-tiny", _gen(), ((r"^frequency = 0.25", "frequency = 1e-9"),), 2, "reference.frequency"),
    Attack("verify-duration-1e-9", _verify(), ((r"^duration = 8.0  ", "duration = 1e-9  "),), 2, "verify.duration"),
    Attack("verify-duration-too-many-steps", _verify(), ((r"^sample_time = 0.001", "sample_time = 1e-5"),
                                                         (r"^duration = 8.0  ", "duration = 3600.0  ")),
           2, "control periods"),
    Attack("value-1MB-not-echoed", _gen(), ((CTL_PREFIX, f'prefix = "{HUGE_VALUE}"'),), 2, "controller.prefix: 'xxx"),
    Attack("key-with-newline", _gen(), ((r"^c1 = 173.9", 'c1 = 173.9\n"a\\nb" = 1'),), 2, r"controller.a\nb"),
    # --- did you mean
    Attack("misspelt-required-key", _gen(), ((r"^beta1 = ", "beta_1 = "),), 2,
           "controller.beta1: missing (required: no default gain is assumed); the unknown key 'beta_1'"),
    Attack("unknown-key-near-miss", _gen(), ((r"^sample_time = ", "sample_tme = 0.001\nsample_time = "),), 2,
           "did you mean 'sample_time'?"),
    Attack("unknown-section-near-miss", _gen(), ((APPEND, "\n[plnat]\nmass = 1.0\n"),), 2, "did you mean 'plant'?"),
    # --- arguments: durations of at least one period, bounded counts, finite reals
    Attack("simulate-duration-1e-9", _sim("--duration", "1e-9"), (), 2, "--duration: must be in [0.001, 3600]"),
    Attack("reproduce-duration-1e-9", ("reproduce", "--config", "{config}", "--out", "{tmp}/r", "--duration", "1e-9"),
           (), 2, "--duration"),
    Attack("pil-duration-1e-9", _pil("--duration", "1e-9"), (), 2, "--duration"),
    Attack("pil-duration-nan", _pil("--duration", "nan"), (), 2, "--duration"),
    Attack("pil-fault-at-nan", _pil("--fault", "stuck", "--fault-at", "nan"), (), 2, "--fault-at: must be finite"),
    Attack("reproduce-tuned-unstable", ("reproduce", "--tuned", "{config}", "--out", "{tmp}/r"),
           ((r"^beta3 = 1.0e6", "beta3 = 1e12"),), 2, "(in --tuned "),
    Attack("pil-fault-at-without-fault", _pil("--fault-at", "1"), (), 2, "--fault-at: needs --fault"),
    Attack("misra-firmware-without-sources", ("misra", "--config", "{config}", "--firmware", "{tmp}"), (), 2,
           "holds no firmware sources (src/*.c)"),
    Attack("misra-firmware-and-no-firmware", ("misra", "--config", "{config}", "--firmware", "{tmp}", "--no-firmware"),
           (), 2, "not allowed with argument"),
    Attack("envelope-force-at-without-force", _gen(), ((r"^frequency = 0.5$", "frequency = 0.5\nforce_at = 1.0"),),
           2, "envelope.case[0].force_at: is set but force is \"none\""),
    Attack("pil-fault-at-outside", _pil("--fault", "stuck", "--fault-at", "100"), (), 2, "--fault-at"),
    Attack("pil-timeout-nan", _pil("--timeout", "nan"), (), 2, "--timeout"),
    Attack("verify-vectors-20-digits", _verify("--vectors", "99999999999999999999"), (), 2, "--vectors"),
    Attack("verify-emulate-vectors-huge", _verify("--emulate-vectors", "99999999999"), (), 2, "--emulate-vectors"),
    Attack("simulate-load-inf", _sim("--load", "inf"), (), 2, "--load"),
    Attack("design-w-o-1e110", _design("--w-o", "1e110"), (), 2, "--w-o: 1e+110 is out of range"),
    Attack("design-w-o-nan", _design("--w-o", "nan"), (), 2, "--w-o: must be finite"),
    Attack("design-w-o-too-fast", _design("--w-o", "3e4"), (), 2, "--w-o: the observer is too fast"),
    Attack("design-w-o-1e30-no-scipy-warning", _design("--w-o", "1e30"), (), 2, "--w-o: 1e+30 is out of range"),
    Attack("design-k1-1e300", _design("--k1", "1e300", "--k2", "1"), (), 2, "--k1: 1e+300 is out of range"),
    Attack("design-beta1-1e200", _design("--beta1", "1e200", "--beta2", "1", "--beta3", "1"), (), 2, "--beta1"),
    # --- paths
    Attack("out-dot-in-empty-folder", ("generate", "--config", "{config}", "--out", "."), (), 2, "current folder"),
    Attack("out-parent-folder", ("generate", "--config", "{config}", "--out", ".."), (), 2, "current folder"),
    Attack("out-name-300-chars", ("generate", "--config", "{config}", "--out", "a" * 300), (), 2, "longer than"),
    Attack("csv-name-300-chars", _sim("--csv", "b" * 300 + ".csv"), (), 2, "--csv: file name"),
    Attack("csv-unwritable-folder", _sim("--csv", "/proc/esostc.csv"), (), 2, "--csv: cannot write into /proc"),
    Attack("csv-missing-folder", _sim("--csv", "{tmp}/nope/x.csv"), (), 2, "--csv: folder"),
    Attack("samples-unwritable-folder", _pil("--samples", "/proc/esostc.csv"), (), 2, "--samples: cannot write"),
    Attack("plot-not-png", _sim("--plot", "{tmp}/x.pdf"), (), 2, "--plot: 'x.pdf' does not end in .png"),
    Attack("keep-unwritable-names-keep", _verify("--keep", "/proc/esostc-keep"), (), 2, "--keep: "),
    Attack("keep-dot", _verify("--keep", "."), (), 2, "--keep: '.' is the current folder"),
    Attack("misra-firmware-missing", ("misra", "--config", "{config}", "--firmware", "{tmp}/no-such-folder"), (), 2,
           "no-such-folder: no such folder"),
    Attack("design-out-name-300-chars", ("design", "--out", "d" * 300 + ".toml"), (), 2, "--out: file name"),
    # --- a missing package is one line too
    Attack("reproduce-without-matplotlib", ("reproduce", "--config", "{config}", "--out", "{tmp}/r"), (), 2,
           "needs matplotlib", setup="no-matplotlib"),
    Attack("simulate-plot-without-matplotlib", _sim("--plot", "{tmp}/p.png"), (), 2, "--plot needs matplotlib",
           setup="no-matplotlib"),
    # --- the build cache's folder: ESOSTC_CACHE naming a regular file (it gave a traceback)
    Attack("simulate-cache-is-a-file", _sim("--duration", "1", "--quiet"), (), 2, "ESOSTC_CACHE: the build cache",
           setup="cache-is-a-file"),
    Attack("cache-command-cache-is-a-file", ("cache",), (), 2, "is not a folder", setup="cache-is-a-file"),
    # --- a tool the machine lacks: one line, exit 2 (not set up), before anything is written
    Attack("generate-target-without-cross-compiler", _gen("--target", "cortex-m4f"), (), 2,
           "arm-none-eabi-gcc not found (scripts/setup.sh installs it)", setup="no-tools"),
    Attack("verify-target-without-cross-compiler", ("verify", "--config", "{config}", "--target", "cortex-m0plus",
                                                    "--quiet"), (), 2, "arm-none-eabi-gcc not found", setup="no-tools"),
    Attack("verify-target-without-unicorn", ("verify", "--config", "{config}", "--target", "cortex-m4f", "--quiet"), (),
           2, "the instruction-set emulator needs unicorn", setup="no-unicorn"),
    Attack("prove-without-unicorn", ("prove", "--config", "{config}", "--quiet"), (), 2,
           "the instruction-set emulator needs unicorn", setup="no-unicorn"),
    # --- a run too short for the settled metrics says so (exit 0)
    Attack("simulate-shorter-than-a-period", _sim("--duration", "2"), (), 0, "they need --duration 4.001 s or more"),
    # --- issue 20 (nothing lost, nothing hangs), items 1 and 8: --config reads a regular file of at most
    # 1 MiB (never /dev/zero, a FIFO or a folder); an output place that takes nothing is refused before the
    # study, the tuning or the report runs; --force never overwrites a file esostc did not write
    Attack("config-dev-zero", ("generate", "--config", "/dev/zero", "--out", "{tmp}/out"), (), 2,
           "--config: /dev/zero: is a device"),
    Attack("config-dev-zero-robust", ("robust", "--config", "/dev/zero", "--samples", "2"), (), 2,
           "--config: /dev/zero: is a device"),
    Attack("config-is-a-folder", ("generate", "--config", "{tmp}/cwd", "--out", "{tmp}/out"), (), 2,
           "cwd: is a directory"),
    Attack("config-is-a-fifo", ("generate", "--config", "{tmp}/cwd/ctl.fifo", "--out", "{tmp}/out"), (), 2,
           "ctl.fifo: is a FIFO", setup="fifo"),
    Attack("config-over-1MiB", _gen(), lambda text: text + "#" * (1 << 20) + "\n", 2, "larger than the 1 MiB"),
    Attack("robust-out-unwritable", ("robust", "--config", "{config}", "--samples", "2", "--out", "/proc/esostc-r"),
           (), 2, "--out: cannot write into /proc"),
    Attack("tune-out-unwritable", ("tune", "--config", "{config}", "--budget", "1", "--out", "/proc/t.toml"), (), 2,
           "--out: cannot write into /proc"),
    Attack("report-out-unwritable", ("report", "--config", "{config}", "--out", "/proc/esostc-report"), (), 2,
           "--out: cannot write into /proc"),
    Attack("reproduce-out-unwritable", ("reproduce", "--config", "{config}", "--out", "/proc/esostc-rep"), (), 2,
           "--out: cannot write into /proc"),
    Attack("firmware-out-unwritable", ("firmware", "--config", "{config}", "--out", "/proc/esostc-fw"), (), 2,
           "--out: cannot write into /proc"),
    Attack("force-over-a-foreign-file-of-an-output-name", ("generate", "--config", "{config}", "--out", "proj",
                                                           "--force"), (), 2,
           "proj/esostc.c was not written by esostc", setup="foreign-esostc-c"),
    Attack("cache-unknown-option", ("cache", "--purge"), (), 2, "unrecognized arguments: --purge"),
    Attack("robust-force-over-a-users-runs-csv", ("robust", "--config", "{config}", "--samples", "2", "--out",
                                                  "proj", "--force"), (), 2,
           "proj/runs.csv was not written by esostc", setup="foreign-runs-csv"),
    Attack("report-force-over-a-users-index-html", ("report", "--config", "{config}", "--out", "proj", "--force"),
           (), 2, "proj/index.html was not written by esostc", setup="foreign-index-html"),
    Attack("reproduce-force-over-a-users-report-md", ("reproduce", "--config", "{config}", "--out", "proj",
                                                      "--force"), (), 2,
           "proj/report.md was not written by esostc", setup="foreign-report-md"),
    Attack("firmware-force-over-a-users-elf", ("firmware", "--config", "{config}", "--target", "cortex-m4f",
                                               "--out", "proj", "--force"), (), 2,
           "proj/esostc_fw.elf was not written by esostc", setup="foreign-esostc-fw-elf"),
    # --- issue 20 items 2, 3 and 8 (a diverging plant, a broken --scheduler, the seed's range): one line,
    # before any work; a diverged run is exit 1 (a result). The services (a port of another service, one
    # that never answers, a cluster whose worker dies) are started by tests/host/test_scheduler.py
    Attack("simulate-diverging-plant", _sim("--quiet"), ((r"^mass = 2\.9 ", "mass = 0.005 "), _LAG_10_MS), 1,
           "simulate ESO-STC: the plant diverged at t = "),
    Attack("simulate-diverging-plant-pid", _sim("--quiet", "--controller", "pid"),
           ((r"^mass = 2\.9 ", "mass = 0.005 "), _LAG_10_MS), 1, "simulate PID: the plant diverged at t = "),
    Attack("robust-seed-2-70", ("robust", "--config", "{config}", "--samples", "2", "--seed", str(2 ** 70)), (), 2,
           "--seed: must be an integer in 0..2^64-1"),
    Attack("tune-seed-2-70", ("tune", "--config", "{config}", "--budget", "1", "--out", "{tmp}/t.toml", "--seed",
                              str(2 ** 70)), (), 2, "--seed"),
    Attack("robust-scheduler-udp", ("robust", "--config", "{config}", "--scheduler", "udp://127.0.0.1:8786"), (), 2,
           "--scheduler: expected an address like tcp://HOST:PORT, got 'udp://127.0.0.1:8786'"),
    Attack("robust-scheduler-port-0", ("robust", "--config", "{config}", "--scheduler", "tcp://127.0.0.1:0"), (), 2,
           "--scheduler: expected an address like tcp://HOST:PORT"),
    Attack("robust-scheduler-unknown-host", ("robust", "--config", "{config}", "--scheduler",
                                             "tcp://no-such-host.invalid:8786"), (), 2,
           "--scheduler: tcp://no-such-host.invalid:8786: unknown host"),
    Attack("tune-scheduler-no-port", ("tune", "--config", "{config}", "--budget", "1", "--out", "{tmp}/t.toml",
                                      "--scheduler", "tcp://127.0.0.1"), (), 2, "--scheduler: expected an address"),
    # --- issue 22 follow-up: the identification commands and the logs, refused in one line before any work
    Attack("experiment-duration-1e-9", _experiment("--duration", "1e-9"), (), 2, "--duration: must be in [2, 600]"),
    Attack("experiment-duration-nan", _experiment("--duration", "nan"), (), 2, "--duration: must be finite"),
    Attack("experiment-seed-2-70", _experiment("--seed", str(2 ** 70)), (), 2, f"--seed: must be in 0..{2 ** 64 - 1}"),
    Attack("experiment-out-unwritable", ("experiment", "--config", "{config}", "--out", "/proc/esostc-exp"), (), 2,
           "--out: cannot write into /proc"),
    Attack("identify-log-missing", ("identify", "--config", "{config}", "--log", "{tmp}/nope.csv", "--out",
                                    "{tmp}/id.toml"), (), 2, "nope.csv: no such file"),
    Attack("identify-log-is-a-config", _identify("--out", "{tmp}/id.toml"), (), 2,
           "cfg.toml: line 5: unknown column '[controller]' (a log has the columns t, u, y"),
    Attack("identify-out-unwritable", _identify("--out", "/proc/id.toml"), (), 2, "--out: cannot write into /proc"),
    Attack("identify-plot-not-png", _identify("--out", "{tmp}/id.toml", "--plot", "{tmp}/x.pdf"), (), 2,
           "--plot: 'x.pdf' does not end in .png"),
    Attack("identify-plot-without-matplotlib", _identify("--out", "{tmp}/id.toml", "--plot", "{tmp}/p.png"), (), 2,
           "--plot needs matplotlib", setup="no-matplotlib"),
    Attack("identify-free-unknown", _identify("--out", "{tmp}/id.toml", "--free", "gain"), (), 2,
           "--free: 'gain' is not a key identify estimates"),
    # a log (the mutated config file) at another period: named with the option, or outside its bounds
    Attack("identify-log-digit-separator", _identify_on_log(),
           lambda _: "t,u,y\n" + "".join(f"{k * 1e-3!r},1_0,0.015\n" for k in range(100)), 2,
           "line 2: u = '1_0' is not a number"),
    Attack("identify-log-at-2-ms", _identify_on_log(), _uniform_log(2e-3, 1000), 2,
           "sample_time 0.001 s (log at the control rate, or resample it: esostc identify --resample)"),
    Attack("identify-resample-too-slow", _identify_on_log("--resample"), _uniform_log(5e-3, 500), 2,
           "the log's period 0.005 s is more than 4x [controller] sample_time 0.001 s: too slow to resample"),
    Attack("identify-resample-too-fast", _identify_on_log("--resample"), _uniform_log(1e-5, 200_000), 2,
           "the log's period 1e-05 s is more than 50x faster than [controller] sample_time 0.001 s"),
    Attack("identify-resample-not-uniform", _identify_on_log("--resample"), _uniform_log(2e-3, 1001, skip=300), 2,
           "line 302: t steps by 0.004 s"),
    Attack("simulate-log-unwritable", _sim("--log", "/proc/esostc.csv"), (), 2, "--log: cannot write into /proc"),
    Attack("simulate-log-missing-folder", _sim("--log", "{tmp}/nope/x.csv"), (), 2, "--log: folder"),
    Attack("pil-log-unwritable", _pil("--log", "/proc/esostc.csv"), (), 2, "--log: cannot write into /proc"),
    Attack("robust-empty-uncertainty-says-so", ("robust", "--config", "{config}", "--samples", "2", "--workers", "1",
                                                "--quiet"),
           ((r"^\[uncertainty\]\n(?:#.*\n)*(?:\w+ = \[.*\n)+", "[uncertainty]\n"),), 0,
           "note: [uncertainty] lists no plant key, so every sample is the nominal plant and, with "
           "plant.sensor_noise = 0, every run is the same run"),
)


# --- issue 20 items 4 and 8 (the Python API is the CLI's equal): the same bad input through the API.
# ``call`` is a Python expression (tests/commands/test_api.py evaluates it with ``esostc``, ``cfg`` = the loaded
# examples/paper.toml, ``replace`` = dataclasses.replace, ``PAPER`` and ``tmp``, an empty folder); it must
# raise ``esostc.<error>`` whose one line contains ``fragment``, and write nothing.
class ApiAttack(NamedTuple):
    name: str
    call: str
    fragment: str
    error: str = "ConfigError"


API_ATTACKS: tuple[ApiAttack, ...] = (
    ApiAttack("api-replace-k1-negative-generate",
              "esostc.generate(replace(cfg, controller=replace(cfg.controller, k1=-5)), tmp / 'out')",
              "controller.k1: must be positive, got -5"),
    ApiAttack("api-replace-k1-negative-verify",
              "esostc.verify(replace(cfg, controller=replace(cfg.controller, k1=-5)))",
              "controller.k1: must be positive, got -5"),
    ApiAttack("api-with-changes-k1-negative", "cfg.with_changes(controller={'k1': -5})",
              "controller.k1: must be positive"),
    ApiAttack("api-load-config-vectors-0", "esostc.load_config(PAPER, vectors=0)", "vectors: must be in 100..10000000"),
    ApiAttack("api-load-config-target-cortex-m99", "esostc.load_config(PAPER, target='cortex-m99')",
              "target: 'cortex-m99' is not one of cortex-m0plus"),
    ApiAttack("api-simulate-load-negative", "esostc.simulate(cfg, load=-1)", "load: must be in [0, 1000], got -1"),
    ApiAttack("api-simulate-load-nan", "esostc.simulate(cfg, load=float('nan'))", "load: must be finite"),
    ApiAttack("api-simulate-x0-5m", "esostc.simulate(replace(cfg, plant=replace(cfg.plant, x0=5.0)))",
              "plant.x0: 5 m is outside the sensor span"),
    ApiAttack("api-verify-valve-tau-1e6", "esostc.verify(replace(cfg, plant=replace(cfg.plant, valve_tau=1e6)))",
              "plant.valve_tau: 1e+06 s is longer than 1 s"),
    ApiAttack("api-render-prefix-sem", "esostc.render(replace(cfg, controller=replace(cfg.controller, prefix='sem')))",
              "controller.prefix: 'sem' gives sem_init"),
    ApiAttack("api-generate-kinds-e", "esostc.generate(cfg, tmp / 'out', kinds='e')", "kinds: 'e' is not one of"),
    ApiAttack("api-render-kind-unknown", "esostc.render(cfg, 'lqr')", "kind: 'lqr' is not one of eso-stc, stc, pid"),
    ApiAttack("api-target-in-code", "esostc.render(replace(cfg, target=replace(cfg.target, name='cortex-m99')))",
              "target.name: 'cortex-m99' is not one of"),
    ApiAttack("api-robust-unknown-option", "esostc.run_robust(cfg, sampels=4)",
              "sampels: not an option of run_robust; did you mean 'samples'?"),
    ApiAttack("api-robust-samples-0", "esostc.run_robust(cfg, samples=0)", "--samples: must be an integer in",
              "UsageError"),
    ApiAttack("api-tune-budget-0", "esostc.tune_config(cfg, budget=0)", "--budget: must be an integer in",
              "UsageError"),
    ApiAttack("api-experiment-duration-1", "esostc.experiment(cfg, duration=1.0)", "duration: must be in [2, 600]"),
    ApiAttack("api-experiment-kind-unknown", "esostc.experiment(cfg, kind='sweep')",
              "kind: 'sweep' is not one of steps, chirp, prbs, closed-loop"),
    ApiAttack("api-identify-free-unknown", "esostc.identify(cfg, tmp / 'log.csv', free='gain')",
              "free: 'gain' is not a key identify estimates"),
    ApiAttack("api-identify-log-missing", "esostc.identify(cfg, tmp / 'log.csv', free='f1')", "log.csv: no such file"),
    ApiAttack("api-not-a-config", "esostc.verify({'controller': {}})", "cfg: expected an esostc Config"),
)
