"""The config's schema: one frozen dataclass per section, every key with its metadata.

Each key is declared once, with ``setting(default, unit, doc, ...)``: its unit, a one-line doc,
whether it is required, and the bounds its value must meet (``Spec``). ``codegen.config.validate``
checks the bounds from this metadata and ``scripts/config_reference.py`` writes docs/config.md
from it; the rules that tie several keys together are hand-written in ``validate``.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ..targets import TARGETS
from .prefix import PREFIX_MAX_LEN
from .trajectory import Trajectory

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
OBSERVER_WT_MAX = 10.0       # observer bandwidth times sample_time (see validate)
VECTORS_MAX = 10_000_000     # open-loop verification vectors
# Physical plausibility of [plant] (values no pneumatic muscle rig has are refused, with the reason):
LOAD_MAX = 1000.0            # kg, extra load (also simulate --load): ~6x what 6 bar can lift with the paper's f1
VALVE_TAU_MAX = 1.0          # s, valve lag: a proportional valve's is milliseconds (the transport delay: DELAY_MAX)
SENSOR_NOISE_MAX = 0.01      # sensor noise (standard deviation) at most this fraction of plant.sensor_range
SENSOR_BIAS_MAX = 0.1        # |sensor offset| at most this fraction of plant.sensor_range
ROBUST_SAMPLES_MAX = 10_000_000
ROBUST_DURATION_MAX = 3600.0       # s
ROBUST_SETTLED_STEPS_MIN = 10      # sample periods after the first reference period
TUNE_BUDGET_MAX = 1_000_000
TUNE_SAMPLES_MAX = 100_000
CLOCK_MAX = 2 ** 32 - 1   # Hz, a clock of [firmware] fits the firmware's uint32_t
# The plant keeps the last DELAY_HISTORY commands (host_sim/loop/csrc/pma_plant.h, pma_plant_t.u_hist),
# so delay / sample_time <= DELAY_HISTORY - 2.
DELAY_MAX = 1.0           # s, longest transport delay
DELAY_HISTORY = 4096      # commands
STROKE_MARGIN = 0.005     # m, the default stroke limit's margin above the reference

SPEC = "esostc"   # the metadata key of a field's Spec


@dataclass(frozen=True)
class Spec:
    """What a key means and which values it takes.

    ``sign``: "positive" (> 0) or "nonneg" (>= 0), checked first. ``lo``/``hi`` (open or closed)
    bound the value: one message for the interval (``must be {what} [lo, hi), got v``, with the
    unit for an integer count and ``note`` in parentheses), or ``too_low``/``too_high``, templates
    of their own ({v}, {lo}, {hi}, {unit}). ``choices``: the values a string (or integer) takes;
    ``empty_ok``: the empty string is allowed too. ``fmt``: how a message formats the value."""

    unit: str = ""
    doc: str = ""
    required: bool = False
    sign: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = ()
    empty_ok: bool = False
    what: str = "in"
    note: str = ""
    fmt: str = ""
    too_low: str = ""
    too_high: str = ""


def setting(default: Any, unit: str = "", doc: str = "", **rules: Any) -> Any:
    """A dataclass field of a config section: its default and its ``Spec``."""
    return field(default=default, metadata={SPEC: Spec(unit=unit, doc=doc, **rules)})


def spec_of(f: dataclasses.Field) -> Spec:
    """The Spec of a section's field (an empty one for a field declared without ``setting``)."""
    return f.metadata.get(SPEC, Spec())


_GAIN = {"required": True, "sign": "positive"}


