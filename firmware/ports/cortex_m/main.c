/**
 * @file main.c
 * @brief Firmware entry of the Cortex-M target ports (STM32F405, STM32G071): configure, then
 *        run the control step from the port's sample-timer update interrupt (TIM2 on the
 *        STM32F405, TIM3 on the STM32G071) at BOARD_SAMPLE_RATE_HZ. The main loop only sleeps.
 *        (The PIL port has its own entry, ports/pil/main_pil.c.)
 */
#include "board_config.h"
#include "control_task.h"
#include "hal.h"

/** The single control task instance (static allocation). */
static control_task_t s_task = { 0 };

static void main_on_tick(void)
{
    control_task_step(&s_task);
}

int main(void)
{
    const control_task_config_t cfg = BOARD_CONTROL_TASK_CONFIG_INIT;

    hal_irq_disable();
    hal_init();
    /* on a rejected configuration the task stays in CONTROL_FAULT_NOT_INIT: every tick then
       writes DAC 0 and keeps the valve disabled, so no further handling is needed here */
    (void)control_task_init(&s_task, &cfg);
    hal_timer_start(BOARD_SAMPLE_RATE_HZ, &main_on_tick);
    hal_irq_enable();

    /* deliberate endless loop: all work happens in the sample interrupt */
    for (;;) {
        hal_idle();
    }
}
