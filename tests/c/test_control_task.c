/**
 * @file test_control_task.c
 * @brief Unit tests of control_task with the host HAL and the esostc test double.
 */
#include "test_util.h"

#include "board_config.h"
#include "control_task.h"
#include "esostc_fake.h"
#include "hal_host.h"

static control_task_t g_task;
static control_task_config_t g_cfg;

/* ADC counts of a position with the task's sensor calibration */
static uint16_t adc_of(float pos_m)
{
    return sensor_position_to_counts(&g_cfg.sensor, pos_m);
}

static uint16_t dac_of(float p_bar)
{
    return valve_bar_to_counts(&g_cfg.valve, p_bar);
}

static uint16_t safe_dac(void)
{
    return dac_of(0.0f);
}

/* Default config with: no slew (DAC = counts(u)), valve offset so that vent != code 0,
   vented at init (initial_bar = 0; test_initial_pressure_* hold a pressure instead),
   stuck detection over 5 samples, budget 1000 cycles. */
static int setup(void **state)
{
    (void)state;
    const control_task_config_t c = BOARD_CONTROL_TASK_CONFIG_INIT;
    g_cfg = c;
    g_cfg.valve.slew_bar_per_s = 0.0f;
    g_cfg.valve.offset_bar = -0.3f;   /* 0 bar = 0.5 V = code 205 */
    g_cfg.valve.initial_bar = 0.0f;
    g_cfg.sensor.stuck_samples = 5U;
    g_cfg.sensor.max_position_m = 0.1f; /* a band inside the span: a position above it is measurable */
    g_cfg.cycle_budget = 1000U;
    hal_host_reset();
    esostc_fake_reset();
    assert_int_equal(control_task_init(&g_task, &g_cfg), CONTROL_TASK_OK);
    return 0;
}

/* One step with a fresh (non-stuck) ADC value around pos. */
static void step_at(float pos_m, uint32_t k)
{
    hal_host_set_adc((uint16_t)(adc_of(pos_m) + (uint16_t)(k & 1U)));
    control_task_step(&g_task);
}

static void run_normal(uint32_t n, float u)
{
    uint32_t k = 0U;
    esostc_fake_set_output(u);
    for (k = 0U; k < n; k++) {
        step_at(0.015f, k);
        assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
        assert_int_equal(hal_host_get_dac(), dac_of(u));
    }
}

static void assert_safe_latched(uint32_t fault_bits)
{
    assert_int_equal(hal_host_get_dac(), safe_dac());
    assert_true((control_task_faults(&g_task) & fault_bits) == fault_bits);
    assert_true(control_task_is_safe(&g_task));
    assert_true(valve_is_latched(&g_task.valve));
}

static void test_init_state(void **state)
{
    (void)state;
    assert_true(safe_dac() > 0U);
    assert_int_equal(hal_host_get_dac(), safe_dac());
    assert_true(hal_host_get_valve_enable());
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
    assert_int_equal(control_task_cycle_count(&g_task), 0U);
    assert_false(control_task_overrun(&g_task));
    assert_false(control_task_is_safe(&g_task));
    assert_int_equal(esostc_fake_init_calls(), 1U); /* placeholder init of the state only */
}

