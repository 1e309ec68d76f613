/**
 * @file test_control_task_experiment.c
 * @brief control_task in experiment mode (experiment.h) and its telemetry frame (telemetry.h):
 *        the valve follows a program with the controller at rest, the controller follows a
 *        reference program, every check stays active, and what init refuses.
 */
#include "test_util.h"

#include <string.h>

#include "board_config.h"
#include "control_task.h"
#include "esostc_fake.h"
#include "hal_host.h"

static control_task_t g_task;
static control_task_config_t g_cfg;

/* lead-in 3 samples at 1 bar, then 1 bar for 2 samples, a step to 3 bar, a ramp to 4 bar over 4 samples */
static const experiment_knot_t k_valve[] = { { 0U, 1.0f }, { 1U, 1.0f }, { 2U, 3.0f }, { 6U, 4.0f } };
static const experiment_program_t p_valve = { EXPERIMENT_VALVE, k_valve, 4U, 3U, 0.001f, 1.0f, 4.0f };
/* a reference from 10 mm to 20 mm over 10 samples */
static const experiment_knot_t k_ref[] = { { 0U, 0.010f }, { 10U, 0.020f } };
static const experiment_program_t p_ref = { EXPERIMENT_REFERENCE, k_ref, 2U, 0U, 0.001f, 0.010f, 0.020f };

static uint16_t dac_of(float p_bar)
{
    return valve_bar_to_counts(&g_cfg.valve, p_bar);
}

static uint16_t adc_of(float pos_m)
{
    return sensor_position_to_counts(&g_cfg.sensor, pos_m);
}

static control_task_status_t init_with(const experiment_program_t *prog)
{
    const control_task_config_t c = BOARD_CONTROL_TASK_CONFIG_INIT;
    g_cfg = c;
    g_cfg.valve.slew_bar_per_s = 0.0f; /* DAC = counts(u) */
    g_cfg.sensor.stuck_samples = 0U;
    g_cfg.experiment = prog;
    hal_host_reset();
    esostc_fake_reset();
    return control_task_init(&g_task, &g_cfg);
}

/* one step with a reading that moves by 3 counts every period (plausible whatever the command) */
static void step_moving(uint32_t k)
{
    hal_host_set_adc((uint16_t)(adc_of(0.015f) + (uint16_t)(3U * (k % 8U))));
    control_task_step(&g_task);
}

static void test_valve_program_drives_the_valve(void **state)
{
    (void)state;
    static const float expected[] = { 1.0f, 1.0f, 1.0f, 1.0f, 1.0f, 3.0f, 3.25f, 3.5f, 3.75f, 4.0f, 4.0f, 4.0f };
    static const uint8_t phase[] = { 0U, 0U, 0U, 1U, 1U, 1U, 1U, 1U, 1U, 1U, 2U, 2U };
    uint32_t k = 0U;
    assert_int_equal(init_with(&p_valve), CONTROL_TASK_OK);
    esostc_fake_set_output(5.5f); /* what the controller would say: never used */
    for (k = 0U; k < 12U; k++) {
        step_moving(k);
        assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
        assert_int_equal(hal_host_get_dac(), dac_of(expected[k]));
        assert_int_equal(control_task_telemetry(&g_task).experiment_phase, phase[k]);
        ASSERT_NEAR(control_task_telemetry(&g_task).u_bar, expected[k], 1e-6);
    }
    assert_int_equal(esostc_fake_step_calls(), 0U); /* the controller rests */
}

static void test_valve_program_keeps_the_checks(void **state)
{
    (void)state;
    uint32_t k = 0U;
    assert_int_equal(init_with(&p_valve), CONTROL_TASK_OK);
    /* a frozen reading while the program steps 2 bar away: stuck after the response time */
    for (k = 0U; k < 5U; k++) {
        hal_host_set_adc(adc_of(0.015f));
        control_task_step(&g_task);
    }
    for (k = 0U; k < BOARD_PLAUS_RESPONSE_SAMPLES - 1U; k++) {
        hal_host_set_adc(adc_of(0.015f));
        control_task_step(&g_task);
        assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
    }
    hal_host_set_adc(adc_of(0.015f));
    control_task_step(&g_task);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_STUCK);
    assert_int_equal(hal_host_get_dac(), valve_safe_counts(&g_task.valve)); /* vented */
    /* the stroke limit too */
    assert_int_equal(init_with(&p_valve), CONTROL_TASK_OK);
    hal_host_set_adc(adc_of(BOARD_STROKE_LIMIT_M + 0.002f));
    control_task_step(&g_task);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_STROKE);
}

