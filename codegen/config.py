"""TOML configuration -> frozen dataclasses.

Every problem with a configuration is reported as a ``ConfigError`` that names the
offending field (``section.key``) and says why, so the CLI can print one line and
exit with status 2 before anything is written.
"""
from __future__ import annotations

import dataclasses
import difflib
import functools
import hashlib
import json
import math
import numbers
import os
import re
import stat
import tomllib
import types
import typing
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from . import output
from .constants import KINDS as KINDS  # the controller laws (codegen.constants: --help needs them, not this module)
from .errors import ConfigError, shown
from .targets import TARGETS, resolve_number_format

C_KEYWORDS = frozenset(
    """auto break case char const continue default do double else enum extern float for goto if
    inline int long register restrict return short signed sizeof static struct switch typedef union
    unsigned void volatile while _Alignas _Alignof _Atomic _Bool _Complex _Generic _Imaginary _Noreturn
    _Static_assert _Thread_local""".split()
)
# C++'s keywords that C lacks: the generated header is also included from C++ (extern "C")
CPP_KEYWORDS = frozenset(
    """alignas alignof and and_eq asm bitand bitor bool catch char8_t char16_t char32_t class compl concept
    consteval constexpr constinit const_cast co_await co_return co_yield decltype delete dynamic_cast explicit
    export false friend mutable namespace new noexcept not not_eq nullptr operator or or_eq private protected
    public reinterpret_cast requires static_assert static_cast template this thread_local throw true try typeid
    typename using virtual wchar_t xor xor_eq""".split()
)
PREFIX_MAX_LEN = 24  # keeps every emitted identifier within C99's 31 significant characters
DISCRETIZATIONS = ("zoh", "euler", "tustin")
NUMBER_FORMATS = ("auto", "float32", "fixed")
MIN_DURATION = 8.0                  # s, shortest default closed-loop run

# Bounds of every number of a config (and of the numeric arguments, see esostc/args.py).
REAL_MAX = 1e18          # a real setting is 0 or has a magnitude in [REAL_MIN, REAL_MAX]: the products
REAL_MIN = 1e-18         # and quotients of two (the emitted constants) stay finite and normal in float32
INT_MAX = 2 ** 64 - 1    # no integer setting is longer (seeds are 64-bit; counts have tighter bounds)
SAMPLE_TIME_MIN = 1e-6   # s, fastest control period (1 MHz)
SAMPLE_TIME_MAX = 1.0    # s, slowest control period
DURATION_MAX = 3600.0    # s, longest closed-loop run
RUN_STEPS_MAX = 10_000_000   # control periods of the longest closed-loop run
OBSERVER_WT_MAX = 10.0       # observer bandwidth times sample_time (see _validate)
VECTORS_MAX = 10_000_000     # open-loop verification vectors
# Physical plausibility of [plant] (values no pneumatic muscle rig has are refused, with the reason):
LOAD_MAX = 1000.0            # kg, extra load (also simulate --load): ~6x what 6 bar can lift with the paper's f1
VALVE_TAU_MAX = 1.0          # s, valve lag: a proportional valve's is milliseconds (the transport delay: DELAY_MAX)
SENSOR_NOISE_MAX = 0.01      # sensor noise (standard deviation) at most this fraction of plant.sensor_range
SENSOR_BIAS_MAX = 0.1        # |sensor offset| at most this fraction of plant.sensor_range
# File names the generated <prefix>.h and <prefix>.c must not take: they would shadow a header on the
# include path (compared ignoring case, as on case-insensitive file systems) or replace a source
# compiled beside them: every header of C99 and C11, the test framework, the sources of firmware/ and
# host_sim/csrc (tests/test_attacks.py checks that this list covers those folders) and the firmware's
# generated controller_api.h.
C_STD_HEADERS = frozenset(
    """assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal stdarg stdbool
    stddef stdint stdio stdlib string tgmath time wchar wctype stdalign stdatomic stdnoreturn threads uchar
    cmocka""".split()
)
PROJECT_FILE_NAMES = frozenset(
    """board_config control_task controller cortex_m_core fw_float hal hal_cortex_m hal_host hal_pil main
    main_pil pil_protocol pil_stm32f405 pil_stm32g071 plausibility sensor startup_cortex_m startup_stm32f405
    startup_stm32g071 stm32f405_core stm32f405_regs stm32g071_core stm32g071_regs hal_stm32f405 hal_stm32g071
    trajectory valve closed_loop fw_loop pma_plant controller_api""".split()
)


@dataclass(frozen=True)
class ControllerConfig:
    """The ESO-STC controller (paper eq. 6-8, 19, 23) and how it is discretised."""

    beta1: float = 113.4          # observer gain, 1/s
    beta2: float = 1.4e5          # observer gain, 1/s^2
    beta3: float = 1.0e6          # observer gain, 1/s^3
    c1: float = 173.9             # sliding-surface slope, 1/s
    k1: float = 7.97              # super-twisting proportional gain, (m/s^2)/sqrt(m/s)
    k2: float = 193.6             # super-twisting integral gain, (m/s^3)/(m/s)^0
    g0: float = 100.4             # nominal input gain, (m/s^2)/bar
    sample_time: float = 0.001    # control period, s
    u_min: float = 0.0            # command lower limit, bar
    u_max: float = 6.0            # command upper limit, bar
    discretization: str = "zoh"   # zoh | euler | tustin (the observer); the STC integral is Euler
    stability_margin: float = 1e-3  # required: spectral radius of the discrete observer <= 1 - margin
    prefix: str = "esostc"        # C identifier prefix of every emitted symbol
    number_format: str = "auto"   # auto (the target's default; float32 without a target) | float32 | fixed


@dataclass(frozen=True)
class TargetConfig:
    """The MCU the code is for (see codegen/targets.py); empty: portable C, host only."""

    name: str = ""


@dataclass(frozen=True)
class StcConfig:
    """Baseline: the STC of eq. (19), (23) without observer (velocity by filtered difference).

    Shares sample_time and limits with [controller]; the gains default to the paper's."""

    c1: float = 173.9
    k1: float = 7.97
    k2: float = 193.6
    g0: float = 100.4
    velocity_tau: float = 0.002   # s, low-pass of the position difference
    prefix: str = "esostc_stc"


@dataclass(frozen=True)
class PidConfig:
    """Baseline PID with a filtered derivative on the measurement and conditional integration.

    Shares sample_time and limits with [controller].  Defaults tuned on the nominal plant
    (see README)."""

    kp: float = 200.0             # bar/m
    ki: float = 4000.0            # bar/(m s)
    kd: float = 2.0               # bar s/m
    derivative_tau: float = 0.005  # s, low-pass of the position difference
    prefix: str = "esostc_pid"


@dataclass(frozen=True)
class RangesConfig:
    """Declared operating ranges of the controller inputs (used for verification vectors)."""

    y: tuple[float, float] = (-0.05, 0.2)        # measured position, m
    r: tuple[float, float] = (0.0, 0.2)          # reference position, m
    r_dot: tuple[float, float] = (-0.5, 0.5)     # reference velocity, m/s
    r_ddot: tuple[float, float] = (-10.0, 10.0)  # reference acceleration, m/s^2
    max_command_error: float = 1e-3               # bar: fixed point is refused above this per-step bound


@dataclass(frozen=True)
class ReferenceConfig:
    """The paper's reference, eq. (34): x1d = amplitude sin(2 pi frequency t) + offset."""

    amplitude: float = 0.015  # m
    offset: float = 0.015     # m
    frequency: float = 0.25   # Hz