static void test_normal_path(void **state)
{
    (void)state;
    const uint32_t init_calls = esostc_fake_init_calls();
    esostc_fake_set_output(3.0f);
    hal_host_set_adc(adc_of(0.012f));
    control_task_step(&g_task);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
    assert_int_equal(hal_host_get_dac(), dac_of(3.0f));
    assert_int_equal(hal_host_get_dac_writes(), 2U); /* init + one step */
    /* the observer was initialised at the first measured position */
    assert_int_equal(esostc_fake_init_calls(), init_calls + 1U);
    ASSERT_NEAR(esostc_fake_last_init_y(), 0.012, 4e-6);
    ASSERT_NEAR(esostc_fake_last_init_u(), 0.0, 0.0); /* the valve held 0 bar (vented) */
    /* inputs to the controller: measurement and the reference at t = 0 */
    ASSERT_NEAR(esostc_fake_last_y(), 0.012, 4e-6);
    ASSERT_NEAR(esostc_fake_last_r(), 0.015, 1e-9);
    ASSERT_NEAR(esostc_fake_last_r_dot(), 0.015 * 6.283185307 * 0.25, 1e-8);
    ASSERT_NEAR(esostc_fake_last_r_ddot(), 0.0, 1e-9);
    /* second step: new output, no new observer init */
    esostc_fake_set_output(1.5f);
    hal_host_set_adc(adc_of(0.0125f));
    control_task_step(&g_task);
    assert_int_equal(hal_host_get_dac(), dac_of(1.5f));
    assert_int_equal(esostc_fake_init_calls(), init_calls + 1U);
    assert_int_equal(esostc_fake_step_calls(), 2U);
    assert_int_equal(control_task_cycle_count(&g_task), 2U);
    const control_task_telemetry_t tm = control_task_telemetry(&g_task);
    ASSERT_NEAR(tm.u_bar, 1.5, 0.0);
    ASSERT_NEAR(tm.applied_bar, 1.5, 0.0);
    assert_int_equal(tm.dac_counts, dac_of(1.5f));
    assert_int_equal(tm.adc_counts, adc_of(0.0125f));
    /* out-of-range controller output is clamped by the valve, not a fault */
    esostc_fake_set_output(9.0f);
    control_task_step(&g_task);
    assert_int_equal(hal_host_get_dac(), dac_of(6.0f));
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
}

static void test_slew_applied(void **state)
{
    (void)state;
    g_cfg.valve.slew_bar_per_s = 600.0f; /* 0.6 bar per sample */
    assert_int_equal(control_task_init(&g_task, &g_cfg), CONTROL_TASK_OK);
    esostc_fake_set_output(3.0f);
    step_at(0.015f, 0U);
    assert_int_equal(hal_host_get_dac(), dac_of(0.6f));
    step_at(0.015f, 1U);
    assert_int_equal(hal_host_get_dac(), dac_of(1.2f));
}

static void test_cycle_counter(void **state)
{
    (void)state;
    uint32_t k = 0U;
    for (k = 0U; k < 100U; k++) {
        step_at(0.015f, k);
        assert_int_equal(control_task_cycle_count(&g_task), k + 1U);
    }
    /* keeps counting while latched */
    hal_host_set_adc(0U);
    control_task_step(&g_task);
    control_task_step(&g_task);
    assert_int_equal(control_task_cycle_count(&g_task), 102U);
    /* wraps modulo 2^32 */
    g_task.cycle_count = UINT32_MAX;
    control_task_step(&g_task);
    assert_int_equal(control_task_cycle_count(&g_task), 0U);
}

static void test_sensor_out_of_range(void **state)
{
    (void)state;
    run_normal(10U, 4.0f);
    const uint32_t steps = esostc_fake_step_calls();
    const uint32_t writes = hal_host_get_dac_writes();
    hal_host_set_adc(10U); /* below min_counts (rail) */
    control_task_step(&g_task);
    /* safe within the same period: exactly one DAC write, and it is the vent value */
    assert_int_equal(hal_host_get_dac_writes(), writes + 1U);
    assert_safe_latched(CONTROL_FAULT_SENSOR);
    assert_true((control_task_sensor_faults(&g_task) & SENSOR_FAULT_COUNTS_RANGE) != 0U);
    assert_int_equal(control_task_first_fault(&g_task), CONTROL_FAULT_SENSOR);
    assert_int_equal(control_task_fault_cycle(&g_task), 11U);
    assert_int_equal(esostc_fake_step_calls(), steps); /* controller not run on a bad sample */
    /* latched: a good sample does not restore the output */
    step_at(0.015f, 0U);
    step_at(0.015f, 1U);
    assert_safe_latched(CONTROL_FAULT_SENSOR);
    assert_int_equal(esostc_fake_step_calls(), steps);
    /* clear: control resumes, observer re-initialised at the new measurement */
    const uint32_t inits = esostc_fake_init_calls();
    assert_int_equal(control_task_fault_clear(&g_task), CONTROL_TASK_OK);
    assert_true(hal_host_irq_enabled()); /* critical section restored */
    step_at(0.02f, 0U);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
    assert_int_equal(hal_host_get_dac(), dac_of(4.0f));
    assert_int_equal(esostc_fake_init_calls(), inits + 1U);
    ASSERT_NEAR(esostc_fake_last_init_y(), 0.02, 4e-6);
    ASSERT_NEAR(esostc_fake_last_init_u(), 0.0, 0.0); /* the safe state had vented the valve */
}

