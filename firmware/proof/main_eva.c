/**
 * @file main_eva.c
 * @brief Frama-C Eva's entry to the firmware's control path (esostc prove): the board's configuration,
 *        control_task_init(), then PERIODS control periods, each on any ADC reading, any ADC status, any
 *        telemetry status, any cycle count and any overrun flag (hal_eva.c).
 */
#include "board_config.h"
#include "control_task.h"

#ifndef EVA_PERIODS
#define EVA_PERIODS (3U)
#endif

static control_task_t s_task;

int main(void)
{
    const control_task_config_t cfg = BOARD_CONTROL_TASK_CONFIG_INIT;
    (void)control_task_init(&s_task, &cfg);
    for (uint32_t k = 0U; k < EVA_PERIODS; ++k) {
        control_task_step(&s_task);
    }
    return 0;
}