@dataclass(frozen=True)
class ControllerConfig:
    """The ESO-STC controller (paper eq. 6-8, 19, 23) and how it is discretised."""

    beta1: float = setting(113.4, "1/s", "observer gain", **_GAIN)
    beta2: float = setting(1.4e5, "1/s^2", "observer gain", **_GAIN)
    beta3: float = setting(1.0e6, "1/s^3", "observer gain", **_GAIN)
    c1: float = setting(173.9, "1/s", "sliding-surface slope", **_GAIN)
    k1: float = setting(7.97, "(m/s^2)/sqrt(m/s)", "super-twisting proportional gain", **_GAIN)
    k2: float = setting(193.6, "m/s^3", "super-twisting integral gain", **_GAIN)
    g0: float = setting(100.4, "(m/s^2)/bar", "nominal input gain", **_GAIN)
    sample_time: float = setting(
        0.001, "s", "control period", **_GAIN, lo=SAMPLE_TIME_MIN, hi=SAMPLE_TIME_MAX,
        too_low="{v:g} s is shorter than the fastest control period of {lo:g} s",
        too_high="{v} s is not a control period (expected <= {hi:g} s)")
    u_min: float = setting(0.0, "bar", "command lower limit (below u_max, within [plant.p_min, plant.p_max])")
    u_max: float = setting(6.0, "bar", "command upper limit (within [plant.p_min, plant.p_max])")
    discretization: str = setting("zoh", "", "the observer's discretisation; the STC integral is Euler",
                                  choices=DISCRETIZATIONS)
    stability_margin: float = setting(1e-3, "", "required: spectral radius of the discrete observer <= 1 - margin",
                                      lo=0.0, hi=1.0, hi_open=True)
    prefix: str = setting("esostc", "", "C identifier prefix of every emitted symbol (at most "
                            f"{PREFIX_MAX_LEN} characters)")
    number_format: str = setting("auto", "", "auto: the target's default (float32 without a target)",
                                 choices=NUMBER_FORMATS)


@dataclass(frozen=True)
class TargetConfig:
    """The MCU the code is for (see codegen/targets.py); empty: portable C, host only."""

    name: str = setting("", "", "target profile (empty: portable C, host only)", choices=tuple(TARGETS),
                        empty_ok=True)


@dataclass(frozen=True)
class StcConfig:
    """Baseline: the STC of eq. (19), (23) without observer (velocity by filtered difference).

    Shares sample_time and limits with [controller]; the gains default to the paper's."""

    c1: float = setting(173.9, "1/s", "sliding-surface slope", sign="positive")
    k1: float = setting(7.97, "(m/s^2)/sqrt(m/s)", "super-twisting proportional gain", sign="positive")
    k2: float = setting(193.6, "m/s^3", "super-twisting integral gain", sign="positive")
    g0: float = setting(100.4, "(m/s^2)/bar", "nominal input gain", sign="positive")
    velocity_tau: float = setting(0.002, "s", "low-pass of the position difference", sign="positive")
    prefix: str = setting("esostc_stc", "", "C identifier prefix (differs from the other controllers')")


@dataclass(frozen=True)
class PidConfig:
    """Baseline PID with a filtered derivative on the measurement and conditional integration.

    Shares sample_time and limits with [controller].  Defaults tuned on the nominal plant
    (docs/studies.md, Baselines)."""

    kp: float = setting(200.0, "bar/m", "proportional gain", sign="positive")
    ki: float = setting(4000.0, "bar/(m s)", "integral gain", sign="nonneg")
    kd: float = setting(2.0, "bar s/m", "derivative gain", sign="nonneg")
    derivative_tau: float = setting(0.005, "s", "low-pass of the position difference", sign="positive")
    prefix: str = setting("esostc_pid", "", "C identifier prefix (differs from the other controllers')")


@dataclass(frozen=True)
class RangesConfig:
    """Declared operating ranges of the controller inputs (used for verification vectors)."""

    y: tuple[float, float] = setting((-0.05, 0.2), "m", "measured position [min, max]")
    r: tuple[float, float] = setting((0.0, 0.2), "m", "reference position [min, max] (holds the reference)")
    r_dot: tuple[float, float] = setting((-0.5, 0.5), "m/s", "reference velocity [min, max] (holds the reference's)")
    r_ddot: tuple[float, float] = setting((-10.0, 10.0), "m/s^2",
                                          "reference acceleration [min, max] (holds the reference's)")
    max_command_error: float = setting(1e-3, "bar", "fixed point is refused above this per-step bound",
                                       sign="positive")