/* Bumpless start: control_task_init() puts the valve at its configured initial pressure, and the
   first step initialises the controller with it as u0; the first command slews from there. */
static void test_initial_pressure_is_held_and_is_u0(void **state)
{
    (void)state;
    g_cfg.valve.initial_bar = 1.25f;
    g_cfg.valve.slew_bar_per_s = 600.0f; /* 0.6 bar per sample */
    hal_host_reset();
    assert_int_equal(control_task_init(&g_task, &g_cfg), CONTROL_TASK_OK);
    assert_int_equal(hal_host_get_dac(), dac_of(1.25f));
    assert_true(hal_host_get_valve_enable());
    ASSERT_NEAR(control_task_telemetry(&g_task).applied_bar, 1.25, 0.0);
    assert_int_equal(control_task_telemetry(&g_task).dac_counts, dac_of(1.25f));
    esostc_fake_set_output(2.0f);
    step_at(0.015f, 0U);
    ASSERT_NEAR(esostc_fake_last_init_u(), 1.25, 0.0);
    ASSERT_NEAR(esostc_fake_last_init_y(), 0.015, 4e-6);
    assert_int_equal(hal_host_get_dac(), dac_of(1.85f)); /* slewed from 1.25 bar, not from 0 */
    /* after a fault and a clear, u0 is the vented 0 bar */
    hal_host_set_adc(10U);
    control_task_step(&g_task);
    assert_safe_latched(CONTROL_FAULT_SENSOR);
    assert_int_equal(control_task_fault_clear(&g_task), CONTROL_TASK_OK);
    step_at(0.015f, 1U);
    ASSERT_NEAR(esostc_fake_last_init_u(), 0.0, 0.0);
    assert_int_equal(hal_host_get_dac(), dac_of(0.6f));
}

/* The initial pressure must be 0 (vented) or a valve pressure: anything else is a config error. */
static void test_initial_pressure_checked(void **state)
{
    (void)state;
    control_task_t t;
    control_task_config_t c = g_cfg;
    c.valve.initial_bar = 6.5f; /* above p_max_bar */
    assert_int_equal(control_task_init(&t, &c), CONTROL_TASK_ERR_CONFIG);
    c.valve.initial_bar = -0.1f;
    assert_int_equal(control_task_init(&t, &c), CONTROL_TASK_ERR_CONFIG);
    c.valve.initial_bar = NAN;
    assert_int_equal(control_task_init(&t, &c), CONTROL_TASK_ERR_CONFIG);
    c.valve.initial_bar = 6.0f;
    assert_int_equal(control_task_init(&t, &c), CONTROL_TASK_OK);
    assert_int_equal(hal_host_get_dac(), dac_of(6.0f));
}

static void test_sensor_position_range_high(void **state)
{
    (void)state;
    run_normal(3U, 2.0f);
    /* counts fine, position just above the plausible range (max_position_m) */
    hal_host_set_adc(adc_of(g_cfg.sensor.max_position_m + 0.0005f));
    control_task_step(&g_task);
    assert_safe_latched(CONTROL_FAULT_SENSOR);
    /* the jump from 15 mm is also a rate fault */
    assert_true((control_task_sensor_faults(&g_task) & SENSOR_FAULT_POS_RANGE) != 0U);
}

static void test_sensor_rate(void **state)
{
    (void)state;
    run_normal(3U, 2.0f);
    hal_host_set_adc(adc_of(0.0165f)); /* 1.5 mm in one 1 ms sample > 1 m/s */
    control_task_step(&g_task);
    assert_safe_latched(CONTROL_FAULT_SENSOR);
    assert_int_equal(control_task_sensor_faults(&g_task), SENSOR_FAULT_RATE);
}

