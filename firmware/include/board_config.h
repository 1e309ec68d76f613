/**
 * @file board_config.h
 * @brief Default runtime configuration of the firmware.
 *
 * `esostc firmware` generates this file from the TOML configuration (templates/board_config.h.j2,
 * codegen/firmware.py); a build without it uses these hand-written defaults for the reference rig
 * (paper: Festo DMSP-20-200N muscle, Festo VPPM 0..6 bar valve, 16-bit position measurement) and
 * the STM32F405 board. Their values equal the generated ones for examples/paper.toml on the
 * cortex-m4f target (tests/host/test_single_source.py checks it): change both together.
 *
 * Calibration chains (all explicit):
 *  - Position: counts (16-bit, 0..65535) -> x = BOARD_SENSOR_OFFSET_M + counts * BOARD_SENSOR_GAIN_M_PER_COUNT.
 *    250 mm span (paper.toml [plant] sensor_range) over 16 bits (3.81 um/count) from -50 mm
 *    ([plant] sensor_min, the [firmware] sensor_offset default): -50 mm .. +200 mm, the span the
 *    simulated sensor reads (the model's muscle stretches to about -42 mm at 0 bar without load).
 *    Plausible positions: the controller's declared y range (paper.toml [ranges] y = -0.05 ..
 *    0.2 m) within the span, less [firmware] sensor_plausible (0) of the span from each end,
 *    i.e. -50 mm .. +200 mm, so that the vented muscle (about -42 mm) stays plausible; beyond
 *    the span's ends the rails catch it. The stm32f405 port reads its 12-bit ADC left-aligned,
 *    so counts stay 16-bit scaled.
 *  - Pressure: DAC code (12-bit, 0..4095) -> 0..3.3 V -> amplifier x 10/3.3 -> 0..10 V ->
 *    VPPM 0.6 bar/V -> 0..6 bar. Vent (safe state) = 0 bar = code 0.
 *
 * Notes for users of the defaults:
 *  - BOARD_SENSOR_STUCK_SAMPLES = 500 (0.5 s at 1 kHz, [firmware] stuck_time)
 *    assumes real ADC noise toggles the LSBs; a noise-free simulation of a plant at rest repeats
 *    counts and should set it to 0 (disabled).
 *  - BOARD_DT_S must equal the sample period the controller was generated for.
 *  - Plausibility monitor (plausibility.h): BOARD_STROKE_LIMIT_M = the reference's maximum
 *    (30 mm) + 5 mm; a reading that stays within +/- BOARD_PLAUS_BAND_COUNTS for at least
 *    BOARD_PLAUS_RESPONSE_SAMPLES (10 ms) while the command is more than BOARD_PLAUS_COMMAND_BAR
 *    (10 % of 0..6 bar) away for as long is stuck (CONTROL_FAULT_STUCK, vent): about 31 ms
 *    after the sensor freezes at the paper's operating point (t = 2 s), instead of the 0.5 s of
 *    BOARD_SENSOR_STUCK_SAMPLES. Nominal and [uncertainty] plants move the command by at most
 *    0.31 bar while the reading stands still.
 */
#ifndef BOARD_CONFIG_H
#define BOARD_CONFIG_H

#include <stddef.h>

#include "experiment.h"
#include "plausibility.h"
#include "sensor.h"
#include "trajectory.h"
#include "valve.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- timing ---- */
#define BOARD_SAMPLE_RATE_HZ        (1000U)      /**< control rate, Hz */
#define BOARD_DT_S                  (0.001f)      /**< control period, s (1 / BOARD_SAMPLE_RATE_HZ) */
#define BOARD_CORE_CLOCK_HZ         (168000000U) /**< STM32F405 core clock, Hz */
#define BOARD_CYCLE_BUDGET          (((BOARD_CORE_CLOCK_HZ / BOARD_SAMPLE_RATE_HZ) * 4U) / 5U) /**< 80 % of a period, cycles (134400) */
#define BOARD_DISABLE_VALVE_ON_FAULT (false)      /**< keep the valve powered so it vents actively */