@dataclass(frozen=True)
class ReferenceConfig:
    """The paper's reference, eq. (34): x1d = amplitude sin(2 pi frequency t) + offset."""

    amplitude: float = setting(0.015, "m", "amplitude of the sine", sign="nonneg")
    offset: float = setting(0.015, "m", "offset of the sine")
    frequency: float = setting(0.25, "Hz", f"frequency of the sine (two periods within {DURATION_MAX:g} s, at "
                                           "most half the sample rate)", sign="positive")


@dataclass(frozen=True)
class PlantConfig:
    """Three-element PMA model (paper eq. 1-2) with valve and sensor; the paper's nominal values."""

    mass: float = setting(2.9, "kg", "moving mass without load", sign="positive")
    load: float = setting(0.0, "kg", "extra load mass", sign="nonneg", hi=LOAD_MAX,
                          too_high="{v:g} {unit} is more than the {hi:g} {unit} a muscle rig can carry")
    f0: float = setting(-165.0, "N", "force offset")
    f1: float = setting(292.0, "N/bar", "force per pressure", sign="positive")
    k0: float = setting(4600.0, "N/m", "stiffness", sign="positive")
    k1: float = setting(4600.0, "N/(m bar)", "stiffness per pressure", sign="nonneg")
    b0i: float = setting(2900.0, "N s/m", "damping while inflating (velocity >= 0)", sign="nonneg")
    b1i: float = setting(0.0, "N s/(m bar)", "damping per pressure while inflating", sign="nonneg")
    b0d: float = setting(1570.0, "N s/m", "damping while deflating", sign="nonneg")
    b1d: float = setting(0.0, "N s/(m bar)", "damping per pressure while deflating", sign="nonneg")
    gravity: float = setting(9.81, "m/s^2", "gravitational acceleration", sign="positive")
    friction: float = setting(0.0, "N", "Coulomb friction of the muscle and its guide, smoothed (0: none)",
                              sign="nonneg")
    friction_velocity: float = setting(0.001, "m/s", "velocity over which the friction is smoothed: "
                                                     "friction tanh(x' / friction_velocity)", sign="positive")
    valve_gain: float = setting(1.0, "", "pressure the valve delivers per pressure commanded (a supply "
                                         "pressure off its nominal)", sign="positive", hi=10.0)
    valve_tau: float = setting(0.0, "s", "valve first-order lag (0: ideal valve)", sign="nonneg", hi=VALVE_TAU_MAX,
                               too_high="{v:g} {unit} is longer than {hi:g} {unit}: a valve's lag is milliseconds "
                                        "(a lag of seconds is no valve of a muscle loop)")
    valve_rate: float = setting(0.0, "bar/s", "valve slew limit |P'| <= valve_rate (0: no limit); while filling",
                                sign="nonneg")
    valve_rate_exhaust: float | None = setting(None, "bar/s", "the slew limit while exhausting (unset: valve_rate; "
                                                              "0: no limit)", sign="nonneg")
    valve_backlash: float = setting(0.0, "bar", "the valve's hysteresis band: its target moves only once the "
                                                "command leaves it (0: none)", sign="nonneg")
    delay: float = setting(0.0, "s", f"transport delay command -> valve (at most {DELAY_HISTORY - 2} control periods)",
                           sign="nonneg", hi=DELAY_MAX,
                           too_high="{v} {unit} exceeds the maximum transport delay of {hi} {unit}")
    p_min: float = setting(0.0, "bar", "valve pressure clamp, low (below p_max)")
    p_max: float = setting(6.0, "bar", "valve pressure clamp, high")
    sensor_min: float = setting(-0.05, "m", "position at ADC count 0 (at most ranges.y's low end)")
    sensor_range: float = setting(0.25, "m", "span over the full ADC scale: [sensor_min, sensor_min + range] "
                                             "covers ranges.y", sign="positive")
    sensor_bits: int = setting(16, "", "ADC resolution, bits", lo=1, hi=32)
    sensor_noise: float = setting(0.0, "m", "standard deviation of Gaussian noise (at most "
                                  f"{100 * SENSOR_NOISE_MAX:g} % of sensor_range)",
                                  sign="nonneg")
    sensor_bias: float = setting(0.0, "m", "constant sensor offset (|bias| at most "
                                 f"{100 * SENSOR_BIAS_MAX:g} % of sensor_range)")
    seed: int = setting(1, "", "noise seed", lo=0, hi=INT_MAX)
    substeps: int = setting(20, "", "at most this many RK4 steps per control period where the valve pressure "
                                    "varies (the plant takes max(4, 4 T / valve_tau, T / its fastest pole's "
                                    "time constant)); constant pressure is solved exactly", lo=1, hi=10000)
    x0: float | None = setting(None, "m", "initial position (unset: static equilibrium at the first command), "
                                          "within the sensor span")

    # Not fields: the bounds of the transport delay (above), kept here for the plant's users.
    DELAY_MAX = DELAY_MAX
    DELAY_HISTORY = DELAY_HISTORY