static void test_stuck_sensor(void **state)
{
    (void)state;
    uint32_t k = 0U;
    esostc_fake_set_output(2.0f);
    hal_host_set_adc(adc_of(0.015f));
    /* N - 1 = 4 identical samples: still running */
    for (k = 0U; k < 4U; k++) {
        control_task_step(&g_task);
        assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
        assert_int_equal(hal_host_get_dac(), dac_of(2.0f));
    }
    /* 5th: safe in that same step */
    control_task_step(&g_task);
    assert_safe_latched(CONTROL_FAULT_SENSOR);
    assert_int_equal(control_task_sensor_faults(&g_task), SENSOR_FAULT_STUCK);
    assert_int_equal(control_task_fault_cycle(&g_task), 5U);
    /* stays latched when the sensor moves again */
    step_at(0.016f, 1U);
    assert_safe_latched(CONTROL_FAULT_SENSOR);
}

/* Plausibility monitor (plausibility.h, board defaults: +/- 2 counts, 10 periods, 0.6 bar): a
   reading that stands still while the command moves latches CONTROL_FAULT_STUCK and vents in
   that same period, long before the identical-count window (here 5 samples: the reading
   flickers by one count, as a frozen converter's LSB may). */
static void test_stuck_reading_vents(void **state)
{
    (void)state;
    uint32_t k = 0U;
    /* the reading follows (0.1 mm per period): no fault however far the command moves */
    for (k = 0U; k < 30U; k++) {
        esostc_fake_set_output(1.0f + 0.1f * (float)k);
        step_at(0.010f + 0.0001f * (float)k, 0U);
        assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
    }
    /* frozen at the last reading (+/- 1 count) while the command is 1 bar below the anchor's 3.9 bar:
       judged once that lasted the response time (10 periods) */
    for (k = 1U; k < 10U; k++) {
        esostc_fake_set_output(2.9f);
        step_at(0.0129f, k);
        assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
        assert_int_equal(hal_host_get_dac(), dac_of(2.9f));
    }
    const uint32_t writes = hal_host_get_dac_writes();
    const uint32_t steps = esostc_fake_step_calls();
    esostc_fake_set_output(2.9f); /* 10 periods still and away */
    step_at(0.0129f, 10U);
    assert_int_equal(hal_host_get_dac_writes(), writes + 1U); /* vented in the same period */
    assert_safe_latched(CONTROL_FAULT_STUCK);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_STUCK);
    assert_int_equal(control_task_first_fault(&g_task), CONTROL_FAULT_STUCK);
    assert_int_equal(control_task_fault_cycle(&g_task), 40U);
    assert_int_equal(control_task_sensor_faults(&g_task), SENSOR_FAULT_NONE); /* not a sensor check */
    assert_int_equal(esostc_fake_step_calls(), steps + 1U); /* judged on this period's command */
    ASSERT_NEAR(control_task_telemetry(&g_task).u_bar, 2.9, 1e-6);
    /* latched while the reading moves again */
    step_at(0.0135f, 0U);
    assert_safe_latched(CONTROL_FAULT_STUCK);
    /* clear: the controller and the monitor's anchor restart at the next sample, so a still
       reading with a new command is judged from there */
    assert_int_equal(control_task_fault_clear(&g_task), CONTROL_TASK_OK);
    esostc_fake_set_output(1.0f);
    for (k = 0U; k < 12U; k++) {
        step_at(0.0135f, k);
        assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
    }
}

/* The stroke limit (BOARD_STROKE_LIMIT_M, the reference's maximum + 5 mm): a position above it
   latches CONTROL_FAULT_STROKE and vents in the same period; the sensor's plausible range
   (up to 100 mm) is not involved. */