@dataclass(frozen=True)
class PlantConfig:
    """Three-element PMA model (paper eq. 1-2) with valve and sensor; nominal values of paper.md."""

    mass: float = 2.9            # moving mass without load, kg
    load: float = 0.0            # extra load mass, kg
    f0: float = -165.0           # force offset, N
    f1: float = 292.0            # force per pressure, N/bar
    k0: float = 4600.0           # stiffness, N/m
    k1: float = 4600.0           # stiffness per pressure, N/(m bar)
    b0i: float = 2900.0          # damping while inflating (velocity >= 0), N s/m
    b1i: float = 0.0             # damping per pressure while inflating, N s/(m bar)
    b0d: float = 1570.0          # damping while deflating, N s/m
    b1d: float = 0.0             # damping per pressure while deflating, N s/(m bar)
    gravity: float = 9.81        # m/s^2
    valve_tau: float = 0.0       # valve first-order lag, s (0 = ideal valve)
    valve_rate: float = 0.0      # valve slew limit |P'| <= valve_rate, bar/s (0 = no limit)
    delay: float = 0.0           # transport delay command -> valve, s (any value in [0, DELAY_MAX])
    p_min: float = 0.0           # valve pressure clamp, bar
    p_max: float = 6.0           # bar
    sensor_min: float = -0.05    # m at ADC count 0 (default: the default ranges.y[0])
    sensor_range: float = 0.25   # m over the full ADC scale: span [sensor_min, sensor_min + range]
    sensor_bits: int = 16        # ADC resolution
    sensor_noise: float = 0.0    # standard deviation of Gaussian noise, m
    sensor_bias: float = 0.0     # constant sensor offset, m
    seed: int = 1                # noise seed
    substeps: int = 20           # plant integration steps per control period (RK4)
    x0: float | None = None      # initial position, m (None: static equilibrium at the first command)

    # Not fields: bounds of the transport delay. The plant keeps the last DELAY_HISTORY commands
    # (host_sim/csrc/pma_plant.h, pma_plant_t.u_hist), so delay / sample_time <= DELAY_HISTORY - 2.
    DELAY_MAX = 1.0        # s
    DELAY_HISTORY = 4096   # commands


@dataclass(frozen=True)
class VerifyConfig:
    """How ``esostc verify`` exercises the generated code."""

    vectors: int = 10000    # random open-loop vectors (edge cases are added to these)
    seed: int = 12345
    duration: float = 8.0   # closed-loop run, s


@dataclass(frozen=True)
class UncertaintyConfig:
    """[uncertainty]: [plant] keys drawn uniformly from ``[low, high]`` by the robust study.

    Any real-valued [plant] key may be listed (found from PlantConfig's fields, so keys added
    to the plant later are sampleable too); integer keys (sensor_bits, substeps, seed) are not:
    each sample's noise seed comes from its own random stream.  ``ranges`` keeps the order of
    the file, which is the column order of ``runs.csv``."""

    ranges: tuple[tuple[str, float, float], ...] = ()   # (plant key, low, high)

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(key for key, _, _ in self.ranges)


@dataclass(frozen=True)
class RobustConfig:
    """[robust]: the Monte Carlo study over [uncertainty] (host_sim/robust.py).

    Neither [robust] nor [uncertainty] enters ``Config.codegen_hash``: they choose what is
    simulated, never what C is emitted.  The spec bounds the settled metrics (after the first
    period of the reference); the defaults are about twice the paper's hardware ESO-STC figures
    of Table 1 (Error_a 4.63e-4 m, Error_b 1.6e-3 m), rounded."""

    samples: int = 256            # Monte Carlo samples (plants), 1..10^7
    seed: int = 0                 # study seed: sample i uses SeedSequence(seed, spawn_key=(i,))
    duration: float | None = None  # run length, s (None: [verify] duration); longer than one reference period
    error_a_max: float = 1e-3     # m, spec on the settled Error_a = mean |x1d - x1|
    error_b_max: float = 3e-3     # m, spec on the settled Error_b = max |x1d - x1|


@dataclass(frozen=True)
class TuneConfig:
    """[tune]: ``esostc tune`` (host_sim/tune.py), CMA-ES over the ESO-STC gains against the p95
    settled Error_b over ``samples`` plants of [uncertainty] (the same plants for every candidate).

    Not part of ``Config.codegen_hash`` (it chooses gains, it emits nothing).  ``budget`` is the
    number of candidate gain sets evaluated, the starting gains included; the default keeps the
    default tune of examples/paper.toml within 10 minutes on 2 cores (README, Gain tuning)."""

    max_command_rate: float | None = None   # bar/s, RMS of (u[k]-u[k-1])/T (None: 1.5x the starting gains')
    budget: int = 240             # candidate evaluations, 1..TUNE_BUDGET_MAX
    samples: int = 48             # plants per candidate, 1..TUNE_SAMPLES_MAX
    seed: int = 1                 # plants: SeedSequence(seed, spawn_key=(i,)); also seeds CMA-ES


@dataclass(frozen=True)
class FirmwareConfig:
    """[firmware]: the valve-driver board of ``esostc firmware`` and ``pil`` (``board_config.h``).

    A key left at ``None`` takes the value stated beside it: derived from the other sections, or
    the target board's (``codegen.boards``: STM32F405 for cortex-m4f, STM32G071 for cortex-m0plus).
    Not part of ``Config.codegen_hash``: it changes no controller C (``board_config.h`` carries a
    hash of its own values)."""

    # position sensor: x = sensor_offset + counts / sensor_counts_per_m, over [plant] sensor_bits
    sensor_counts_per_m: float | None = None   # ADC counts per m (None: 2^sensor_bits / [plant] sensor_range)
    sensor_offset: float | None = None     # m read at count 0 (None: [plant] sensor_min, as the simulated sensor)
    sensor_margin: float = 1.0 / 1024.0    # counts within this fraction of full scale of a rail: wiring fault
    sensor_plausible: float = 0.0          # plausible positions: [ranges] y within the span, less this fraction
    #                                        of the span from each end (0: all of [ranges] y; the vented muscle,
    #                                        about -42 mm for the paper, stays plausible)
    sensor_max_rate: float = 1.0           # m/s, plausible |velocity|
    stuck_time: float = 0.5                # s of identical counts: stuck sensor (0: off). The paper's sine never
    #                                        repeats a count for more than ~20 samples; a noise-free plant at rest does
    stroke_limit: float | None = None      # m, highest position before the firmware vents (None: the
    #                                        reference's maximum + STROKE_MARGIN)
    # pressure valve: bar = valve_offset + valve_bar_per_volt * valve_amp_gain * valve_vref * counts / (2^bits - 1)
    valve_dac_bits: int = 12               # DAC resolution (STM32F405, STM32G071: 12)
    valve_vref: float = 3.3                # V, DAC full scale
    valve_amp_gain: float = 3.03030303     # V/V, DAC to valve input (10 V / 3.3 V)
    valve_bar_per_volt: float = 0.6        # bar/V at the valve input (Festo VPPM 0..10 V = 0..6 bar)
    valve_offset: float = 0.0              # bar at DAC count 0
    valve_slew: float = 600.0              # bar/s (0: off); keep it above the loop's largest |du|/T
    disable_valve_on_fault: bool = False   # false: keep the valve powered so that it vents actively
    # timing
    core_clock_hz: int | None = None       # core clock (None: the board's: 168 MHz, 64 MHz)
    timer_clock_hz: int | None = None      # sample timer's counter clock (None: the board's: 84 MHz TIM2, 1 MHz TIM3)
    adc_channel: int | None = None         # ADC input of the position sensor (None: the port's, 0 = PA0)
    dac_channel: int | None = None         # DAC output of the valve setpoint (None: the port's, 1 = PA4)
    cycle_budget: float = 0.8              # fraction of a period a step may take before it is an overrun
    renorm_interval: int = 16              # reference generator: renormalise the rotation every N samples

    STROKE_MARGIN = 0.005   # m, not a field: the default stroke limit's margin above the reference