@dataclass(frozen=True)
class VerifyConfig:
    """How ``esostc verify`` exercises the generated code."""

    vectors: int = setting(10000, "", "random open-loop vectors (edge cases are added to these)",
                           lo=100, hi=VECTORS_MAX)
    seed: int = setting(12345, "", "seed of the random vectors", lo=0, hi=INT_MAX)
    duration: float = setting(8.0, "s", f"closed-loop run (at least one control period, at most {DURATION_MAX:g} s "
                                            f"and {RUN_STEPS_MAX} periods)")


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
    """[robust]: the Monte Carlo study over [uncertainty] (``esostc robust``).

    Neither [robust] nor [uncertainty] enters ``Config.codegen_hash``: they choose what is
    simulated, never what C is emitted.  The spec bounds the settled metrics (after the first
    period of the reference); the defaults are about twice the paper's hardware ESO-STC figures
    of Table 1 (Error_a 4.63e-4 m, Error_b 1.6e-3 m), rounded."""

    samples: int = setting(256, "", "Monte Carlo samples (plants)", lo=1, hi=ROBUST_SAMPLES_MAX)
    seed: int = setting(0, "", "study seed: sample i uses SeedSequence(seed, spawn_key=(i,))", sign="nonneg")
    duration: float | None = setting(None, "s", "run length (unset: [verify] duration); one reference period "
                                                f"and {ROBUST_SETTLED_STEPS_MIN} sample periods at least, at most "
                                                f"{ROBUST_DURATION_MAX:g} s")
    error_a_max: float = setting(1e-3, "m", "spec on the settled Error_a = mean |x1d - x1|", sign="positive")
    error_b_max: float = setting(3e-3, "m", "spec on the settled Error_b = max |x1d - x1|", sign="positive")


@dataclass(frozen=True)
class TuneConfig:
    """[tune]: ``esostc tune``, CMA-ES over the ESO-STC gains against the p95
    settled Error_b over ``samples`` plants of [uncertainty] (the same plants for every candidate).

    Not part of ``Config.codegen_hash`` (it chooses gains, it emits nothing).  ``budget`` is the
    number of candidate gain sets evaluated, the starting gains included; the default keeps the
    default tune of examples/paper.toml within 10 minutes on 2 cores (docs/studies.md, Gain tuning)."""

    max_command_rate: float | None = setting(None, "bar/s", "RMS of (u[k]-u[k-1])/T (unset: 1.5x the starting "
                                                            "gains')", sign="positive")
    budget: int = setting(240, "", "candidate evaluations", lo=1, hi=TUNE_BUDGET_MAX)
    samples: int = setting(48, "", "plants per candidate", lo=1, hi=TUNE_SAMPLES_MAX)
    seed: int = setting(1, "", "plants: SeedSequence(seed, spawn_key=(i,)); also seeds CMA-ES", sign="nonneg")
    max_regression: float = setting(0.0, "", "no [envelope] case's p95 settled Error_b may exceed the starting "
                                             "gains' by more than this fraction", sign="nonneg", hi=10.0,
                                    note="a fraction", fmt="g")
    rho_margin: float = setting(1.0, "", "the super-twisting condition k2 >= rho_margin x |rho'| (|rho'| measured "
                                         "on the nominal plant with the candidate's gains) is imposed on the "
                                         "[reference] and each [envelope] case where the starting gains meet it "
                                         "(0: measured and reported, not imposed)",
                                sign="nonneg", hi=100.0, fmt="g")