/* ---- position sensor ---- */
#define BOARD_SENSOR_ADC_BITS         (16U)
#define BOARD_SENSOR_MIN_COUNTS       (64U)        /**< below: wiring fault (rail) */
#define BOARD_SENSOR_MAX_COUNTS       (65471U)     /**< above: wiring fault (rail) */
#define BOARD_SENSOR_GAIN_M_PER_COUNT (3.814697265625e-6f) /**< 0.25 m / 65536 counts */
#define BOARD_SENSOR_OFFSET_M         (-0.05f)     /**< position at 0 counts, m */
#define BOARD_SENSOR_MIN_POSITION_M   (-0.05f)     /**< plausible contraction range, m */
#define BOARD_SENSOR_MAX_POSITION_M   (0.2f)
#define BOARD_SENSOR_MAX_RATE_M_PER_S (1.0f)       /**< plausible |velocity|, m/s */
#define BOARD_SENSOR_STUCK_SAMPLES    (500U)       /**< identical samples = stuck; 0 disables */

/* ---- pressure valve ---- */
#define BOARD_VALVE_DAC_BITS       (12U)
#define BOARD_VALVE_DAC_VREF_V     (3.3f)          /**< DAC full-scale output, V */
#define BOARD_VALVE_AMP_GAIN       (3.03030303f)   /**< 10 V / 3.3 V */
#define BOARD_VALVE_BAR_PER_VOLT   (0.6f)          /**< VPPM: 6 bar / 10 V */
#define BOARD_VALVE_OFFSET_BAR     (0.0f)
#define BOARD_VALVE_P_MIN_BAR      (0.0f)
#define BOARD_VALVE_P_MAX_BAR      (6.0f)
#define BOARD_VALVE_SLEW_BAR_PER_S (600.0f)        /**< full range in 10 ms; 0 disables */
/** Pressure control_task_init() puts the valve at, and the controller's u0 when the loop closes
    (bumpless start): the pressure holding the muscle at rest at the reference's start (15 mm,
    no load, eq. 1); 0 would vent instead. */
#define BOARD_VALVE_INITIAL_BAR    (1.1769013f)

/* ---- reference (paper eq. 34) ---- */
#define BOARD_TRAJ_KIND             (TRAJECTORY_SINE)
#define BOARD_TRAJ_AMPLITUDE_M      (0.015f)
#define BOARD_TRAJ_OFFSET_M         (0.015f)
#define BOARD_TRAJ_FREQUENCY_HZ     (0.25f)
#define BOARD_TRAJ_PHASE_RAD        (0.0f)
#define BOARD_TRAJ_RENORM_INTERVAL  (16U)
#define BOARD_TRAJ_HOLD_M           (0.015f)
#define BOARD_TRAJ_RAMP_START_M     (0.0f)
#define BOARD_TRAJ_RAMP_END_M       (0.015f)
#define BOARD_TRAJ_RAMP_DURATION_S  (2.0f)

/* ---- plausibility monitor (plausibility.h) ---- */
#define BOARD_STROKE_LIMIT_M          (0.035f)     /**< position above = CONTROL_FAULT_STROKE (vent), m */
#define BOARD_PLAUS_BAND_COUNTS       (2U)         /**< reading within +/- this of its anchor = still */
#define BOARD_PLAUS_RESPONSE_SAMPLES  (10U)        /**< still this long before a command change counts */
#define BOARD_PLAUS_COMMAND_BAR       (0.6f)       /**< command change while still = stuck, bar; 0 disables */
#define BOARD_PLAUS_SAME_SAMPLES      (30U)        /**< identical counts this long ... */
#define BOARD_PLAUS_REFERENCE_M       (1.1444092e-05f) /**< ... while the reference moved more = stuck, m */

