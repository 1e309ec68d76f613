/*
 * Undefined-behaviour / safety harness of the hand-written firmware modules, host port.
 *
 *   fuzz_firmware N [SEED]      N inputs per target (sensor, valve, trajectory, control_task)
 *
 * Built with -fsanitize=address,undefined -fno-sanitize-recover=all (tests/fuzz/build_firmware.sh)
 * with the firmware sources (src, ports/host/hal_host.c) and the generated float32 controller, so
 * any sanitizer report aborts the run. Checks (a violation prints FAIL, exit status 1):
 *   sensor      counts over the whole uint16 range (at and beyond the ADC range: the board's
 *               16-bit config and a 12-bit one, where every count above 4095 is beyond the ADC),
 *               plus sensor_position_to_counts() of arbitrary floats: S1 the position is finite;
 *               S2 counts outside [min_counts, max_counts] are flagged SENSOR_FAULT_COUNTS_RANGE;
 *               S3 a sample without fault lies within [min_position_m, max_position_m];
 *               S4 position_to_counts() stays within [0, 2^adc_bits - 1].
 *   valve       commands: NaN, +/-inf, huge, negative, subnormal, random bit patterns, in range;
 *               V1 the DAC counts are within [0, 2^dac_bits - 1]; V2 a non-finite command latches
 *               the safe state (safe counts) and V3 it stays latched (safe counts) for any later
 *               command until valve_fault_clear(); V4 the applied pressure is finite and within
 *               [p_min, p_max].
 *   trajectory  random configs (valid and invalid: NaN/inf/huge fields) and runs of steps:
 *               T1 after a successful init every point is finite; T2 a refused config gives zeros.
 *   control     control_task with the generated controller on the host HAL: random ADC counts
 *               (whole range), ADC read failures, pending overruns, execution times over the
 *               budget, occasional fault clears. C1 the DAC value is within the 12-bit range;
 *               C2 the telemetry's u is finite; C3 with a fault latched the DAC holds the safe
 *               counts; C4 fault bits never drop without control_task_fault_clear(); C5 an ADC
 *               failure or counts outside the sensor range latch their fault in that step.
 * Deterministic: splitmix64 PRNG seeded from SEED (default 1).
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "board_config.h"
#include "control_task.h"
#include "hal_host.h"
#include "sensor.h"
#include "trajectory.h"
#include "valve.h"
#include "fuzz_common.h"

#define MAX_REPORTED 20UL

static unsigned long g_failures;

static void fail(const char *target, const char *what, unsigned long i, double value)
{
    g_failures++;
    if (g_failures <= MAX_REPORTED) {
        printf("FAIL %s %s at input %lu (value %a)\n", target, what, i, value);
    }
}

/* a float from: special values, huge, negative, subnormal, random bits, or [lo, hi] */
static float draw_float(float lo, float hi)
{
    static const float specials[] = { 0.0f, -0.0f, FLT_MIN, -FLT_MIN, FLT_MAX, -FLT_MAX, 1.0e-45f, -1.0e-45f,
                                      1.0e30f, -1.0e30f, 1.0e6f, -1.0e6f, -1.0f };
    const uint32_t p = rng_below(100U);
    float f;
    if (p < 8U) {
        f = NAN;
    } else if (p < 12U) {
        f = (rng_below(2U) == 0U) ? INFINITY : -INFINITY;
    } else if (p < 25U) {
        f = specials[rng_below((uint32_t)(sizeof specials / sizeof specials[0]))];
    } else if (p < 40U) {
        f = bits_to_float((uint32_t)rng_next());
    } else if (p < 50U) {
        f = -(hi - lo) * 10.0f * rng_unit();               /* negative */
    } else {
        f = lo + (hi - lo) * rng_unit();
    }
    return f;
}

static uint16_t g_prev_counts;

/* whole uint16 range (beyond a 12-bit ADC), the range corners +/- 1, or (6 in 10) a small step
   from the previous sample inside [min_counts, max_counts], so that plausible samples occur too */