# the [plant] keys esostc identify estimates unless told otherwise: the three-element model, the valve
IDENTIFY_FREE = ("f0", "f1", "k0", "k1", "b0i", "b0d", "valve_tau", "delay")


@dataclass(frozen=True)
class IdentifyConfig:
    """[identify]: ``esostc identify``, the plant estimated from a bench log (docs/identification.md).

    Not part of ``Config.codegen_hash``: it chooses what is estimated and when a fit is good enough,
    it emits nothing (the identified config's [plant] and [controller] g0 do)."""

    min_fit: float = setting(90.0, "%", "exit 0 when the NRMSE fit of the validation log (else of the log) is at "
                                        "least this", lo=0.0, hi=100.0, lo_open=True)
    free: tuple[str, ...] = setting(IDENTIFY_FREE, "", "the [plant] keys estimated (real-valued [plant] keys, each "
                                                       "once; --free overrides)")
    interval_floor: float = setting(0.05, "", "each written [uncertainty] range is at least +- this fraction of "
                                              "the estimate", lo=0.0, hi=1.0, hi_open=True,
                                    note="a fraction of the estimate", fmt="g")


@dataclass(frozen=True)
class IdentifiedLog:
    """One log of ``[[identification.logs]]``: what the identified model made of it."""

    role: str = setting("fit", "", "fit: a log the plant was estimated from; validation: the --validate log",
                        required=True, choices=("fit", "validation"))
    path: str = setting("", "", "the log file, relative to the config's folder (absolute when it cannot be)",
                        required=True)
    sha256: str = setting("", "", "the log file's SHA-256 (64 hex digits): report redraws it only while it matches",
                          required=True)
    fit: float = setting(0.0, "%", "NRMSE fit of the identified model to the log", required=True, hi=100.0)
    x0: float = setting(0.0, "m", "the start position fitted for the log (where its run starts at rest)",
                        required=True)
    lags_outside: int = setting(0, "", "residual autocorrelation lags outside the whiteness band", required=True,
                                lo=0, hi=INT_MAX)
    lags: int = setting(0, "", "lags checked", required=True, lo=0, hi=INT_MAX)
    band: float = setting(0.0, "", "the whiteness band +-1.96 / sqrt(samples)", required=True, sign="positive")


@dataclass(frozen=True)
class IdentifiedKey:
    """One estimate of ``[identification.estimates]`` (``key = {estimate = , low = , high = }``)."""

    key: str = ""               # the table's key: a real-valued [plant] key, or g0
    estimate: float = setting(0.0, "", "the estimate (the key's unit)", required=True)
    low: float = setting(0.0, "", "its 95 % interval, low end", required=True)
    high: float = setting(0.0, "", "its 95 % interval, high end", required=True)
    at_bound: bool = setting(False, "", "the fit left it at its upper bound (the interval is no confidence interval)")


@dataclass(frozen=True)
class IdentificationRecord:
    """[identification]: what ``esostc identify`` found, written into ID.toml for ``esostc report``.

    A record, not a setting: no command but report reads it, and it is not part of
    ``Config.codegen_hash``. It holds no date, so the same logs give the same file. Beside the keys
    below: ``[identification.estimates]`` (one inline table per estimated key, and g0 when f1 is
    estimated: ``f1 = {estimate = 380.1, low = 379.2, high = 381.0}``) and one ``[[identification.logs]]``
    table per log."""

    free: tuple[str, ...] = setting(IDENTIFY_FREE, "", "the [plant] keys estimated", required=True)
    min_fit: float = setting(90.0, "%", "[identify] min_fit the fit was judged against", required=True,
                             lo=0.0, hi=100.0, lo_open=True)
    mass: float = setting(0.0, "kg", "mass + load the estimates are scaled to (the config's)", required=True,
                          sign="positive")
    residual_std: float = setting(0.0, "m", "the residual's standard deviation", required=True, sign="nonneg")
    sensor_noise: float = setting(0.0, "m", "the residual's spread less the sensor's quantisation", required=True,
                                  sign="nonneg")
    residual: str = setting("white", "", "the whiteness verdict over every log (coloured: written with "
                                         "--allow-coloured-residual)", required=True, choices=("white", "coloured"))
    estimates: tuple[IdentifiedKey, ...] = ()
    logs: tuple[IdentifiedLog, ...] = ()