@dataclass(frozen=True)
class Config:
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    stc: StcConfig = field(default_factory=StcConfig)
    pid: PidConfig = field(default_factory=PidConfig)
    ranges: RangesConfig = field(default_factory=RangesConfig)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    verify: VerifyConfig = field(default_factory=VerifyConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    # the robust study's sections: what is simulated, not what is emitted (not in codegen_hash)
    robust: RobustConfig = field(default_factory=RobustConfig)
    uncertainty: UncertaintyConfig = field(default_factory=UncertaintyConfig)
    tune: TuneConfig = field(default_factory=TuneConfig)   # esostc tune (not in codegen_hash)
    firmware: FirmwareConfig = field(default_factory=FirmwareConfig)   # the board (not in codegen_hash)
    source: str = ""  # path the config was read from (not part of the hash)

    def with_changes(self, **sections: Any) -> Config:
        """A copy with the given keys changed, validated by the rules of a config file::

            cfg.with_changes(controller={"k1": 9.5}, plant={"load": 1.5, "x0": None})

        Each keyword is a section and maps keys to new values (None: the key's default);
        ``uncertainty`` maps [plant] keys to ``(low, high)`` (None: not sampled).  A bad value
        raises ``ConfigError`` naming ``section.key``, as loading the file would."""
        table = config_table(self)
        for section, changes in sections.items():
            if section not in SECTIONS and section not in TABLE_SECTIONS:
                raise ConfigError(section, f"unknown section{did_you_mean(section, [*SECTIONS, *TABLE_SECTIONS])} "
                                           f"(known: {', '.join([*SECTIONS, *TABLE_SECTIONS])})")
            if not isinstance(changes, dict):
                raise ConfigError(section, f"expected a dict of keys to change, got {type(changes).__name__}")
            target = table.setdefault(section, {})
            for key, value in changes.items():
                if value is None:
                    target.pop(key, None)
                else:
                    target[key] = _table_value(value)
        return parse_config(table, source=self.source if isinstance(self.source, str) else "")

    def codegen_hash(self, kind: str = "eso-stc") -> str:
        """SHA-256 of everything the emitted C of ``kind`` depends on (canonical JSON)."""
        payload: dict[str, Any] = {
            "kind": kind,
            "controller": dataclasses.asdict(self.controller),
            "ranges": dataclasses.asdict(self.ranges),
            "target": dataclasses.asdict(self.target),
        }
        if resolve_number_format(self.controller.number_format, self.target.name or None) == "fixed":
            # fixed-point ranges are widened by a closed-loop simulation of the plant
            payload["plant"] = dataclasses.asdict(self.plant)
            payload["verify_duration"] = self.verify.duration
        if kind == "stc":
            payload["stc"] = dataclasses.asdict(self.stc)
        elif kind == "pid":
            payload["pid"] = dataclasses.asdict(self.pid)
        text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


SECTIONS = {
    "controller": ControllerConfig,
    "stc": StcConfig,
    "pid": PidConfig,
    "ranges": RangesConfig,
    "reference": ReferenceConfig,
    "plant": PlantConfig,
    "verify": VerifyConfig,
    "target": TargetConfig,
    "robust": RobustConfig,
    "tune": TuneConfig,
    "firmware": FirmwareConfig,
}
# Sections that are not one dataclass of fixed keys ([uncertainty] maps any [plant] key to a range).
TABLE_SECTIONS = ("uncertainty",)


# Gains and period must be stated: a silently defaulted gain is a surprise on a real rig.
REQUIRED_CONTROLLER_KEYS = ("beta1", "beta2", "beta3", "c1", "k1", "k2", "g0", "sample_time")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_real(name: str, x: float) -> float:
    """A real setting (or numeric argument) must be finite and 0 or of a magnitude in [REAL_MIN, REAL_MAX]."""
    if not math.isfinite(x):
        raise ConfigError(name, f"must be finite, got {x}")
    if abs(x) > REAL_MAX or 0.0 < abs(x) < REAL_MIN:
        raise ConfigError(name, f"{x:g} is out of range: a value is 0 or of magnitude {REAL_MIN:g} to {REAL_MAX:g} "
                                "(so every constant derived from it is finite in float32)")
    return x


def _as_float(name: str, v: Any) -> float:
    if not _is_number(v):
        raise ConfigError(name, f"expected a number, got {type(v).__name__} {shown(v)}")
    try:
        x = float(v)
    except OverflowError:   # an integer beyond float64
        raise ConfigError(name, f"{shown(v)} is out of range: a value is 0 or of magnitude {REAL_MIN:g} to "
                                f"{REAL_MAX:g}") from None
    return check_real(name, x)


def _as_int(name: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(name, f"expected an integer, got {type(v).__name__} {shown(v)}")
    if abs(v) > INT_MAX:
        raise ConfigError(name, f"{shown(v)} is out of range (at most {INT_MAX}, 64 bits)")
    return v


def _as_bool(name: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(name, f"expected true or false, got {type(v).__name__} {shown(v)}")
    return v


def _optional_int(cls: type, key: str) -> bool:
    """Whether field ``key`` of ``cls`` is ``int | None`` (an integer setting whose default is None)."""
    try:
        hint = typing.get_type_hints(cls).get(key)
    except (NameError, TypeError):
        return False
    return set(typing.get_args(hint)) == {int, type(None)}


def _as_str(name: str, v: Any) -> str:
    if not isinstance(v, str):
        raise ConfigError(name, f"expected a string, got {type(v).__name__} {shown(v)}")
    return v


def _as_range(name: str, v: Any) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise ConfigError(name, f"expected [min, max], got {shown(v)}")
    lo, hi = _as_float(name, v[0]), _as_float(name, v[1])
    if not lo < hi:
        raise ConfigError(name, f"min must be below max, got [{lo}, {hi}]")
    return (lo, hi)


def did_you_mean(word: str, known) -> str:
    """``; did you mean 'x'?`` for the known name closest to a misspelt ``word`` (empty if none is close)."""
    close = difflib.get_close_matches(word, list(known), n=1) if len(word) <= 100 else []
    return f"; did you mean {close[0]!r}?" if close else ""


def _convert(section: str, cls: type, table: Any) -> Any:
    if not isinstance(table, dict):
        raise ConfigError(section, f"expected a table [{section}], got {type(table).__name__}")
    known = {f.name: f for f in fields(cls)}
    for key in table:
        if key not in known:
            raise ConfigError(f"{section}.{key}", f"unknown key{did_you_mean(key, known)} (known: {', '.join(known)})")
    values: dict[str, Any] = {}
    for key, raw in table.items():
        name = f"{section}.{key}"
        default = known[key].default
        if isinstance(default, tuple):
            values[key] = _as_range(name, raw)
        elif isinstance(default, str):
            values[key] = _as_str(name, raw)
        elif isinstance(default, bool):
            values[key] = _as_bool(name, raw)
        elif (isinstance(default, int) and not isinstance(default, float)) or _optional_int(cls, key):
            values[key] = _as_int(name, raw)
        else:
            values[key] = _as_float(name, raw)
    return cls(**values)


def _positive(name: str, v: float) -> None:
    if not v > 0.0:
        raise ConfigError(name, f"must be positive, got {v}")


def _validate(cfg: Config) -> None:
    c = cfg.controller
    for key in ("beta1", "beta2", "beta3", "c1", "k1", "k2", "g0", "sample_time"):
        _positive(f"controller.{key}", getattr(c, key))
    if c.sample_time > SAMPLE_TIME_MAX:
        raise ConfigError("controller.sample_time", f"{c.sample_time} s is not a control period (expected <= 1 s)")
    if c.sample_time < SAMPLE_TIME_MIN:
        raise ConfigError("controller.sample_time", f"{c.sample_time:g} s is shorter than the fastest control period "
                                                    f"of {SAMPLE_TIME_MIN:g} s")
    # The observer's speed: w = max(beta1/3, sqrt(beta2/3), cbrt(beta3)) is the bandwidth of a triple
    # pole and bounds every pole within a factor of 6.  Beyond w T = OBSERVER_WT_MAX the discrete
    # observer is exp(-w T) ~ 0 to float64 and its matrices lose the structure the emitted form relies on.
    speeds = {"beta1": c.beta1 / 3.0, "beta2": math.sqrt(c.beta2 / 3.0), "beta3": c.beta3 ** (1.0 / 3.0)}
    fastest = max(speeds, key=lambda k: speeds[k])
    if speeds[fastest] * c.sample_time > OBSERVER_WT_MAX:
        raise ConfigError(f"controller.{fastest}", f"the observer is too fast for sample_time {c.sample_time:g} s: its "
                                                   f"bandwidth max(beta1/3, sqrt(beta2/3), cbrt(beta3)) = "
                                                   f"{speeds[fastest]:.4g} rad/s times sample_time is "
                                                   f"{speeds[fastest] * c.sample_time:.4g} > {OBSERVER_WT_MAX:g}")
    if not c.u_min < c.u_max:
        raise ConfigError("controller.u_min", f"must be below controller.u_max ({c.u_min} >= {c.u_max})")
    if c.discretization not in DISCRETIZATIONS:
        raise ConfigError("controller.discretization",
                          f"{shown(c.discretization)} is not one of {', '.join(DISCRETIZATIONS)}")
    if c.number_format not in NUMBER_FORMATS:
        raise ConfigError("controller.number_format",
                          f"{shown(c.number_format)} is not one of {', '.join(NUMBER_FORMATS)}")
    if not 0.0 <= c.stability_margin < 1.0:
        raise ConfigError("controller.stability_margin", f"must be in [0, 1), got {c.stability_margin}")
    validate_prefix("controller.prefix", c.prefix)

    for key in ("c1", "k1", "k2", "g0", "velocity_tau"):
        _positive(f"stc.{key}", getattr(cfg.stc, key))
    for key in ("kp", "derivative_tau"):
        _positive(f"pid.{key}", getattr(cfg.pid, key))
    for key in ("ki", "kd"):
        if getattr(cfg.pid, key) < 0.0:
            raise ConfigError(f"pid.{key}", f"must not be negative, got {getattr(cfg.pid, key)}")
    validate_prefix("stc.prefix", cfg.stc.prefix)
    validate_prefix("pid.prefix", cfg.pid.prefix)
    validate_prefixes(cfg)

    _positive("ranges.max_command_error", cfg.ranges.max_command_error)

    ref = cfg.reference
    _positive("reference.frequency", ref.frequency)
    f_lo, f_hi = 2.0 / DURATION_MAX, 0.5 / c.sample_time
    if not f_lo <= ref.frequency <= f_hi:
        raise ConfigError("reference.frequency", f"must be in [{f_lo:g}, {f_hi:g}] Hz (two periods within "
                                                 f"{DURATION_MAX:g} s, at most half the sample rate), "
                                                 f"got {ref.frequency:g}")
    if ref.amplitude < 0.0:
        raise ConfigError("reference.amplitude", f"must not be negative, got {ref.amplitude}")
    # the reference and its derivatives must lie in their declared ranges: the fixed-point step
    # limits each input to its range on entry, so a reference outside would be tracked clipped
    w = 2.0 * math.pi * ref.frequency
    reach = {"r": ("reference.amplitude", "m", ref.offset - ref.amplitude, ref.offset + ref.amplitude),
             "r_dot": ("reference.frequency", "m/s", -ref.amplitude * w, ref.amplitude * w),
             "r_ddot": ("reference.frequency", "m/s^2", -ref.amplitude * w * w, ref.amplitude * w * w)}
    for key, (name, unit, lo, hi) in reach.items():
        r_lo, r_hi = getattr(cfg.ranges, key)
        if lo < r_lo - 1e-12 or hi > r_hi + 1e-12:
            what = "the reference spans" if key == "r" else f"the reference's {key} spans"
            raise ConfigError(name, f"{what} [{lo:.6g}, {hi:.6g}] {unit}, outside ranges.{key} "
                                    f"[{r_lo:g}, {r_hi:g}]: change [reference] or widen ranges.{key}")

    p = cfg.plant
    for key in ("mass", "f1", "k0", "sensor_range", "gravity"):
        _positive(f"plant.{key}", getattr(p, key))
    for key in ("load", "k1", "b0i", "b1i", "b0d", "b1d", "valve_tau", "valve_rate", "delay", "sensor_noise"):
        if getattr(p, key) < 0.0:
            raise ConfigError(f"plant.{key}", f"must not be negative, got {getattr(p, key)}")
    if p.load > LOAD_MAX:
        raise ConfigError("plant.load", f"{p.load:g} kg is more than the {LOAD_MAX:g} kg a muscle rig can carry")
    if p.valve_tau > VALVE_TAU_MAX:
        raise ConfigError("plant.valve_tau", f"{p.valve_tau:g} s is longer than {VALVE_TAU_MAX:g} s: a valve's lag is "
                                             "milliseconds (a lag of seconds is no valve of a muscle loop)")
    if p.delay > PlantConfig.DELAY_MAX:
        raise ConfigError("plant.delay",
                          f"{p.delay} s exceeds the maximum transport delay of {PlantConfig.DELAY_MAX} s")
    if p.delay / c.sample_time > PlantConfig.DELAY_HISTORY - 2:
        raise ConfigError("plant.delay", f"{p.delay} s is {p.delay / c.sample_time:.6g} control periods; the plant "
                                         f"keeps at most {PlantConfig.DELAY_HISTORY - 2} "
                                         f"(delay <= {(PlantConfig.DELAY_HISTORY - 2) * c.sample_time:.6g} s)")
    if not p.p_min < p.p_max:
        raise ConfigError("plant.p_min", f"must be below plant.p_max ({p.p_min} >= {p.p_max})")
    if c.u_min < p.p_min:
        raise ConfigError("controller.u_min", f"{c.u_min} bar is below the valve's plant.p_min ({p.p_min} bar): "
                                              "the command limits must lie inside [plant.p_min, plant.p_max]")
    if c.u_max > p.p_max:
        raise ConfigError("controller.u_max", f"{c.u_max} bar is above the valve's plant.p_max ({p.p_max} bar): "
                                              "the command limits must lie inside [plant.p_min, plant.p_max]")
    y_lo, y_hi = cfg.ranges.y
    span = f"[{p.sensor_min:g}, {p.sensor_min + p.sensor_range:g}] m"
    if p.sensor_min > y_lo + 1e-12:   # 1e-12 m forgives decimal rounding of the sum
        raise ConfigError("plant.sensor_min", f"the sensor span {span} does not cover ranges.y "
                                              f"[{y_lo:g}, {y_hi:g}] m: needs plant.sensor_min <= {y_lo:g}")
    if p.sensor_min + p.sensor_range < y_hi - 1e-12:
        raise ConfigError("plant.sensor_range", f"the sensor span {span} does not cover ranges.y "
                                                f"[{y_lo:g}, {y_hi:g}] m: needs plant.sensor_range >= "
                                                f"{y_hi - p.sensor_min:g}")
    lo, hi = p.sensor_min, p.sensor_min + p.sensor_range
    if p.x0 is not None and not lo - 1e-12 <= p.x0 <= hi + 1e-12:
        raise ConfigError("plant.x0", f"{p.x0:g} m is outside the sensor span {span} (plant.sensor_min, "
                                      "plant.sensor_range): the muscle would start where the sensor cannot read it")
    if p.sensor_noise > SENSOR_NOISE_MAX * p.sensor_range:
        raise ConfigError("plant.sensor_noise", f"{p.sensor_noise:g} m is not well below the sensor span "
                                                f"{p.sensor_range:g} m: at most "
                                                f"{SENSOR_NOISE_MAX * p.sensor_range:g} m "
                                                f"({100 * SENSOR_NOISE_MAX:g} % of plant.sensor_range)")
    if abs(p.sensor_bias) > SENSOR_BIAS_MAX * p.sensor_range:
        raise ConfigError("plant.sensor_bias", f"{p.sensor_bias:g} m is not well below the sensor span "
                                               f"{p.sensor_range:g} m: |bias| at most "
                                               f"{SENSOR_BIAS_MAX * p.sensor_range:g} m "
                                               f"({100 * SENSOR_BIAS_MAX:g} % of plant.sensor_range)")
    if not 1 <= p.sensor_bits <= 32:
        raise ConfigError("plant.sensor_bits", f"must be in 1..32, got {p.sensor_bits}")
    if not 1 <= p.substeps <= 10000:
        raise ConfigError("plant.substeps", f"must be in 1..10000, got {p.substeps}")
    if p.seed < 0:
        raise ConfigError("plant.seed", f"must be in 0..{INT_MAX}, got {p.seed}")

    if cfg.target.name:
        if cfg.target.name not in TARGETS:
            raise ConfigError("target.name", f"{shown(cfg.target.name)} is not one of {', '.join(TARGETS)}")

    v = cfg.verify
    if not 100 <= v.vectors <= VECTORS_MAX:
        raise ConfigError("verify.vectors", f"must be in 100..{VECTORS_MAX}, got {v.vectors}")
    if v.seed < 0:
        raise ConfigError("verify.seed", f"must be in 0..{INT_MAX}, got {v.seed}")
    check_duration("verify.duration", v.duration, cfg)


CLOCK_MAX = 2 ** 32 - 1   # Hz, a clock of [firmware] fits the firmware's uint32_t


def _validate_firmware(cfg: Config) -> None:
    """[firmware] on its own and against the other sections; what depends on the target board
    (its clocks, the sample rate they take, the sensor's plausible band around the reference)
    is checked by ``codegen.firmware.board_values`` when a firmware is built."""
    fw, ref = cfg.firmware, cfg.reference
    if fw.sensor_counts_per_m is not None:
        _positive("firmware.sensor_counts_per_m", fw.sensor_counts_per_m)
    if not 0.0 <= fw.sensor_margin < 0.5:
        raise ConfigError("firmware.sensor_margin", f"must be in [0, 0.5) (a fraction of full scale), "
                                                    f"got {fw.sensor_margin:g}")
    if not 0.0 <= fw.sensor_plausible < 0.5:
        raise ConfigError("firmware.sensor_plausible", f"must be in [0, 0.5) (a fraction of the span), "
                                                       f"got {fw.sensor_plausible:g}")
    _positive("firmware.sensor_max_rate", fw.sensor_max_rate)
    if fw.stuck_time < 0.0:
        raise ConfigError("firmware.stuck_time", f"must not be negative (0: off), got {fw.stuck_time:g}")
    if fw.stroke_limit is not None and not fw.stroke_limit > ref.offset + abs(ref.amplitude):
        raise ConfigError("firmware.stroke_limit", f"{fw.stroke_limit:g} m is not above the reference's maximum "
                                                   f"{ref.offset + abs(ref.amplitude):g} m: the firmware would vent "
                                                   "while following it")
    if not 1 <= fw.valve_dac_bits <= 16:
        raise ConfigError("firmware.valve_dac_bits", f"must be in 1..16, got {fw.valve_dac_bits}")
    for key in ("valve_vref", "valve_amp_gain", "valve_bar_per_volt"):
        _positive(f"firmware.{key}", getattr(fw, key))
    if fw.valve_slew < 0.0:
        raise ConfigError("firmware.valve_slew", f"must not be negative (0: off), got {fw.valve_slew:g}")
    for key in ("core_clock_hz", "timer_clock_hz"):
        hz = getattr(fw, key)
        if hz is not None and not 1 <= hz <= CLOCK_MAX:
            raise ConfigError(f"firmware.{key}", f"must be in 1..{CLOCK_MAX} Hz, got {hz}")
    if fw.adc_channel is not None and not 0 <= fw.adc_channel <= 18:
        raise ConfigError("firmware.adc_channel", f"must be an ADC input 0..18, got {fw.adc_channel}")
    if fw.dac_channel is not None and fw.dac_channel not in (1, 2):
        raise ConfigError("firmware.dac_channel", f"must be DAC output 1 or 2, got {fw.dac_channel}")
    if not 0.0 < fw.cycle_budget <= 1.0:
        raise ConfigError("firmware.cycle_budget", f"must be in (0, 1] (a fraction of the period), "
                                                   f"got {fw.cycle_budget:g}")
    if not 1 <= fw.renorm_interval <= 65535:
        raise ConfigError("firmware.renorm_interval", f"must be in 1..65535 samples, got {fw.renorm_interval}")


def check_duration(name: str, duration: float, cfg: Config) -> float:
    """A closed-loop run length: finite, at least one control period, at most DURATION_MAX and
    RUN_STEPS_MAX periods.  ``name`` is the setting or the argument (``--duration``) it came from."""
    T = cfg.controller.sample_time
    if not (math.isfinite(duration) and T <= duration <= DURATION_MAX):
        raise ConfigError(name, f"must be in [{T:g}, {DURATION_MAX:g}] s (at least one control period, "
                                f"controller.sample_time), got {duration:g}")
    if duration / T > RUN_STEPS_MAX:
        raise ConfigError(name, f"{duration:g} s is {duration / T:.0f} control periods, more than {RUN_STEPS_MAX} "
                                f"(at T = {T:g} s: at most {RUN_STEPS_MAX * T:g} s)")
    return duration


def validate_prefixes(cfg: Config) -> None:
    """The three prefixes go into one folder (``--controller all``) and one build: no two may give
    the same file, include guard (upper case) or cmocka test file (``<prefix>_test.c``)."""
    named = (("controller.prefix", cfg.controller.prefix), ("stc.prefix", cfg.stc.prefix),
             ("pid.prefix", cfg.pid.prefix))
    for i, (name, prefix) in enumerate(named):
        for other, earlier in named[:i]:
            if prefix == earlier:
                raise ConfigError(name, f"{prefix!r} is also {other}: each controller needs its own prefix "
                                        "(their files share one folder)")
            if prefix.upper() == earlier.upper():
                raise ConfigError(name, f"{prefix!r} and {other} {earlier!r} differ only in case: their include "
                                        f"guards {prefix.upper()}_H collide (and their files, on a "
                                        "case-insensitive file system)")
            for a, b in ((prefix, earlier), (earlier, prefix)):
                if a.upper() == f"{b.upper()}_TEST":
                    raise ConfigError(name, f"{a!r} is {b!r} + '_test': the name of the cmocka test file "
                                            f"{b}_test.c (--tests) of the other controller")


_IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")

# Names the C library reserves, as regular expressions matched at the start of each name a prefix gives
# (``prefix_names``): the prefix as written followed by "_" and a lowercase word (functions, types; the
# state type ends in "_t"), and the prefix in upper case followed by "_" and an uppercase word (macros,
# the include guard).  C11 7.1.3 and 7.31 (future library directions) and POSIX.1-2017 2.2.2 (the name
# space); the rule is named in the message.  (C11 7.31.3's E + digit or uppercase letter is applied to
# the prefix as written, not to its macros: every prefix starting with "e", esostc's own among them,
# would fall under it in upper case.)
_C11 = "C11 7.31 (future library directions)"
_POSIX = "POSIX.1 2.2.2 (reserved name space)"
_RESERVED_RULES: tuple[tuple[str, str, str], ...] = (
    # (which names: "id" as written | "macro" upper case | "both", pattern, the rule)
    ("id", r"(is|to)[a-z]", f"{_C11}, <ctype.h> and <wctype.h>: is or to + a lowercase letter"),
    ("id", r"(str|mem|wcs)[a-z]",
     f"{_C11}, <stdlib.h>, <string.h> and <wchar.h>: str, mem or wcs + a lowercase letter"),
    ("id", r"E[0-9A-Z]", f"{_C11}, <errno.h>: E + a digit or an uppercase letter"),
    ("id", r"u?int[A-Za-z0-9_]*_t\Z", f"{_C11}, <stdint.h>: int or uint ... _t (type names)"),
    ("macro", r"U?INT[A-Z0-9_]*_(MAX|MIN|C)\Z", f"{_C11}, <stdint.h>: INT or UINT ... _MAX, _MIN or _C (macros)"),
    ("macro", r"SIG_?[A-Z]", f"{_C11}, <signal.h>: SIG or SIG_ + an uppercase letter (macros)"),
    ("macro", r"LC_[A-Z]", f"{_C11}, <locale.h>: LC_ + an uppercase letter (macros)"),
    ("macro", r"(PRI|SCN)[a-zX]", f"{_C11}, <inttypes.h>: PRI or SCN + a lowercase letter or X (macros)"),
    ("macro", r"FE_[A-Z]", f"{_C11}, <fenv.h>: FE_ + an uppercase letter (macros)"),
    ("macro", r"FP_[A-Z]", "C11 7.12, <math.h>: FP_ + an uppercase letter (macros)"),
    ("macro", r"TIME_[A-Z]", "C23 7.33, <time.h>: TIME_ + an uppercase letter (macros)"),
    ("id", r"(atomic|memory_order)_[a-z]", f"{_C11}, <stdatomic.h>: atomic_ or memory_order_ + a lowercase letter"),
    ("macro", r"ATOMIC_[A-Z]", f"{_C11}, <stdatomic.h>: ATOMIC_ + an uppercase letter (macros)"),
    ("id", r"(cnd|mtx|thrd|tss)_[a-z]", f"{_C11}, <threads.h>: cnd_, mtx_, thrd_ or tss_ + a lowercase letter"),
    ("both", r"(pthread|PTHREAD)_", f"{_POSIX}, <pthread.h>: pthread_, PTHREAD_"),
    ("both", r"(sem|SEM)_", f"{_POSIX}, <semaphore.h>: sem_, SEM_"),
    ("both", r"(sched|SCHED)_", f"{_POSIX}, <sched.h>: sched_, SCHED_"),
    ("both", r"(mq|MQ)_", f"{_POSIX}, <mqueue.h>: mq_, MQ_"),
    ("both", r"(aio|lio|AIO|LIO)_", f"{_POSIX}, <aio.h>: aio_, lio_, AIO_, LIO_"),
    ("both", r"(posix|POSIX)_", f"{_POSIX}: posix_, POSIX_ (reserved for POSIX itself)"),
    ("id", r"(sa|si|sigev|sival|sv|ss|uc)_", f"{_POSIX}, <signal.h>: sa_, si_, sigev_, sival_, sv_, ss_, uc_"),
    ("macro", r"(SA|SI|SIGEV|SS|BUS|CLD|FPE|ILL|POLL|SEGV|TRAP)_",
     f"{_POSIX}, <signal.h>: SA_, SI_, SIGEV_, SS_, BUS_, CLD_, FPE_, ILL_, POLL_, SEGV_, TRAP_ (macros)"),
    ("both", r"(clock|timer|tm|it|tv|CLOCK|TIMER)_",
     f"{_POSIX}, <time.h>: clock_, timer_, tm_, it_, tv_, CLOCK_, TIMER_"),
    ("both", r"(st|S|ST)_", f"{_POSIX}, <sys/stat.h> and <sys/statvfs.h>: st_, S_, ST_"),
    ("both", r"(fd|fds|FD)_", f"{_POSIX}, <sys/select.h>: fd_, fds_, FD_"),
    ("both", r"(l|F|O)_", f"{_POSIX}, <fcntl.h>: l_, F_, O_"),
    ("id", r"d_", f"{_POSIX}, <dirent.h>: d_"),
    ("both", r"(shm|MAP|MCL|MS|PROT)_", f"{_POSIX}, <sys/mman.h>: shm_, MAP_, MCL_, MS_, PROT_"),
    ("both", r"(re|rm|REG)_", f"{_POSIX}, <regex.h>: re_, rm_, REG_"),
    ("both", r"(in|inet|ip|sin|IN|INADDR|IP|IPPROTO)_",
     f"{_POSIX}, <netinet/in.h> and <arpa/inet.h>: in_, inet_, ip_, sin_, IN_, INADDR_, IP_, IPPROTO_"),
    ("both", r"(msg|cmsg|AF|PF|SO|MSG|SCM|SHUT)_", f"{_POSIX}, <sys/socket.h>: msg_, cmsg_, AF_, PF_, SO_, MSG_, "
                                                 "SCM_, SHUT_"),
    ("both", r"(ipc|IPC)_", f"{_POSIX}, <sys/ipc.h>: ipc_, IPC_"),
    ("both", r"(rlim|ru|PRIO|RLIMIT|RUSAGE)_", f"{_POSIX}, <sys/resource.h>: rlim_, ru_, PRIO_, RLIMIT_, RUSAGE_"),
)
_RESERVED = tuple((where, re.compile(pattern), rule) for where, pattern, rule in _RESERVED_RULES)


def prefix_names(prefix: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(functions and types, macros) of the kinds the generated files declare for ``prefix``."""
    upper = prefix.upper()
    return ((f"{prefix}_init", f"{prefix}_step", f"{prefix}_state_t", f"{prefix}_state_is_finite"),
            (f"{upper}_H", f"{upper}_U_MIN", f"{upper}_U_MAX", f"{upper}_SAMPLE_TIME_S"))


@functools.lru_cache(maxsize=256)   # every sampled plant of [uncertainty] validates the same three prefixes
def reserved_by(prefix: str) -> tuple[str, str] | None:
    """(a generated name, the rule that reserves it), or None when no name ``prefix`` gives is reserved."""
    if prefix.endswith("_t"):
        return prefix, f"{_POSIX}: names ending in _t (any header)"
    ids, macros = prefix_names(prefix)
    for where, pattern, rule in _RESERVED:
        for name in (ids if where == "id" else macros if where == "macro" else ids + macros):
            if pattern.match(name):
                return name, rule
    return None


def validate_prefix(name: str, prefix: str) -> None:
    """A prefix must be a plain C identifier that cannot collide with keywords or reserved names."""
    if not _IDENT.match(prefix):
        raise ConfigError(name, f"{shown(prefix)} is not a C identifier (letters, digits, '_', starting with a letter)")
    if prefix in C_KEYWORDS:
        raise ConfigError(name, f"{prefix!r} is a C keyword")
    if prefix in CPP_KEYWORDS:
        raise ConfigError(name, f"{prefix!r} is a C++ keyword (the generated header is also included from C++)")
    if len(prefix) > PREFIX_MAX_LEN:
        raise ConfigError(name, f"{shown(prefix)} is longer than {PREFIX_MAX_LEN} characters")
    if prefix.endswith("_"):
        raise ConfigError(name, f"{prefix!r} must not end with '_' (one is added)")
    if prefix.lower() in C_STD_HEADERS:
        raise ConfigError(name, f"{prefix!r} would name {prefix}.h after the standard header <{prefix.lower()}.h> "
                                "and shadow it")
    if prefix.lower() in PROJECT_FILE_NAMES:
        raise ConfigError(name, f"{prefix!r} would name {prefix}.h and {prefix}.c after a source of the firmware "
                                "or the host simulation built beside them")
    reserved = reserved_by(prefix)
    if reserved is not None:
        ident, rule = reserved
        what = "is a name" if ident == prefix else f"gives {ident}, a name"
        raise ConfigError(name, f"{prefix!r} {what} the C library reserves: {rule}")


ROBUST_SAMPLES_MAX = 10_000_000
ROBUST_DURATION_MAX = 3600.0       # s
ROBUST_SETTLED_STEPS_MIN = 10      # sample periods after the first reference period


def plant_key_kinds() -> dict[str, str]:
    """Each [plant] key with its kind: "real" (sampleable), "integer" or "other"."""
    try:
        hints = typing.get_type_hints(PlantConfig)
    except (NameError, TypeError):  # an annotation that does not evaluate: fall back to the defaults
        hints = {}
    kinds = {}
    for f in fields(PlantConfig):
        hint = hints.get(f.name, type(f.default))
        args = set(typing.get_args(hint)) if isinstance(hint, types.UnionType) or \
            typing.get_origin(hint) is typing.Union else {hint}
        if hint is bool or bool in args:
            kinds[f.name] = "other"
        elif float in args and args <= {float, int, type(None)}:
            kinds[f.name] = "real"
        elif int in args and args <= {int, type(None)}:
            kinds[f.name] = "integer"
        else:
            kinds[f.name] = "other"
    return kinds


def _parse_uncertainty(table: Any) -> UncertaintyConfig:
    if not isinstance(table, dict):
        raise ConfigError("uncertainty", f"expected a table [uncertainty], got {type(table).__name__}")
    kinds = plant_key_kinds()
    real = ", ".join(k for k, v in kinds.items() if v == "real")
    ranges = []
    for key, raw in table.items():
        name = f"uncertainty.{key}"
        if key not in kinds:
            raise ConfigError(name, f"not a [plant] key (sampleable: {real})")
        if kinds[key] == "integer":
            raise ConfigError(name, f"plant.{key} is an integer setting and cannot be sampled (sampleable: {real})")
        if kinds[key] != "real":
            raise ConfigError(name, f"plant.{key} is not numeric and cannot be sampled (sampleable: {real})")
        if not isinstance(raw, list) or len(raw) != 2:
            raise ConfigError(name, f"expected [low, high], got {raw!r}")
        lo, hi = _as_float(name, raw[0]), _as_float(name, raw[1])
        if lo > hi:
            raise ConfigError(name, f"low must not exceed high, got [{lo}, {hi}]")
        ranges.append((key, lo, hi))
    return UncertaintyConfig(tuple(ranges))


def robust_duration(cfg: Config) -> float:
    """Run length of the robust study: [robust] duration, else [verify] duration."""
    return cfg.robust.duration if cfg.robust.duration is not None else cfg.verify.duration


def check_robust_duration(cfg: Config) -> float:
    """The study's run length, refused unless it covers a reference period and some settled steps."""
    dur, period, T = robust_duration(cfg), 1.0 / cfg.reference.frequency, cfg.controller.sample_time
    shortest = period + ROBUST_SETTLED_STEPS_MIN * T
    if not shortest <= dur <= ROBUST_DURATION_MAX:
        origin = "" if cfg.robust.duration is not None else " (the default, verify.duration)"
        raise ConfigError("robust.duration", f"must be in [{shortest:g}, {ROBUST_DURATION_MAX:g}] s (one reference "
                                             f"period and {ROBUST_SETTLED_STEPS_MIN} sample periods to settle on), "
                                             f"got {dur:g}{origin}")
    return dur


def _validate_robust(cfg: Config) -> None:
    """[robust] and [uncertainty]; runs after _validate (it re-validates sampled plants with it)."""
    r = cfg.robust
    if not 1 <= r.samples <= ROBUST_SAMPLES_MAX:
        raise ConfigError("robust.samples", f"must be in 1..{ROBUST_SAMPLES_MAX}, got {r.samples}")
    if r.seed < 0:
        raise ConfigError("robust.seed", f"must not be negative, got {r.seed}")
    if r.duration is not None:   # the default ([verify] duration) is checked when a study starts
        check_robust_duration(cfg)
    _positive("robust.error_a_max", r.error_a_max)
    _positive("robust.error_b_max", r.error_b_max)

    # Every sampled plant must be a valid [plant]: each bound on its own, then each pair of bounds
    # of two keys (the plant's rules involve at most two keys, e.g. p_min < p_max, and are monotone,
    # so the corners of the box decide).
    base = dataclasses.replace(cfg, robust=RobustConfig(), uncertainty=UncertaintyConfig())

    def check(values: dict, blame: str, also: str = "") -> None:
        try:
            _validate(dataclasses.replace(base, plant=dataclasses.replace(cfg.plant, **values)))
        except ConfigError as exc:
            where = "" if exc.field == f"plant.{blame}" else f" ({exc.field})"
            raise ConfigError(f"uncertainty.{blame}", f"{values[blame]:g}{also} is not a valid plant.{blame}"
                                                      f"{where}: {exc.reason}") from None

    ranges = cfg.uncertainty.ranges
    for key, lo, hi in ranges:
        for v in (lo, hi):
            check({key: v}, key)
    for i, (ka, loa, hia) in enumerate(ranges):
        for kb, lob, hib in ranges[i + 1:]:
            for va in (loa, hia):
                for vb in (lob, hib):
                    check({ka: va, kb: vb}, kb, f" with uncertainty.{ka} at {va:g}")


TUNE_BUDGET_MAX = 1_000_000
TUNE_SAMPLES_MAX = 100_000


def _validate_tune(cfg: Config) -> None:
    t = cfg.tune
    if t.max_command_rate is not None:
        _positive("tune.max_command_rate", t.max_command_rate)
    if not 1 <= t.budget <= TUNE_BUDGET_MAX:
        raise ConfigError("tune.budget", f"must be in 1..{TUNE_BUDGET_MAX}, got {t.budget}")
    if not 1 <= t.samples <= TUNE_SAMPLES_MAX:
        raise ConfigError("tune.samples", f"must be in 1..{TUNE_SAMPLES_MAX}, got {t.samples}")
    if t.seed < 0:
        raise ConfigError("tune.seed", f"must not be negative, got {t.seed}")


def _table_value(v: Any) -> Any:
    """A value of a dataclass field as a config file would hold it (tuples as lists, numpy scalars as numbers)."""
    if isinstance(v, (tuple, list)):
        return [_table_value(x) for x in v]
    if isinstance(v, numbers.Integral) and not isinstance(v, (bool, int)) and type(v).__module__ == "numpy":
        return int(v)
    if isinstance(v, numbers.Real) and not isinstance(v, (bool, int, float)) and type(v).__module__ == "numpy":
        return float(v)
    return v


def config_table(cfg: Config) -> dict[str, Any]:
    """``cfg`` as the parsed TOML document it would be read from (keys at None left out)."""
    if not isinstance(cfg, Config):
        raise ConfigError("cfg", f"expected an esostc Config (esostc.load_config), got {type(cfg).__name__}")
    table: dict[str, Any] = {}
    for name, cls in SECTIONS.items():
        section = getattr(cfg, name)
        if not isinstance(section, cls):
            raise ConfigError(name, f"expected a {cls.__name__}, got {type(section).__name__}")
        table[name] = {f.name: _table_value(getattr(section, f.name)) for f in fields(cls)
                       if not (getattr(section, f.name) is None and f.default is None)}   # None: not set
    unc = cfg.uncertainty
    ranges = unc.ranges if isinstance(unc, UncertaintyConfig) else None
    if not isinstance(ranges, tuple) or not all(isinstance(r, tuple) and len(r) == 3 and isinstance(r[0], str)
                                                for r in ranges):
        raise ConfigError("uncertainty", "expected an UncertaintyConfig of (plant key, low, high) ranges")
    table["uncertainty"] = {key: _table_value([lo, hi]) for key, lo, hi in ranges}
    return table


# Configs parse_config accepted, by repr (which tells 1 from 1.0 and True, unlike ==): check_config of one of
# them (each command's config, handed on to the API) costs a lookup, not a second validation (~50 ms)
_VALIDATED: dict[str, Config] = {}
_VALIDATED_MAX = 64


def check_config(cfg: Config) -> Config:
    """``cfg`` validated by the rules of a config file (a Config built or changed in code gets no less):
    the equal Config, or a ``ConfigError`` naming the field."""
    try:
        known = _VALIDATED.get(repr(cfg))
    except Exception:   # noqa: BLE001 -- a field whose repr fails: validated below, which names it
        known = None
    if known is not None:
        return known
    table = config_table(cfg)
    return parse_config(table, source=cfg.source if isinstance(cfg.source, str) else "")


def parse_config(data: dict, source: str = "") -> Config:
    """Build and validate a Config from a parsed TOML document."""
    for key in data:
        if key not in SECTIONS and key not in TABLE_SECTIONS:
            raise ConfigError(key, f"unknown section{did_you_mean(key, [*SECTIONS, *TABLE_SECTIONS])} "
                                   f"(known: {', '.join([*SECTIONS, *TABLE_SECTIONS])})")
    if "controller" not in data:
        raise ConfigError("controller", "missing section [controller] (gains and sample_time are required)")
    if isinstance(data["controller"], dict):
        table = data["controller"]
        for key in REQUIRED_CONTROLLER_KEYS:
            if key not in table:
                unknown = [k for k in table if k not in ControllerConfig.__dataclass_fields__ and len(k) <= 100]
                near = difflib.get_close_matches(key, unknown, n=1)
                hint = f"; the unknown key {near[0]!r} looks like a misspelling of it" if near else ""
                raise ConfigError(f"controller.{key}", f"missing (required: no default gain is assumed){hint}")
    parts = {name: _convert(name, cls, data.get(name, {})) for name, cls in SECTIONS.items()}
    cfg = Config(**parts, uncertainty=_parse_uncertainty(data.get("uncertainty", {})), source=source)
    _validate(cfg)
    _validate_firmware(cfg)
    _validate_robust(cfg)
    _validate_tune(cfg)
    if len(_VALIDATED) >= _VALIDATED_MAX:
        _VALIDATED.pop(next(iter(_VALIDATED)))
    _VALIDATED[repr(cfg)] = cfg
    return cfg


CONFIG_MAX_BYTES = 1 << 20   # a config file is at most 1 MiB (the shipped ones are about 5 kB)


def _read_config_file(p: Path) -> bytes:
    """The bytes of config file ``p``: a regular file (not a FIFO, a device such as /dev/zero, a
    directory) of at most ``CONFIG_MAX_BYTES``, checked before it is opened and again on the open file."""
    def refuse(reason: str) -> ConfigError:
        return ConfigError("--config", f"{p}: {reason}")

    def kind(mode: int) -> str:
        return ("is a directory" if stat.S_ISDIR(mode) else "is a FIFO (named pipe)" if stat.S_ISFIFO(mode)
                else "is a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "is a socket"
                if stat.S_ISSOCK(mode) else "is not a regular file") + "; give a TOML file"

    def too_big(size: int) -> ConfigError:
        return refuse(f"{size} bytes is larger than the {CONFIG_MAX_BYTES // (1 << 20)} MiB a config may have")

    try:
        st = os.stat(p)
        if not stat.S_ISREG(st.st_mode):
            raise refuse(kind(st.st_mode))
        if st.st_size > CONFIG_MAX_BYTES:
            raise too_big(st.st_size)
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
        with os.fdopen(fd, "rb") as fh:
            st = os.fstat(fh.fileno())          # the file opened, not one swapped in after the check
            if not stat.S_ISREG(st.st_mode):
                raise refuse(kind(st.st_mode))
            raw = fh.read(CONFIG_MAX_BYTES + 1)
            output.reading(fh.fileno())         # an output folder holding it keeps it (even with --force)
    except FileNotFoundError:
        raise refuse("no such file") from None
    except OSError as exc:
        raise refuse(str(exc.strerror or exc)) from None
    if len(raw) > CONFIG_MAX_BYTES:
        raise too_big(len(raw))
    return raw


def read_config_text(path: str | Path) -> str:
    """The text of config file ``path``, read as ``load_config`` reads it (a regular file of at most
    ``CONFIG_MAX_BYTES``, UTF-8)."""
    p = Path(path)
    try:
        return _read_config_file(p).decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError("--config", f"{p}: not UTF-8 text") from None


def load_config(path: str | Path) -> Config:
    """Read, parse and validate a TOML config file."""
    p = Path(path)
    text = read_config_text(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("--config", f"{p}: TOML syntax error: {exc}") from None
    except RecursionError:   # tomllib parses nested arrays and inline tables recursively
        raise ConfigError("--config", f"{p}: TOML nesting too deep (arrays or inline tables)") from None
    except ValueError as exc:   # e.g. an integer of more than sys.get_int_max_str_digits() digits
        raise ConfigError("--config", f"{p}: TOML value out of range: {exc}") from None
    return parse_config(data, source=str(p))


def default_duration(cfg: Config) -> float:
    """Default closed-loop run: two periods of the reference, at least ``MIN_DURATION`` seconds."""
    return max(MIN_DURATION, 2.0 / cfg.reference.frequency)