static uint16_t draw_counts(const sensor_config_t *c)
{
    const uint32_t full = (1U << c->adc_bits) - 1U;
    const uint32_t p = rng_below(10U);
    uint32_t v;
    if (p < 3U) {
        v = (uint32_t)(rng_next() & 0xFFFFU);                /* whole uint16: beyond a 12-bit ADC */
    } else if (p < 5U) {
        static const int32_t d[] = { -1, 0, 1 };
        const uint32_t which = rng_below(5U);
        const uint32_t base = (which == 0U) ? 0U : ((which == 1U) ? c->min_counts
                             : ((which == 2U) ? c->max_counts : ((which == 3U) ? full : 0xFFFFU)));
        const int32_t x = (int32_t)base + d[rng_below(3U)];
        v = (x < 0) ? 0U : ((x > 0xFFFF) ? 0xFFFFU : (uint32_t)x);
    } else {
        const int32_t x = (int32_t)g_prev_counts + (int32_t)rng_below(41U) - 20;
        v = (x < (int32_t)c->min_counts) ? c->min_counts : ((x > (int32_t)c->max_counts) ? c->max_counts : (uint32_t)x);
    }
    g_prev_counts = (uint16_t)v;
    return (uint16_t)v;
}

static void fuzz_sensor(unsigned long n)
{
    const sensor_config_t c16 = BOARD_SENSOR_CONFIG_INIT;
    sensor_config_t c12 = c16;
    sensor_t s;
    unsigned long i;
    unsigned long flagged = 0UL;
    c12.adc_bits = 12U;
    c12.min_counts = 16U;
    c12.max_counts = 4079U;
    c12.gain_m_per_count = 0.2f / 4096.0f;
    for (i = 0UL; i < n; i++) {
        const sensor_config_t *c = ((i / 1000UL) % 2UL == 0UL) ? &c16 : &c12;
        if (i % 1000UL == 0UL) {
            if (sensor_init(&s, c) != SENSOR_OK) {
                fail("sensor", "board config refused", i, 0.0);
                return;
            }
        }
        {
            const uint16_t counts = draw_counts(c);
            const sensor_result_t r = sensor_convert(&s, counts);
            const uint16_t back = sensor_position_to_counts(c, draw_float(c->min_position_m, c->max_position_m));
            if (!isfinite(r.position_m)) {
                fail("sensor", "S1 position not finite", i, (double)r.position_m);
            }
            if (((counts < c->min_counts) || (counts > c->max_counts)) && ((r.faults & SENSOR_FAULT_COUNTS_RANGE) == 0U)) {
                fail("sensor", "S2 counts outside the range not flagged", i, (double)counts);
            }
            if ((r.faults == SENSOR_FAULT_NONE) && !((r.position_m >= c->min_position_m) && (r.position_m <= c->max_position_m))) {
                fail("sensor", "S3 unflagged position outside the plausible range", i, (double)r.position_m);
            }
            if ((uint32_t)back > ((1UL << c->adc_bits) - 1UL)) {
                fail("sensor", "S4 position_to_counts beyond the ADC range", i, (double)back);
            }
            flagged += (r.faults != SENSOR_FAULT_NONE) ? 1UL : 0UL;
        }
    }
    printf("FUZZ-SUMMARY target=sensor inputs=%lu flagged=%lu\n", n, flagged);
}