ENVELOPE_CASES_MAX = 64   # cases of [envelope]: each is a run per sample and controller
ENVELOPE_NAME = r"[a-z0-9][a-z0-9-]{0,31}"   # a case's name: a column of runs.csv (controller@name)
# the [[envelope.case]] keys that may be given as a range [low, high] (EnvelopeCase.points)
CASE_RANGE_KEYS = ("amplitude", "offset", "frequency", "force_amplitude", "force_frequency", "friction",
                   "sensor_noise")
REFERENCE_KINDS = ("sine", "step", "ramp", "trajectory")
FORCE_KINDS = ("none", "step", "sine")


@dataclass(frozen=True)
class EnvelopeCase:
    """One ``[[envelope.case]]``: a motion the muscle is asked for and what it suffers meanwhile.

    The reference: a sine (``amplitude``, ``offset``, ``frequency``; each unset key the [reference]'s),
    or a step of ``amplitude`` from ``offset`` at ``step_at``, a quintic (zero velocity and acceleration
    at both ends) over ``step_rise``, or a ramp of the same: constant speed between two blends of a
    quarter of ``step_rise`` each (the speed a quintic over each blend).  The force on the muscle (N, +
    lifts the load): none, a step of ``force_amplitude`` at ``force_at`` (a ramp over ``force_rise``), or
    a sine of ``force_amplitude`` at ``force_frequency`` from ``force_at`` on (unset: the middle of the
    run, whatever its length).
    Or the user's own trajectory: ``trajectory``, a CSV file of (time, position) points, the natural
    cubic spline through them (``codegen.config.trajectory``), which must cover the study's run.
    ``friction`` and ``sensor_noise`` replace the plant's (unset: the plant's, sampled or not)."""

    name: str = setting("", "", f"the case's name ({ENVELOPE_NAME}): runs.csv's columns are controller@name",
                        required=True)
    reference: str = setting("sine", "", "the reference: sine, step, ramp or trajectory (a file)",
                             choices=REFERENCE_KINDS)
    trajectory: str = setting("", "", "the reference's CSV file (reference = \"trajectory\"): header "
                                      "time,position (s, m), times from 0 increasing, through a natural cubic "
                                      "spline; relative to the config's folder")
    amplitude: float | None = setting(None, "m", "sine amplitude, or the step's (ramp's) height (unset: [reference] "
                                                 "amplitude)")
    offset: float | None = setting(None, "m", "sine offset, or where the step (ramp) starts (unset: [reference] "
                                              "offset)")
    frequency: float | None = setting(None, "Hz", "sine frequency (unset: [reference] frequency)", sign="positive")
    step_at: float = setting(1.0, "s", "when the step (ramp) starts", sign="nonneg")
    step_rise: float = setting(0.2, "s", "the step's (ramp's) transition time", sign="positive")
    force: str = setting("none", "", "the external force: none, step or sine", choices=FORCE_KINDS)
    force_amplitude: float = setting(0.0, "N", "the force step's height or the force sine's amplitude")
    force_at: float | None = setting(None, "s", "when the force step (or sine) starts (unset: the middle of the "
                                                "run)", sign="nonneg")
    force_rise: float = setting(0.0, "s", "the force step's ramp time (0: a step)", sign="nonneg")
    force_frequency: float = setting(1.0, "Hz", "the force sine's frequency", sign="positive")
    friction: float | None = setting(None, "N", "Coulomb friction of this case (unset: plant.friction)",
                                     sign="nonneg")
    sensor_noise: float | None = setting(None, "m", "sensor noise of this case (unset: plant.sensor_noise)",
                                         sign="nonneg")
    settled_after: float | None = setting(None, "s", "the settled metrics from this time on (unset: one period of "
                                                     "a sine; a step's start)", sign="nonneg")
    error_a_max: float | None = setting(None, "m", "this case's spec on the settled Error_a (unset: [robust]'s)",
                                        sign="positive")
    error_b_max: float | None = setting(None, "m", "this case's spec on the settled Error_b (unset: [robust]'s)",
                                        sign="positive")
    points: int = setting(1, "", "a grid: each of the keys given as [low, high] ("
                          + ", ".join(CASE_RANGE_KEYS) + ") takes this many values evenly over its range, "
                          "every combination a case of its own, named name-1, name-2, ... (1: no range)",
                          lo=1, hi=ENVELOPE_CASES_MAX)

    def motion(self, reference: ReferenceConfig) -> tuple[float, float, float]:
        """(amplitude, offset, frequency) of the case's reference, each unset key ``reference``'s (a
        step's frequency is [reference]'s too, and unused)."""
        return (reference.amplitude if self.amplitude is None else self.amplitude,
                reference.offset if self.offset is None else self.offset,
                reference.frequency if self.frequency is None else self.frequency)

    def force_start(self, duration: float) -> float:
        """When the force starts in a ``duration`` s run: ``force_at``, else the middle of the run."""
        return 0.5 * duration if self.force_at is None else self.force_at

    def settles_at(self, reference: ReferenceConfig) -> float:
        """When the settled metrics start, s: ``settled_after``, else one period of the sine, the step's
        start, or a trajectory's start (0)."""
        if self.settled_after is not None:
            return self.settled_after
        if self.reference == "trajectory":
            return 0.0
        return 1.0 / self.motion(reference)[2] if self.reference == "sine" else self.step_at


