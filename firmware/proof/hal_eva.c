/**
 * @file hal_eva.c
 * @brief The HAL as Frama-C's Eva sees it (esostc prove): every reading any value of its type, every
 *        status any truth value, every write accepted. Not a port: it is never compiled for a board.
 */
#include <stdbool.h>
#include <stdint.h>

#include "__fc_builtin.h"
#include "hal.h"

void hal_init(void)
{
}

bool hal_adc_read(uint16_t *counts)
{
    *counts = (uint16_t)Frama_C_unsigned_int_interval(0U, 65535U);
    return Frama_C_nondet(0, 1) != 0;
}

void hal_dac_write(uint16_t counts)
{
    (void)counts;
}

void hal_valve_enable(bool enable)
{
    (void)enable;
}

bool hal_telemetry_write(const uint8_t *frame, uint32_t n)
{
    (void)frame;
    (void)n;
    return Frama_C_nondet(0, 1) != 0;
}

uint32_t hal_cycles_now(void)
{
    return Frama_C_unsigned_int_interval(0U, 0xFFFFFFFFU);
}

uint32_t hal_cycles_per_second(void)
{
    return Frama_C_unsigned_int_interval(1U, 0xFFFFFFFFU);
}

bool hal_tick_overrun_pending(void)
{
    return Frama_C_nondet(0, 1) != 0;
}

void hal_timer_start(uint32_t sample_rate_hz, hal_tick_fn_t fn)
{
    (void)sample_rate_hz;
    (void)fn;
}

uint32_t hal_irq_save_disable(void)
{
    return Frama_C_unsigned_int_interval(0U, 0xFFFFFFFFU);
}

void hal_irq_restore(uint32_t state)
{
    (void)state;
}

void hal_irq_enable(void)
{
}

void hal_irq_disable(void)
{
}

void hal_idle(void)
{
}