static void test_stroke_limit_vents(void **state)
{
    (void)state;
    uint32_t k = 0U;
    float pos = 0.015f;
    esostc_fake_set_output(2.0f);
    /* up to the limit in 0.5 mm steps (the rate check allows 1 mm per period) */
    for (k = 0U; (pos + 0.0005f) < BOARD_STROKE_LIMIT_M; k++) {
        pos = 0.015f + 0.0005f * (float)k;
        step_at(pos, 0U);
        assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
        assert_int_equal(hal_host_get_dac(), dac_of(2.0f));
    }
    assert_true(control_task_telemetry(&g_task).y_m <= BOARD_STROKE_LIMIT_M);
    const uint32_t writes = hal_host_get_dac_writes();
    hal_host_set_adc(adc_of(BOARD_STROKE_LIMIT_M + 0.0002f));
    control_task_step(&g_task);
    assert_true(control_task_telemetry(&g_task).y_m > BOARD_STROKE_LIMIT_M);
    assert_int_equal(hal_host_get_dac_writes(), writes + 1U);
    assert_safe_latched(CONTROL_FAULT_STROKE);
    assert_int_equal(control_task_first_fault(&g_task), CONTROL_FAULT_STROKE);
    assert_int_equal(control_task_sensor_faults(&g_task), SENSOR_FAULT_NONE);
    /* latched below the limit again, until cleared */
    step_at(0.0345f, 0U);
    assert_safe_latched(CONTROL_FAULT_STROKE);
    assert_int_equal(control_task_fault_clear(&g_task), CONTROL_TASK_OK);
    step_at(0.0345f, 1U);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
    assert_int_equal(hal_host_get_dac(), dac_of(2.0f));
    /* a configured limit replaces the default: here 20 mm */
    g_cfg.plausibility.stroke_limit_m = 0.02f;
    assert_int_equal(control_task_init(&g_task, &g_cfg), CONTROL_TASK_OK);
    step_at(0.0199f, 0U);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
    step_at(0.0202f, 1U);
    assert_safe_latched(CONTROL_FAULT_STROKE);
}

static void test_adc_read_failure(void **state)
{
    (void)state;
    run_normal(3U, 2.0f);
    hal_host_set_adc_fail(true);
    control_task_step(&g_task);
    assert_safe_latched(CONTROL_FAULT_ADC_READ);
}

static void test_controller_nan(void **state)
{
    (void)state;
    run_normal(5U, 5.0f);
    const uint32_t writes = hal_host_get_dac_writes();
    esostc_fake_set_output(NAN);
    step_at(0.015f, 0U);
    assert_int_equal(hal_host_get_dac_writes(), writes + 1U);
    assert_safe_latched(CONTROL_FAULT_CONTROLLER);
    assert_int_equal(control_task_first_fault(&g_task), CONTROL_FAULT_CONTROLLER);
    /* latched: a finite output afterwards does not drive the valve, and the controller
       is no longer run */
    const uint32_t steps = esostc_fake_step_calls();
    esostc_fake_set_output(5.0f);
    step_at(0.015f, 1U);
    assert_safe_latched(CONTROL_FAULT_CONTROLLER);
    assert_int_equal(esostc_fake_step_calls(), steps);
    assert_int_equal(control_task_fault_clear(&g_task), CONTROL_TASK_OK);
    step_at(0.015f, 0U);
    assert_int_equal(hal_host_get_dac(), dac_of(5.0f));
}

static void test_controller_inf(void **state)
{
    (void)state;
    run_normal(2U, 5.0f);
    esostc_fake_set_output(-INFINITY);
    step_at(0.015f, 0U);
    assert_safe_latched(CONTROL_FAULT_CONTROLLER);
}

/* The generated float32 step returns U_MIN (a valid command) from a non-finite state: the task
   must look at the state after every step and latch CONTROLLER although the output is finite. */