# the [plant] keys a case replaces (EnvelopeCase fields of those names; unset: the plant's, sampled or not)
CASE_PLANT_KEYS = ("friction", "sensor_noise")


@dataclass(frozen=True)
class EnvelopeConfig:
    """[envelope]: what the muscle will be asked to do and suffer beside the [reference] (``esostc robust``
    runs each sampled plant on the [reference] and on every case).  Not part of ``Config.codegen_hash``."""

    cases: tuple[EnvelopeCase, ...] = ()
    # per case, the [[envelope.case]] table it comes from (its index) and its point of that table's grid
    # (0: a table without a range); empty: each case its own table
    sources: tuple[tuple[int, int], ...] = field(default=(), compare=False)
    # the cases' trajectory files, read (``codegen.config.trajectory``), one per path: part of the config
    # (their points are what the runs follow), carried to the workers with it
    trajectories: tuple[Trajectory, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cases)

    def source_field(self, i: int) -> str:
        """The config field of case ``i`` for an error: its table, and its point of a grid (``[j]``: the
        case named name-j)."""
        table, point = self.sources[i] if i < len(self.sources) else (i, 0)
        return f"envelope.case[{table}]" + (f"[{point}]" if point else "")

    def trajectory(self, case: EnvelopeCase) -> Trajectory:
        """The points of ``case``'s trajectory file."""
        for tr in self.trajectories:
            if tr.path == case.trajectory:
                return tr
        raise KeyError(case.trajectory)


_OFF = {"sign": "nonneg", "note": "0: off", "fmt": "g"}