static void test_reference_program_is_followed(void **state)
{
    (void)state;
    uint32_t k = 0U;
    assert_int_equal(init_with(&p_ref), CONTROL_TASK_OK);
    esostc_fake_set_output(2.0f);
    for (k = 0U; k < 14U; k++) {
        const float r = (k < 10U) ? (0.010f + 0.001f * (float)k) : 0.020f;
        step_moving(k);
        assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
        ASSERT_NEAR(esostc_fake_last_r(), r, 1e-7);
        ASSERT_NEAR(esostc_fake_last_r_dot(), (k < 10U) ? 1.0 : 0.0, 1e-5); /* 1 mm per ms */
        ASSERT_NEAR(esostc_fake_last_r_ddot(), 0.0, 0.0);
        assert_int_equal(hal_host_get_dac(), dac_of(2.0f)); /* the controller's command */
    }
    assert_int_equal(esostc_fake_step_calls(), 14U);
}

static void test_refused_programs(void **state)
{
    (void)state;
    static const experiment_knot_t too_high[] = { { 0U, 1.0f }, { 1U, 6.5f } };
    static const experiment_knot_t past_stroke[] = { { 0U, 0.010f }, { 1U, 0.036f } };
    experiment_program_t p = p_valve;
    p.knots = too_high;
    p.n_knots = 2U;
    p.value_max = 6.5f; /* above the valve's p_max */
    assert_int_equal(init_with(&p), CONTROL_TASK_ERR_CONFIG);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NOT_INIT);
    assert_int_equal(hal_host_get_dac(), 0U);
    p = p_ref;
    p.knots = past_stroke;
    p.value_max = 0.036f; /* above the stroke limit */
    assert_int_equal(init_with(&p), CONTROL_TASK_ERR_CONFIG);
    p = p_valve;
    p.dt_s = 0.002f; /* made for another period */
    assert_int_equal(init_with(&p), CONTROL_TASK_ERR_CONFIG);
    p = p_valve;
    p.n_knots = 0U;
    assert_int_equal(init_with(&p), CONTROL_TASK_ERR_CONFIG);
    assert_int_equal(init_with(NULL), CONTROL_TASK_OK); /* no program: normal operation */
}

static void test_telemetry_frame_per_period(void **state)
{
    (void)state;
    uint32_t k = 0U;
    uint8_t f[TELEMETRY_FRAME_SIZE];
    assert_int_equal(init_with(&p_valve), CONTROL_TASK_OK);
    for (k = 0U; k < 6U; k++) {
        step_moving(k);
    }
    assert_int_equal(hal_host_get_telemetry_frames(), 6U);
    (void)memcpy(f, hal_host_get_telemetry(), sizeof f);
    assert_int_equal(f[0], TELEMETRY_SYNC_0);
    assert_int_equal(f[1], TELEMETRY_SYNC_1);
    assert_int_equal(f[2] | (f[3] << 8), 6);                                  /* cycle count */
    assert_int_equal(f[4] | (f[5] << 8), control_task_telemetry(&g_task).adc_counts);
    assert_int_equal(f[6] | (f[7] << 8), dac_of(3.0f));
    assert_int_equal(f[12] | (f[13] << 8), 0);                                /* no fault */
    assert_int_equal(f[14], (uint8_t)(EXPERIMENT_PHASE_PROGRAM | TELEMETRY_OPEN_LOOP | TELEMETRY_VALVE_ON));
    assert_int_equal(f[16] | (f[17] << 8), telemetry_crc16(f, 16U));
    /* a busy link drops the frame; the step itself is unchanged, the drop counted */
    hal_host_set_telemetry_busy(true);
    step_moving(6U);
    step_moving(7U);
    assert_int_equal(hal_host_get_telemetry_frames(), 6U);
    assert_int_equal(control_task_telemetry_dropped(&g_task), 2U);
    assert_int_equal(hal_host_get_dac(), dac_of(3.5f));
    hal_host_set_telemetry_busy(false);
    step_moving(8U);
    assert_int_equal(hal_host_get_telemetry_frames(), 7U);
    assert_int_equal(control_task_telemetry_dropped(NULL), 0U);
}

#define T(fn) cmocka_unit_test(fn)

int main(void)
{
    const struct CMUnitTest tests[] = {
        T(test_valve_program_drives_the_valve),
        T(test_valve_program_keeps_the_checks),
        T(test_reference_program_is_followed),
        T(test_refused_programs),
        T(test_telemetry_frame_per_period),
    };
    return cmocka_run_group_tests_name("control_task_experiment", tests, NULL, NULL);
}