/** Initialiser for a sensor_config_t with the defaults. */
#define BOARD_SENSOR_CONFIG_INIT { \
    .adc_bits = BOARD_SENSOR_ADC_BITS, \
    .min_counts = BOARD_SENSOR_MIN_COUNTS, \
    .max_counts = BOARD_SENSOR_MAX_COUNTS, \
    .gain_m_per_count = BOARD_SENSOR_GAIN_M_PER_COUNT, \
    .offset_m = BOARD_SENSOR_OFFSET_M, \
    .min_position_m = BOARD_SENSOR_MIN_POSITION_M, \
    .max_position_m = BOARD_SENSOR_MAX_POSITION_M, \
    .max_rate_m_per_s = BOARD_SENSOR_MAX_RATE_M_PER_S, \
    .dt_s = BOARD_DT_S, \
    .stuck_samples = BOARD_SENSOR_STUCK_SAMPLES }

/** Initialiser for a valve_config_t with the defaults. */
#define BOARD_VALVE_CONFIG_INIT { \
    .dac_bits = BOARD_VALVE_DAC_BITS, \
    .dac_vref_v = BOARD_VALVE_DAC_VREF_V, \
    .amp_gain = BOARD_VALVE_AMP_GAIN, \
    .bar_per_volt = BOARD_VALVE_BAR_PER_VOLT, \
    .offset_bar = BOARD_VALVE_OFFSET_BAR, \
    .p_min_bar = BOARD_VALVE_P_MIN_BAR, \
    .p_max_bar = BOARD_VALVE_P_MAX_BAR, \
    .slew_bar_per_s = BOARD_VALVE_SLEW_BAR_PER_S, \
    .dt_s = BOARD_DT_S, \
    .initial_bar = BOARD_VALVE_INITIAL_BAR }

/** Initialiser for a trajectory_config_t with the defaults. */
#define BOARD_TRAJECTORY_CONFIG_INIT { \
    .kind = BOARD_TRAJ_KIND, \
    .dt_s = BOARD_DT_S, \
    .sine_amplitude_m = BOARD_TRAJ_AMPLITUDE_M, \
    .sine_offset_m = BOARD_TRAJ_OFFSET_M, \
    .sine_frequency_hz = BOARD_TRAJ_FREQUENCY_HZ, \
    .sine_phase_rad = BOARD_TRAJ_PHASE_RAD, \
    .renorm_interval = BOARD_TRAJ_RENORM_INTERVAL, \
    .hold_position_m = BOARD_TRAJ_HOLD_M, \
    .ramp_start_m = BOARD_TRAJ_RAMP_START_M, \
    .ramp_end_m = BOARD_TRAJ_RAMP_END_M, \
    .ramp_duration_s = BOARD_TRAJ_RAMP_DURATION_S }

/** Initialiser for a plausibility_config_t with the defaults. */
#define BOARD_PLAUSIBILITY_CONFIG_INIT { \
    .band_counts = BOARD_PLAUS_BAND_COUNTS, \
    .response_samples = BOARD_PLAUS_RESPONSE_SAMPLES, \
    .command_bar = BOARD_PLAUS_COMMAND_BAR, \
    .stroke_limit_m = BOARD_STROKE_LIMIT_M, \
    .same_samples = BOARD_PLAUS_SAME_SAMPLES, \
    .reference_m_max = BOARD_PLAUS_REFERENCE_M }

/* ---- identification experiment (experiment.h): none, normal operation ---- */
#define BOARD_EXPERIMENT_PROGRAM (NULL)

/** Initialiser for a control_task_config_t with the defaults (include control_task.h first). */
#define BOARD_CONTROL_TASK_CONFIG_INIT { \
    .sensor = BOARD_SENSOR_CONFIG_INIT, \
    .valve = BOARD_VALVE_CONFIG_INIT, \
    .trajectory = BOARD_TRAJECTORY_CONFIG_INIT, \
    .plausibility = BOARD_PLAUSIBILITY_CONFIG_INIT, \
    .cycle_budget = BOARD_CYCLE_BUDGET, \
    .disable_valve_on_fault = BOARD_DISABLE_VALVE_ON_FAULT, \
    .experiment = BOARD_EXPERIMENT_PROGRAM }

#ifdef __cplusplus
}
#endif

#endif /* BOARD_CONFIG_H */