static void fuzz_valve(unsigned long n)
{
    valve_config_t c = BOARD_VALVE_CONFIG_INIT;
    valve_t v;
    unsigned long i;
    unsigned long latches = 0UL;
    uint32_t full;
    bool latched = false;
    c.offset_bar = -0.3f; /* safe counts != 0, so "safe" is distinguishable */
    full = (1U << c.dac_bits) - 1U;
    if (valve_init(&v, &c) != VALVE_OK) {
        fail("valve", "board config refused", 0UL, 0.0);
        return;
    }
    for (i = 0UL; i < n; i++) {
        const float cmd = draw_float(-1.0f, 7.0f);
        uint16_t counts;
        if (rng_below(200U) == 0U) {
            valve_fault_clear(&v);
            latched = false;
        }
        counts = valve_update(&v, cmd);
        if ((uint32_t)counts > full) {
            fail("valve", "V1 DAC counts beyond the DAC range", i, (double)counts);
        }
        if (!isfinite(cmd)) {
            if (!valve_is_latched(&v) || (counts != valve_safe_counts(&v))) {
                fail("valve", "V2 non-finite command did not latch the safe state", i, (double)cmd);
            }
            latches += latched ? 0UL : 1UL;
            latched = true;
        } else if (latched && (!valve_is_latched(&v) || (counts != valve_safe_counts(&v)))) {
            fail("valve", "V3 latch released without valve_fault_clear()", i, (double)cmd);
        } else {
            /* finite command, not latched: any counts within the range */
        }
        {
            const float a = valve_applied_bar(&v);
            if (!(isfinite(a) && (a >= c.p_min_bar) && (a <= c.p_max_bar))) {
                fail("valve", "V4 applied pressure not finite or outside [p_min, p_max]", i, (double)a);
            }
        }
        if ((uint32_t)valve_bar_to_counts(&c, cmd) > full) {
            fail("valve", "V1 valve_bar_to_counts beyond the DAC range", i, (double)cmd);
        }
    }
    printf("FUZZ-SUMMARY target=valve inputs=%lu latches=%lu\n", n, latches);
}

static void fuzz_trajectory(unsigned long n)
{
    unsigned long i = 0UL;
    unsigned long refused = 0UL, runs = 0UL;
    trajectory_t t;
    while (i < n) {
        trajectory_config_t c = BOARD_TRAJECTORY_CONFIG_INIT;
        const uint32_t len = 1U + rng_below(2000U);
        uint32_t k;
        const bool ok_cfg = (rng_below(2U) == 0U);
        c.kind = (trajectory_kind_t)rng_below(3U);
        if (ok_cfg) {
            c.sine_amplitude_m = 0.05f * rng_unit();
            c.sine_offset_m = 0.05f * rng_unit();
            c.sine_frequency_hz = 0.01f + 10.0f * rng_unit();
            c.sine_phase_rad = 6.0f * rng_unit() - 3.0f;
            c.renorm_interval = (uint16_t)(1U + rng_below(64U));
            c.ramp_start_m = 0.1f * rng_unit();
            c.ramp_end_m = 0.1f * rng_unit();
            c.ramp_duration_s = 5.0f * rng_unit();
        } else {
            c.sine_amplitude_m = draw_float(0.0f, 0.05f);
            c.sine_offset_m = draw_float(0.0f, 0.05f);
            c.sine_frequency_hz = draw_float(0.0f, 1000.0f);
            c.sine_phase_rad = draw_float(-1.0e4f, 1.0e4f);
            c.renorm_interval = (uint16_t)rng_below(70U);
            c.hold_position_m = draw_float(0.0f, 0.1f);
            c.ramp_start_m = draw_float(0.0f, 0.1f);
            c.ramp_end_m = draw_float(0.0f, 0.1f);
            c.ramp_duration_s = draw_float(0.0f, 1.0e5f);
            c.dt_s = (rng_below(4U) == 0U) ? draw_float(0.0f, 0.01f) : c.dt_s;
        }
        runs++;
        if (trajectory_init(&t, &c) != TRAJECTORY_OK) {
            const trajectory_point_t p = trajectory_step(&t);
            refused++;
            i++;
            if ((p.x != 0.0f) || (p.x_dot != 0.0f) || (p.x_ddot != 0.0f)) {
                fail("trajectory", "T2 refused config did not give zeros", i, (double)p.x);
            }
            continue;
        }
        for (k = 0U; (k < len) && (i < n); k++, i++) {
            const trajectory_point_t p = trajectory_step(&t);
            if (!(isfinite(p.x) && isfinite(p.x_dot) && isfinite(p.x_ddot))) {
                fail("trajectory", "T1 point not finite", i, (double)p.x);
            }
        }
    }
    printf("FUZZ-SUMMARY target=trajectory inputs=%lu runs=%lu refused=%lu\n", n, runs, refused);
}