static void test_controller_state_nonfinite(void **state)
{
    (void)state;
    run_normal(3U, 2.0f);
    assert_int_equal(esostc_fake_state_checks(), esostc_fake_step_calls()); /* checked after each step */
    const uint32_t writes = hal_host_get_dac_writes();
    esostc_fake_set_output(0.0f); /* U_MIN, as the generated step returns it then */
    esostc_fake_set_state_finite(false);
    step_at(0.015f, 0U);
    assert_int_equal(hal_host_get_dac_writes(), writes + 1U);
    assert_safe_latched(CONTROL_FAULT_CONTROLLER);
    assert_int_equal(control_task_first_fault(&g_task), CONTROL_FAULT_CONTROLLER);
    assert_true(control_task_telemetry(&g_task).u_bar == 0.0f); /* the output alone looked fine */
    /* latched: the state becoming finite again does not release it, the controller is not run */
    const uint32_t steps = esostc_fake_step_calls();
    esostc_fake_set_state_finite(true);
    esostc_fake_set_output(2.0f);
    step_at(0.015f, 1U);
    assert_safe_latched(CONTROL_FAULT_CONTROLLER);
    assert_int_equal(esostc_fake_step_calls(), steps);
    /* clear: the controller is re-initialised at the next sample and drives the valve again */
    const uint32_t inits = esostc_fake_init_calls();
    assert_int_equal(control_task_fault_clear(&g_task), CONTROL_TASK_OK);
    step_at(0.015f, 0U);
    assert_int_equal(esostc_fake_init_calls(), inits + 1U);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
    assert_int_equal(hal_host_get_dac(), dac_of(2.0f));
}

/* A non-finite output is found first; the state check is not needed then (one fault bit). */
static void test_controller_nan_output_and_state(void **state)
{
    (void)state;
    run_normal(1U, 2.0f);
    esostc_fake_set_output(NAN);
    esostc_fake_set_state_finite(false);
    step_at(0.015f, 0U);
    assert_safe_latched(CONTROL_FAULT_CONTROLLER);
    assert_int_equal(control_task_first_fault(&g_task), CONTROL_FAULT_CONTROLLER);
}

static void test_overrun_budget(void **state)
{
    (void)state;
    run_normal(3U, 3.0f);
    /* exactly at the budget: fine */
    hal_host_set_cycle_step(1000U);
    step_at(0.015f, 0U);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
    assert_int_equal(control_task_max_exec_cycles(&g_task), 1000U);
    /* one cycle more: overrun, safe within the same step */
    const uint32_t writes = hal_host_get_dac_writes();
    hal_host_set_cycle_step(1001U);
    step_at(0.015f, 1U);
    assert_int_equal(hal_host_get_dac_writes(), writes + 1U);
    assert_safe_latched(CONTROL_FAULT_OVERRUN);
    assert_true(control_task_overrun(&g_task));
    assert_int_equal(control_task_overrun_count(&g_task), 1U);
    /* the measurement survives counter wrap-around */
    assert_int_equal(control_task_fault_clear(&g_task), CONTROL_TASK_OK);
    assert_false(control_task_overrun(&g_task));
    hal_host_set_cycle_step(500U);
    hal_host_set_cycles(UINT32_MAX - 100U);
    step_at(0.015f, 0U);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
    assert_int_equal(hal_host_get_dac(), dac_of(3.0f));
}

static void test_overrun_budget_disabled(void **state)
{
    (void)state;
    g_cfg.cycle_budget = 0U;
    assert_int_equal(control_task_init(&g_task, &g_cfg), CONTROL_TASK_OK);
    hal_host_set_cycle_step(1000000U);
    run_normal(3U, 3.0f);
}

static void test_overrun_tick_pending(void **state)
{
    (void)state;
    run_normal(3U, 3.0f);
    hal_host_set_tick_overrun(true);
    step_at(0.015f, 0U);
    assert_safe_latched(CONTROL_FAULT_OVERRUN);
    assert_true(control_task_overrun(&g_task));
    hal_host_set_tick_overrun(false);
    step_at(0.015f, 1U);
    assert_safe_latched(CONTROL_FAULT_OVERRUN);
}

/* emulate the sample interrupt firing while the controller is still computing */
static void nested_tick(void)
{
    control_task_step(&g_task);
}