@dataclass(frozen=True)
class FirmwareConfig:
    """[firmware]: the valve-driver board of ``esostc firmware`` and ``pil`` (``board_config.h``).

    A key left at ``None`` takes the value stated beside it: derived from the other sections, or
    the target board's (``codegen.boards``: STM32F405 for cortex-m4f, STM32G071 for cortex-m0plus).
    Not part of ``Config.codegen_hash``: it changes no controller C (``board_config.h`` carries a
    hash of its own values)."""

    # position sensor: x = sensor_offset + counts / sensor_counts_per_m, over [plant] sensor_bits
    sensor_counts_per_m: float | None = setting(None, "1/m", "ADC counts per m (unset: 2^sensor_bits / [plant] "
                                                             "sensor_range)", sign="positive")
    sensor_offset: float | None = setting(None, "m", "position read at count 0 (unset: [plant] sensor_min, as the "
                                                     "simulated sensor)")
    sensor_margin: float = setting(1.0 / 1024.0, "", "counts within this fraction of full scale of a rail: "
                                                     "wiring fault", lo=0.0, hi=0.5, hi_open=True,
                                   note="a fraction of full scale", fmt="g")
    # plausible positions: [ranges] y within the span, less this fraction of the span from each end (0: all of
    # [ranges] y; the vented muscle, about -42 mm for the paper, stays plausible)
    sensor_plausible: float = setting(0.0, "", "plausible positions: [ranges] y less this fraction of the span "
                                               "from each end", lo=0.0, hi=0.5, hi_open=True,
                                      note="a fraction of the span", fmt="g")
    sensor_max_rate: float = setting(1.0, "m/s", "plausible |velocity|", sign="positive")
    # the paper's sine never repeats a count for more than ~20 samples; a noise-free plant at rest does
    stuck_time: float = setting(0.5, "s", "identical counts for this long: stuck sensor (0: off)", **_OFF)
    stroke_limit: float | None = setting(None, "m", "highest position before the firmware vents (unset: the "
                                                    f"reference's maximum + {STROKE_MARGIN * 1000:g} mm), above the "
                                                    "reference's maximum")
    # pressure valve: bar = valve_offset + valve_bar_per_volt * valve_amp_gain * valve_vref * counts / (2^bits - 1)
    valve_dac_bits: int = setting(12, "", "DAC resolution, bits (STM32F405, STM32G071: 12)", lo=1, hi=16)
    valve_vref: float = setting(3.3, "V", "DAC full scale", sign="positive")
    valve_amp_gain: float = setting(3.03030303, "V/V", "DAC to valve input (10 V / 3.3 V)", sign="positive")
    valve_bar_per_volt: float = setting(0.6, "bar/V", "at the valve input (Festo VPPM 0..10 V = 0..6 bar)",
                                        sign="positive")
    valve_offset: float = setting(0.0, "bar", "pressure at DAC count 0")
    valve_slew: float = setting(600.0, "bar/s", "valve slew limit (0: off); keep it above the loop's largest |du|/T",
                                **_OFF)
    disable_valve_on_fault: bool = setting(False, "", "false: keep the valve powered so that it vents actively")
    # timing
    core_clock_hz: int | None = setting(None, "Hz", "core clock (unset: the board's: 168 MHz, 64 MHz)",
                                        lo=1, hi=CLOCK_MAX)
    timer_clock_hz: int | None = setting(None, "Hz", "sample timer's counter clock (unset: the board's: 84 MHz "
                                                     "TIM2, 1 MHz TIM3)", lo=1, hi=CLOCK_MAX)
    adc_channel: int | None = setting(None, "", "ADC input of the position sensor (unset: the port's, 0 = PA0)",
                                      lo=0, hi=18, what="an ADC input")
    dac_channel: int | None = setting(None, "", "DAC output of the valve setpoint (unset: the port's, 1 = PA4)",
                                      choices=(1, 2), what="DAC output")
    cycle_budget: float = setting(0.8, "", "fraction of a period a step may take before it is an overrun",
                                  lo=0.0, hi=1.0, lo_open=True, note="a fraction of the period", fmt="g")
    renorm_interval: int = setting(16, "samples", "reference generator: renormalise the rotation every N samples",
                                   lo=1, hi=65535)

    STROKE_MARGIN = STROKE_MARGIN   # not a field: the default stroke limit's margin above the reference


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
    "identify": IdentifyConfig,
}
# Sections that are not one dataclass of fixed keys ([uncertainty] maps any [plant] key to a range;
# [identification] is a record of tables, codegen.config.identification).
TABLE_SECTIONS = ("uncertainty", "identification", "envelope")

# Gains and period must be stated: a silently defaulted gain is a surprise on a real rig.
REQUIRED_CONTROLLER_KEYS = tuple(f.name for f in dataclasses.fields(ControllerConfig) if spec_of(f).required)