static control_task_t g_task;

static void fuzz_control(unsigned long n)
{
    control_task_config_t cfg = BOARD_CONTROL_TASK_CONFIG_INIT;
    unsigned long i;
    unsigned long faulted = 0UL, clears = 0UL;
    cfg.valve.offset_bar = -0.3f;
    cfg.sensor.stuck_samples = 50U;
    hal_host_reset();
    if (control_task_init(&g_task, &cfg) != CONTROL_TASK_OK) {
        fail("control", "board config refused", 0UL, 0.0);
        return;
    }
    for (i = 0UL; i < n; i++) {
        const uint32_t before = control_task_faults(&g_task);
        const bool adc_fail = (rng_below(200U) == 0U);
        const uint16_t counts = (rng_below(50U) == 0U) ? draw_counts(&cfg.sensor)
                              : sensor_position_to_counts(&cfg.sensor, 0.015f + 0.001f * (rng_unit() - 0.5f));
        bool cleared = false;
        if ((before != CONTROL_FAULT_NONE) && (rng_below(5U) == 0U)) {
            (void)control_task_fault_clear(&g_task);
            cleared = true;
            clears++;
        }
        hal_host_set_adc(counts);
        hal_host_set_adc_fail(adc_fail);
        hal_host_set_tick_overrun(rng_below(500U) == 0U);
        hal_host_set_cycle_step((rng_below(500U) == 0U) ? (uint32_t)rng_next() : 0U);
        control_task_step(&g_task);
        {
            const uint32_t after = control_task_faults(&g_task);
            const control_task_telemetry_t tm = control_task_telemetry(&g_task);
            const uint16_t dac = hal_host_get_dac();
            if (dac > 4095U) {
                fail("control", "C1 DAC value beyond the 12-bit range", i, (double)dac);
            }
            if (!isfinite(tm.u_bar)) {
                fail("control", "C2 telemetry u not finite", i, (double)tm.u_bar);
            }
            if ((after != CONTROL_FAULT_NONE) && (dac != valve_safe_counts(&g_task.valve))) {
                fail("control", "C3 fault latched but DAC not at the safe counts", i, (double)dac);
            }
            if (!cleared && ((after & before) != before)) {
                fail("control", "C4 fault bits dropped without a clear", i, (double)before);
            }
            if (adc_fail && ((after & CONTROL_FAULT_ADC_READ) == 0U)) {
                fail("control", "C5 ADC failure not latched", i, 0.0);
            }
            if (!adc_fail && ((counts < cfg.sensor.min_counts) || (counts > cfg.sensor.max_counts)) &&
                ((after & CONTROL_FAULT_SENSOR) == 0U)) {
                fail("control", "C5 counts outside the sensor range not latched", i, (double)counts);
            }
            faulted += (after != CONTROL_FAULT_NONE) ? 1UL : 0UL;
        }
    }
    hal_host_set_adc_fail(false);
    printf("FUZZ-SUMMARY target=control_task inputs=%lu faulted_steps=%lu clears=%lu\n", n, faulted, clears);
}

int main(int argc, char **argv)
{
    unsigned long n;
    char *end = NULL;
    if (argc < 2 || argc > 3) {
        fprintf(stderr, "usage: %s N [SEED]\n", argv[0]);
        return 2;
    }
    n = strtoul(argv[1], &end, 10);
    if (end == argv[1] || *end != '\0' || n == 0UL) {
        fprintf(stderr, "fuzz_firmware: N must be a positive integer\n");
        return 2;
    }
    g_rng = (argc == 3) ? (uint64_t)strtoull(argv[2], NULL, 10) : 1ULL;
    {
        const uint64_t seed = g_rng;
        fuzz_sensor(n);
        fuzz_valve(n);
        fuzz_trajectory(n);
        fuzz_control(n);
        printf("FUZZ-SUMMARY firmware inputs_per_target=%lu seed=%llu failures=%lu\n", n, (unsigned long long)seed,
               g_failures);
    }
    return (g_failures == 0UL) ? 0 : 1;
}
