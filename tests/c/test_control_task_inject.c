/**
 * @file test_control_task_inject.c
 * @brief The fault-injection hook of control_task (built with -DFW_FAULT_INJECTION=1, as the
 *        host simulator and the PIL image are): control_task_inject_nan() makes exactly the next
 *        controller output NaN, which latches CONTROL_FAULT_CONTROLLER and vents in that step.
 */
#include "test_util.h"

#include "board_config.h"
#include "control_task.h"
#include "esostc_fake.h"
#include "hal_host.h"

#if !defined(FW_FAULT_INJECTION) || (FW_FAULT_INJECTION == 0)
#error "build this test with -DFW_FAULT_INJECTION=1"
#endif

static control_task_t g_task;
static control_task_config_t g_cfg;

static int setup(void **state)
{
    (void)state;
    const control_task_config_t c = BOARD_CONTROL_TASK_CONFIG_INIT;
    g_cfg = c;
    g_cfg.valve.slew_bar_per_s = 0.0f;
    g_cfg.sensor.stuck_samples = 0U;
    hal_host_reset();
    esostc_fake_reset();
    esostc_fake_set_output(3.0f);
    assert_int_equal(control_task_init(&g_task, &g_cfg), CONTROL_TASK_OK);
    hal_host_set_adc(sensor_position_to_counts(&g_cfg.sensor, 0.015f));
    return 0;
}

static void test_inject_nan_vents_in_the_same_step(void **state)
{
    (void)state;
    control_task_step(&g_task);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
    assert_int_equal(hal_host_get_dac(), valve_bar_to_counts(&g_cfg.valve, 3.0f));
    control_task_inject_nan(&g_task);
    control_task_step(&g_task);
    assert_int_equal(control_task_first_fault(&g_task), CONTROL_FAULT_CONTROLLER);
    assert_int_equal(hal_host_get_dac(), valve_safe_counts(&g_task.valve));
    assert_true(control_task_telemetry(&g_task).u_bar != control_task_telemetry(&g_task).u_bar);
}

static void test_inject_is_one_shot(void **state)
{
    (void)state;
    control_task_inject_nan(&g_task);
    control_task_step(&g_task);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_CONTROLLER);
    assert_int_equal(control_task_fault_clear(&g_task), CONTROL_TASK_OK);
    control_task_step(&g_task);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
    assert_int_equal(hal_host_get_dac(), valve_bar_to_counts(&g_cfg.valve, 3.0f));
}

static void test_inject_waits_for_a_controller_step(void **state)
{
    (void)state;
    /* while a sensor fault is latched the controller does not run: the hook stays armed */
    hal_host_set_adc(0U);
    control_task_inject_nan(&g_task);
    control_task_step(&g_task);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_SENSOR);
    hal_host_set_adc(sensor_position_to_counts(&g_cfg.sensor, 0.015f));
    assert_int_equal(control_task_fault_clear(&g_task), CONTROL_TASK_OK);
    control_task_step(&g_task);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_CONTROLLER);
}

static void test_inject_null_ignored(void **state)
{
    (void)state;
    control_task_inject_nan(NULL);
    control_task_step(&g_task);
    assert_int_equal(control_task_faults(&g_task), CONTROL_FAULT_NONE);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_inject_nan_vents_in_the_same_step, setup),
        cmocka_unit_test_setup(test_inject_is_one_shot, setup),
        cmocka_unit_test_setup(test_inject_waits_for_a_controller_step, setup),
        cmocka_unit_test_setup(test_inject_null_ignored, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