static void test_reentry(void **state)
{
    (void)state;
    run_normal(3U, 3.0f);
    const uint32_t writes = hal_host_get_dac_writes();
    const uint32_t cycles = control_task_cycle_count(&g_task);
    esostc_fake_set_hook(&nested_tick);
    step_at(0.015f, 0U);
    esostc_fake_set_hook(NULL);
    /* nested call vented at once, the outer step vented too */
    assert_int_equal(hal_host_get_dac_writes(), writes + 2U);
    assert_safe_latched(CONTROL_FAULT_REENTRY | CONTROL_FAULT_OVERRUN);
    assert_true(control_task_overrun(&g_task));
    assert_int_equal(control_task_cycle_count(&g_task), cycles + 1U); /* nested call not counted */
    assert_int_equal(esostc_fake_step_calls(), 4U);
    assert_false(g_task.in_step);
    /* re-entry flag seen directly (step interrupted before reaching the controller) */
    assert_int_equal(control_task_fault_clear(&g_task), CONTROL_TASK_OK);
    g_task.in_step = true;
    control_task_step(&g_task);
    assert_safe_latched(CONTROL_FAULT_REENTRY);
    g_task.in_step = false;
}

static void test_disable_valve_on_fault(void **state)
{
    (void)state;
    g_cfg.disable_valve_on_fault = true;
    assert_int_equal(control_task_init(&g_task, &g_cfg), CONTROL_TASK_OK);
    run_normal(2U, 3.0f);
    assert_true(hal_host_get_valve_enable());
    esostc_fake_set_output(NAN);
    step_at(0.015f, 0U);
    assert_safe_latched(CONTROL_FAULT_CONTROLLER);
    assert_false(hal_host_get_valve_enable());
    assert_int_equal(control_task_fault_clear(&g_task), CONTROL_TASK_OK);
    assert_true(hal_host_get_valve_enable());
}

static void test_default_keeps_valve_enabled(void **state)
{
    (void)state;
    hal_host_set_adc(0U);
    control_task_step(&g_task);
    assert_safe_latched(CONTROL_FAULT_SENSOR);
    assert_true(hal_host_get_valve_enable());
}

static void test_multiple_faults_same_step(void **state)
{
    (void)state;
    run_normal(2U, 3.0f);
    hal_host_set_tick_overrun(true);
    hal_host_set_adc(0U);
    control_task_step(&g_task);
    assert_int_equal(control_task_first_fault(&g_task), CONTROL_FAULT_SENSOR | CONTROL_FAULT_OVERRUN);
    hal_host_set_tick_overrun(false);
    /* a later, different fault is recorded but does not change the first one */
    assert_int_equal(control_task_fault_clear(&g_task), CONTROL_TASK_OK);
    step_at(0.015f, 0U);
    hal_host_set_adc_fail(true);
    control_task_step(&g_task);
    hal_host_set_adc_fail(false);
    hal_host_set_tick_overrun(true);
    step_at(0.015f, 1U);
    assert_int_equal(control_task_first_fault(&g_task), CONTROL_FAULT_ADC_READ);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_ADC_READ | CONTROL_FAULT_OVERRUN);
}

