/**
 * @file hal_host.c
 * @brief Host port of hal.h, see hal_host.h.
 */
#include "hal_host.h"

#include <stddef.h>
#include <string.h>

static uint16_t      s_adc = 0U;
static bool          s_adc_fail = false;
static uint16_t      s_dac = 0U;
static uint32_t      s_dac_writes = 0U;
static bool          s_valve_enable = false;
static uint32_t      s_cycles = 0U;
static uint32_t      s_cycle_step = 0U;
static bool          s_tick_overrun = false;
static bool          s_irq_enabled = true;
static uint32_t      s_timer_rate = 0U;
static hal_tick_fn_t s_tick_fn = NULL;
static uint8_t       s_frame[TELEMETRY_FRAME_SIZE] = { 0 };
static uint32_t      s_frames = 0U;
static bool          s_link_busy = false;

void hal_host_reset(void)
{
    s_adc = 0U;
    s_adc_fail = false;
    s_dac = 0U;
    s_dac_writes = 0U;
    s_valve_enable = false;
    s_cycles = 0U;
    s_cycle_step = 0U;
    s_tick_overrun = false;
    s_irq_enabled = true;
    s_timer_rate = 0U;
    s_tick_fn = NULL;
    s_frames = 0U;
    s_link_busy = false;
    (void)memset(s_frame, 0, sizeof s_frame);
}

void hal_init(void)
{
    s_dac = 0U;
    s_valve_enable = false;
}

bool hal_adc_read(uint16_t *counts)
{
    bool ok = false;
    if (counts != NULL) {
        if (s_adc_fail) {
            *counts = 0U;
        } else {
            *counts = s_adc;
            ok = true;
        }
    }
    return ok;
}

void hal_dac_write(uint16_t counts)
{
    s_dac = counts;
    s_dac_writes++;
}

bool hal_telemetry_write(const uint8_t *frame, uint32_t n)
{
    bool taken = false;
    if ((frame != NULL) && (n == TELEMETRY_FRAME_SIZE) && (!s_link_busy)) {
        (void)memcpy(s_frame, frame, TELEMETRY_FRAME_SIZE);
        s_frames++;
        taken = true;
    }
    return taken;
}

const uint8_t *hal_host_get_telemetry(void)
{
    return s_frame;
}

uint32_t hal_host_get_telemetry_frames(void)
{
    return s_frames;
}

void hal_host_set_telemetry_busy(bool busy)
{
    s_link_busy = busy;
}

void hal_valve_enable(bool enable)
{
    s_valve_enable = enable;
}

uint32_t hal_cycles_now(void)
{
    const uint32_t now = s_cycles;
    s_cycles += s_cycle_step; /* unsigned wrap-around intended */
    return now;
}

uint32_t hal_cycles_per_second(void)
{
    return HAL_HOST_CYCLES_PER_SECOND;
}

bool hal_tick_overrun_pending(void)
{
    return s_tick_overrun;
}

void hal_timer_start(uint32_t sample_rate_hz, hal_tick_fn_t fn)
{
    if ((sample_rate_hz == 0U) || (fn == NULL)) {
        s_timer_rate = 0U;
        s_tick_fn = NULL;
    } else {
        s_timer_rate = sample_rate_hz;
        s_tick_fn = fn;
    }
}

uint32_t hal_irq_save_disable(void)
{
    const uint32_t state = s_irq_enabled ? 1U : 0U;
    s_irq_enabled = false;
    return state;
}

void hal_irq_restore(uint32_t state)
{
    s_irq_enabled = (state != 0U);
}

void hal_irq_enable(void)
{
    s_irq_enabled = true;
}

void hal_irq_disable(void)
{
    s_irq_enabled = false;
}

void hal_idle(void)
{
    /* nothing to wait for on the host */
}

void hal_host_set_adc(uint16_t counts)
{
    s_adc = counts;
}

void hal_host_set_adc_fail(bool fail)
{
    s_adc_fail = fail;
}

uint16_t hal_host_get_dac(void)
{
    return s_dac;
}

uint32_t hal_host_get_dac_writes(void)
{
    return s_dac_writes;
}

bool hal_host_get_valve_enable(void)
{
    return s_valve_enable;
}

void hal_host_set_cycles(uint32_t cycles)
{
    s_cycles = cycles;
}

void hal_host_set_cycle_step(uint32_t step)
{
    s_cycle_step = step;
}

void hal_host_set_tick_overrun(bool pending)
{
    s_tick_overrun = pending;
}

bool hal_host_irq_enabled(void)
{
    return s_irq_enabled;
}

uint32_t hal_host_timer_rate(void)
{
    return s_timer_rate;
}

bool hal_host_tick(void)
{
    bool called = false;
    if ((s_tick_fn != NULL) && s_irq_enabled) {
        s_tick_fn();
        called = true;
    }
    return called;
}