static void test_bad_config_and_null(void **state)
{
    (void)state;
    control_task_t t;
    control_task_config_t c = g_cfg;
    run_normal(2U, 3.0f);
    c.valve.p_max_bar = -1.0f;
    assert_int_equal(control_task_init(&t, &c), CONTROL_TASK_ERR_CONFIG);
    assert_int_equal(hal_host_get_dac(), 0U);
    assert_false(hal_host_get_valve_enable());
    assert_int_equal(control_task_faults(&t), CONTROL_FAULT_NOT_INIT);
    hal_dac_write(1234U);
    hal_valve_enable(true);
    control_task_step(&t);
    assert_int_equal(hal_host_get_dac(), 0U);
    assert_false(hal_host_get_valve_enable());
    assert_int_equal(control_task_fault_clear(&t), CONTROL_TASK_ERR_CONFIG);
    c = g_cfg;
    c.trajectory.sine_frequency_hz = -1.0f;
    assert_int_equal(control_task_init(&t, &c), CONTROL_TASK_ERR_CONFIG);
    c = g_cfg;
    c.sensor.gain_m_per_count = 0.0f;
    assert_int_equal(control_task_init(&t, &c), CONTROL_TASK_ERR_CONFIG);
    c = g_cfg;
    c.plausibility.command_bar = -0.5f;
    assert_int_equal(control_task_init(&t, &c), CONTROL_TASK_ERR_CONFIG);
    c = g_cfg;
    c.plausibility.stroke_limit_m = NAN;
    assert_int_equal(control_task_init(&t, &c), CONTROL_TASK_ERR_CONFIG);
    /* runtime configuration must match the generated controller (ESOSTC_* macros) */
    c = g_cfg;
    c.sensor.dt_s = 0.002f;
    c.valve.dt_s = 0.002f;
    c.trajectory.dt_s = 0.002f;
    assert_int_equal(control_task_init(&t, &c), CONTROL_TASK_ERR_CONFIG);
    c = g_cfg;
    c.valve.p_max_bar = 5.0f;
    assert_int_equal(control_task_init(&t, &c), CONTROL_TASK_ERR_CONFIG);
    c = g_cfg;
    c.valve.p_min_bar = -0.5f; /* wider than the controller range is fine */
    assert_int_equal(control_task_init(&t, &c), CONTROL_TASK_OK);
    assert_int_equal(control_task_init(NULL, &c), CONTROL_TASK_ERR_NULL);
    assert_int_equal(control_task_init(&t, NULL), CONTROL_TASK_ERR_NULL);
    control_task_step(NULL);
    assert_int_equal(control_task_fault_clear(NULL), CONTROL_TASK_ERR_NULL);
    assert_int_equal(control_task_faults(NULL), CONTROL_FAULT_NOT_INIT);
    assert_int_equal(control_task_cycle_count(NULL), 0U);
    assert_true(control_task_is_safe(NULL));
    assert_false(control_task_overrun(NULL));
    const control_task_telemetry_t tm = control_task_telemetry(NULL);
    assert_int_equal(tm.dac_counts, 0U);
}

static void tick_handler(void)
{
    control_task_step(&g_task);
}

static void test_timer_driven(void **state)
{
    (void)state;
    uint32_t k = 0U;
    hal_timer_start(BOARD_SAMPLE_RATE_HZ, &tick_handler);
    assert_int_equal(hal_host_timer_rate(), BOARD_SAMPLE_RATE_HZ);
    esostc_fake_set_output(2.5f);
    for (k = 0U; k < 50U; k++) {
        hal_host_set_adc((uint16_t)(adc_of(0.015f) + (uint16_t)(k & 1U)));
        assert_true(hal_host_tick());
    }
    assert_int_equal(control_task_cycle_count(&g_task), 50U);
    assert_int_equal(hal_host_get_dac(), dac_of(2.5f));
    /* masked interrupts: no tick delivered */
    const uint32_t irq = hal_irq_save_disable();
    assert_false(hal_host_tick());
    hal_irq_restore(irq);
    hal_timer_start(0U, NULL);
    assert_false(hal_host_tick());
}

#define T(fn) cmocka_unit_test_setup(fn, setup)

int main(void)
{
    const struct CMUnitTest tests[] = {
        T(test_init_state),
        T(test_normal_path),
        T(test_slew_applied),
        T(test_cycle_counter),
        T(test_sensor_out_of_range),
        T(test_initial_pressure_is_held_and_is_u0),
        T(test_initial_pressure_checked),
        T(test_sensor_position_range_high),
        T(test_sensor_rate),
        T(test_stuck_sensor),
        T(test_stuck_reading_vents),
        T(test_stroke_limit_vents),
        T(test_adc_read_failure),
        T(test_controller_nan),
        T(test_controller_inf),
        T(test_controller_state_nonfinite),
        T(test_controller_nan_output_and_state),
        T(test_overrun_budget),
        T(test_overrun_budget_disabled),
        T(test_overrun_tick_pending),
        T(test_reentry),
        T(test_disable_valve_on_fault),
        T(test_default_keeps_valve_enabled),
        T(test_multiple_faults_same_step),
        T(test_bad_config_and_null),
        T(test_timer_driven),
    };
    return cmocka_run_group_tests_name("control_task", tests, NULL, NULL);
}
